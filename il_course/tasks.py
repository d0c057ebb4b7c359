"""The two tasks on which units 04-05 compare imitation methods at equal numbers of expert labels.

Behavior cloning fails on both, for different reasons:

| task | env | why BC fails | learner |
|---|---|---|---|
| `RING` | ``il_course/CartRing-v0`` | covariate shift (unit 03) | 2 x 32 tanh MLP, MSE |
| `POLE` | ``il_course/CartPole-v0``, noisy observations | a privileged teacher (unit 02) | linear, least squares |

On the ring the expert's demonstrations never leave a 1 cm band round the centre line and the
learner drifts off it. On the cart-pole the expert acts on the true state and the learner sees it
through noise, so least squares on the expert's narrow states is diluted (errors-in-variables, a
conditional shift of p(a* | o)); the expert's own gain applied to the noisy observation balances,
so the linear class holds a good policy.

A `ComparisonTask` holds every number a comparison needs (the env and its arguments, the label
budget, how demonstrations and learner episodes are cut, the horizons, the evaluation and
validation episodes, the learner's training settings, and the DAgger rounds lecture 04 used), so
that unit 05 compares DART with lecture 04's BC and DAgger on exactly the same terms.

Seeds (disjoint ranges, so no evaluation episode was ever a training episode):

| what | env seeds |
|---|---|
| demonstrations of training seed ``k`` | ``task.demo_seed(k)`` = ``1000 k`` ... (< ``1000 (k + 1)``) |
| held-out expert demonstrations | ``HELD_OUT_SEED`` = 5 000 ... |
| evaluation (test) episodes | ``task.eval_seed`` = 10 000 ... 10 000 + ``n_eval`` - 1 |
| validation episodes (choosing among iterates) | ``task.val_seed`` = 20 000 ... |
| learner episodes of round ``i`` (0-based) | ``task.learner_seed(i)`` = ``100 000 + 10 000 i`` ... |

(In round ``i`` the training seeds' learners drive side by side, seed ``k``'s block after seed ``k - 1``'s.)

`side_by_side` runs several policies (say the five training seeds' learners) in one batched
rollout, each on its own block of episodes, and `LinearPolicy` is `POLE`'s policy class.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

__all__ = ["ComparisonTask", "RING", "POLE", "TASKS", "HELD_OUT_SEED", "LinearPolicy", "side_by_side"]

HELD_OUT_SEED = 5_000


@dataclass(frozen=True)
class ComparisonTask:
    """The settings of one comparison task (see the module docstring for the two instances).

    | field | what |
    |---|---|
    | ``name``, ``env_id``, ``env_kwargs`` | the task; ``env_kwargs`` go to every `rollout` on it |
    | ``why_bc_fails`` | one line: covariate shift or a privileged teacher |
    | ``horizons`` | success is read off at each horizon (steps); the last is the evaluation horizon |
    | ``label_budget`` | expert labels every method gets (one label per visited state) |
    | ``demo_steps`` | length of one expert demonstration (BC: ``label_budget // demo_steps`` of them) |
    | ``learner_steps`` | cap on one learner episode when its states are labelled (DAgger's rounds) |
    | ``dagger_round_labels`` | the labels DAgger collects in rounds 1, 2, ... (sum = ``label_budget``) |
    | ``dagger_betas`` | lecture 04's beta in those rounds (1 then 0: round 1 is expert demonstrations) |
    | ``learner`` | ``"mlp"`` (``hidden``, ``train_steps``, ``retrain_steps``, ``batch_size``, ``lr``) or ``"linear"`` |
    | ``n_eval``, ``eval_seed`` | test episodes per trained policy, and their first env seed |
    | ``n_val``, ``val_seed`` | validation episodes per candidate policy, and their first env seed |
    | ``n_train_seeds`` | training seeds per method (each: other demonstrations and initial weights) |
    """

    name: str
    env_id: str
    why_bc_fails: str
    horizons: tuple[int, ...]
    label_budget: int
    demo_steps: int
    learner_steps: int
    dagger_round_labels: tuple[int, ...]
    dagger_betas: tuple[float, ...]
    learner: str
    env_kwargs: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    hidden: tuple[int, ...] = (64, 64)
    train_steps: int = 1000
    retrain_steps: int = 300
    batch_size: int = 256
    lr: float = 1e-3
    n_eval: int = 200
    eval_seed: int = 10_000
    n_val: int = 20
    val_seed: int = 20_000
    n_train_seeds: int = 5

    def __post_init__(self):
        if sum(self.dagger_round_labels) != self.label_budget:
            raise ValueError(f"{self.name}: dagger_round_labels {self.dagger_round_labels} sum to "
                             f"{sum(self.dagger_round_labels)}, not the label budget {self.label_budget}")
        if len(self.dagger_betas) != len(self.dagger_round_labels):
            raise ValueError(f"{self.name}: one beta per round: {len(self.dagger_betas)} betas for "
                             f"{len(self.dagger_round_labels)} rounds")
        if self.label_budget % self.demo_steps:
            raise ValueError(f"{self.name}: the label budget {self.label_budget} is not a whole number of "
                             f"{self.demo_steps}-step demonstrations")
        if self.learner not in ("mlp", "linear"):
            raise ValueError(f"{self.name}: learner must be 'mlp' or 'linear', got {self.learner!r}")
        object.__setattr__(self, "env_kwargs", MappingProxyType(dict(self.env_kwargs)))

    @property
    def horizon(self) -> int:
        """The evaluation horizon, ``horizons[-1]`` (steps)."""
        return self.horizons[-1]

    @property
    def n_demos(self) -> int:
        """BC's number of demonstrations at the label budget."""
        return self.label_budget // self.demo_steps

    def demo_seed(self, train_seed: int) -> int:
        """First env seed of training seed ``train_seed``'s demonstrations (up to 1000 of them)."""
        return 1000 * _seed(train_seed, "train_seed")

    def learner_seed(self, round_index: int) -> int:
        """First env seed of the learner episodes of round ``round_index`` (0-based): up to 10 000 of
        them, the training seeds' blocks side by side (see `side_by_side`)."""
        i = _seed(round_index, "round_index")
        if i >= 90:
            raise ValueError(f"learner seeds are laid out for round_index < 90, got {i}")
        return 100_000 + 10_000 * i

    def describe(self) -> str:
        """The settings as a short table, for a notebook to print."""
        rows = [("task", f"{self.name}: {self.env_id} {dict(self.env_kwargs) or ''}".rstrip()),
                ("why BC fails", self.why_bc_fails),
                ("label budget", f"{self.label_budget} expert labels per method"),
                ("BC data", f"{self.n_demos} demonstrations of {self.demo_steps} steps"),
                ("DAgger rounds", f"labels {self.dagger_round_labels}, beta {self.dagger_betas}, learner episodes "
                                  f"of at most {self.learner_steps} steps"),
                ("learner", "linear least squares" if self.learner == "linear" else
                 f"MLP {self.hidden}, tanh, MSE, Adam lr {self.lr}, batch {self.batch_size}, {self.train_steps} "
                 f"steps (+{self.retrain_steps} per later round)"),
                ("evaluation", f"{self.n_eval} episodes (env seeds {self.eval_seed}...) per policy, horizons "
                               f"{self.horizons}; validation {self.n_val} episodes (seeds {self.val_seed}...)"),
                ("training seeds", str(self.n_train_seeds))]
        width = max(len(k) for k, _ in rows)
        return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def _seed(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be an int >= 0, got {value!r}")
    return int(value)


RING = ComparisonTask(
    name="ring", env_id="il_course/CartRing-v0",
    why_bc_fails="covariate shift (the expert never leaves a 1 cm band; the learner drifts off it)",
    horizons=(100, 200, 400, 800, 1600), label_budget=8000, demo_steps=400, learner_steps=400,
    dagger_round_labels=(1600, 1600, 1600, 1600, 1600), dagger_betas=(1.0, 0.0, 0.0, 0.0, 0.0),
    learner="mlp", hidden=(32, 32), train_steps=1000, retrain_steps=300, n_eval=100, n_val=10)

POLE = ComparisonTask(
    name="pole", env_id="il_course/CartPole-v0", env_kwargs={"obs_noise": (0.02, 0.05, 0.02, 0.05)},
    why_bc_fails="a privileged teacher (the expert sees the true state, the learner a noisy one): errors-in-variables",
    horizons=(500,), label_budget=1000, demo_steps=50, learner_steps=50,
    dagger_round_labels=(400, 200, 200, 200), dagger_betas=(1.0, 0.0, 0.0, 0.0), learner="linear", n_val=10)

TASKS = MappingProxyType({t.name: t for t in (RING, POLE)})


class LinearPolicy:
    """``act = obs @ gain + intercept``, batched: ``obs (N, obs_dim)`` -> ``act (N, act_dim)`` float32.

    Args:
        gain: ``(obs_dim, act_dim)`` (or ``(obs_dim,)`` for one action dimension).
        intercept: ``(act_dim,)`` or a scalar.
    """

    def __init__(self, gain, intercept=0.0):
        g = np.asarray(gain, dtype=np.float64)
        if g.ndim == 1:
            g = g[:, None]
        if g.ndim != 2 or not np.all(np.isfinite(g)):
            raise ValueError(f"gain must be a finite (obs_dim, act_dim) array, got shape {np.shape(gain)}")
        b = np.broadcast_to(np.asarray(intercept, dtype=np.float64), (g.shape[1],)).copy()
        if not np.all(np.isfinite(b)):
            raise ValueError(f"intercept must be finite, got {intercept!r}")
        self.gain, self.intercept = g, b

    def __call__(self, obs) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim != 2 or o.shape[1] != self.gain.shape[0]:
            raise ValueError(f"obs must have shape (N, {self.gain.shape[0]}), got {o.shape}")
        return (o @ self.gain + self.intercept).astype(np.float32)

    def __repr__(self) -> str:
        gain, intercept = np.round(self.gain.ravel(), 3).tolist(), np.round(self.intercept, 3).tolist()
        return f"LinearPolicy(gain={gain}, intercept={intercept})"


def side_by_side(policies, n_each: int):
    """One policy that runs ``K`` policies in one batched rollout, each on its own block of episodes.

    In ``rollout(env_id, side_by_side(policies, n), K * n, seed, num_envs=K * n)`` episode rows
    ``k n ... (k + 1) n - 1`` (env seeds ``seed + k n ...``) are driven by policy ``k``; the ``K n``
    episodes must run in one vector env (``num_envs >= K n``), which is what makes it cheaper than
    ``K`` rollouts. ``beta`` and ``expert`` work as in `rollout` (the expert labels every row).

    Args:
        policies: a list of ``K`` learners ``act = policy(obs)`` (``(n, obs_dim) -> (n, act_dim)``), or
            an `il_course.ensemble.EnsembleMLP` of ``K`` members (evaluated in one batched pass).
        n_each: episodes per policy.

    Returns:
        a callable ``(K n, obs_dim) -> (K n, act_dim)`` float32.
    """
    n = _seed(n_each, "n_each")
    if n < 1:
        raise ValueError(f"n_each must be >= 1, got {n_each!r}")
    ensemble = sys.modules.get("il_course.ensemble")
    if ensemble is not None and isinstance(policies, ensemble.EnsembleMLP):
        import torch

        model, k = policies, policies.n_members

        def joint(obs):
            _check_rows(obs, k, n)
            x = torch.from_numpy(np.asarray(obs, dtype=np.float32).reshape(k, n, -1).transpose(1, 0, 2).copy())
            with torch.no_grad():
                y = model(x)  # (n, K, act_dim)
            return y.numpy().transpose(1, 0, 2).reshape(k * n, -1)

        return joint
    if callable(policies) or not isinstance(policies, Sequence) or not policies:
        raise TypeError("policies must be a non-empty list of policies or an EnsembleMLP")
    fns = list(policies)
    for j, fn in enumerate(fns):
        if not callable(fn) or getattr(fn, "uses_state", False):
            raise TypeError(f"policies[{j}] must be a learner act = policy(obs) (experts: use rollout)")

    def joint(obs):
        _check_rows(obs, len(fns), n)
        obs = np.asarray(obs, dtype=np.float32)
        return np.concatenate([np.asarray(fn(obs[j * n : (j + 1) * n]), dtype=np.float32)
                               for j, fn in enumerate(fns)])

    return joint


def _check_rows(obs, k: int, n: int) -> None:
    if len(obs) != k * n:
        raise ValueError(f"side_by_side of {k} policies x {n} episodes got {len(obs)} rows: run all {k * n} "
                         f"episodes in one vector env (rollout(..., num_envs={k * n}))")


__all__.append("numpy_member")  # appended (units 04 and 05 share this module)
_NUMPY_ACTIVATIONS = {"Tanh": np.tanh, "ReLU": lambda h: np.maximum(h, 0.0),
                      "ELU": lambda h: np.where(h > 0, h, np.expm1(np.minimum(h, 0.0)))}


def numpy_member(model, s: int):
    """Member ``s`` of an `il_course.ensemble.EnsembleMLP` as a torch-free policy, for long rollouts.

    The same function as ``as_policy(member(model, s))`` (float32, equal up to float rounding) without
    torch's per-call overhead (about 0.5 ms against 0.05 ms for a 2 x 32 network on 100 rows), which
    dominates a rollout of thousands of steps. The weights are copied: training ``model`` further
    does not change the returned policy.

    Args:
        model: an `EnsembleMLP` with a tanh, ReLU or ELU activation.
        s: the member, an int in ``[0, model.n_members)``.

    Returns:
        a callable ``obs (N, in_dim) -> act (N, out_dim)`` float32.
    """
    ensemble = sys.modules.get("il_course.ensemble")
    if ensemble is None or not isinstance(model, ensemble.EnsembleMLP):
        raise TypeError(f"numpy_member takes an il_course.ensemble.EnsembleMLP, got {type(model).__name__}")
    if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or not 0 <= s < model.n_members:
        raise ValueError(f"s must be an int in [0, {model.n_members}), got {s!r}")
    activation = _NUMPY_ACTIVATIONS.get(type(model.activation).__name__)
    if activation is None:
        raise ValueError(f"numpy_member supports {sorted(_NUMPY_ACTIVATIONS)} activations, got "
                         f"{type(model.activation).__name__}: use as_policy(member(model, s))")
    weights = [w[s].detach().numpy().astype(np.float32) for w in model.weights]  # copies: (d_i, d_{i+1})
    biases = [b[s].detach().numpy().astype(np.float32) for b in model.biases]
    shift = model.in_shift[s].numpy().astype(np.float32)
    scale = model.in_scale[s].numpy().astype(np.float32)
    in_dim = model.in_dim

    def policy(obs) -> np.ndarray:
        h = np.asarray(obs, dtype=np.float32)
        if h.ndim != 2 or h.shape[1] != in_dim:
            raise ValueError(f"obs must have shape (N, {in_dim}), got {h.shape}")
        h = (h - shift) / scale
        for i, (w, b) in enumerate(zip(weights, biases)):
            h = h @ w + b
            if i < len(weights) - 1:
                h = activation(h)
        return h.astype(np.float32, copy=False)

    policy.arrays = (weights, biases, shift, scale, activation)  # for stacked_members (appended)
    return policy


# ---- unit 05 (DART) on the ring: appended ------------------------------------------------------
__all__ += ["RING_CONVERGED", "select_members"]

RING_CONVERGED = ComparisonTask(
    name="ring_converged", env_id=RING.env_id, why_bc_fails=RING.why_bc_fails, horizons=RING.horizons,
    label_budget=RING.label_budget, demo_steps=RING.demo_steps, learner_steps=RING.learner_steps,
    dagger_round_labels=RING.dagger_round_labels, dagger_betas=RING.dagger_betas, learner="mlp",
    hidden=RING.hidden, train_steps=2000, retrain_steps=300, batch_size=128, lr=5e-3, n_eval=200,
    n_val=RING.n_val)
"""`RING` with the learner fitted to convergence (2000 Adam steps at learning rate 5e-3, batch 128,
against 1000 steps at 1e-3, batch 256) and 200 test episodes per policy: unit 05's settings, the
same for BC, DART and DAgger. Noisy demonstrations are harder to fit than the expert's 1 cm band;
with `RING`'s early stop DART's learners underfit them and fail (measured in unit 05's prototype),
so its comparison fits every method to convergence."""


def select_members(model, members):
    """A new `il_course.ensemble.EnsembleMLP` made of copies of ``model``'s members ``members`` (in order).

    For training some members further (say DAgger's next round continuing from the first round's
    learners, which were fitted in a larger ensemble): the copies share nothing with ``model``.

    Args:
        model: an `EnsembleMLP`.
        members: a non-empty sequence of member indices in ``[0, model.n_members)`` (a repeated index gives
            independent copies of one member).

    Returns:
        an `EnsembleMLP` with ``len(members)`` members; member ``j`` computes what ``model``'s member
        ``members[j]`` computes (same weights, same input scaling, same activation).
    """
    ensemble = sys.modules.get("il_course.ensemble")
    if ensemble is None or not isinstance(model, ensemble.EnsembleMLP):
        raise TypeError(f"select_members takes an il_course.ensemble.EnsembleMLP, got {type(model).__name__}")
    idx = list(members) if isinstance(members, Sequence) and not isinstance(members, str) else None
    if not idx or any(isinstance(s, bool) or not isinstance(s, (int, np.integer)) or not 0 <= s < model.n_members
                      for s in idx):
        raise ValueError(f"members must be a non-empty list of ints in [0, {model.n_members}), got {members!r}")
    import torch

    idx = [int(s) for s in idx]
    hidden = [w.shape[2] for w in model.weights[:-1]]
    from il_course.train import _ACTIVATIONS

    name = next(k for k, v in _ACTIVATIONS.items() if type(model.activation) is v)
    out = ensemble.EnsembleMLP(model.in_dim, model.out_dim, len(idx), hidden, activation=name,
                               in_shift=model.in_shift[idx, 0], in_scale=model.in_scale[idx, 0])
    with torch.no_grad():
        for dst, src in zip(list(out.weights) + list(out.biases), list(model.weights) + list(model.biases)):
            dst.copy_(src[idx])
    return out


__all__ += ["stacked_members"]  # appended (unit 05)


def stacked_members(policies, n_each: int):
    """`side_by_side` of `numpy_member` policies, evaluated in one stacked pass per step.

    ``policies``: ``K`` policies made by `numpy_member` (from any models, of one architecture);
    rows ``[k n, (k + 1) n)`` of the ``(K n, in_dim)`` input go to policy ``k``, as in
    ``side_by_side(policies, n_each)``, with one batched matrix product per layer for all ``K``
    (block k computes what policy k computes on its rows, up to float rounding: tested).

    Returns:
        a callable ``(K n, in_dim) -> (K n, out_dim)`` float32.
    """
    n = _seed(n_each, "n_each")
    if n < 1:
        raise ValueError(f"n_each must be >= 1, got {n_each!r}")
    if callable(policies) or not isinstance(policies, Sequence) or not policies:
        raise TypeError("policies must be a non-empty list of numpy_member policies")
    arrays = [getattr(p, "arrays", None) for p in policies]
    if any(a is None for a in arrays):
        raise TypeError("stacked_members takes policies made by numpy_member (use side_by_side for others)")
    shapes = {tuple(w.shape for w in a[0]) for a in arrays}
    if len(shapes) != 1 or len({a[4] for a in arrays}) != 1:
        raise ValueError("stacked_members needs policies of one architecture and one activation")
    k = len(policies)
    weights = [np.stack([a[0][i] for a in arrays]) for i in range(len(arrays[0][0]))]  # (K, d_i, d_{i+1})
    biases = [np.stack([a[1][i] for a in arrays]).reshape(k, 1, -1) for i in range(len(arrays[0][1]))]
    shift = np.stack([a[2] for a in arrays]).reshape(k, 1, -1)
    scale = np.stack([a[3] for a in arrays]).reshape(k, 1, -1)
    activation, in_dim = arrays[0][4], weights[0].shape[1]

    def joint(obs) -> np.ndarray:
        _check_rows(obs, k, n)
        h = np.asarray(obs, dtype=np.float32)
        if h.ndim != 2 or h.shape[1] != in_dim:
            raise ValueError(f"obs must have shape ({k * n}, {in_dim}), got {h.shape}")
        h = (h.reshape(k, n, in_dim) - shift) / scale
        for i, (w, b) in enumerate(zip(weights, biases)):
            h = np.matmul(h, w) + b
            if i < len(weights) - 1:
                h = activation(h)
        return h.reshape(k * n, -1).astype(np.float32, copy=False)

    return joint
