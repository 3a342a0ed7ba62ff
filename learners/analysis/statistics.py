"""Statistics over seeds and layouts: reward-curve bands, censored quantiles and ratios of convergence
times, and interquartile means and medians across layouts with bootstrap intervals.

The rule for a seed that never converged (None) is one, here: it counts as beyond the budget
(+inf), later than every seed that converged. It stays in its group (never dropped) and moves
the quantiles up; a quantile that falls on such a seed, or interpolates towards one, is
infinite ("not reached").

Across layouts (a study's scenarios), the rule is one too: the interquartile mean (IQM, the mean
of the middle half, Agarwal et al., NeurIPS 2021) of every (layout, seed) value, with a
percentile bootstrap that resamples layouts, then seeds within each (:func:`iqm_interval`; the share
of (layout, seed) optimal has the same bootstrap, :func:`share_interval`); and
the median over layouts of one value per layout (a per-layout ratio), resampling layouts
(:func:`median_interval`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["curve_bands", "censored", "censored_quantiles", "censored_median", "censored_summary",
           "RatioEstimate", "median_ratio_interval", "ratio_of_medians", "Interval", "iqm", "iqm_interval", "share_interval", "median_interval"]


def curve_bands(rewards: np.ndarray, window: int = 1) -> np.ndarray:
    """``(3, E, k)`` median, 25th and 75th percentile over seeds of ``rewards (S, E, k)``.

    With ``window > 1`` each seed's curve is first smoothed by a trailing moving average.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    if window > 1 and rewards.shape[1] > 0:
        cumulative = np.cumsum(rewards, axis=1)
        lagged = np.zeros_like(cumulative)
        lagged[:, window:] = cumulative[:, :-window]
        counts = np.minimum(np.arange(1, rewards.shape[1] + 1), window)
        rewards = (cumulative - lagged) / counts[None, :, None]
    return _nan_percentiles(rewards, (50, 25, 75)) if rewards.size else np.zeros((3, *rewards.shape[1:]))


def _nan_percentiles(values: np.ndarray, percents: tuple[float, ...]) -> np.ndarray:
    """``np.nanpercentile(values, percents, axis=0)`` (linear interpolation, bit for bit) in array
    operations: numpy's own loops over every column in Python once a NaN is present (a seed that
    stopped early has NaN from then on), about 65 µs a column.

    Example:
        >>> _nan_percentiles(np.array([[1.0, np.nan], [3.0, 2.0], [np.nan, np.nan]]), (50, 25))
        array([[2. , 2. ],
               [1.5, 2. ]])
    """
    ordered = np.sort(values, axis=0)  # NaN last
    valid = np.count_nonzero(~np.isnan(values), axis=0)
    out = np.full((len(percents), *values.shape[1:]), np.nan)
    for row, percent in enumerate(percents):
        position = (valid - 1) * (percent / 100.0)
        below = np.floor(position).astype(np.intp)
        above = np.minimum(below + 1, np.maximum(valid - 1, 0))
        below = np.clip(below, 0, None)
        a = np.take_along_axis(ordered, below[None], axis=0)[0]
        b = np.take_along_axis(ordered, above[None], axis=0)[0]
        t = position - below
        step = b - a
        # numpy's _lerp: a + (b - a) t, from the far end when t >= 0.5, and a itself where a == b
        value = np.where(t >= 0.5, b - step * (1 - t), a + step * t)
        value = np.where(a == b, a, value)
        out[row] = np.where(valid > 0, value, np.nan)
    return out


