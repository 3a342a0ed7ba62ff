"""What the benchmark scripts share: a median timer and Spot's own pipeline, timed in a worker process."""

from __future__ import annotations

import json
import statistics
import time


def median_time(call, repeats: int, budget: float = 5.0) -> tuple[float, object]:
    """Median seconds of ``call()`` over up to ``repeats`` runs (fewer once past ``budget`` s)."""
    times, result, spent = [], None, 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - start)
        spent += times[-1]
        if spent > budget:
            break
    return statistics.median(times), result


def spot_worker(text: str, repeats: int, budget: float = 5.0) -> None:
    """Run in a subprocess: time Spot's LTLf pipeline on Spot-syntax ``text``; print JSON."""
    import spot

    def pipeline():
        aut = spot.translate(spot.from_ltlf(spot.formula(text), "alive"), "Buchi", "SBAcc", "Deterministic")
        aut = spot.to_finite(aut, "alive")
        return (aut if spot.is_complete(aut) else spot.complete(aut)).num_states()

    seconds, states = median_time(pipeline, repeats, budget)
    print(json.dumps({"seconds": seconds, "states": states}))
