"""Figures of a run: learning curves (paper Figs. 5, 6) and greedy trajectories on the grid (Figs. 3b, 3c).

Pure renderers: data in, a matplotlib ``Axes`` out (drawn on ``ax`` if given). The statistics
come from :func:`learners.analysis.statistics.curve_bands`; nothing here computes them. matplotlib is
imported here only, with the Agg backend, and nothing is shown.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from tlkit.files import atomic_write  # noqa: E402

__all__ = ["draw_learning_curves", "draw_trajectory", "draw_states", "draw_rollout", "save_figure"]

_COLORS = plt.get_cmap("tab10").colors  # type: ignore[attr-defined]  # tab10 is a ListedColormap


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
        _, ax = plt.subplots(figsize=(6.4, 4.0))
    episodes = np.arange(1, bands.shape[1] + 1)
    for k, label in enumerate(labels):
        color = _COLORS[k % len(_COLORS)]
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
    if ax is None:
        _, ax = plt.subplots(figsize=(0.8 * width + 1.5, 0.8 * height + 1.0))
    cells = np.asarray(cells, dtype=np.int64)
    for name, where in obstacles.items():
        for c in where:
            _square(ax, c, width, "0.25", name, "white")
    for name, where in sites.items():
        for c in where:
            _square(ax, c, width, "#f4d58d", name, "black")
    n = cells.shape[1]
    for i in range(n):
        color = _COLORS[i % len(_COLORS)]
        offset = (i - (n - 1) / 2) * 0.12
        rows, cols = np.divmod(cells[:, i], width)
        ax.plot(cols + offset, rows + offset, "-o", color=color, markersize=3, linewidth=2,
                label=f"{agent_names[i]} ({len(cells) - 1} steps)")
        ax.annotate(agent_names[i], (cols[0] + offset, rows[0] + offset), color=color, fontweight="bold",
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
        _, ax = plt.subplots(figsize=(6.4, 4.0))
    states = np.asarray(states, dtype=np.int64)
    steps = np.arange(states.shape[0])
    for i, name in enumerate(agent_names):
        ax.step(steps, states[:, i], where="post", color=_COLORS[i % len(_COLORS)], marker="o", markersize=3,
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


def _square(ax, cell: int, width: int, face: str, label: str, text_color: str) -> None:
    row, col = divmod(int(cell), width)
    ax.add_patch(Rectangle((col - 0.5, row - 0.5), 1, 1, facecolor=face, edgecolor="0.5", zorder=0))
    ax.text(col, row, label, ha="center", va="center", color=text_color, fontsize=12, zorder=1)


def save_figure(ax, path) -> None:
    """Write the figure of ``ax`` to ``path`` (format from the suffix) atomically, and close it."""
    figure = ax.figure
    buffer = io.BytesIO()
    figure.savefig(buffer, format=str(path).rsplit(".", 1)[-1], bbox_inches="tight", dpi=120)
    plt.close(figure)
    atomic_write(path, buffer.getvalue())