@dataclass(frozen=True, slots=True)
class RatioEstimate:
    """``median(numerator) / median(denominator)`` over seeds, never-converged seeds censored.

    A seed that never converged counts as beyond the budget (+inf): it stays in its group and
    moves the median up. A median is "not reached" (inf) when half or more of its group never
    converged (with exactly half, the middle pair holds an infinite value).

    Attributes:
        ratio: the ratio of medians; inf when only the numerator's is not reached, 0 when only the
            denominator's is, None when neither is reached.
        low, high: percentile bootstrap interval (seeds resampled with replacement within each group,
            independently); a resample whose two medians are both not reached counts as 0 for ``low``
            and inf for ``high`` (unknown, so the interval widens).
        converged: ``(numerator, denominator)`` seeds that converged; ``seeds``: the group sizes.
    """

    ratio: float | None
    low: float
    high: float
    converged: tuple[int, int]
    seeds: tuple[int, int]

    def text(self, digits: int = 2) -> str:
        """``2.10 [1.80, 2.50] (20/20 vs 19/20 converged)``, or ``not reached (...)``."""
        counts = (f"{self.converged[0]}/{self.seeds[0]} vs {self.converged[1]}/{self.seeds[1]} converged")
        if self.ratio is None or math.isinf(self.ratio) or self.ratio == 0:
            side = "either" if self.ratio is None else ("the numerator" if self.ratio else "the denominator")
            return f"not reached by {side} ({counts})"
        return f"{self.ratio:.{digits}f} [{_bound(self.low, digits)}, {_bound(self.high, digits)}] ({counts})"


def _bound(x: float, digits: int) -> str:
    return "inf" if math.isinf(x) else f"{x:.{digits}f}"


def censored(values) -> np.ndarray:
    """Floats with None (never converged) as +inf."""
    return np.asarray([math.inf if v is None else float(v) for v in values], dtype=float)


def censored_quantiles(values, qs=(0.25, 0.5, 0.75)) -> tuple[float, ...]:
    """Quantiles (numpy's linear rule) with never-converged seeds as +inf; inf where the rule touches one."""
    a = np.sort(censored(values))
    if a.size == 0:
        raise ValueError("the quantiles of no seeds")
    out = []
    for q in qs:
        pos = q * (a.size - 1)
        lo, hi = int(math.floor(pos)), int(math.ceil(pos))
        if pos == lo:
            out.append(float(a[lo]))
        elif math.isinf(a[hi]):
            out.append(math.inf)
        else:
            out.append(float(a[lo] + (a[hi] - a[lo]) * (pos - lo)))
    return tuple(out)


def censored_median(values) -> float:
    """The median with never-converged seeds as +inf (inf: not reached)."""
    return censored_quantiles(values, (0.5,))[0]


def censored_summary(values, *, counts: bool = True) -> str:
    """``1,234 [IQR 1,000–1,500] (19/20 converged)``; ``not reached`` for a median that is not.

    Example:
        >>> censored_summary([100, 200, None, 300])
        '250 [IQR 175–inf] (3/4 converged)'
        >>> censored_summary([100, None, None])
        'not reached (1/3 converged)'
    """
    q25, q50, q75 = censored_quantiles(values)
    kept = sum(v is not None for v in values)
    suffix = f" ({kept}/{len(values)} converged)" if counts else ""
    if math.isinf(q50):
        return f"not reached{suffix}"
    return f"{q50:,.0f} [IQR {q25:,.0f}–{'inf' if math.isinf(q75) else f'{q75:,.0f}'}]{suffix}"


