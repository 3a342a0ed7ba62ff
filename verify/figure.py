"""A trace drawn on the grid: the one place verify imports matplotlib (Agg, no pyplot).

``draw_trace`` is a pure renderer: data in, an ``Axes`` out, nothing shown or saved.
"""

from __future__ import annotations

import io
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from tlkit.errors import DependencyNotInstalled
from tlkit.files import atomic_write
from verify.results import TraceRecord

__all__ = ["draw_trace", "save_trace_figure"]


def _matplotlib():
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.figure import Figure
    except ImportError as error:
        raise DependencyNotInstalled("figures need matplotlib: pip install matplotlib") from error
    return Figure


def _xy(cells: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray]:
    return cells % width, cells // width


def _cell_xy(cell: int, width: int) -> tuple[int, int]:
    return cell % width, cell // width


def _sites(sites: Mapping[str, object]) -> Iterable[tuple[str, int]]:
    for name, where in sites.items():
        for cell in np.atleast_1d(np.asarray(where, dtype=np.int64)):
            yield name, int(cell)


def draw_trace(record: TraceRecord, width: int, height: int, *, sites: Mapping[str, object] | None = None,
               obstacles: Iterable[int] = (), ax=None):
    """Draw ``record``'s positions on a ``width x height`` grid (row 0 at the top).

    Args:
        record: a trace with positions.
        width: grid columns.
        height: grid rows.
        sites: proposition -> cell or cells, drawn as labelled squares.
        obstacles: cells drawn dark.
        ax: the Axes to draw on (a new Figure's when None).

    Returns:
        The Axes.
    """
    if ax is None:
        ax = _matplotlib()(figsize=(1.0 + 0.8 * width, 1.0 + 0.8 * height)).subplots()
    ax.set_xlim(-0.5, width - 0.5)
    ax.set_ylim(height - 0.5, -0.5)
    ax.set_xticks(range(width))
    ax.set_yticks(range(height))
    ax.set_aspect("equal")
    ax.grid(True, color="0.85")
    for cell in obstacles:
        col, row = _cell_xy(int(cell), width)
        ax.add_patch(_square(col, row, "0.25"))
    for name, cell in _sites(sites or {}):
        col, row = _cell_xy(int(cell), width)
        ax.add_patch(_square(col, row, "#ffe9a8"))
        ax.text(col, row, name, ha="center", va="center", fontsize=12, weight="bold")
    positions = np.asarray(record.positions)
    for agent in range(positions.shape[1]):
        x, y = _xy(positions[:, agent], width)
        jitter = 0.12 * (agent - (positions.shape[1] - 1) / 2)
        ax.plot(x + jitter, y + jitter, "-o", markersize=4, label=f"agent {agent + 1}")
        ax.plot(x[:1] + jitter, y[:1] + jitter, "s", markersize=9, color=ax.lines[-1].get_color())
    ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    verdict = "accepted" if record.accepted else "rejected"
    ax.set_title(f"trace {record.index}: {verdict}, rho = {record.robustness:.3g}, {len(record.states)} steps")
    return ax


def _square(x, y, color):
    from matplotlib.patches import Rectangle

    return Rectangle((float(x) - 0.5, float(y) - 0.5), 1.0, 1.0, color=color, zorder=0)


def save_trace_figure(record: TraceRecord, layout, path: str | Path) -> Path:
    """Render ``record`` on a grid ``layout`` (``width``, ``height``, ``sites``, ``obstacles``) to PNG."""
    obstacles = getattr(layout, "obstacles", ())
    if isinstance(obstacles, Mapping):  # name -> cells, as learners.model.grid.GridLayout holds them
        obstacles = [cell for cells in obstacles.values() for cell in cells]
    ax = draw_trace(record, int(layout.width), int(layout.height), sites=getattr(layout, "sites", None),
                    obstacles=obstacles)
    buffer = io.BytesIO()
    ax.figure.savefig(buffer, format="png", dpi=100, bbox_inches="tight")
    return atomic_write(path, buffer.getvalue())
