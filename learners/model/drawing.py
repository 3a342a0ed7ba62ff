"""What learners' and verify's figures share: the palette, paths drawn on the grid, and matplotlib's set-up.

:func:`draw_grid_paths` is the one renderer of a trajectory on the grid (a run's ``trajectory.svg``,
verify's ``worst.svg``): SVG text from :mod:`learners.model.svg`, no matplotlib. The other figures of
a study or a report (:mod:`learners.runs.sweep.figures`, :mod:`verify.figure`) use matplotlib's object
API through :func:`new_axes` and :func:`save_figure` (a :class:`matplotlib.figure.Figure`, whose canvas
is Agg's when saved to a raster format): no pyplot, no global backend switch, nothing shown.
matplotlib is imported inside the functions, so importing this module costs nothing.

Coordinates: cell ``c`` of a ``width``-column grid is column ``c % width``, row ``c // width``,
row 0 at the top.
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from learners.model import svg
from tlkit.errors import DependencyNotInstalled
from tlkit.files import atomic_write

__all__ = ["new_axes", "colors", "draw_grid_paths", "save_figure", "save_svg", "CELL"]

_SITE = "#f4d58d"
_OBSTACLE = "#404040"

#: matplotlib's ``tab10``: the colours of successive curves and agents, in SVG and matplotlib figures alike.
_TAB10 = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
          "#17becf")

#: Pixels per grid cell in :func:`draw_grid_paths`.
CELL = 48


def new_axes(width: float, height: float) -> Any:
    """The Axes of a new ``width x height`` inch matplotlib Figure (object API).

    Raises:
        DependencyNotInstalled: matplotlib is not installed.
    """
    try:
        from matplotlib.figure import Figure
    except ImportError as error:
        raise DependencyNotInstalled("figures need matplotlib: pip install matplotlib") from error
    return Figure(figsize=(width, height)).subplots()


def colors() -> tuple[str, ...]:
    """The colours of successive curves and agents (matplotlib's ``tab10``, as hex strings)."""
    return _TAB10


def _cells(where: object) -> list[int]:
    return [int(c) for c in np.atleast_1d(np.asarray(where, dtype=np.int64))]


def draw_grid_paths(width: int, height: int, cells: np.ndarray, *, sites: Mapping[str, object] | None = None,
                    obstacles: Mapping[str, object] | Iterable[int] = (), labels: Sequence[str],
                    start_names: Sequence[str] | None = None, title: str = "") -> str:
    """The grid with its obstacles and sites, and each agent's path, as an SVG document.

    Args:
        width, height: grid size.
        cells: ``(T + 1, n)`` joint cells along the trajectory.
        sites: name -> cell or cells, drawn as labelled squares.
        obstacles: name -> cells (labelled dark squares), or cells (unlabelled).
        labels: ``n`` legend entries, one per agent.
        start_names: ``n`` names written at the start cells (None: none).
        title: the title.

    Returns:
        The SVG text. Each agent's path is drawn a little apart from the others' (so paths that share
        cells stay visible), with a dot at each step and a square at its start.
    """
    layers: list[svg.Layer] = []
    named = obstacles.items() if isinstance(obstacles, Mapping) else [("", list(obstacles))]
    for name, where in named:
        layers.extend(_square(c, width, _OBSTACLE, name, "white") for c in _cells(where))
    for name, where in (sites or {}).items():
        layers.extend(_square(c, width, _SITE, name, "black") for c in _cells(where))
    cells = np.asarray(cells, dtype=np.int64).reshape(len(cells), -1)
    palette = colors()
    n = cells.shape[1]
    for i in range(n):
        color = palette[i % len(palette)]
        offset = (i - (n - 1) / 2) * 0.12
        rows, cols = np.divmod(cells[:, i], width)
        layers.append(svg.Line(cols + offset, rows + offset, color, width=2.0, marker="circle", marker_size=2.5,
                               label=labels[i]))
        layers.append(svg.Line(cols[:1] + offset, rows[:1] + offset, color, width=0, marker="square",
                               marker_size=5.0))
        if start_names is not None:
            layers.append(svg.Label(float(cols[0] + offset), float(rows[0] + offset), start_names[i], color=color,
                                    dx=6, dy=12, bold=True))
    ticks = svg.Axis(-0.5, width - 0.5, "column", ticks=range(width))
    rows_axis = svg.Axis(-0.5, height - 0.5, "row", ticks=range(height), down=True)
    return svg.render(ticks, rows_axis, layers, width=CELL * width, height=CELL * height, title=title)


def _square(cell: int, width: int, face: str, label: str, text_color: str) -> svg.Box:
    row, col = divmod(int(cell), width)
    return svg.Box(col - 0.5, row - 0.5, col + 0.5, row + 0.5, fill=face, text=label, text_color=text_color)


def save_svg(document: str, path: str | Path) -> Path:
    """Write an SVG ``document`` to ``path`` atomically; returns the path.

    Raises:
        ValueError: ``path`` does not end in ``.svg``.
    """
    if Path(path).suffix.lower() != ".svg":
        raise ValueError(f"an SVG figure: expected a path ending in .svg, found {str(path)!r}")
    return atomic_write(path, document)


def save_figure(ax, path: str | Path, *, dpi: int = 120) -> Path:
    """Write the figure of ``ax`` to ``path`` (format from the suffix) atomically; returns the path."""
    buffer = io.BytesIO()
    ax.figure.savefig(buffer, format=str(path).rsplit(".", 1)[-1], bbox_inches="tight", dpi=dpi)
    return atomic_write(path, buffer.getvalue())
