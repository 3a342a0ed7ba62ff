"""Paths drawn on the grid: the one renderer of a trajectory for learners' figures and verify's reports.

matplotlib's object API only (a :class:`matplotlib.figure.Figure`, whose canvas is Agg's when
saved to a raster format): no pyplot, no global backend switch, nothing shown. matplotlib is
imported inside the functions, so importing this module costs nothing.

Coordinates: cell ``c`` of a ``width``-column grid is column ``c % width``, row ``c // width``,
row 0 at the top.
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tlkit.errors import DependencyNotInstalled
from tlkit.files import atomic_write

__all__ = ["new_axes", "colors", "draw_grid_paths", "save_figure"]

_SITE = "#f4d58d"
_OBSTACLE = "0.25"


def new_axes(width: float, height: float) -> Any:
    """The Axes of a new ``width x height`` inch Figure (object API).

    Raises:
        DependencyNotInstalled: matplotlib is not installed.
    """
    try:
        from matplotlib.figure import Figure
    except ImportError as error:
        raise DependencyNotInstalled("figures need matplotlib: pip install matplotlib") from error
    return Figure(figsize=(width, height)).subplots()


def colors() -> tuple:
    """The colours of successive curves and agents (matplotlib's ``tab10``)."""
    from matplotlib import colormaps

    return tuple(colormaps["tab10"].colors)  # type: ignore[attr-defined]  # tab10 is a ListedColormap


def _cells(where: object) -> list[int]:
    return [int(c) for c in np.atleast_1d(np.asarray(where, dtype=np.int64))]


def draw_grid_paths(width: int, height: int, cells: np.ndarray, *, sites: Mapping[str, object] | None = None,
                    obstacles: Mapping[str, object] | Iterable[int] = (), labels: Sequence[str],
                    start_names: Sequence[str] | None = None, title: str = "", ax=None):
    """The grid with its obstacles and sites, and each agent's path.

    Args:
        width, height: grid size.
        cells: ``(T + 1, n)`` joint cells along the trajectory.
        sites: name -> cell or cells, drawn as labelled squares.
        obstacles: name -> cells (labelled dark squares), or cells (unlabelled).
        labels: ``n`` legend entries, one per agent.
        start_names: ``n`` names written at the start cells (None: none).
        title: axes title.
        ax: the Axes to draw on (a new Figure's when None).

    Returns:
        The Axes.
    """
    if ax is None:
        ax = new_axes(0.8 * width + 1.5, 0.8 * height + 1.0)
    named = obstacles.items() if isinstance(obstacles, Mapping) else [("", list(obstacles))]
    for name, where in named:
        for c in _cells(where):
            _square(ax, c, width, _OBSTACLE, name, "white")
    for name, where in (sites or {}).items():
        for c in _cells(where):
            _square(ax, c, width, _SITE, name, "black")
    cells = np.asarray(cells, dtype=np.int64)
    palette = colors()
    n = cells.shape[1]
    for i in range(n):
        color = palette[i % len(palette)]
        offset = (i - (n - 1) / 2) * 0.12
        rows, cols = np.divmod(cells[:, i], width)
        ax.plot(cols + offset, rows + offset, "-o", color=color, markersize=3, linewidth=2, label=labels[i])
        ax.plot(cols[:1] + offset, rows[:1] + offset, "s", color=color, markersize=8)
        if start_names is not None:
            ax.annotate(start_names[i], (cols[0] + offset, rows[0] + offset), color=color, fontweight="bold",
                        xytext=(4, -10), textcoords="offset points")
    ax.set_xlim(-0.5, width - 0.5)
    ax.set_ylim(height - 0.5, -0.5)
    ax.set_xticks(range(width))
    ax.set_yticks(range(height))
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")
    return ax


def _square(ax, cell: int, width: int, face: str, label: str, text_color: str) -> None:
    from matplotlib.patches import Rectangle

    row, col = divmod(int(cell), width)
    ax.add_patch(Rectangle((col - 0.5, row - 0.5), 1, 1, facecolor=face, edgecolor="0.5", zorder=0))
    if label:
        ax.text(col, row, label, ha="center", va="center", color=text_color, fontsize=12, zorder=1)


def save_figure(ax, path: str | Path, *, dpi: int = 120) -> Path:
    """Write the figure of ``ax`` to ``path`` (format from the suffix) atomically; returns the path."""
    buffer = io.BytesIO()
    ax.figure.savefig(buffer, format=str(path).rsplit(".", 1)[-1], bbox_inches="tight", dpi=dpi)
    return atomic_write(path, buffer.getvalue())
