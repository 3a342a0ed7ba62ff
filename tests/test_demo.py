"""`tlkit demo`, reduced (few seeds, few episodes), end to end: the report's structure and numbers."""

from __future__ import annotations

import contextlib
import io
import json
import re

import pytest

from learners import GridGame, Product, load_scenario
from learners.analysis.optimum import assignment_makespan
from learners.runs.demo import DESIGNS, ablation_cells, plan
from tests.test_docs_console import ALL_BLOCKS, is_demo, matches
from tlkit.cli import main

ARGS = dict(seeds=2, episodes=200, verify_episodes=200)


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    """The one demo run of this module: its exit code, its folder, and what it printed (stdout, stderr)."""
    out = tmp_path_factory.mktemp("demo") / "out"
    out.mkdir()
    (out / "worst.png").write_bytes(b"a stale file of an earlier demo")
    printed, progress = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(progress):
        code = main(["demo", "-o", str(out), "--seeds", "2", "--episodes", "200", "--verify-episodes", "200",
                     "--force"])
    return code, out, printed.getvalue(), progress.getvalue()


@pytest.fixture(scope="module")
def demo(demo_run):
    return demo_run[:2]


def test_the_documented_transcript_is_this_run(demo_run):
    """README's `tlkit demo` transcript is this module's run, as printed (durations masked)."""
    code, out, printed, progress = demo_run
    [steps] = [steps for steps in ALL_BLOCKS if is_demo(steps)]
    [step] = steps
    argv = step.argv[1:]
    folder = argv[argv.index("-o") + 1]
    assert argv == ["demo", "-o", folder, "--seeds", "2", "--episodes", "200", "--verify-episodes", "200"]
    assert code == 0
    actual = (progress + printed.replace(str(out), folder)).splitlines()
    assert matches(actual, step.output), f"{step.where}\n{progress}{printed}"


def test_demo_succeeds_and_writes_every_file(demo):
    code, out = demo
    assert code == 0
    for relative in [
        "report.md", "automata/paper/fsa.json", "automata/paper/fsa.png", "automata/example3/fsa.svg",
        "runs/centralized/summary.json", "runs/semi/policy.npz", "runs/semi/curves.svg",
        "runs/centralized/trajectory.svg", "verify/semi-paper-slip/report.json",
        "runs/ablation/dense-crm-off-centralized/summary.json", "runs/ablation/sparse-crm-on-semi/summary.json",
        "runs/three-agents-semi/summary.json", "runs/four-agents-semi/summary.json",
    ]:
        assert (out / relative).is_file(), relative
    assert sorted(p.stem for p in (out / "logs").iterdir()) == sorted(step.name for step in plan(**ARGS))


def test_force_replaces_the_old_folder_whole(demo):
    _, out = demo
    assert not (out / "worst.png").exists()
    assert sorted(p.name for p in out.parent.iterdir()) == ["out"]  # no staged or set-aside copy beside it


def test_report_has_every_section_and_figure(demo):
    _, out = demo
    text = (out / "report.md").read_text()
    headings = re.findall(r"^## (\d)\. ", text, flags=re.M)
    assert headings == ["1", "2", "3", "4", "5", "6", "7"]
    for image in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (out / image).is_file(), image
    assert text.count("![") == 6


def test_report_numbers_come_from_the_files(demo):
    _, out = demo
    text = (out / "report.md").read_text()
    cen = json.loads((out / "runs/centralized/summary.json").read_text())
    semi = json.loads((out / "runs/semi/summary.json").read_text())
    assert cen["table_entries"] == 80_000 and semi["table_entries"] == 1_600
    assert "| 80,000 vs 1,600 | 80,000 vs 1,600 |" in text
    assert f"semi `{semi['automaton_trajectory']}`" in text
    check = json.loads((out / "verify/semi-paper-slip/report.json").read_text())
    low, high = check["ci"]
    assert f"| semi | paper-slip | {check['episodes']:,} | {check['satisfied']:,} |" in text
    assert f"[{low:.6f}, {high:.6f}]" in text


