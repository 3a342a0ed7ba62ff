"""Figures of a trace: on the grid (:func:`learners.model.drawing.draw_grid_paths`, the renderer of
learners' trajectory figures too: SVG), its robustness step by step, and a replayed episode's frames
beside the automaton state and the robustness. The last two use matplotlib's object API (``Figure``
and the Agg canvas), no pyplot, imported when drawing; the GIF is written by Pillow, which matplotlib needs.

``draw_trace`` (an SVG document out) and ``draw_robustness`` (an ``Axes`` out) are pure renderers:
data in, nothing shown or saved.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from learners.model.drawing import draw_grid_paths, save_figure, save_svg
from tlkit.errors import DependencyNotInstalled
from tlkit.files import atomic_write, staged_directory
from verify.results import TraceRecord

__all__ = ["draw_trace", "save_trace_figure", "draw_robustness", "save_robustness_figure", "replay_figure",
           "figure_pixels", "write_frames", "write_gif"]


def draw_trace(record: TraceRecord, width: int, height: int, *, sites: Mapping[str, object] | None = None,
               obstacles: Iterable[int] = ()) -> str:
    """Draw ``record``'s positions on a ``width x height`` grid (row 0 at the top).

    Args:
        record: a trace with positions.
        width: grid columns.
        height: grid rows.
        sites: proposition -> cell or cells, drawn as labelled squares.
        obstacles: cells drawn dark.

    Returns:
        The SVG text.
    """
    positions = np.asarray(record.positions)
    verdict = "accepted" if record.accepted else "rejected"
    return draw_grid_paths(width, height, positions, sites=sites, obstacles=list(obstacles),
                           labels=[f"agent {agent + 1}" for agent in range(positions.shape[1])],
                           title=f"trace {record.index}: {verdict}, rho = {record.robustness:.3g}, "
                                 f"{len(record.states)} steps")


def save_trace_figure(record: TraceRecord, layout, path: str | Path) -> Path:
    """Render ``record`` on a grid ``layout`` (``width``, ``height``, ``sites``, ``obstacles``) to SVG
    (``path`` ends in ``.svg``)."""
    obstacles = getattr(layout, "obstacles", ())
    if isinstance(obstacles, Mapping):  # name -> cells, as learners.model.grid.GridLayout holds them
        obstacles = [cell for cells in obstacles.values() for cell in cells]
    document = draw_trace(record, int(layout.width), int(layout.height), sites=getattr(layout, "sites", None),
                          obstacles=obstacles)
    return save_svg(document, path)


def _figure(width: float, height: float):
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        raise DependencyNotInstalled("drawing needs matplotlib: pip install matplotlib") from None
    figure = Figure(figsize=(width, height))
    FigureCanvasAgg(figure)
    return figure


def draw_robustness(record: TraceRecord, ax=None, *, step: int | None = None):
    """Each proposition's robustness and the spec's (on the suffix from each step) against the step.

    The automaton state of each step is written along the top; ``step`` marks one step.

    Returns:
        The Axes.
    """
    if ax is None:
        ax = _figure(7.0, 3.2).add_subplot()
    steps = np.arange(len(record.states))
    finite = np.isfinite(record.spec_robustness)
    ax.plot(steps[finite], record.spec_robustness[finite], color="black", linewidth=2, marker="o", markersize=3,
            label="spec (suffix)")
    for i, name in enumerate(record.proposition_names):
        values = record.proposition_robustness[:, i]
        shown = np.isfinite(values)
        ax.plot(steps[shown], values[shown], linewidth=1, marker=".", label=name)
    ax.axhline(0.0, color="grey", linewidth=0.8)
    for t, state in enumerate(record.states):  # the automaton state where it changes, along the top
        if t == 0 or state != record.states[t - 1]:
            ax.text(t, 1.0, f" {state}", transform=ax.get_xaxis_transform(), fontsize=7, va="top", color="tab:purple")
    if step is not None:
        ax.axvline(step, color="tab:red", linewidth=1)
    ax.set_xlabel("step")
    ax.set_ylabel("robustness")
    ax.set_xlim(-0.5, max(len(steps) - 0.5, 0.5))
    verdict = "accepted" if record.accepted else "rejected"
    ax.set_title(f"trace {record.index}: {verdict}, rho = {record.robustness:.3g}, {len(record.states)} steps",
                 fontsize=9)
    ax.legend(fontsize=7, loc="best")
    return ax


def save_robustness_figure(record: TraceRecord, path: str | Path) -> Path:
    """:func:`draw_robustness` of ``record`` to PNG (``worst.png`` of an environment's report)."""
    return save_figure(draw_robustness(record), path, dpi=100)


def _action_text(action: Mapping[str, object] | None) -> str:
    if not action:
        return "-"
    if list(action) == ["agent"]:
        return str(_plain(action["agent"]))
    return ", ".join(f"{agent}: {_plain(value)}" for agent, value in action.items())


def _plain(value: object) -> object:
    return value.tolist() if isinstance(value, np.ndarray | np.generic) else value


def replay_figure(frame: np.ndarray, record: TraceRecord, step: int, action: Mapping[str, object] | None = None):
    """One step of a replayed episode: the environment's frame, and beside it the move that led
    there, the true propositions, the automaton state and the robustness (the whole trace's, with
    this step marked).

    Returns:
        The Figure.
    """
    figure = _figure(9.0, 3.8)
    left, right = figure.subplots(1, 2, width_ratios=[1.0, 1.3])
    left.imshow(frame)
    left.set_axis_off()
    left.set_title(f"step {step} of {len(record.states) - 1}", fontsize=10)
    props = ", ".join(f"rho {n} = {v:.3g}" for n, v in zip(record.proposition_names,
                                                            record.proposition_robustness[step], strict=True))
    text = (f"move: {_action_text(action)}    holds: {' '.join(record.valuations[step]) or '-'}\n"
            f"automaton: {record.states[step]}    rho spec (suffix) = {record.spec_robustness[step]:.3g}\n{props}")
    draw_robustness(record, right, step=step)
    right.text(0.0, 1.18, text, transform=right.transAxes, fontsize=8, va="bottom", family="monospace")
    figure.subplots_adjust(top=0.72, wspace=0.25)
    return figure


def figure_pixels(figure) -> np.ndarray:
    """The figure drawn as ``(H, W, 3)`` uint8 RGB."""
    figure.canvas.draw()
    return np.asarray(figure.canvas.buffer_rgba())[..., :3].copy()


def _png(figure) -> bytes:
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    return buffer.getvalue()


def write_frames(figures: list, folder: str | Path, *, force: bool = False) -> list[Path]:
    """Each figure as ``step-000.png``, ... in ``folder``, which appears whole (:func:`tlkit.files.staged_directory`).

    Raises:
        OutputExistsError: ``folder`` exists and is not empty (and not ``force``).
    """
    target = Path(folder)
    names = [f"step-{t:03d}.png" for t in range(len(figures))]
    with staged_directory(target, force=force) as stage:
        for name, figure in zip(names, figures, strict=True):
            atomic_write(stage / name, _png(figure))
    return [target / name for name in names]


def write_gif(figures: list, path: str | Path, *, seconds: float = 0.6) -> Path:
    """The figures as one animated GIF (each shown ``seconds``, looping), with Pillow."""
    import io

    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow is a dependency of matplotlib
        raise DependencyNotInstalled("an animated GIF needs Pillow: pip install pillow") from None
    images = [Image.fromarray(figure_pixels(figure)) for figure in figures]
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=int(seconds * 1000),
                   loop=0)
    return atomic_write(path, buffer.getvalue())
