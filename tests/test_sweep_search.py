"""`tlkit sweep` with a [search] table: a real Optuna study (TPE, median pruner) over a folder of layouts,
stored in the sweep folder and resumed; the bad-input paths of sweep files and --cluster."""

from __future__ import annotations

import json
import math
import sqlite3
import time
from pathlib import Path

import optuna
import pytest

from learners.analysis import statistics
from learners.runs.sweep import expand, load_sweep, parse_sweep
from learners.runs.sweep.backends import check_address
from learners.runs.sweep.search import STUDY_FILE, STUDY_NAME, objective_value, trial_cells
from tests.test_sweep_local import ROOT, assert_only_complete_cells, rows, tlkit
from tlkit.errors import ClusterError, SweepError

LAYOUTS = ROOT / "learners" / "layouts"
SEARCH = """[sweep]
scenarios = ["{layouts}"]
algos = ["semi", "centralized"]
seeds = 2
episodes = 60

[search]
trials = {trials}
objective = "optimal_share"
seed = 3
startup_trials = 1

[search.space]
"learning.alpha" = {{ low = 0.1, high = 1.0 }}
"learning.crm" = {{ choices = [false, true] }}
"""


def _layouts(folder: Path, n: int = 2) -> Path:
    target = folder / "layouts"
    target.mkdir()
    for path in sorted((LAYOUTS / "train").glob("*.toml"))[:n]:
        (target / path.name).write_text(path.read_text())
    return target


def _search_file(folder: Path, trials: int) -> Path:
    path = folder / "search.toml"
    path.write_text(SEARCH.format(layouts=_layouts(folder) if not (folder / "layouts").exists()
                                  else folder / "layouts", trials=trials))
    return path


def _trials(folder: Path) -> list:
    storage = f"sqlite:///{folder / STUDY_FILE}"
    return optuna.load_study(study_name=STUDY_NAME, storage=storage).get_trials()


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    folder = tmp_path_factory.mktemp("search")
    path = _search_file(folder, trials=2)
    done = tlkit("sweep", str(path), "-o", str(folder / "out"), "--workers", "1")
    assert done.returncode == 0, done.stderr
    return path, folder / "out", done


def test_a_search_stores_its_study_and_trains_each_trial_on_every_layout(searched):
    path, out, done = searched
    trials = _trials(out)
    assert [t.state.name for t in trials] == ["COMPLETE", "COMPLETE"]
    runs = assert_only_complete_cells(out)
    assert len(runs) == 2 * 2 * 2  # trials x layouts x learners (distinct settings: distinct cells)
    for trial in trials:
        cells = trial_cells(load_sweep(path), trial.params)
        assert {c.id for c in cells} <= set(runs)
        summaries = {c.id: json.loads((out / "runs" / c.id / "summary.json").read_text()) for c in cells}
        seeds = [g == s["optimal_makespan"] for s in summaries.values() for g in s["greedy_makespan"]]
        assert trial.value == pytest.approx(sum(seeds) / len(seeds))  # the objective is the pooled share
        assert objective_value(load_sweep(path).search, ("semi", "centralized"), cells, summaries) == trial.value
        assert sorted(trial.intermediate_values) == [1, 2]  # reported as each layout completed
    document = json.loads((out / "search.json").read_text())
    assert [t["trial"] for t in document["trials"]] == [0, 1]
    assert document["best"]["value"] == max(t.value for t in trials)
    across = document["best"]["across_scenarios"]
    assert {r["algo"] for r in across["learners"]} == {"semi", "centralized"}
    assert all(r["scenarios"] == 2 and r["seeds"] == 4 for r in across["learners"])
    assert {r["key"] for r in across["ratios"]} == {"steps_to_optimal", "steps_to_optimal_k"}
    text = (out / "search.md").read_text()
    assert "TPE sampler" in text and "## Best: trial" in text
    assert "## Across scenarios" in (out / "report.md").read_text()
    assert len(rows(out)) == 8


