"""`tlkit demo`, reduced (few seeds, few episodes), end to end: the report's structure and numbers."""

from __future__ import annotations

import json
import re

import pytest

from tlkit.cli import main
from tlkit.commands.demo_plan import plan


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    code = main(["demo", "-o", str(out), "--seeds", "2", "--episodes", "1500", "--verify-episodes", "200"])
    return code, out


def test_demo_succeeds_and_writes_every_file(demo):
    code, out = demo
    assert code == 0
    for relative in [
        "report.md", "automata/paper/fsa.json", "automata/paper/fsa.png", "automata/example3/fsa.svg",
        "runs/centralized/summary.json", "runs/semi/policy.npz", "runs/semi/curves.png",
        "runs/centralized/trajectory.png", "verify/semi-paper-slip/report.json",
        "runs/ablation/dense-centralized/summary.json", "runs/ablation/sparse-semi/summary.json",
    ]:
        assert (out / relative).is_file(), relative
    assert sorted(p.stem for p in (out / "logs").iterdir()) == sorted(step.name for step in plan(
        seeds=2, episodes=1500, verify_episodes=200))


def test_report_has_every_section_and_figure(demo):
    _, out = demo
    text = (out / "report.md").read_text()
    headings = re.findall(r"^## (\d)\. ", text, flags=re.M)
    assert headings == ["1", "2", "3", "4", "5", "6"]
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


def test_report_diagnoses_the_papers_dense_reward(demo):
    _, out = demo
    text = (out / "report.md").read_text()
    dense = json.loads((out / "runs/ablation/dense-centralized/summary.json").read_text())
    assert dense["reward"]["mode"] == "dense" and dense["alignment"]["aligned"] is False
    assert "misaligned: reward-optimal makespan 10, optimal 9 (dense reward, gamma 0.95)" in text
    section = text.split("## 4. ", 1)[1].split("## 5. ", 1)[0]
    assert section.count("| dense (paper, eq. 3.10) |") == 2 and section.count("| shipped |") == 2
    assert "converged" in section and "env steps to optimality, first of 20 in a row" in section


def test_report_lists_the_commands_that_reproduce_it(demo):
    _, out = demo
    text = (out / "report.md").read_text()
    block = text.split("```sh\n", 1)[1].split("```", 1)[0].splitlines()
    assert block == [step.command for step in plan(seeds=2, episodes=1500, verify_episodes=200)]
    assert block[2] == "tlkit train paper --algo centralized --seeds 2 --episodes 1500 -o runs/centralized"


def test_bad_demo_arguments_exit_2(capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "-o", str(tmp_path), "--seeds", "0"])
    assert exit_info.value.code == 2
    assert "expected a positive integer" in capsys.readouterr().err