def _section(text: str, number: int) -> str:
    return text.split(f"## {number}. ", 1)[1].split(f"## {number + 1}. ", 1)[0]


def test_report_diagnoses_the_papers_dense_reward(demo):
    _, out = demo
    text = (out / "report.md").read_text()
    dense = json.loads((out / "runs/ablation/dense-crm-off-centralized/summary.json").read_text())
    assert dense["reward"]["mode"] == "dense" and dense["alignment"]["aligned"] is False
    assert "misaligned: reward-optimal makespan 10, optimal 9 (dense reward, gamma 0.95)" in _section(text, 4)


def test_ablation_table_has_every_cell_under_both_rules(demo):
    _, out = demo
    section = _section((out / "report.md").read_text(), 4)
    rows = [line for line in section.splitlines() if line.startswith("| ") and "`runs/" in line]
    assert len(rows) == 2 + len(ablation_cells()) == 2 + len(DESIGNS) * 2 * 2
    assert "env steps to optimality, first of 20 in a row" in section and "200 episodes per seed" in section
    for design, crm, algo in ablation_cells():
        run = json.loads((out / f"runs/ablation/{design}-{crm}-{algo}/summary.json").read_text())
        assert run["hyperparameters"]["crm"] is (crm == "crm-on")
        row = next(r for r in rows if f"runs/ablation/{design}-{crm}-{algo}/" in r)
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[:3] == [DESIGNS[design][0], "on" if crm == "crm-on" else "off", algo]
        hits = sum(g == run["optimal_makespan"] for g in run["greedy_makespan"])
        assert cells[3] == f"{hits}/2"
        assert cells[4].endswith(f"({sum(s is not None for s in run['steps_to_optimal'])}/2 converged)")
        assert cells[5].endswith(f"({sum(s is not None for s in run['steps_to_optimal_k'])}/2 converged)")
        assert (cells[6] != "") is (algo == "semi") and (cells[7] != "") is (algo == "semi")
        assert cells[8] == ("no" if design == "dense" else "yes")


def test_larger_teams_are_reported_beside_the_exact_optimum(demo):
    _, out = demo
    section = _section((out / "report.md").read_text(), 5)
    three = json.loads((out / "runs/three-agents-semi/summary.json").read_text())
    assert f"| `three-agents` | 3 | 6,912 | {three['optimal_makespan']} (BFS) |" in section
    four = json.loads((out / "runs/four-agents-semi/summary.json").read_text())
    exact = assignment_makespan(Product(GridGame(load_scenario("four-agents"))))
    found = four["optimal_makespan"]
    assert f"| `four-agents` | 4 | 32,768 | {exact} (assignment search) |" in section
    assert exact is not None and (found is None or found == exact)


def test_report_lists_the_commands_that_reproduce_it(demo):
    _, out = demo
    text = (out / "report.md").read_text()
    block = text.split("```sh\n", 1)[1].split("```", 1)[0].splitlines()
    assert block == [step.command for step in plan(**ARGS)]
    assert block[2] == "tlkit train paper --algo centralized --seeds 2 --episodes 200 -o runs/centralized"
    assert "tlkit train paper --algo semi --reward sparse --shaping automaton --crm --seeds 2 --episodes 200 " \
           "-o runs/ablation/shaping-crm-on-semi" in block


def test_ablation_episodes_apply_to_the_ablation_only():
    steps = {s.name: s for s in plan(seeds=3, episodes=None, verify_episodes=10, ablation_episodes=700)}
    assert "--episodes" not in steps["train-semi"].argv
    assert steps["ablation-dense-crm-off-semi"].argv[-4:] == ("--episodes", "700", "-o",
                                                              "runs/ablation/dense-crm-off-semi")


def test_bad_demo_arguments_exit_2(capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "-o", str(tmp_path), "--seeds", "0"])
    assert exit_info.value.code == 2
    assert "expected a positive integer" in capsys.readouterr().err
