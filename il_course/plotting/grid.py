"""Gridworld pictures: the grid with values as a heat map, policy arrows, sampled trajectories.

Works for any :class:`il_course.mdp.TabularMDP` with a ``grid`` layout (``gridworld``,
``gridworld_from_map``, ``chain``). Every function draws on ``ax`` (a new figure when None) and
returns the Axes; layer them::

    ax = plot_grid(mdp, values=vi.V[0])
    plot_policy(mdp, vi.policy, t=0, ax=ax)
    plot_trajectories(mdp, states[:10], ax=ax)
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Rectangle

__all__ = ["grid_values", "plot_grid", "plot_policy", "plot_trajectories"]

_WALL_COLOR = "0.25"
_GOAL_COLOR = "tab:green"


def _layout(mdp):
    if getattr(mdp, "grid", None) is None:
        raise ValueError("this MDP has no grid layout (mdp.grid is None): build it with "
                         "il_course.mdp.gridworld, gridworld_from_map or chain to plot it")
    return mdp.grid


def _new_ax(ax: Axes | None, layout) -> Axes:
    if ax is not None:
        return ax
    h, w = layout.shape
    _, ax = plt.subplots(figsize=(min(0.7 * w + 1.5, 12), min(0.7 * h + 0.8, 9)))
    return ax


def grid_values(mdp, values) -> np.ndarray:
    """State values ``(S,)`` as an ``(H, W)`` float64 image, NaN on walls."""
    layout = _layout(mdp)
    values = np.asarray(values, dtype=float)
    if values.shape != (mdp.n_states,):
        raise ValueError(f"values must have shape (S,) = ({mdp.n_states},), got {values.shape}; "
                         f"for V (T+1, S) pick one time, e.g. V[0]")
    image = np.full(layout.shape, np.nan)
    image[layout.cell_of_state[:, 0], layout.cell_of_state[:, 1]] = values
    return image


def plot_grid(
    mdp,
    values=None,
    *,
    ax: Axes | None = None,
    cmap: str = "viridis",
    colorbar: bool = True,
    annotate: bool = False,
    vmin: float | None = None,
    vmax: float | None = None,
    title: str | None = None,
    label: str = "value",
) -> Axes:
    """Draw the grid: walls dark, goal cells outlined green, start cells marked "S".

    Args:
        mdp: a TabularMDP with ``grid``.
        values: optional ``(S,)`` per-state numbers (e.g. ``V[0]``, visit counts) as a heat map.
        annotate: write each value in its cell.
        label: colorbar label.

    Returns:
        the Axes.
    """
    layout = _layout(mdp)
    ax = _new_ax(ax, layout)
    h, w = layout.shape
    if values is not None:
        image = grid_values(mdp, values)
        im = ax.imshow(image, cmap=cmap, vmin=vmin, vmax=vmax, origin="upper",
                       extent=(-0.5, w - 0.5, h - 0.5, -0.5))
        if colorbar:
            ax.figure.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label=label)
        if annotate:
            finite = image[np.isfinite(image)]
            mid = 0.5 * (finite.min() + finite.max()) if finite.size else 0.0
            for s, (row, col) in enumerate(layout.cell_of_state):
                v = image[row, col]
                ax.text(col, row + 0.3, f"{v:.2g}", ha="center", va="center", fontsize=7,
                        color="black" if v > mid else "white")
    else:
        ax.add_patch(Rectangle((-0.5, -0.5), w, h, facecolor="0.97", edgecolor="none", zorder=0))
    for row, col in np.argwhere(layout.walls):
        ax.add_patch(Rectangle((col - 0.5, row - 0.5), 1, 1, facecolor=_WALL_COLOR, edgecolor="none", zorder=1))
    for row, col in np.argwhere(layout.goals):
        ax.add_patch(Rectangle((col - 0.45, row - 0.45), 0.9, 0.9, fill=False, edgecolor=_GOAL_COLOR,
                               linewidth=2.5, zorder=3))
        ax.text(col - 0.32, row - 0.28, "G", color=_GOAL_COLOR, fontsize=8, fontweight="bold", zorder=3)
    starts = np.flatnonzero(mdp.p0 > 0)
    if len(starts) <= 4:  # a uniform start over the whole grid would only clutter the picture
        for s in starts:
            row, col = layout.cell_of_state[s]
            ax.text(col - 0.32, row - 0.28, "S", color="tab:orange", fontsize=8, fontweight="bold", zorder=3)
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)  # row 0 at the top
    ax.set_xticks(np.arange(-0.5, w, 1.0), minor=True)
    ax.set_yticks(np.arange(-0.5, h, 1.0), minor=True)
    ax.grid(which="minor", color="0.8", linewidth=0.5)
    ax.tick_params(which="both", length=0, labelbottom=False, labelleft=False)
    ax.set_aspect("equal")
    if title:
        ax.set_title(title)
    return ax


def plot_policy(
    mdp,
    policy,
    *,
    t: int = 0,
    ax: Axes | None = None,
    color: str = "white",
    min_prob: float = 0.02,
    skip_goals: bool = True,
) -> Axes:
    """Draw one arrow per (state, action), its length proportional to ``pi_t(a | s)``.

    Args:
        policy: ``(S, A)`` stationary or ``(T, S, A)`` time-indexed (then ``t`` picks the step).
        min_prob: arrows of smaller probability are not drawn.
        skip_goals: no arrows in goal cells (every action stays there).

    Returns:
        the Axes (drawn on top of ``plot_grid`` if ``ax`` is given, else on a bare grid).
    """
    layout = _layout(mdp)
    pi = np.asarray(policy, dtype=float)
    S, A = mdp.n_states, mdp.n_actions
    if pi.shape == (mdp.horizon, S, A):
        if not 0 <= t < mdp.horizon:
            raise ValueError(f"t must be in 0..{mdp.horizon - 1} for a time-indexed policy, got {t}")
        pi = pi[t]
    elif pi.shape != (S, A):
        raise ValueError(f"policy must have shape (S, A) = ({S}, {A}) or (T, S, A) = ({mdp.horizon}, {S}, {A}), "
                         f"got {pi.shape}")
    if ax is None:
        ax = plot_grid(mdp)
        color = "black" if color == "white" else color
    rows, cols = layout.cell_of_state[:, 0], layout.cell_of_state[:, 1]
    keep_state = ~layout.goals[rows, cols] if skip_goals else np.ones(S, bool)
    for a in range(A):
        d_row, d_col = layout.action_deltas[a]
        length = 0.42 * pi[:, a]
        draw = keep_state & (pi[:, a] >= min_prob)
        if draw.any():
            ax.quiver(cols[draw], rows[draw], d_col * length[draw], d_row * length[draw], angles="xy",
                      scale_units="xy", scale=1, color=color, width=0.006, headwidth=4, headlength=4,
                      headaxislength=3.5, zorder=4)
    return ax


def plot_trajectories(
    mdp,
    states,
    *,
    ax: Axes | None = None,
    max_trajectories: int = 20,
    color: str | None = "tab:red",
    alpha: float = 0.7,
    jitter: float = 0.18,
) -> Axes:
    """Draw trajectories as paths through cell centres; a dot at the start, a cross at the end.

    Args:
        states: ``(n, T+1)`` or ``(T+1,)`` int state indices (e.g. from ``sample_trajectories``).
        max_trajectories: draw only the first this many.
        color: one colour for all, or None for matplotlib's colour cycle.
        jitter: each path is shifted by a different small offset so overlapping paths stay visible.

    Returns:
        the Axes.
    """
    layout = _layout(mdp)
    states = np.asarray(states)
    if states.ndim == 1:
        states = states[None]
    if states.ndim != 2 or states.dtype.kind not in "iu":
        raise ValueError(f"states must be an int array of shape (n, T+1) or (T+1,), got {states.shape} {states.dtype}")
    if states.size and (states.min() < 0 or states.max() >= mdp.n_states):
        raise ValueError(f"states must lie in 0..{mdp.n_states - 1}, got values in {states.min()}..{states.max()}")
    states = states[:max_trajectories]
    if ax is None:
        ax = plot_grid(mdp)
    n = len(states)
    offsets = np.linspace(-jitter, jitter, n) if n > 1 else np.zeros(1)
    for i, path in enumerate(states):
        cells = layout.cell_of_state[path]
        x, y = cells[:, 1] + offsets[i], cells[:, 0] + offsets[::-1][i]
        (line,) = ax.plot(x, y, "-", color=color, alpha=alpha, linewidth=1.5, zorder=5)
        ax.plot(x[0], y[0], "o", color=line.get_color(), markersize=4, alpha=alpha, zorder=5)
        ax.plot(x[-1], y[-1], "x", color=line.get_color(), markersize=5, alpha=alpha, zorder=5)
    return ax
