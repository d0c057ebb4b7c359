"""Rollouts and evaluation on the course's gymnasium environments, batched and deterministic.

``rollout(env_id, policy, n_episodes, seed)`` runs ``n_episodes`` episodes in one vector env
(``gymnasium.make_vec``; chunks of ``num_envs``). Episode ``i`` runs in an env reset with seed
``seed + i``, for exactly one episode (gymnasium's autoreset step after it ends is dropped), and any
per-episode randomness (a stateful expert's ``reset``, the ``beta`` coin flips) comes from a
generator derived from ``seed + i`` alone. So episode ``i`` is the same however the episodes are
batched, as long as the policy treats the rows of its input independently (a matrix product may
round differently for another number of rows: rerunning with the same ``num_envs`` is always
bit-identical, rebatching a neural policy can differ in the last bit). Two calls whose seed
ranges overlap share episodes: keep training seeds and evaluation seeds in disjoint ranges
(e.g. ``seed=0`` for demos and ``seed=10_000`` for evaluation).

Policies (the ``policy`` and ``expert`` arguments) are batched callables:

- a learner, ``act = policy(obs)``: ``obs (N, obs_dim)`` float32 numpy -> ``act (N, act_dim)``
  (numpy, float32 or anything ``np.asarray`` converts); a ``torch.nn.Module`` is wrapped with
  `il_course.train.as_policy` (it acts with its first output, e.g. a Gaussian policy's mean);
- an expert-like object with ``uses_state = True``: it gets the true state ``info["state"]``,
  ``(N, state_dim)`` float64, instead of the observation. A ``reset(rng, n=1, index=None)``
  method, if present, is called before the episodes start, with a generator derived from each
  episode's seed; the policy and the labelling expert get the same one, so two instances of a
  stateful expert (say a noisy one executing, a clean one labelling) make the same per-episode
  choices. For DART, pass ``policy=with_noise(expert, ...)`` and ``expert=expert``.

With ``expert=...`` every step also records ``label = expert(state)`` at the visited true state
while ``policy`` picks the executed action: DAgger and DART need exactly that. Executed actions are
clipped to the action space; labels are stored as the expert returned them.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass

import gymnasium
import numpy as np

from il_course.data import Trajectory, flatten

__all__ = ["rollout", "evaluate", "summarize", "wilson_interval", "Evaluation", "Trajectory", "flatten",
           "success_at_horizons", "rollout_side_by_side"]

_DEFAULT_NUM_ENVS = 200


# --------------------------------------------------------------------------- validation helpers

def _check_env_id(env_id) -> gymnasium.envs.registration.EnvSpec:
    if not isinstance(env_id, str):
        raise TypeError(f"env_id must be a registered gymnasium id (a str), got {type(env_id).__name__}")
    if env_id not in gymnasium.registry:
        ours = sorted(k for k in gymnasium.registry if k.startswith("il_course/"))
        raise ValueError(f"unknown env id {env_id!r}; the course's environments are {ours} "
                         "(did you `import il_course`?)")
    return gymnasium.spec(env_id)


def _check_count(value, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)


def _as_callable(policy, name: str):
    if "torch" in sys.modules and isinstance(policy, sys.modules["torch"].nn.Module):
        from il_course.train import as_policy

        return as_policy(policy)
    if not callable(policy):
        raise TypeError(f"{name} must be a callable act = {name}(obs) on numpy arrays (or a torch "
                        f"module), got {type(policy).__name__}")
    return policy


def _call(fn, x: np.ndarray, n: int, act_dim: int, name: str) -> np.ndarray:
    out = fn(x)
    if hasattr(out, "detach"):  # a torch tensor from a hand-written policy
        out = out.detach().cpu().numpy()
    out = np.asarray(out, dtype=np.float32)
    if out.shape != (n, act_dim):
        what = "states" if getattr(fn, "uses_state", False) else "observations"
        raise ValueError(f"{name} returned shape {out.shape}, expected ({n}, {act_dim}): one action of "
                         f"size act_dim = {act_dim} for each of the {n} {what} of shape {x.shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} returned non-finite actions (nan or inf)")
    return out


def _episode_rng(env_seed: int, stream: int) -> np.random.Generator:
    # one stream per use, keyed by the env seed only, so batching does not change any draw
    return np.random.default_rng([int(env_seed), stream])  # stream 1: expert resets, 3: beta coins


def _reset_stateful(obj, env_seeds: Sequence[int], stream: int) -> None:
    if not hasattr(obj, "reset"):
        return
    n = len(env_seeds)
    obj.reset(_episode_rng(env_seeds[0], stream), n=n)  # sizes the per-episode state
    for j, s in enumerate(env_seeds):  # then redraw entry j from episode j's own generator
        obj.reset(_episode_rng(s, stream), n=n, index=np.array([j]))


def _info(info: dict, key: str, n: int, default) -> np.ndarray:
    if key not in info:
        return np.full(n, default)
    values = np.asarray(info[key])
    mask = np.asarray(info.get("_" + key, np.ones(n, bool)), dtype=bool)
    return np.where(mask, values, default) if values.ndim == 1 else values


# --------------------------------------------------------------------------- rollout

def _run_chunk(env, env_seeds, policy, expert, beta, cap, act_dim, low, high) -> list[Trajectory]:
    n = len(env_seeds)
    obs, info = env.reset(seed=list(env_seeds))
    if "state" not in info:
        raise ValueError("the env does not put its true state in info['state'], which rollout records")
    state = np.asarray(info["state"], dtype=np.float64)
    # Stateful experts draw their per-episode choices from one stream per episode, the same for the
    # policy and the labelling expert: two instances of one expert (or a noise wrapper and a clean
    # copy) then make the same choices, e.g. go round the obstacle on the same side. A wrapper and
    # the expert inside it share that state: reset once.
    if hasattr(policy, "reset"):
        _reset_stateful(policy, env_seeds, stream=1)
    if expert is not None and expert is not policy and expert is not getattr(policy, "expert", None):
        _reset_stateful(expert, env_seeds, stream=1)
    coins = np.stack([_episode_rng(s, 3).random(cap) for s in env_seeds]) if beta > 0 else None

    uses_state = bool(getattr(policy, "uses_state", False))
    obs_buf, state_buf, act_buf, rew_buf, label_buf = [obs.astype(np.float32)], [state], [], [], []
    length = np.zeros(n, int)
    done = np.zeros(n, bool)
    term, trunc, success = np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, bool)
    collision = np.zeros(n, bool)
    has_collision = "collision" in info
    for t in range(cap):
        act = _call(policy, state if uses_state else obs, n, act_dim, "policy")
        if expert is not None:
            label = act if expert is policy else _call(expert, state, n, act_dim, "expert")
            label_buf.append(label)
            if coins is not None:  # DAgger's mixture: the expert acts with probability beta
                act = np.where(coins[:, t : t + 1] < beta, label, act)
        act = np.clip(act, low, high).astype(np.float32)
        obs, rew, terminated, truncated, info = env.step(act)
        state = np.asarray(info["state"], dtype=np.float64)
        obs_buf.append(obs.astype(np.float32))
        state_buf.append(state)
        act_buf.append(act)
        rew_buf.append(np.asarray(rew, dtype=np.float64))
        has_collision |= "collision" in info
        ended = ~done & (np.asarray(terminated) | np.asarray(truncated) | (t == cap - 1))
        if ended.any():
            length[ended] = t + 1
            term[ended] = np.asarray(terminated)[ended]
            trunc[ended] = ~term[ended]  # ended without terminating: the env's limit or ours
            success[ended] = _info(info, "is_success", n, False).astype(bool)[ended]
            collision[ended] = _info(info, "collision", n, False).astype(bool)[ended]
            done |= ended
        if done.all():
            break

    obs_a, state_a, act_a, rew_a = (np.stack(b, axis=1) for b in (obs_buf, state_buf, act_buf, rew_buf))
    label_a = np.stack(label_buf, axis=1).astype(np.float32) if expert is not None else None
    trajs = []
    for j in range(n):
        T = length[j]
        trajs.append(Trajectory(
            obs=obs_a[j, : T + 1].copy(), state=state_a[j, : T + 1].copy(), act=act_a[j, :T].copy(),
            rew=rew_a[j, :T].copy(), label=None if label_a is None else label_a[j, :T].copy(),
            terminated=bool(term[j]), truncated=bool(trunc[j]), success=bool(success[j]),
            collision=bool(collision[j]) if has_collision else None, seed=int(env_seeds[j])))
    return trajs


def _episode_cap(spec, env_id: str, env_kwargs: dict | None, max_steps) -> tuple[dict, int | None, int]:
    """The env's keyword arguments, the checked ``max_steps`` and the episode cap shared by every rollout."""
    kwargs = dict(env_kwargs or {})
    if max_steps is not None:
        max_steps = _check_count(max_steps, "max_steps", 1)
        kwargs.setdefault("max_episode_steps", max_steps)
    cap = max_steps or spec.max_episode_steps
    if cap is None:
        raise ValueError(f"{env_id} has no max_episode_steps: pass max_steps=")
    return kwargs, max_steps, cap


