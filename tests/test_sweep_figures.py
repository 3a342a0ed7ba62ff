"""The study's figures: matplotlib's object API, imported only when a figure is drawn."""

from __future__ import annotations

import subprocess
import sys


def test_importing_the_figures_loads_no_matplotlib_and_drawing_uses_no_pyplot():
    code = (
        "import sys\n"
        "from learners.runs.sweep import figures\n"
        "print('before', 'matplotlib' in sys.modules)\n"
        "rows = [{'algo': a, 'steps_to_optimal_median': m, 'steps_to_optimal_q25': m - 1, 'steps_to_optimal_q75': m + 1}\n"
        "        for a, m in (('semi', 5.0), ('centralized', 9.0))]\n"
        "dimension = figures.draw_dimension(rows, 'algo', ['scenario', 'algo'], ['steps_to_optimal'])\n"
        "ratios = figures.draw_ratios([{'scenario': 'paper', 'numerator': 'semi', 'denominator': 'centralized',\n"
        "                               'key': 'steps_to_optimal', 'ratio': 0.5, 'low': 0.4, 'high': None}], [])\n"
        "from matplotlib.figure import Figure\n"
        "print('figures', isinstance(dimension, Figure) and isinstance(ratios, Figure))\n"
        "print('pyplot', 'matplotlib.pyplot' in sys.modules)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.split() == ["before", "False", "figures", "True", "pyplot", "False"]
