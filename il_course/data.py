"""Data containers: one episode as a frozen `Trajectory`, and `flatten` to training pairs.

A `Trajectory` of length ``T`` (``len(traj)``) holds

| field | shape, dtype | what |
|---|---|---|
| ``obs`` | ``(T+1, obs_dim)`` float32 | what the policy observed (noisy if the env adds noise) |
| ``state`` | ``(T+1, state_dim)`` float64 | the true, noise-free state (``info["state"]``) |
| ``act`` | ``(T, act_dim)`` float32 | the executed actions (after clipping to the action space) |
| ``rew`` | ``(T,)`` float64 | rewards |
| ``label`` | ``(T, act_dim)`` float32 or None | the expert's action at ``state[t]`` (None without expert) |

and the episode's flags ``terminated``, ``truncated``, ``success``, ``collision`` (None where the
env has no collisions) and the env ``seed`` that reproduces it. Arrays are read-only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Trajectory", "flatten"]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One episode; see the module docstring for shapes."""

    obs: np.ndarray
    state: np.ndarray
    act: np.ndarray
    rew: np.ndarray
    label: np.ndarray | None
    terminated: bool
    truncated: bool
    success: bool
    collision: bool | None
    seed: int

    def __post_init__(self):
        T = len(self.act)
        shapes = {"obs": (self.obs, T + 1), "state": (self.state, T + 1), "rew": (self.rew, T)}
        if self.label is not None:
            shapes["label"] = (self.label, T)
        for name, (a, n) in shapes.items():
            if len(a) != n:
                raise ValueError(f"Trajectory.{name} must have length {n} for {T} actions, got {len(a)}")
        for a in (self.obs, self.state, self.act, self.rew, self.label):
            if a is not None:
                a.setflags(write=False)

    def __len__(self) -> int:
        return len(self.act)

    @property
    def ret(self) -> float:
        """The undiscounted return, ``sum(rew)``."""
        return float(self.rew.sum())

    def __repr__(self) -> str:
        flags = f"success={self.success}" + ("" if self.collision is None else f", collision={self.collision}")
        return (f"Trajectory(T={len(self)}, obs_dim={self.obs.shape[1]}, act_dim={self.act.shape[1]}, "
                f"labels={self.label is not None}, {flags}, seed={self.seed})")


def flatten(trajectories: Sequence[Trajectory], *, target: str = "label") -> tuple[np.ndarray, np.ndarray]:
    """Stack episodes into supervised pairs ``(obs[t], target[t])`` for ``t < T``.

    Args:
        trajectories: episodes from `il_course.rollout.rollout`.
        target: ``"label"`` (the expert's labels: what BC, DAgger and DART train on) or ``"act"``
            (the executed actions: only right when the executing policy *is* the clean expert).

    Returns:
        obs: ``(M, obs_dim)`` float32 and act: ``(M, act_dim)`` float32, ``M = sum(len(traj))``,
        in episode order.
    """
    if isinstance(trajectories, Trajectory):
        trajectories = [trajectories]
    trajectories = list(trajectories)
    if not trajectories:
        raise ValueError("flatten needs at least one trajectory, got none")
    if not all(isinstance(t, Trajectory) for t in trajectories):
        raise TypeError("flatten expects Trajectory objects, as returned by il_course.rollout.rollout")
    if target not in ("label", "act"):
        raise ValueError(f"target must be 'label' or 'act', got {target!r}")
    if target == "label" and any(t.label is None for t in trajectories):
        raise ValueError("these trajectories have no expert labels: collect them with "
                         "rollout(..., expert=expert), or pass target='act' to train on the executed actions")
    obs = np.concatenate([t.obs[:-1] for t in trajectories]).astype(np.float32)
    act = np.concatenate([t.label if target == "label" else t.act for t in trajectories]).astype(np.float32)
    return obs, act