def _vector_env(spec, env_id: str, n: int, kwargs: dict, caller: str):
    """``(env, action_space)``: ``n`` batched copies of ``env_id`` (its own vector entry point where it has
    one), refused (and closed) unless its actions are a 1-D Box, as every rollout here needs."""
    mode = "vector_entry_point" if spec.vector_entry_point is not None else "sync"
    env = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode=mode, **kwargs)
    space = env.single_action_space
    if not isinstance(space, gymnasium.spaces.Box) or len(space.shape) != 1:
        env.close()
        raise ValueError(f"{caller} supports 1-D Box action spaces, {env_id} has {space}")
    return env, space


def _check_env_seeds(env_seeds) -> list[int]:
    if isinstance(env_seeds, (str, bytes)) or not isinstance(env_seeds, (Sequence, np.ndarray)) or len(env_seeds) == 0:
        raise ValueError(f"env_seeds must be a non-empty sequence of ints >= 0, got {env_seeds!r}")
    return [_check_count(s, "env_seeds[j]", 0) for s in np.asarray(env_seeds).tolist()]


def rollout(env_id: str, policy, n_episodes: int, seed: int, expert=None, *,
            env_kwargs: dict | None = None, max_steps: int | None = None, beta: float = 0.0,
            num_envs: int = _DEFAULT_NUM_ENVS) -> list[Trajectory]:
    """Run ``n_episodes`` episodes of ``policy``; episode ``i`` in an env seeded ``seed + i``.

    Args:
        env_id: a registered id, e.g. ``"il_course/CartNav-v0"``.
        policy: picks the executed action: a learner ``act = policy(obs)`` on numpy arrays
            (``(N, obs_dim)`` -> ``(N, act_dim)``), a torch module, or an expert-like callable with
            ``uses_state = True`` (fed the true state). See the module docstring.
        n_episodes: number of episodes, >= 1.
        seed: env seeds are ``seed, seed + 1, ..., seed + n_episodes - 1``.
        expert: if given, ``label[t] = expert(state[t])`` is recorded at every visited true state.
        env_kwargs: passed to the env, e.g. ``{"obs_noise": (0.02, 0.05, 0.02, 0.05)}``.
        max_steps: cap on the episode length (default: the env's ``max_episode_steps``).
        beta: probability that the expert's label is executed instead of the policy's action, per
            step (DAgger's mixture policy); needs ``expert``. The label is recorded either way.
        num_envs: how many episodes run side by side in one vector env.

    Returns:
        A list of ``n_episodes`` `Trajectory` (``obs (T+1, obs_dim)``, ``state (T+1, state_dim)``,
        ``act (T, act_dim)``, ``rew (T,)``, ``label (T, act_dim)`` or None, and flags), in seed order.
    """
    spec = _check_env_id(env_id)
    n_episodes = _check_count(n_episodes, "n_episodes", 1)
    seed = _check_count(seed, "seed", 0)
    num_envs = _check_count(num_envs, "num_envs", 1)
    policy = _as_callable(policy, "policy")
    if expert is not None:
        expert = _as_callable(expert, "expert")
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {beta}")
    if beta > 0 and expert is None:
        raise ValueError(f"beta = {beta} executes the expert's action with probability beta: pass expert=")
    kwargs, max_steps, cap = _episode_cap(spec, env_id, env_kwargs, max_steps)

    trajs: list[Trajectory] = []
    envs: dict[int, tuple] = {}
    try:
        for start in range(0, n_episodes, num_envs):
            n = min(num_envs, n_episodes - start)
            if n not in envs:
                envs[n] = _vector_env(spec, env_id, n, kwargs, "rollout")
            env, space = envs[n]
            trajs += _run_chunk(env, range(seed + start, seed + start + n), policy, expert, beta, cap,
                                space.shape[0], space.low, space.high)
    finally:
        for env, _ in envs.values():
            env.close()
    return trajs


