"""Figures of a run: learning curves (paper Figs. 5, 6) and greedy trajectories on the grid (Figs. 3b, 3c).

Pure renderers: data in, an SVG document (a string) out, drawn by :mod:`learners.model.svg` in a
few milliseconds, with no matplotlib. The statistics come from
:func:`learners.analysis.statistics.curve_bands`; nothing here computes them. The grid is drawn by
:func:`learners.model.drawing.draw_grid_paths` (verify's trace figure draws with it too).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from learners.model import svg
from learners.model.drawing import colors, draw_grid_paths, save_svg

__all__ = ["draw_learning_curves", "draw_trajectory", "draw_states", "draw_rollout", "save_figure", "CURVE_POINTS"]

#: At most this many episodes of a curve are drawn, evenly spaced, the last among them: the plot is about 560
#: pixels wide, and the curves are moving averages over 1% of the episodes, so nothing between them shows.
CURVE_POINTS = 1000


def _thinned(n: int) -> np.ndarray:
    if n <= CURVE_POINTS:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, CURVE_POINTS).round().astype(np.int64))


def draw_learning_curves(bands: np.ndarray, labels: Sequence[str], *, title: str = "") -> str:
    """Median and inter-quartile band over seeds of each curve.

    Args:
        bands: ``(3, E, k)`` median, 25th and 75th percentile (:func:`learners.analysis.statistics.curve_bands`).
        labels: ``k`` curve names (agents, or ``global``).
        title: the title.

    Returns:
        The SVG text; beyond :data:`CURVE_POINTS` episodes, that many are drawn, evenly spaced.
    """
    bands = np.asarray(bands, dtype=np.float64)
    shown = _thinned(bands.shape[1])
    episodes = (shown + 1).astype(np.float64)
    palette = colors()
    layers: list[svg.Layer] = []
    for k, label in enumerate(labels):
        color = palette[k % len(palette)]
        layers.append(svg.Band(episodes, bands[1, shown, k], bands[2, shown, k], color))
        layers.append(svg.Line(episodes, bands[0, shown, k], color, label=f"{label} (median, IQR band)"))
    finite = bands[np.isfinite(bands)]
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    pad = 0.05 * (high - low) if high > low else 0.5
    x = svg.Axis(1.0 if len(episodes) else 0.0, float(episodes[-1]) if len(episodes) else 1.0, "episode")
    y = svg.Axis(low - pad, high + pad, "episode reward")
    return svg.render(x, y, layers, title=title, legend="inside")


def draw_trajectory(width: int, height: int, cells: np.ndarray, *, sites: Mapping[str, Sequence[int]],
                    obstacles: Mapping[str, Sequence[int]], agent_names: Sequence[str], title: str = "") -> str:
    """The grid with its obstacles and sites, and each agent's path (row 0 at the top).

    Args:
        width, height: grid size.
        cells: ``(T + 1, n)`` joint cells along the trajectory.
        sites, obstacles: name -> cell indices.
        agent_names: ``n`` names, written at the start cells.
        title: the title.

    Returns:
        The SVG text.
    """
    cells = np.asarray(cells, dtype=np.int64)
    return draw_grid_paths(width, height, cells, sites=sites, obstacles=obstacles, title=title,
                           labels=[f"{name} ({len(cells) - 1} steps)" for name in agent_names],
                           start_names=agent_names)


def draw_states(states: np.ndarray, *, agent_names: Sequence[str], title: str = "") -> str:
    """Each agent's state index by step (for teams that are not grids).

    Args:
        states: ``(T + 1, n)`` joint states along the trajectory.
        agent_names: ``n`` names.
        title: the title.

    Returns:
        The SVG text.
    """
    states = np.asarray(states, dtype=np.int64).reshape(len(states), -1)
    steps = np.arange(states.shape[0], dtype=np.float64)
    palette = colors()
    layers: list[svg.Layer] = [
        svg.Line(steps, states[:, i].astype(np.float64), palette[i % len(palette)], marker="circle", step=True,
                 label=f"{name} ({len(states) - 1} steps)")
        for i, name in enumerate(agent_names)]
    top = float(states.max()) if states.size else 1.0
    low = float(states.min()) if states.size else 0.0
    x = svg.Axis(-0.5, max(len(steps) - 0.5, 0.5), "step", ticks=_integer_ticks(0, len(steps) - 1))
    y = svg.Axis(low - 0.5, top + 0.5, "state", ticks=_integer_ticks(int(low), int(top)))
    return svg.render(x, y, layers, title=title, legend="outside")


def _integer_ticks(low: int, high: int) -> list[float]:
    ticks = [t for t in svg.nice_ticks(low, max(high, low + 1)) if float(t).is_integer()]
    return ticks or [float(low)]


def draw_rollout(layout, states: np.ndarray, *, agent_names: Sequence[str], title: str = "") -> str:
    """:func:`draw_trajectory` on a grid team's layout (:class:`learners.model.grid.GridLayout`), else :func:`draw_states`."""
    if all(hasattr(layout, key) for key in ("width", "height", "sites", "obstacles")):
        return draw_trajectory(layout.width, layout.height, states, sites=layout.sites, obstacles=layout.obstacles,
                               agent_names=agent_names, title=title)
    return draw_states(states, agent_names=agent_names, title=title)


def save_figure(document: str, path: str | Path) -> Path:
    """Write an SVG ``document`` of this module to ``path`` (ending in ``.svg``) atomically; returns the path."""
    return save_svg(document, path)
