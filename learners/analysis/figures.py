"""Figures of a run: learning curves (paper Figs. 5, 6) and greedy trajectories on the grid (Figs. 3b, 3c).

Pure renderers: data in, a matplotlib ``Axes`` out (drawn on ``ax`` if given). The statistics
come from :func:`learners.analysis.statistics.curve_bands`; nothing here computes them. The grid
is drawn by :func:`learners.model.drawing.draw_grid_paths` (verify's trace figure draws with it
too); matplotlib's object API only, imported when a figure is drawn, and nothing is shown.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from learners.model.drawing import colors, draw_grid_paths, new_axes
from learners.model.drawing import save_figure as _save

__all__ = ["draw_learning_curves", "draw_trajectory", "draw_states", "draw_rollout", "save_figure"]


def draw_learning_curves(bands: np.ndarray, labels: Sequence[str], *, title: str = "", ax=None):
    """Median and inter-quartile band over seeds of each curve.

    Args:
        bands: ``(3, E, k)`` median, 25th and 75th percentile (:func:`learners.analysis.statistics.curve_bands`).
        labels: ``k`` curve names (agents, or ``global``).
        title: axes title.
        ax: axes to draw on (a new figure if None).

    Returns:
        The axes.
    """
    if ax is None:
        ax = new_axes(6.4, 4.0)
    episodes = np.arange(1, bands.shape[1] + 1)
    palette = colors()
    for k, label in enumerate(labels):
        color = palette[k % len(palette)]
        ax.fill_between(episodes, bands[1, :, k], bands[2, :, k], color=color, alpha=0.25, linewidth=0)
        ax.plot(episodes, bands[0, :, k], color=color, label=f"{label} (median, IQR band)")
    ax.set_xlabel("episode")
    ax.set_ylabel("episode reward")
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize="small")
    ax.grid(alpha=0.3)
    return ax


def draw_trajectory(width: int, height: int, cells: np.ndarray, *, sites: Mapping[str, Sequence[int]],
                    obstacles: Mapping[str, Sequence[int]], agent_names: Sequence[str], title: str = "", ax=None):
    """The grid with its obstacles and sites, and each agent's path (row 0 at the top).

    Args:
        width, height: grid size.
        cells: ``(T + 1, n)`` joint cells along the trajectory.
        sites, obstacles: name -> cell indices.
        agent_names: ``n`` names, written at the start cells.
        title: axes title.
        ax: axes to draw on (a new figure if None).

    Returns:
        The axes.
    """
    cells = np.asarray(cells, dtype=np.int64)
    return draw_grid_paths(width, height, cells, sites=sites, obstacles=obstacles, title=title, ax=ax,
                           labels=[f"{name} ({len(cells) - 1} steps)" for name in agent_names],
                           start_names=agent_names)


def draw_states(states: np.ndarray, *, agent_names: Sequence[str], title: str = "", ax=None):
    """Each agent's state index by step (for teams that are not grids).

    Args:
        states: ``(T + 1, n)`` joint states along the trajectory.
        agent_names: ``n`` names.
        title: axes title.
        ax: axes to draw on (a new figure if None).

    Returns:
        The axes.
    """
    if ax is None:
        ax = new_axes(6.4, 4.0)
    states = np.asarray(states, dtype=np.int64)
    steps = np.arange(states.shape[0])
    palette = colors()
    for i, name in enumerate(agent_names):
        ax.step(steps, states[:, i], where="post", color=palette[i % len(palette)], marker="o", markersize=3,
                label=f"{name} ({len(states) - 1} steps)")
    ax.set_xlabel("step")
    ax.set_ylabel("state")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")
    return ax


def draw_rollout(layout, states: np.ndarray, *, agent_names: Sequence[str], title: str = "", ax=None):
    """:func:`draw_trajectory` on a grid team's layout (:class:`learners.model.grid.GridLayout`), else :func:`draw_states`."""
    if all(hasattr(layout, key) for key in ("width", "height", "sites", "obstacles")):
        return draw_trajectory(layout.width, layout.height, states, sites=layout.sites, obstacles=layout.obstacles,
                               agent_names=agent_names, title=title, ax=ax)
    return draw_states(states, agent_names=agent_names, title=title, ax=ax)


def save_figure(ax, path) -> None:
    """Write the figure of ``ax`` to ``path`` (format from the suffix) atomically."""
    _save(ax, path, dpi=120)