class _Blocks:
    """Several policies as one batched callable: rows ``[i * n, (i + 1) * n)`` go to policy ``i``."""

    def __init__(self, policies: Sequence, n: int, act_dim: int, uses_state: bool):
        self.policies, self.n, self.act_dim, self.uses_state = policies, n, act_dim, uses_state

    def __call__(self, x: np.ndarray) -> np.ndarray:
        n = self.n
        return np.concatenate([_call(p, x[i * n : (i + 1) * n], n, self.act_dim, f"policies[{i}]")
                               for i, p in enumerate(self.policies)])


class _EnsembleBlocks:
    """A `GaussianMLPEnsemble` as one batched callable: member k acts with its mean on rows ``[k * n, (k + 1) * n)``,
    all members in one batched forward pass."""

    uses_state = False

    def __init__(self, ensemble, n: int):
        self.ensemble, self.n = ensemble, n

    def __call__(self, x: np.ndarray) -> np.ndarray:
        import torch

        from il_course.train import one_thread

        k = self.ensemble.n_members
        obs = torch.from_numpy(np.array(x, dtype=np.float32)).reshape(k, self.n, -1)
        with torch.no_grad(), one_thread():
            mean = self.ensemble(obs)[0]
        return mean.reshape(k * self.n, -1).numpy()


