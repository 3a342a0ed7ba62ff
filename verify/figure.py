"""A trace drawn on the grid, with :func:`learners.model.drawing.draw_grid_paths` (the renderer of
learners' trajectory figures too): matplotlib's object API, no pyplot, imported when drawing.

``draw_trace`` is a pure renderer: data in, an ``Axes`` out, nothing shown or saved.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from learners.model.drawing import draw_grid_paths, save_figure
from verify.results import TraceRecord

__all__ = ["draw_trace", "save_trace_figure"]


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

    Raises:
        DependencyNotInstalled: matplotlib is not installed.
    """
    positions = np.asarray(record.positions)
    verdict = "accepted" if record.accepted else "rejected"
    return draw_grid_paths(width, height, positions, sites=sites, obstacles=list(obstacles), ax=ax,
                           labels=[f"agent {agent + 1}" for agent in range(positions.shape[1])],
                           title=f"trace {record.index}: {verdict}, rho = {record.robustness:.3g}, "
                                 f"{len(record.states)} steps")


def save_trace_figure(record: TraceRecord, layout, path: str | Path) -> Path:
    """Render ``record`` on a grid ``layout`` (``width``, ``height``, ``sites``, ``obstacles``) to PNG."""
    obstacles = getattr(layout, "obstacles", ())
    if isinstance(obstacles, Mapping):  # name -> cells, as learners.model.grid.GridLayout holds them
        obstacles = [cell for cells in obstacles.values() for cell in cells]
    ax = draw_trace(record, int(layout.width), int(layout.height), sites=getattr(layout, "sites", None),
                    obstacles=obstacles)
    return save_figure(ax, path, dpi=100)
