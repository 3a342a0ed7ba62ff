"""The SVG charts of a run's figures (learners.model.svg) and the figures drawn with them."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from learners.model import svg

NS = "{http://www.w3.org/2000/svg}"


def parsed(document: str) -> ET.Element:
    root = ET.fromstring(document)
    assert root.tag == f"{NS}svg"
    return root


def texts(root: ET.Element) -> list[str]:
    return [t.text or "" for t in root.iter(f"{NS}text")]


def points(element: ET.Element) -> np.ndarray:
    return np.array([[float(v) for v in pair.split(",")] for pair in element.get("points", "").split()])


def plot_area(root: ET.Element) -> tuple[float, float, float, float]:
    rect = root.find(f"{NS}defs/{NS}clipPath/{NS}rect")
    assert rect is not None
    return tuple(float(rect.get(k)) for k in ("x", "y", "width", "height"))  # type: ignore[return-value]


@pytest.mark.parametrize(("low", "high", "expected"), [
    (0, 6000, (0.0, 2000.0, 4000.0, 6000.0)),  # 1,200 a step at most six ticks: the next round step is 2,000
    (-1.6, 2.6, (-1.0, 0.0, 1.0, 2.0)),
    (0, 1, (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)),
    (3, 3, (3.0,)),
])
def test_ticks_are_the_least_round_step_that_keeps_them_to_about_six(low, high, expected):
    assert svg.nice_ticks(low, high) == expected


def test_a_line_is_placed_by_its_axes_and_a_down_axis_puts_low_values_on_top():
    line = svg.Line(np.array([0.0, 10.0]), np.array([0.0, 10.0]), "#123456")
    root = parsed(svg.render(svg.Axis(0, 10), svg.Axis(0, 10), [line], width=100, height=50, legend=None))
    left, top, width, height = plot_area(root)
    (polyline,) = root.iter(f"{NS}polyline")
    assert points(polyline).tolist() == [[left, top + height], [left + width, top]]
    assert polyline.get("stroke") == "#123456"
    root = parsed(svg.render(svg.Axis(0, 10), svg.Axis(0, 10, down=True), [line], width=100, height=50))
    left, top, width, height = plot_area(root)
    assert points(next(root.iter(f"{NS}polyline"))).tolist() == [[left, top], [left + width, top + height]]


def test_a_line_breaks_where_a_value_is_not_finite_and_a_step_line_holds_each_value():
    xs = np.arange(5.0)
    broken = svg.Line(xs, np.array([1.0, 2.0, np.nan, 3.0, 4.0]), "red")
    root = parsed(svg.render(svg.Axis(0, 4), svg.Axis(0, 5), [broken], legend=None))
    assert [len(points(p)) for p in root.iter(f"{NS}polyline")] == [2, 2]
    step = svg.Line(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 0.0]), "red", step=True)
    drawn = points(next(parsed(svg.render(svg.Axis(0, 2), svg.Axis(0, 1), [step])).iter(f"{NS}polyline")))
    assert len(drawn) == 5
    assert drawn[1, 1] == drawn[0, 1] and drawn[1, 0] == drawn[2, 0]  # along, then up


def test_a_band_is_one_polygon_from_its_high_side_back_along_its_low_side():
    band = svg.Band(np.array([0.0, 1.0, 2.0]), np.array([0.0, 0.0, 0.0]), np.array([1.0, 2.0, 1.0]), "blue")
    root = parsed(svg.render(svg.Axis(0, 2), svg.Axis(0, 2), [band], width=100, height=100))
    left, top, width, height = plot_area(root)
    (polygon,) = root.iter(f"{NS}polygon")
    assert polygon.get("fill-opacity") == "0.25"
    drawn = points(polygon)
    assert drawn[:, 1].tolist() == [top + 50, top, top + 50, top + 100, top + 100, top + 100]


def test_boxes_labels_and_the_legend_write_their_texts_escaped_and_in_order():
    layers = [svg.Box(0, 0, 1, 1, fill="#eeeeee", text="a<b"),
              svg.Line(np.array([0.0, 1.0]), np.array([0.0, 1.0]), "red", label="first & one"),
              svg.Line(np.array([0.0, 1.0]), np.array([1.0, 0.0]), "blue", label="second"),
              svg.Label(0.5, 0.5, "start", bold=True)]
    document = svg.render(svg.Axis(0, 1, "x"), svg.Axis(0, 1, "y"), layers, title='"quoted" <title>')
    assert "a&lt;b" in document and "first &amp; one" in document
    root = parsed(document)
    shown = texts(root)
    assert shown[0] == '"quoted" <title>'
    assert shown.index("first & one") < shown.index("second")
    assert {"a<b", "start", "x", "y"} <= set(shown)
    assert document == svg.render(svg.Axis(0, 1, "x"), svg.Axis(0, 1, "y"), layers, title='"quoted" <title>')


def test_a_wide_title_widens_the_document_so_none_of_it_is_cut():
    title = "greedy policy, seed 0: q0 -c/A1-> q3 -b/A2-> q6 -a/A1-> qf and more"
    root = parsed(svg.render(svg.Axis(0, 1), svg.Axis(0, 1), [], width=100, height=100, title=title))
    assert float(root.get("width")) >= len(title) * 13 * svg.CHAR


def test_learning_curves_draw_each_agents_median_and_band_thinned_to_at_most_a_thousand_episodes():
    from learners.analysis import figures

    episodes = 6000
    rising = np.minimum(np.arange(episodes) / 1000, 1.0)
    bands = np.stack([np.stack([rising, rising / 2], axis=1), np.stack([rising - 0.1, rising / 2 - 0.1], axis=1),
                      np.stack([rising + 0.1, rising / 2 + 0.1], axis=1)])
    root = parsed(figures.draw_learning_curves(bands, ["A1", "A2"], title="paper: semi"))
    left, top, width, height = plot_area(root)
    lines = list(root.iter(f"{NS}polyline"))
    assert len(lines) == 2 and len(list(root.iter(f"{NS}polygon"))) == 2
    first, second = (points(line) for line in lines)
    assert len(first) <= figures.CURVE_POINTS
    assert first[0, 0] == pytest.approx(left) and first[-1, 0] == pytest.approx(left + width)  # episodes 1 and 6000
    assert (first[:, 1] <= second[:, 1]).all()  # A1's curve above A2's (pixels grow downwards)
    assert {"A1 (median, IQR band)", "A2 (median, IQR band)", "episode", "episode reward", "paper: semi"} <= \
        set(texts(root))
    short = parsed(figures.draw_learning_curves(bands[:, :300], ["A1", "A2"]))
    assert len(points(next(short.iter(f"{NS}polyline")))) == 300


def test_the_rollout_figure_follows_the_layout():
    import learners
    from learners.analysis import figures
    from learners.model.drawing import CELL
    from learners.model.game import make_game
    from learners.model.scenario import load_scenario

    states = np.array([[0, 0], [1, 5], [2, 10]])
    grid = learners.GridGame(load_scenario("paper")).team.layout
    root = parsed(figures.draw_rollout(grid, states, agent_names=["A1", "A2"], title="t"))
    shown = texts(root)
    assert {"column", "row", "A1 (2 steps)", "A2 (2 steps)", "d", "a", "b", "c"} <= set(shown)
    paths = [points(p) for p in root.iter(f"{NS}polyline")]
    assert np.diff(paths[0][:, 0]) == pytest.approx([CELL, CELL], abs=0.11)  # A1 along row 0: a cell a step
    assert np.diff(paths[1][:, 1]) == pytest.approx([CELL, CELL], abs=0.11)  # A2 down column 0
    env = make_game(load_scenario("frozenlake-two")).team.layout
    root = parsed(figures.draw_rollout(env, states, agent_names=["a", "b"]))
    assert {"step", "state", "a (2 steps)", "b (2 steps)"} <= set(texts(root))


def test_a_figure_is_written_only_to_an_svg_path(tmp_path):
    from learners.analysis import figures

    document = figures.draw_states(np.array([[0], [1]]), agent_names=["a"])
    with pytest.raises(ValueError, match=r"expected a path ending in \.svg, found '.*curves\.png'"):
        figures.save_figure(document, tmp_path / "curves.png")
    assert list(tmp_path.iterdir()) == []
    assert figures.save_figure(document, tmp_path / "states.svg").read_text() == document


def test_drawing_a_run_figure_imports_no_matplotlib():
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from learners.analysis import figures\n"
            "figures.draw_learning_curves(np.zeros((3, 5, 1)), ['global'])\n"
            "figures.draw_trajectory(2, 2, np.zeros((2, 1), dtype=int), sites={'a': [1]}, obstacles={}, "
            "agent_names=['A1'])\n"
            "print('matplotlib' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"


@pytest.mark.parametrize("bands", [np.zeros((3, 0, 2)), np.full((3, 5, 2), np.nan), np.ones((3, 1, 2))],
                         ids=["no episodes", "every seed stopped (NaN rewards)", "one episode"])
def test_learning_curves_of_degenerate_runs_are_still_documents(bands):
    from learners.analysis import figures

    root = parsed(figures.draw_learning_curves(bands, ["A1", "A2"]))
    assert {"A1 (median, IQR band)", "A2 (median, IQR band)"} <= set(texts(root))
    assert all(np.isfinite(points(p)).all() for p in root.iter(f"{NS}polyline"))