def rollout_side_by_side(env_id: str, policies: Sequence, n_episodes: int, seed: int, expert=None, *,
                 env_kwargs: dict | None = None, max_steps: int | None = None,
                 num_envs: int = 1000) -> list[list[Trajectory]]:
    """``[rollout(env_id, p, n_episodes, seed, expert, ...) for p in policies]``, in fewer env steps.

    Every policy runs the same ``n_episodes`` episodes (env seeds ``seed, ..., seed + n_episodes -
    1``), side by side in one vector env of up to ``num_envs`` envs (whole policies per chunk), so
    the per-step overhead is paid once for all of them. Each policy is called on its own
    ``(n_episodes, obs_dim)`` block, as `rollout` calls it, so the episodes are those of separate
    `rollout` calls (bit for bit where the env is batching invariant, as the course's envs are).

    Args:
        policies: learners (callables or torch modules, as for `rollout`), all with the same
            ``uses_state``; no stateful policies (with a ``reset``): roll those out with `rollout`.
            Or a `il_course.train.GaussianMLPEnsemble`: its members act with their means, all in one
            batched forward pass per step (faster; a batched matrix product may round differently
            in the last bit from the member's own forward pass).
        n_episodes, seed, expert, env_kwargs, max_steps: as for `rollout` (no ``beta``).
        num_envs: at most this many envs side by side (at least one policy's ``n_episodes``).

    Returns:
        ``len(policies)`` lists of ``n_episodes`` `Trajectory`, in the order of ``policies``.
    """
    ensemble = None
    if "torch" in sys.modules:
        from il_course.train import GaussianMLPEnsemble

        if isinstance(policies, GaussianMLPEnsemble):
            ensemble, policies = policies, [None] * policies.n_members
    if isinstance(policies, (str, bytes)) or not isinstance(policies, Sequence) or not policies:
        raise TypeError("policies must be a non-empty list of policies (callables or torch modules)")
    spec = _check_env_id(env_id)
    n_episodes = _check_count(n_episodes, "n_episodes", 1)
    seed = _check_count(seed, "seed", 0)
    num_envs = _check_count(num_envs, "num_envs", 1)
    fns = policies if ensemble is not None else [_as_callable(p, f"policies[{i}]") for i, p in enumerate(policies)]
    if any(hasattr(f, "reset") for f in fns):
        raise ValueError("rollout_side_by_side does not take stateful policies (with a reset method): use rollout")
    uses_state = {bool(getattr(f, "uses_state", False)) for f in fns}
    if len(uses_state) != 1:
        raise ValueError("policies must all act on observations or all on states (uses_state): split the list")
    if expert is not None:
        expert = _as_callable(expert, "expert")
    kwargs, max_steps, cap = _episode_cap(spec, env_id, env_kwargs, max_steps)

    per_chunk = len(fns) if ensemble is not None else max(1, num_envs // n_episodes)  # an ensemble: one chunk
    out: list[list[Trajectory]] = []
    envs: dict[int, tuple] = {}
    try:
        for start in range(0, len(fns), per_chunk):
            group = fns[start : start + per_chunk]
            n = len(group) * n_episodes
            if n not in envs:
                envs[n] = _vector_env(spec, env_id, n, kwargs, "rollout_side_by_side")
            env, space = envs[n]
            act_dim = space.shape[0]
            blocks = (_EnsembleBlocks(ensemble, n_episodes) if ensemble is not None
                      else _Blocks(group, n_episodes, act_dim, next(iter(uses_state))))
            seeds = [seed + i for _ in group for i in range(n_episodes)]
            trajs = _run_chunk(env, seeds, blocks, expert, 0.0, cap, act_dim, space.low, space.high)
            out += [trajs[i * n_episodes : (i + 1) * n_episodes] for i in range(len(group))]
    finally:
        for env, _ in envs.values():
            env.close()
    return out


# --------------------------------------------------------------------------- evaluation

def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval for a success probability from ``k`` successes in ``n`` trials.

    Default ``z`` gives 95%. Unlike ``p +- z sqrt(p (1-p) / n)`` it stays in [0, 1] and is not
    empty at ``k = 0`` or ``k = n``.
    """
    n = _check_count(n, "n", 1)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k <= n:
        raise ValueError(f"k must be an int in [0, n] = [0, {n}], got {k!r}")
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


@dataclass(frozen=True)
class Evaluation:
    """Summary of ``n_episodes`` episodes.

    | field | what |
    |---|---|
    | ``n_episodes``, ``n_success`` | counts |
    | ``success_rate`` | ``n_success / n_episodes`` |
    | ``success_ci`` | 95% Wilson interval ``(low, high)`` of the success probability |
    | ``collision_rate`` | fraction of episodes that ended in a collision; None if the env has none |
    | ``mean_return`` | mean undiscounted return |
    | ``lengths`` | ``(n_episodes,)`` int, the episode lengths ``T`` |
    """

    n_episodes: int
    n_success: int
    success_rate: float
    success_ci: tuple[float, float]
    collision_rate: float | None
    mean_return: float
    lengths: np.ndarray

    def __str__(self) -> str:
        lo, hi = self.success_ci
        s = (f"success {100 * self.success_rate:.1f}% (95% CI {100 * lo:.1f}-{100 * hi:.1f}%) "
             f"over {self.n_episodes} episodes")
        if self.collision_rate is not None:
            s += f", collisions {100 * self.collision_rate:.1f}%"
        return s + f", mean return {self.mean_return:.1f}, mean length {self.lengths.mean():.1f}"


def summarize(trajectories: Sequence[Trajectory]) -> Evaluation:
    """An `Evaluation` of trajectories already collected (e.g. by `rollout`)."""
    trajectories = list(trajectories)
    if not trajectories or not all(isinstance(t, Trajectory) for t in trajectories):
        raise ValueError("summarize needs a non-empty list of Trajectory objects")
    n = len(trajectories)
    k = sum(t.success for t in trajectories)
    collisions = [t.collision for t in trajectories]
    lengths = np.array([len(t) for t in trajectories])
    lengths.setflags(write=False)
    return Evaluation(
        n_episodes=n, n_success=int(k), success_rate=k / n, success_ci=wilson_interval(int(k), n),
        collision_rate=None if any(c is None for c in collisions) else float(np.mean(collisions)),
        mean_return=float(np.mean([t.ret for t in trajectories])), lengths=lengths)


def evaluate(env_id: str, policy, n_episodes: int, seed: int, **kwargs) -> Evaluation:
    """Run `rollout` (same arguments, e.g. ``env_kwargs``, ``max_steps``) and `summarize` it."""
    return summarize(rollout(env_id, policy, n_episodes, seed, **kwargs))


# --------------------------------------------------------------------------- several horizons at once

def success_at_horizons(trajectories: Sequence[Trajectory], horizons: Sequence[int]) -> np.ndarray:
    """Success rate at each horizon ``h``, read off episodes run to a horizon ``H >= max(horizons)``.

    For tasks where success at horizon h means "no failure in the first h steps" and only a
    failure ends an episode before its time limit (``il_course/CartRing-v0``,
    ``il_course/CartPole-v0``): an episode succeeds at h iff it did not terminate within its first
    h steps, i.e. ``not terminated or len(traj) > h``. Since neither these envs nor a stationary
    policy know the time limit, this equals running a separate evaluation with ``max_steps=h``
    (same seeds), at the cost of one rollout.

    Args:
        trajectories: episodes from :func:`rollout`, e.g. ``rollout(env_id, policy, n, seed,
            max_steps=max(horizons))``.
        horizons: the horizons h >= 1 to read off.

    Returns:
        ``(len(horizons),)`` float64, the fraction of episodes that succeed at each horizon.

    Raises:
        ValueError: an episode was truncated before ``max(horizons)`` (run the rollout with
        ``max_steps=max(horizons)``), or the horizons are not positive ints.
    """
    trajectories = list(trajectories)
    if not trajectories or not all(isinstance(t, Trajectory) for t in trajectories):
        raise ValueError("success_at_horizons needs a non-empty list of Trajectory objects (from rollout)")
    hs = [_check_count(h, "each horizon", 1) for h in np.atleast_1d(np.asarray(horizons, dtype=object)).tolist()]
    length = np.array([len(t) for t in trajectories])
    terminated = np.array([t.terminated for t in trajectories])
    short = ~terminated & (length < max(hs))
    if short.any():
        raise ValueError(f"{int(short.sum())} episodes were truncated after {int(length[short].min())} steps, "
                         f"before the longest horizon {max(hs)}: roll out with max_steps={max(hs)}")
    return np.array([np.mean(~terminated | (length > h)) for h in hs], dtype=np.float64)


__all__ += ["rollout_seeds"]  # appended (unit 05)


def rollout_seeds(env_id: str, policy, env_seeds: Sequence[int], expert=None, *, env_kwargs: dict | None = None,
                  max_steps: int | None = None) -> list[Trajectory]:
    """``rollout`` of one episode per entry of ``env_seeds``, all in one vector env, in that order.

    For batching several evaluations (each with its own seed range, say validation and test episodes
    of many policies) into one rollout: episode ``j`` is the episode ``rollout`` runs with env seed
    ``env_seeds[j]`` (the same reset, the same per-episode generators), driven by rows ``j`` of
    ``policy``'s batches; a block-wise policy (`il_course.tasks.side_by_side`, `il_course.tasks.stacked_members`)
    gives each evaluation its own rows. The rollout runs until every episode has ended.

    Args:
        env_id, policy, expert, env_kwargs, max_steps: as in `rollout` (``beta`` is 0).
        env_seeds: a non-empty sequence of ints >= 0 (repeats allowed: the same episode again).

    Returns:
        ``len(env_seeds)`` `Trajectory`, in the order of ``env_seeds``.
    """
    spec = _check_env_id(env_id)
    seeds = _check_env_seeds(env_seeds)
    policy = _as_callable(policy, "policy")
    if expert is not None:
        expert = _as_callable(expert, "expert")
    kwargs, _, cap = _episode_cap(spec, env_id, env_kwargs, max_steps)
    env, space = _vector_env(spec, env_id, len(seeds), kwargs, "rollout_seeds")
    try:
        return _run_chunk(env, seeds, policy, expert, 0.0, cap, space.shape[0], space.low, space.high)
    finally:
        env.close()


__all__ += ["episode_ends"]  # appended (unit 05)


def episode_ends(env_id: str, policy, env_seeds: Sequence[int], *, env_kwargs: dict | None = None,
                 max_steps: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """How each episode of `rollout_seeds` ends, without recording it: ``(length, terminated)``.

    The same episodes as ``rollout_seeds(env_id, policy, env_seeds, ...)`` (same resets, same actions,
    clipped the same way), but nothing is stored per step: for evaluations of thousands of long
    episodes that only need "did it fail, and when" (success at ``max_steps`` on `success_at_horizons`'s
    tasks is ``~terminated``). Learners only (no ``uses_state`` experts, no labels).

    Returns:
        ``length (n,)`` int (steps until the episode ended) and ``terminated (n,)`` bool, in the order of
        ``env_seeds``; equal to ``[len(t) for t in trajs]`` and ``[t.terminated for t in trajs]``.
    """
    spec = _check_env_id(env_id)
    seeds = _check_env_seeds(env_seeds)
    fn = _as_callable(policy, "policy")
    if getattr(fn, "uses_state", False):
        raise TypeError("episode_ends runs learners on observations, not experts (uses_state=True): use rollout")
    kwargs, _, cap = _episode_cap(spec, env_id, env_kwargs, max_steps)
    n = len(seeds)
    env, space = _vector_env(spec, env_id, n, kwargs, "episode_ends")
    try:
        obs, _ = env.reset(seed=seeds)
        if hasattr(fn, "reset"):
            _reset_stateful(fn, seeds, stream=1)
        length, term, done = np.zeros(n, int), np.zeros(n, bool), np.zeros(n, bool)
        for t in range(cap):
            act = np.clip(_call(fn, obs, n, space.shape[0], "policy"), space.low, space.high).astype(np.float32)
            obs, _, terminated, truncated, _ = env.step(act)
            ended = ~done & (np.asarray(terminated) | np.asarray(truncated) | (t == cap - 1))
            if ended.any():
                length[ended] = t + 1
                term[ended] = np.asarray(terminated)[ended]
                done |= ended
            if done.all():
                break
    finally:
        env.close()
    return length, term