def median_ratio_interval(
    numerator, denominator, *, confidence: float = 0.95, resamples: int = 10_000, seed: int = 0,
) -> RatioEstimate:
    """The experience ratio of two learners (one value per seed, None = never converged), censored.

    See :class:`RatioEstimate`. Raises ValueError when a group is empty.

    Example:
        >>> median_ratio_interval([30, 40, None], [10, 10, 10], resamples=200).text()
        '4.00 [3.00, inf] (2/3 vs 3/3 converged)'
    """
    a, b = censored(numerator), censored(denominator)
    if a.size == 0 or b.size == 0:
        raise ValueError("both groups need at least one seed")
    rng = np.random.default_rng(seed)
    boot_a = _medians(a[rng.integers(0, a.size, (resamples, a.size))])
    boot_b = _medians(b[rng.integers(0, b.size, (resamples, b.size))])
    with np.errstate(invalid="ignore", divide="ignore"):
        ratios = boot_a / boot_b
    both = np.isnan(ratios)
    tail = (1 - confidence) / 2
    low = float(np.quantile(np.where(both, 0.0, ratios), tail, method="lower"))
    high = float(np.quantile(np.where(both, math.inf, ratios), 1 - tail, method="higher"))
    ratio = ratio_of_medians(numerator, denominator)
    return RatioEstimate(ratio, low, high, (int(np.isfinite(a).sum()), int(np.isfinite(b).sum())),
                         (int(a.size), int(b.size)))


def ratio_of_medians(numerator, denominator) -> float | None:
    """``censored_median(numerator) / censored_median(denominator)``: inf when only the numerator's is not
    reached, 0 when only the denominator's is, None when neither is.

    Example:
        >>> ratio_of_medians([30, 40, None], [10, 10, 10]), ratio_of_medians([None], [None])
        (4.0, None)
    """
    ma, mb = censored_median(numerator), censored_median(denominator)
    if math.isinf(ma) and math.isinf(mb):
        return None
    return math.inf if math.isinf(ma) else ma / mb