def test_running_again_continues_the_stored_study(searched, tmp_path):
    path, out, _ = searched
    import shutil

    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    before = set(p.name for p in (copy / "runs").iterdir())
    stamps = {p.name: p.stat().st_mtime_ns for p in (copy / "runs").iterdir()}
    # the same command with the same trials: nothing left to do, nothing trained
    done = tlkit("sweep", str(path), "-o", str(copy), "--workers", "1")
    assert done.returncode == 0, done.stderr
    assert len(_trials(copy)) == 2
    # more trials: the study goes on from the two stored ones, whose cells stay as they were
    path.write_text(path.read_text().replace("trials = 2", "trials = 3"))
    try:
        done = tlkit("sweep", str(path), "-o", str(copy), "--workers", "1")
    finally:
        path.write_text(path.read_text().replace("trials = 3", "trials = 2"))
    assert done.returncode == 0, done.stderr
    trials = _trials(copy)
    assert [t.number for t in trials] == [0, 1, 2] and trials[2].state.name in ("COMPLETE", "PRUNED")
    after = {p.name: p.stat().st_mtime_ns for p in (copy / "runs").iterdir()}
    assert before <= set(after) and all(after[name] == stamps[name] for name in before)


def test_a_trial_stopped_midway_is_tried_again_and_its_complete_cells_are_kept(searched, tmp_path):
    path, out, _ = searched
    import shutil

    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    # as if the sweep had been killed during trial 1: the trial is still RUNNING in the storage
    with sqlite3.connect(copy / STUDY_FILE) as db:
        db.execute("UPDATE trials SET state = 'RUNNING' WHERE number = 1")
        db.execute("DELETE FROM trial_values WHERE trial_id = (SELECT trial_id FROM trials WHERE number = 1)")
    kept = {p.name: p.stat().st_mtime_ns for p in (copy / "runs").iterdir()}
    done = tlkit("sweep", str(path), "-o", str(copy), "--workers", "1")
    assert done.returncode == 0, done.stderr
    trials = _trials(copy)
    assert [t.state.name for t in trials] == ["COMPLETE", "FAIL", "COMPLETE"]
    assert trials[2].params == trials[1].params  # the same settings again
    assert {p.name: p.stat().st_mtime_ns for p in (copy / "runs").iterdir()} == kept  # nothing retrained


