"""Several independently seeded MLPs trained as one batched network: S training seeds at once.

A comparison of methods is measured over at least five training seeds, which multiplies the cost
of every experiment by five. `EnsembleMLP` holds S MLPs of `il_course.train.mlp`'s architecture
and runs them in one batched pass (about 2x the time of one network for S = 5 small ones):

| name | what |
|---|---|
| `ensemble_mlp(in_dim, out_dim, seeds, ...)` | member s starts from the weights of ``mlp(..., seed=seeds[s])`` |
| `stack_members(datasets)` | S data sets ``(x_s, y_s, ...)`` -> arrays ``(N, S, ...)`` for `il_course.train.fit` |
| `member(model, s)` | member s alone: a module ``(B, in_dim) -> (B, out_dim)`` sharing the ensemble's weights |
| `member_blocks(model)` | all members on stacked row blocks: ``(S n, in_dim) -> (S n, out_dim)``, block s to member s |
| `rollout_members(env_id, policy, n_members, n_episodes, seed)` | one rollout of S blocks of episodes, the same seeds per block |

Shapes: ``forward(x)`` maps ``x (B, S, in_dim)`` (row b, member s) to ``(B, S, out_dim)``; an
``x (B, in_dim)`` is fed to every member. Data are stacked member-wise, ``(N, S, dim)``, so that
`fit`'s minibatch of rows hands each member its own samples from its own data set. Members
share no weights and Adam's update is element-wise, so each member trains as it would alone on
its data with a loss averaged over members (up to Adam's epsilon and float rounding: tested).

The batched layers themselves are `il_course.train.MemberStack`, the same ones under
`il_course.train.GaussianMLPEnsemble` (units 01-02). The two ensembles differ in what they train:
`GaussianMLPEnsemble` with `fit_ensemble` trains Gaussian policies member-major (``(K, B, obs_dim)``),
each on a data set of its own size with its own shuffling, exactly as K separate `fit` calls; an
`EnsembleMLP` has any output (a mixture's parameters, an action chunk) and trains with plain `fit`
and any loss on one member-minor data set (``(N, S, dim)``, equal sizes, one shuffling for all).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from il_course.train import MemberStack, mlp

__all__ = ["EnsembleMLP", "ensemble_mlp", "member", "stack_members", "member_blocks", "rollout_members"]


def _per_member(value, n: int, dim: int, name: str, default: float) -> np.ndarray:
    if value is None:
        return np.full((n, dim), default, dtype=np.float32)
    t = np.asarray(value, dtype=np.float32)
    if t.ndim <= 1:
        t = t.reshape(-1)
        if t.size == 1:
            t = np.repeat(t, dim)
        if t.shape != (dim,):
            raise ValueError(f"{name} must be a scalar, ({dim},) or ({n}, {dim}), got shape {t.shape}")
        t = np.broadcast_to(t, (n, dim))
    if t.shape != (n, dim):
        raise ValueError(f"{name} must be a scalar, ({dim},) or ({n}, {dim}), got shape {t.shape}")
    if name == "in_scale" and not np.all(t > 0):
        raise ValueError("in_scale must be positive in every entry")
    return t


class EnsembleMLP(MemberStack):
    """S MLPs ``y_s = net_s((x - in_shift[s]) / in_scale[s])`` evaluated together (a `MemberStack`).

    ``weights[i]``: ``(S, d_i, d_{i+1})``, ``biases[i]``: ``(S, 1, d_{i+1})``; ``in_shift``/``in_scale``
    are ``(S, 1, in_dim)`` buffers. ``forward(x (B, S, in_dim) or (B, in_dim))`` -> ``(B, S, out_dim)``.
    """

    def __init__(self, in_dim: int, out_dim: int, n_members: int, hidden: Sequence[int] = (64, 64), *,
                 in_shift=None, in_scale=None, activation: str = "tanh"):
        for name, d in (("in_dim", in_dim), ("out_dim", out_dim), ("n_members", n_members)):
            if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 1:
                raise ValueError(f"{name} must be a positive int, got {d!r}")
        super().__init__(n_members, [int(in_dim), *[int(h) for h in hidden], int(out_dim)], activation=activation,
                         in_shift=_per_member(in_shift, int(n_members), int(in_dim), "in_shift", 0.0),
                         in_scale=_per_member(in_scale, int(n_members), int(in_dim), "in_scale", 1.0))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        S = self.n_members
        if x.ndim == 2 and x.shape[1] == self.in_dim:
            x = x.unsqueeze(1).expand(-1, S, -1)
        if x.ndim != 3 or x.shape[1:] != (S, self.in_dim):
            raise ValueError(f"expected inputs of shape (B, {S}, {self.in_dim}) or (B, {self.in_dim}), "
                             f"got {tuple(x.shape)}")
        return self.scaled_layers(x.transpose(0, 1)).transpose(0, 1)  # (S, B, .) inside


def ensemble_mlp(in_dim: int, out_dim: int, seeds: Sequence[int], hidden: Sequence[int] = (64, 64), *,
                 in_shift=None, in_scale=None, activation: str = "tanh") -> EnsembleMLP:
    """An `EnsembleMLP` whose member s is initialised as ``mlp(in_dim, out_dim, hidden, seed=seeds[s])``.

    ``in_shift``/``in_scale``: None, one ``(in_dim,)`` scaling for all members, or ``(S, in_dim)``,
    one per member (e.g. ``input_scaling`` of each member's own data).
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must name at least one member")
    model = EnsembleMLP(in_dim, out_dim, len(seeds), hidden, in_shift=in_shift, in_scale=in_scale,
                        activation=activation)
    for s, seed in enumerate(seeds):
        model.load_member(s, mlp(in_dim, out_dim, hidden, activation=activation, seed=seed))
    return model


class _Member(nn.Module):
    def __init__(self, ensemble: EnsembleMLP, s: int):
        super().__init__()
        self.ensemble, self.s = ensemble, s

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e, s = self.ensemble, self.s
        if x.ndim != 2 or x.shape[1] != e.in_dim:
            raise ValueError(f"expected inputs of shape (B, {e.in_dim}), got {tuple(x.shape)}")
        h = (x - e.in_shift[s]) / e.in_scale[s]
        last = len(e.weights) - 1
        for i, (w, b) in enumerate(zip(e.weights, e.biases)):
            h = torch.addmm(b[s], h, w[s])
            if i < last:
                h = e.activation(h)
        return h


def member(model: EnsembleMLP, s: int) -> nn.Module:
    """Member ``s`` of ``model`` as a module ``(B, in_dim) -> (B, out_dim)`` (weights shared, not copied)."""
    if not isinstance(model, EnsembleMLP):
        raise TypeError(f"member() takes an EnsembleMLP, got {type(model).__name__}")
    if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or not 0 <= s < model.n_members:
        raise ValueError(f"s must be an int in [0, {model.n_members}), got {s!r}")
    return _Member(model, int(s))


def stack_members(datasets: Sequence[Sequence[np.ndarray]]) -> tuple[np.ndarray, ...]:
    """S data sets, each a tuple of arrays with one leading length N_s, -> arrays ``(N, S, ...)``.

    ``N = min(N_s)``: longer data sets are cut to their first N rows (so pass them in a random
    or episode order that makes the cut harmless, and say how many rows each member kept).
    """
    datasets = [tuple(d) for d in datasets]
    if not datasets or not datasets[0]:
        raise ValueError("stack_members needs a non-empty list of non-empty tuples of arrays")
    width = len(datasets[0])
    if any(len(d) != width for d in datasets):
        raise ValueError("every data set must hold the same number of arrays")
    n = min(len(a) for d in datasets for a in d)
    for s, d in enumerate(datasets):
        if len({len(a) for a in d}) != 1:
            raise ValueError(f"data set {s}: its arrays have different lengths {[len(a) for a in d]}")
    return tuple(np.stack([np.asarray(d[i])[:n] for d in datasets], axis=1) for i in range(width))


class _MemberBlocks(nn.Module):
    def __init__(self, ensemble: MemberStack):
        super().__init__()
        self.ensemble = ensemble

    def forward(self, x: torch.Tensor):
        e = self.ensemble
        S = e.n_members
        if x.ndim != 2 or x.shape[1] != e.in_dim or len(x) % S:
            raise ValueError(f"expected inputs of shape (S n, {e.in_dim}) with S = {S} blocks of n rows, "
                             f"got {tuple(x.shape)}")
        blocks = x.reshape(S, len(x) // S, e.in_dim)  # (S, n, in_dim): block s is member s's
        if isinstance(e, EnsembleMLP):
            return e.scaled_layers(blocks).reshape(len(x), -1)
        out = e(blocks)  # a GaussianMLPEnsemble: (mean, log_std), each (S, n, act_dim)
        return tuple(o.reshape(len(x), -1) for o in out)


def member_blocks(model: MemberStack) -> nn.Module:
    """Every member of ``model`` at once, on stacked row blocks: ``x (S n, in_dim)`` -> ``(S n, out_dim)``,
    rows ``[s n, (s + 1) n)`` through member ``s`` (a `GaussianMLPEnsemble`: ``(mean, log_std)``, each
    ``(S n, act_dim)``), in one batched pass.

    For `rollout_members`: a policy built on it (a `il_course.stochastic.StochasticPolicy`, `as_policy`, ...)
    acts for all S members in one call per step instead of S. Block s gives what ``member(model, s)`` gives
    on the same rows (the same products, batched; tests/test_ensemble.py compares them bit for bit).
    """
    if not isinstance(model, MemberStack):
        raise TypeError(f"member_blocks() takes an EnsembleMLP or a GaussianMLPEnsemble, got {type(model).__name__}")
    return _MemberBlocks(model)


def rollout_members(env_id: str, policy, n_members: int, n_episodes: int, seed: int, *,
                    env_kwargs: dict | None = None, max_steps: int | None = None) -> list[list]:
    """``n_members`` blocks of the same ``n_episodes`` episodes in one vector env, for one batched policy.

    Block ``s`` (rows ``[s n, (s + 1) n)`` of every batch ``policy`` gets) runs the episodes of env seeds
    ``seed, ..., seed + n_episodes - 1``, as ``rollout(env_id, policy_s, n_episodes, seed)`` would; a
    stateful policy (with ``reset``, e.g. a `il_course.stochastic.StochasticPolicy`) is reset with each
    episode's own generator, so block s's episode i makes the draws of that rollout's episode i. With
    ``policy`` acting through `member_blocks`, the result is ``[rollout(env_id, policy_s, ...) for s]`` for
    the members' own policies (bit for bit: the course's envs are batching invariant), in one env step and
    one policy call per step for all members.

    Args:
        env_id: a registered id, e.g. ``"il_course/CartNavObstacle-v0"``.
        policy: a learner ``act = policy(obs)`` on ``(n_members n_episodes, obs_dim)`` numpy observations
            (or a torch module), treating its rows independently; no experts (``uses_state``).
        n_members, n_episodes: blocks, and episodes per block, each >= 1.
        seed, env_kwargs, max_steps: as in `il_course.rollout.rollout`.

    Returns:
        ``trajs[s][i]``: ``n_members`` lists of ``n_episodes`` Trajectory, in seed order.
    """

    from il_course import rollout as ro

    spec = ro._check_env_id(env_id)
    n_members = ro._check_count(n_members, "n_members", 1)
    n_episodes = ro._check_count(n_episodes, "n_episodes", 1)
    seed = ro._check_count(seed, "seed", 0)
    fn = ro._as_callable(policy, "policy")
    if getattr(fn, "uses_state", False):
        raise TypeError("rollout_members runs learners on observations, not experts (uses_state=True): use rollout")
    kwargs, _, cap = ro._episode_cap(spec, env_id, env_kwargs, max_steps)
    env, space = ro._vector_env(spec, env_id, n_members * n_episodes, kwargs, "rollout_members")
    try:
        seeds = [seed + i for _ in range(n_members) for i in range(n_episodes)]
        trajs = ro._run_chunk(env, seeds, fn, None, 0.0, cap, space.shape[0], space.low, space.high)
    finally:
        env.close()
    return [trajs[s * n_episodes : (s + 1) * n_episodes] for s in range(n_members)]