def _medians(samples: np.ndarray) -> np.ndarray:
    """Row medians with +inf entries (no NaN from inf - inf)."""
    ordered = np.sort(samples, axis=1)
    n = ordered.shape[1]
    if n % 2:
        return ordered[:, n // 2]
    lo, hi = ordered[:, n // 2 - 1], ordered[:, n // 2]
    return np.where(np.isinf(hi), math.inf, (lo + np.where(np.isinf(hi), 0.0, hi)) / 2)


@dataclass(frozen=True, slots=True)
class Interval:
    """An estimate with its percentile bootstrap interval (any of them may be inf: not reached).

    Attributes:
        value: the estimate on the data as given.
        low, high: the bootstrap interval's bounds.
        n: how many values (or layouts) it was taken over.
    """

    value: float
    low: float
    high: float
    n: int

    def text(self, digits: int = 2, *, thousands: bool = False) -> str:
        """``0.31 [0.25, 0.40]``; ``1,234 [1,000, 1,500]`` with ``thousands``; ``inf`` where not reached."""
        def show(x: float) -> str:
            if math.isinf(x):
                return "inf"
            return f"{x:,.0f}" if thousands else f"{x:.{digits}f}"

        return f"{show(self.value)} [{show(self.low)}, {show(self.high)}]"

    def to_dict(self) -> dict[str, float | int | None]:
        """Strict-JSON fields: an infinite bound as None."""
        return {"value": _json(self.value), "low": _json(self.low), "high": _json(self.high), "n": self.n}


def _json(x: float) -> float | None:
    return None if math.isinf(x) or math.isnan(x) else float(x)


def _trimmed_means(samples: np.ndarray) -> np.ndarray:
    """Row IQMs: the mean of each sorted row without its lowest and highest quarter (``int(n / 4)`` each)."""
    ordered = np.sort(samples, axis=1)
    n = ordered.shape[1]
    cut = int(0.25 * n)
    return ordered[:, cut:n - cut].mean(axis=1)


def iqm(values) -> float:
    """The interquartile mean: the mean of the middle half (scipy's ``trim_mean(x, 0.25)``), None as +inf.

    It is inf when a never-converged value lies in the middle half (more than a quarter never converged).

    Example:
        >>> iqm([1, 2, 3, 4, 100, None, 5, 6])
        4.5
        >>> iqm([1, None, None, 2])
        inf
    """
    a = censored(values)
    if a.size == 0:
        raise ValueError("the IQM of no values")
    return float(_trimmed_means(a[None, :])[0])


def _percentile_bounds(boot: np.ndarray, confidence: float) -> tuple[float, float]:
    tail = (1 - confidence) / 2
    return (float(np.quantile(boot, tail, method="lower")), float(np.quantile(boot, 1 - tail, method="higher")))


def _two_level(arrays: list[np.ndarray], statistic, resamples: int, seed: int) -> np.ndarray:
    """``(resamples,)`` ``statistic`` (rows of values -> one value per row) of two-level bootstrap samples:
    layouts drawn with replacement, then values within each drawn layout."""
    rng = np.random.default_rng(seed)
    sizes = {a.size for a in arrays}
    if len(sizes) == 1:  # the usual case: the same seeds on every layout, vectorized
        table, n = np.stack(arrays), sizes.pop()
        layouts = rng.integers(0, len(arrays), (resamples, len(arrays)))
        seeds = rng.integers(0, n, (resamples, len(arrays), n))
        return statistic(table[layouts[..., None], seeds].reshape(resamples, -1))
    boot = np.empty(resamples)
    for r in range(resamples):
        picked = [arrays[i] for i in rng.integers(0, len(arrays), len(arrays))]
        boot[r] = statistic(np.concatenate([a[rng.integers(0, a.size, a.size)] for a in picked])[None])[0]
    return boot


def iqm_interval(groups, *, confidence: float = 0.95, resamples: int = 2000, seed: int = 0) -> Interval:
    """The IQM of every value of every group (one group per layout, one value per seed, None never converged),
    with a two-level percentile bootstrap: layouts drawn with replacement, then seeds within each drawn layout.

    Example:
        >>> iqm_interval([[10, 12, 14], [20, 22, None]], resamples=200).text(1)
        '17.0 [11.0, inf]'
    """
    arrays = [censored(g) for g in groups]
    if not arrays or any(a.size == 0 for a in arrays):
        raise ValueError("the IQM needs at least one layout, each with at least one value")
    value = iqm(np.concatenate(arrays).tolist())
    low, high = _percentile_bounds(_two_level(arrays, _trimmed_means, resamples, seed), confidence)
    return Interval(value, low, high, len(arrays))


def share_interval(groups, *, confidence: float = 0.95, resamples: int = 2000, seed: int = 0) -> Interval:
    """The share of true values over every group (one group per layout, one flag per seed: optimal or not),
    with the bootstrap of :func:`iqm_interval` (layouts, then seeds within each drawn layout).

    Example:
        >>> share_interval([[True, True], [False, False]]).text()  # all on one layout, none on the other
        '0.50 [0.00, 1.00]'
        >>> share_interval([[True] * 10, [True] * 9 + [False]] * 12).text()
        '0.95 [0.92, 0.98]'
    """
    arrays = [np.asarray(g, dtype=bool).astype(np.float64) for g in groups]
    if not arrays or any(a.size == 0 for a in arrays):
        raise ValueError("a share needs at least one layout, each with at least one value")
    value = float(np.concatenate(arrays).mean())
    low, high = _percentile_bounds(_two_level(arrays, lambda rows: rows.mean(axis=1), resamples, seed), confidence)
    return Interval(value, low, high, len(arrays))


def median_interval(values, *, confidence: float = 0.95, resamples: int = 2000, seed: int = 0) -> Interval:
    """The median of one value per layout (inf allowed: not reached there), resampling layouts.

    Example:
        >>> median_interval([0.2, 0.3, 0.25, 0.4, float("inf")], resamples=200).text()
        '0.30 [0.20, inf]'
    """
    a = np.asarray([math.inf if v is None else float(v) for v in values], dtype=float)
    if a.size == 0:
        raise ValueError("the median of no layouts")
    rng = np.random.default_rng(seed)
    boot = _medians(a[rng.integers(0, a.size, (resamples, a.size))])
    low, high = _percentile_bounds(boot, confidence)
    return Interval(float(_medians(a[None, :])[0]), low, high, int(a.size))