def test_another_search_on_a_stored_study_is_refused(searched, tmp_path):
    path, out, _ = searched
    import shutil

    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    other = tmp_path / "other.toml"
    other.write_text(path.read_text().replace("seed = 3", "seed = 4").replace(
        'scenarios = ["', f'scenarios = ["{path.parent}/').replace(f"{path.parent}/{path.parent}", str(path.parent)))
    done = tlkit("sweep", str(other), "-o", str(copy), "--workers", "1")
    assert done.returncode == 2, done.stderr
    assert "holds a study of another search" in done.stderr and len(done.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("warmup", [0, 2])
def test_the_median_pruner_stops_a_trial_behind_the_median(tmp_path, warmup):
    # two trials queued in the stored study: the first learns (600 episodes), the second cannot (2 episodes);
    # after its first layout the second is below the first's curve there, so the median pruner stops it, or
    # after its second with warmup_scenarios = 2
    layouts = tmp_path / "layouts"
    layouts.mkdir()
    for name in ("layout-0006", "layout-0004", "layout-0007"):
        (layouts / f"{name}.toml").write_text((LAYOUTS / "train" / f"{name}.toml").read_text())
    path = tmp_path / "prune.toml"
    path.write_text(f"""[sweep]
scenarios = ["{layouts}"]
algos = ["centralized"]
seeds = 2

[search]
trials = 2
objective = "optimal_share"
startup_trials = 1
warmup_scenarios = {warmup}

[search.space]
"defaults" = {{ choices = ["algorithm-1"] }}
"learning.episodes" = {{ choices = [600, 2] }}
"learning.alpha" = {{ choices = [1.0] }}
"learning.crm" = {{ choices = [true] }}
"learning.epsilon.rate" = {{ choices = [0.99] }}
"reward.mode" = {{ choices = ["sparse"] }}
""")
    out = tmp_path / "out"
    out.mkdir()
    study = optuna.create_study(study_name=STUDY_NAME, storage=f"sqlite:///{out / STUDY_FILE}", direction="maximize")
    fixed = {"defaults": "algorithm-1", "learning.alpha": 1.0, "learning.crm": True, "learning.epsilon.rate": 0.99,
             "reward.mode": "sparse"}
    study.enqueue_trial({"learning.episodes": 600, **fixed})
    study.enqueue_trial({"learning.episodes": 2, **fixed})
    done = tlkit("sweep", str(path), "-o", str(out), "--workers", "1")
    assert done.returncode == 0, done.stderr
    first, second = _trials(out)
    assert first.state.name == "COMPLETE" and first.value > 0 and sorted(first.intermediate_values) == [1, 2, 3]
    assert second.state.name == "PRUNED" and second.params["learning.episodes"] == 2
    reported = [1] if warmup == 0 else [1, 2]
    assert sorted(second.intermediate_values) == reported
    assert second.intermediate_values[reported[-1]] < first.intermediate_values[reported[-1]]
    assert len(list((out / "runs").iterdir())) == 3 + len(reported)  # the pruned trial trained these layouts only
    assert "pruned" in (out / "search.md").read_text()


@pytest.mark.parametrize(("search", "message"), [
    ({"objective": "optimal_share", "space": {"learning.alpha": {"low": 0.1, "high": 1}}}, "search.trials: missing"),
    ({"trials": 0, "objective": "optimal_share", "space": {"learning.alpha": {"low": 0.1, "high": 1}}},
     "search.trials: must be >= 1"),
    ({"trials": 2, "objective": "speed", "space": {}}, "search.objective: one of optimal_share"),
    ({"trials": 2, "objective": "ratio", "direction": "up", "space": {}}, "search.direction: minimize or maximize"),
    ({"trials": 2, "objective": "steps_to_optimal", "space": {"learning.alpha": {"low": 0.1, "high": 1}}},
     "search.algo: missing"),
    ({"trials": 2, "objective": "optimal_share", "algo": "dqn", "space": {}}, "search.algo: one of the sweep's"),
    ({"trials": 2, "objective": "optimal_share", "space": {}}, "search.space: at least one setting"),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.alpha": 0.5}},
     'search.space."learning.alpha": a table { low = .., high = .. } or { choices = [..] } is expected'),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.alpha": {"low": 1, "high": 0.5}}},
     'search.space."learning.alpha": low must be below high'),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.alpha": {"low": 0.1, "high": math.nan}}},
     'search.space."learning.alpha".high: a finite number is expected, found nan'),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.alpha": {"low": 0, "high": 1, "log": True}}},
     'search.space."learning.alpha".low: a log range needs low > 0'),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.alpha": {"low": 0.1, "high": 1, "step": 2}}},
     'search.space."learning.alpha".step: an integer >= 1 on an integer range'),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.alpha": {"low": 0.1, "hi": 1}}},
     'search.space."learning.alpha".hi: unknown key'),
    ({"trials": 2, "objective": "optimal_share", "warmup_scenarios": -1, "space": {"learning.crm": {"choices": [1]}}},
     "search.warmup_scenarios: must be >= 0"),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.crm": {"choices": []}}},
     'search.space."learning.crm".choices: a non-empty list'),
    ({"trials": 2, "objective": "optimal_share", "space": {"seeds": {"choices": [1]}}},
     'search.space."seeds": a dotted scenario key'),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.epsilon": {"choices": [{"start": [1]}]}}},
     'search.space."learning.epsilon".choices: numbers, strings, booleans or tables of them are expected'),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.epsilon": {"choices": [{}]}}},
     'search.space."learning.epsilon".choices: numbers, strings, booleans or tables of them are expected'),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.epsilon": {"choices": [{"end": math.inf}]}}},
     'search.space."learning.epsilon".choices: finite numbers are expected'),
    ({"trials": 2, "objective": "optimal_share", "space": {"learning.alpha": {"low": 0.1, "high": 1}}, "x": 1},
     "search.x: unknown key"),
])
def test_a_malformed_search_table_names_the_key(search, message):
    data = {"sweep": {"scenarios": ["paper"], "algos": ["semi", "centralized"]}, "search": search}
    with pytest.raises(SweepError) as caught:
        parse_sweep(data, source="s.toml")
    assert str(caught.value).startswith("s.toml: ") and message in str(caught.value)


def test_a_table_among_the_choices_is_tried_as_that_table(tmp_path):
    # Optuna's choices are plain values: a table goes to the study as its JSON text and comes back as the table
    linear = {"schedule": "linear", "start": 1.0, "end": 0.0, "decay_episodes": 20}
    exponential = {"schedule": "exponential", "start": 1.0, "end": 0.05, "rate": 0.9}
    path = tmp_path / "tables.toml"
    path.write_text(f"""[sweep]
scenarios = ["{LAYOUTS / 'train' / 'layout-0004.toml'}"]
algos = ["semi"]
seeds = 1
episodes = 40

[search]
trials = 2
objective = "optimal_share"
startup_trials = 2

[search.space]
"learning.epsilon" = {{ choices = [{{ schedule = "linear", start = 1.0, end = 0.0, decay_episodes = 20 }},
                                   {{ schedule = "exponential", start = 1.0, end = 0.05, rate = 0.9 }}] }}
"learning.alpha" = {{ choices = [0.5] }}
""")
    out = tmp_path / "out"
    out.mkdir()
    study = optuna.create_study(study_name=STUDY_NAME, storage=f"sqlite:///{out / STUDY_FILE}", direction="maximize")
    for table in (exponential, linear):
        study.enqueue_trial({"learning.epsilon": json.dumps(table, sort_keys=True), "learning.alpha": 0.5})
    done = tlkit("sweep", str(path), "-o", str(out), "--workers", "1")
    assert done.returncode == 0, done.stderr
    trained = [json.loads(run.joinpath("scenario.json").read_text())["learning"]["epsilon"]
               for run in sorted((out / "runs").iterdir(), key=lambda run: run.stat().st_mtime)]
    assert trained == [exponential, linear]
    document = json.loads((out / "search.json").read_text())
    assert [row["learning.epsilon"] for row in document["trials"]] == [exponential, linear]
    sweep = load_sweep(path)
    (param,) = [p for p in sweep.search.space if p.key == "learning.epsilon"]
    assert param.decode(param.encode(linear)) == linear and param.decode(0.5) == 0.5


def test_grid_and_search_together_are_refused():
    data = {"sweep": {"scenarios": ["paper"], "algos": ["semi"]}, "grid": {"learning.alpha": [0.1]},
            "search": {"trials": 1, "objective": "optimal_share", "space": {"learning.alpha": {"low": 0.1, "high": 1}}}}
    with pytest.raises(SweepError, match="a \\[grid\\] or a \\[search\\] table, not both"):
        parse_sweep(data)


def test_a_searched_value_the_scenario_refuses_is_refused_before_work(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[sweep]\nscenarios = ["paper"]\nalgos = ["semi"]\nseeds = 1\n[search]\ntrials = 1\n'
                    'objective = "optimal_share"\n[search.space]\n"learning.alpha" = { low = 0.5, high = 2.0 }\n')
    done = tlkit("sweep", str(path), "-o", str(tmp_path / "out"))
    assert done.returncode == 2 and 'grid."learning.alpha" = 2.0' in done.stderr and "learning.alpha" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_a_folder_of_layouts_is_every_scenario_in_it():
    sweep = parse_sweep({"sweep": {"scenarios": [str(LAYOUTS / "train")], "algos": ["semi"]}})
    assert [Path(s).name for s in sweep.scenarios] == [f"layout-{i:04d}.toml" for i in range(24)]
    with pytest.raises(SweepError, match="holds no \\*.toml scenario file"):
        parse_sweep({"sweep": {"scenarios": [str(ROOT / "docs")], "algos": ["semi"]}})


def test_a_grid_of_a_billion_cells_is_refused_at_once(tmp_path):
    values = ", ".join(f"{0.0005 + i / 1001:.6f}" for i in range(1000))
    path = tmp_path / "huge.toml"
    path.write_text(f'[sweep]\nscenarios = ["paper"]\nalgos = ["semi"]\n[grid]\n"learning.alpha" = [{values}]\n'
                    f'"learning.q_init" = [{values}]\n"learning.epsilon.start" = [{values}]\n')
    began = time.perf_counter()
    with pytest.raises(SweepError, match="1,000 x 1,000 x 1,000|1000 x 1000 x 1000"):
        load_sweep(path)
    assert time.perf_counter() - began < 5
    done = tlkit("sweep", str(path), "-o", str(tmp_path / "out"))
    assert done.returncode == 2 and "make 1,000,000,000 cells; at most 100,000 are allowed" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_a_nan_in_the_grid_is_refused_like_train_refuses_it(tmp_path):
    path = tmp_path / "nan.toml"
    path.write_text('[sweep]\nscenarios = ["paper"]\nalgos = ["semi"]\n[grid]\n"learning.gamma" = [nan]\n')
    done = tlkit("sweep", str(path), "-o", str(tmp_path / "out"))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert 'grid."learning.gamma": a finite number is expected, found nan' in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()
    scenario = tmp_path / "scenario.toml"
    scenario.write_text((ROOT / "learners" / "scenarios" / "paper.toml").read_text().replace(
        "gamma = 0.95", "gamma = nan"))
    train = tlkit("train", str(scenario), "-o", str(tmp_path / "run"))
    assert train.returncode == 2 and "a finite number is expected, found nan" in train.stderr


@pytest.mark.parametrize("address", ["bogus", "tcp://", "tcp://[::1", "tcp://host:port", "udp://h:1", "tcp://h:0",
                                     "tcp://[::1]"])
def test_a_malformed_cluster_address_is_one_line_at_once(tmp_path, address):
    path = tmp_path / "s.toml"
    path.write_text('[sweep]\nscenarios = ["paper"]\nalgos = ["semi"]\nseeds = 1\nepisodes = 5\n')
    began = time.perf_counter()
    done = tlkit("sweep", str(path), "-o", str(tmp_path / "out"), "--cluster", address)
    assert time.perf_counter() - began < 20  # no connect timeout (Dask's is 30 s)
    assert done.returncode == 2 and done.stderr.startswith(f"tlkit sweep: error: --cluster {address!r}:")
    assert len(done.stderr.strip().splitlines()) == 1 and "Exception ignored" not in done.stderr
    assert not (tmp_path / "out").exists()
    with pytest.raises(ClusterError):
        check_address(address)


def test_well_formed_cluster_addresses_pass():
    assert check_address("10.0.0.5:8786") == "tcp://10.0.0.5:8786"
    assert check_address("tls://scheduler.example:8786") == "tls://scheduler.example:8786"
    assert check_address("tcp://[::1]:8786") == "tcp://[::1]:8786"


def test_iqm_and_its_interval_follow_the_censoring_rule():
    assert statistics.iqm([1, 2, 3, 4]) == 2.5
    assert statistics.iqm([5, 1, 100, 2, 3, 4, 6, 1000]) == pytest.approx((3 + 4 + 5 + 6) / 4)
    assert math.isinf(statistics.iqm([1, None, None, 2]))  # the middle half holds a never-converged seed
    same = statistics.iqm_interval([[3, 3], [3, 3]])
    assert (same.value, same.low, same.high) == (3, 3, 3)
    spread = statistics.iqm_interval([[1, 2, 3], [10, 11, 12], [5, 6, 7]], resamples=500)
    assert spread.low <= spread.value <= spread.high and spread.low < spread.high
    uneven = statistics.iqm_interval([[1, 2], [3, 4, 5]], resamples=200)
    assert uneven.low <= uneven.value <= uneven.high
    median = statistics.median_interval([0.2, 0.3, math.inf])
    assert median.value == 0.3 and math.isinf(median.high)
    assert median.to_dict()["high"] is None


def test_the_share_optimal_and_its_interval_resample_layouts_then_seeds():
    # two layouts, all optimal on one and none on the other: a draw of layouts holds both (share 0.5), or the
    # same one twice (0 or 1, a quarter of the draws each), so the 95% interval spans [0, 1]
    split = statistics.share_interval([[True, True], [False, False]])
    assert (split.value, split.low, split.high, split.n) == (0.5, 0.0, 1.0, 2)
    every = statistics.share_interval([[True] * 3] * 4)
    assert (every.value, every.low, every.high) == (1.0, 1.0, 1.0)
    # one layout: only the seeds are resampled; 9 of 10 optimal
    one = statistics.share_interval([[True] * 9 + [False]], resamples=4000)
    assert one.value == 0.9 and 0.6 <= one.low < 0.9 and one.high == 1.0
    uneven = statistics.share_interval([[True, False, True], [True]], resamples=500)
    assert uneven.value == 0.75 and 0 <= uneven.low <= uneven.value <= uneven.high <= 1
    assert statistics.share_interval([[1, 0]] * 5, seed=3) == statistics.share_interval([[1, 0]] * 5, seed=3)
    for empty in ([], [[True], []]):
        with pytest.raises(ValueError, match="a share needs at least one layout"):
            statistics.share_interval(empty)


def test_a_grid_sweep_over_layouts_reports_across_them(tmp_path):
    layouts = _layouts(tmp_path, 2)
    path = tmp_path / "grid.toml"
    path.write_text(f'[sweep]\nscenarios = ["{layouts}"]\nalgos = ["semi", "centralized"]\nseeds = 2\n'
                    f'episodes = 40\n[grid]\n"learning.crm" = [false, true]\n')
    done = tlkit("sweep", str(path), "-o", str(tmp_path / "out"), "--workers", "1")
    assert done.returncode == 0, done.stderr
    document = json.loads((tmp_path / "out" / "results.json").read_text())
    across = document["across_scenarios"]
    assert sorted((r["algo"], r["learning.crm"]) for r in across["learners"]) == [
        ("centralized", False), ("centralized", True), ("semi", False), ("semi", True)]
    assert all(r["scenarios"] == 2 and r["seeds"] == 4 for r in across["learners"])
    cells = expand(load_sweep(path))
    for row in across["learners"]:
        mine = [c for c in cells if c.algo == row["algo"] and dict(c.changes)["learning.crm"] == row["learning.crm"]]
        lists = [document["per_seed"][c.id]["steps_to_optimal"] for c in mine]
        expected = statistics.iqm([v for values in lists for v in values])
        assert row["steps_to_optimal_iqm"] == (None if math.isinf(expected) else pytest.approx(expected))
        summaries = [json.loads((tmp_path / "out" / "runs" / c.id / "summary.json").read_text()) for c in mine]
        share = statistics.share_interval([[g == s["optimal_makespan"] for g in s["greedy_makespan"]]
                                           for s in summaries])
        assert (row["share_optimal"], row["share_optimal_low"], row["share_optimal_high"]) == (
            share.value, share.low, share.high)
        aligned = [s["alignment"]["aligned"] for s in summaries if s["alignment"]["checked"]]
        assert (row["scenarios_aligned"], row["scenarios_checked"]) == (sum(aligned), len(aligned)) == (
            row["scenarios_aligned"], 2)
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Across scenarios" in report
    for row in across["learners"]:
        assert f"| {row['scenarios_aligned']}/2 | {row['seeds_optimal']}/4 ({row['share_optimal']:.0%} " \
               f"[{row['share_optimal_low']:.0%}, {row['share_optimal_high']:.0%}]) |" in report
    assert "| optimal | satisfied | reward aligned |" in report


def test_a_combination_the_scenario_refuses_fails_its_trial_and_the_search_goes_on(tmp_path):
    # each value alone is valid; together they are not (the optimistic update takes no initial value)
    path = tmp_path / "s.toml"
    layout = LAYOUTS / "train" / "layout-0004.toml"  # no [learning] table: tlkit's q_init is not taken under optimistic
    path.write_text(f'[sweep]\nscenarios = ["{layout}"]\nalgos = ["semi"]\nseeds = 1\nepisodes = 5\n[search]\n'
                    'trials = 2\nobjective = "optimal_share"\nstartup_trials = 1\n[search.space]\n'
                    '"learning.update" = { choices = ["optimistic"] }\n"learning.q_init" = { low = 0.5, high = 1.0 }\n')
    done = tlkit("sweep", str(path), "-o", str(tmp_path / "out"), "--workers", "1")
    assert done.returncode == 0, done.stderr
    trials = _trials(tmp_path / "out")
    assert [t.state.name for t in trials] == ["FAIL", "FAIL"]
    assert all("optimistic update" in t.user_attrs["refused"] for t in trials)
    document = json.loads((tmp_path / "out" / "search.json").read_text())
    assert [t["state"] for t in document["trials"]] == ["refused", "refused"] and document["best"] is None
    assert not list((tmp_path / "out" / "runs").iterdir())
