# %% [markdown]
# # Exercise 05: DART, noisy demonstrations with clean labels
#
# Lecture 05 ran DART on the noisy cart-pole of units 02 and 04 (the expert acts on the true state,
# the learner sees it through noise). Here you build it yourself. You implement
#
# 1. `noisy_expert(expert, cov, rng)`: an executor that takes the expert's action plus Gaussian
#    noise of a given covariance, for any number of action dimensions;
# 2. `collect(expert, cov, n_labels, seed, rng)`: exactly `n_labels` clean expert labels from noisy
#    demonstrations on the cart-pole;
# 3. `estimate_cov(policy, obs, labels, alpha=None, diagonal=False)`: Laskey et al.'s noise estimate,
#    the learner's error second moment, full or diagonal, optionally scaled to a prior trace;
# 4. `dart(...)`: the DART loop: collect with the current noise, aggregate, fit, re-estimate.
#
# Test cells compare with independent truth: the expert re-evaluated at the recorded states,
# z-scores of sample moments with their exact standard errors (`il_course.dart.noise_zscores`),
# closed forms written out by the tests, re-run environment resets, and rollouts on seeds you do
# not see. Run the whole notebook top to bottom; it takes a few seconds.
#
# Check your work: run every cell; a test cell that finishes without an error has passed. Some tests
# are hidden and run only when the notebook is graded, on other covariances, seeds and data: solve
# the problem, not the examples. To grade the notebook as the autograder will, hidden tests
# included, save it and run `make check NB=work/05_dart.ipynb` (your copy; in the student edition `NB=exercises/05_dart/05_dart.ipynb`) in a terminal in the
# course folder, or use the cell at the very end.

# %% nbgrader={"grade_id": "setup", "locked": true}
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

import il_course  # noqa: F401  (registers the environments, binds the test helpers)
from il_course import checks
from il_course.dart import noise_zscores
from il_course.experts import expert_for
from il_course.rollout import rollout, success_at_horizons
from il_course.tasks import POLE, LinearPolicy

POLE_ID, NOISE = POLE.env_id, dict(POLE.env_kwargs)  # il_course/CartPole-v0 with observation noise
EXPERT = expert_for(POLE_ID)  # the LQR expert on the true state: EXPERT(state (N, 4)) -> (N, 1) float32
DEMO_STEPS = POLE.demo_steps  # 50: a demonstration is at most 50 steps


def least_squares(obs, labels):
    """The learner of this exercise: a LinearPolicy fitted by least squares, labels ~ obs @ gain + intercept.

    obs (N, 4), labels (N, 1) -> LinearPolicy (a callable (n, 4) -> (n, 1) float32)."""
    coef = np.linalg.lstsq(np.c_[obs, np.ones(len(obs))], labels, rcond=None)[0]
    return LinearPolicy(coef[:-1], coef[-1])


class Expert2D:
    """A stand-in expert with two action dimensions, for the tests: a = tanh(state[:, :2])."""

    uses_state, act_dim = True, 2

    def __call__(self, state):
        return np.tanh(np.asarray(state, dtype=np.float64)[:, :2]).astype(np.float32)


def raises_value_error(make) -> bool:
    """True if make() raises a ValueError, False if it returns; another exception fails the test with its name."""
    try:
        checks.quietly(make)
    except ValueError:
        return True
    except Exception as err:  # another exception type is a wrong answer, not a crash of the test
        raise AssertionError(f"expected a ValueError, got {type(err).__name__}: {err}") from None
    return False


def assert_noise(deviations, cov, what):
    """Fail unless deviations (n, d) look like n draws of N(0, cov): every |z| <= 4.5 (see noise_zscores)."""
    mean_z, moment_z = noise_zscores(deviations, cov)
    worst = max(np.abs(mean_z).max(), np.abs(moment_z).max())
    assert worst <= 4.5, (f"{what}: the deviations do not look like N(0, cov): largest |z| = {worst:.1f} "
                          f"(mean z {np.round(mean_z, 1)}, second-moment z {np.round(moment_z, 1)}); "
                          f"their second moment is {np.round(deviations.T @ deviations / len(deviations), 4)}, "
                          f"cov is {np.round(np.asarray(cov), 4)}")


# %% [markdown]
# ## 1. The noisy executor
#
# `noisy_expert(expert, cov, rng)` returns a policy for `rollout` that, at true states `state`
# `(N, state_dim)`, executes `expert(state) + eps` with one independent draw
# $\epsilon_n \sim \mathcal N(0, \Sigma)$ per row, `cov` $= \Sigma$ of shape `(act_dim, act_dim)`
# (`act_dim = expert.act_dim`), drawn from `rng`. Return the actions **unclipped**, `(N, act_dim)`
# (rollout clips what it executes to the action space). The returned callable must have the
# attribute `uses_state = True`, so that rollout feeds it the true state.
#
# Check `cov` when the executor is made: not of shape `(act_dim, act_dim)`, not finite, not
# symmetric (up to `np.allclose`), or not positive semi-definite (an eigenvalue below
# $-10^{-10}$ times the largest absolute eigenvalue): raise a `ValueError` that says which.
#
# Hint: if $z \sim \mathcal N(0, I)$ and $L L^\top = \Sigma$ then $Lz \sim \mathcal N(0, \Sigma)$; for a
# batch of rows $z$ `(N, d)` that is `z @ L.T`. `np.linalg.cholesky` fails on a singular
# $\Sigma$ (no noise in some direction, e.g. $\Sigma = 0$), which is allowed here; with
# `w, V = np.linalg.eigh(cov)`, `L = V * np.sqrt(np.clip(w, 0, None))` works for every valid $\Sigma$.

# %% nbgrader={"grade_id": "noisy_expert", "solution": true}
def noisy_expert(expert, cov, rng: np.random.Generator) -> Callable:
    """An executor of expert(state) + eps, eps ~ N(0, cov) independently per row, drawn from rng.

    Args:
        expert: a callable on true states (N, state_dim) -> (N, act_dim), with attribute act_dim.
        cov: (act_dim, act_dim) symmetric positive semi-definite.
        rng: numpy Generator the noise is drawn from.

    Returns:
        a callable state (N, state_dim) -> (N, act_dim) float (unclipped), with uses_state = True.
    """
    ### BEGIN SOLUTION
    d = expert.act_dim
    c = np.asarray(cov, dtype=np.float64)
    if c.shape != (d, d):
        raise ValueError(f"cov must have shape ({d}, {d}) for an expert with act_dim = {d}, got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("cov must be finite")
    if not np.allclose(c, c.T):
        raise ValueError("cov must be symmetric")
    w, V = np.linalg.eigh((c + c.T) / 2)
    if w.min() < -1e-10 * max(np.abs(w).max(), 1e-300):
        raise ValueError(f"cov must be positive semi-definite; its eigenvalues are {w}")
    L = V * np.sqrt(np.clip(w, 0.0, None))

    def act(state):
        clean = np.asarray(expert(state), dtype=np.float64)
        return clean + rng.standard_normal(clean.shape) @ L.T

    act.uses_state = True
    return act
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_noisy_expert_distribution", "points": 2}
rng = np.random.default_rng(0)
states = rng.normal(size=(20_000, 4))
for cov in (np.diag([0.3, 0.05]), np.array([[0.5, 0.3], [0.3, 0.4]])):
    executor = checks.quietly(noisy_expert, Expert2D(), cov, np.random.default_rng(1))
    assert getattr(executor, "uses_state", False) is True, "the executor needs the attribute uses_state = True"
    out = checks.to_numpy(checks.quietly(executor, states), name="executor(states)")
    checks.assert_shape(out, (20_000, 2), name="executor(states) on 20 000 states of a 2-D expert")
    assert_noise(out - Expert2D()(states), cov, f"executed minus clean actions, cov {cov.tolist()}")
one = checks.quietly(noisy_expert, EXPERT, np.array([[0.04]]), np.random.default_rng(2))
checks.assert_shape(checks.to_numpy(checks.quietly(one, states[:7])), (7, 1), name="the cart-pole expert, 7 states")
wide = checks.quietly(noisy_expert, EXPERT, np.array([[25.0]]), np.random.default_rng(4))
assert np.abs(checks.to_numpy(checks.quietly(wide, states[:200]))).max() > 1, \
    "return the actions unclipped (sigma = 5 must give some beyond +-1): rollout clips what it executes"
zero = checks.quietly(noisy_expert, Expert2D(), np.zeros((2, 2)), np.random.default_rng(3))
checks.assert_close(checks.quietly(zero, states[:50]), Expert2D()(states[:50]), rtol=1e-6, atol=1e-7,
                    name="cov = 0 (singular: cholesky fails): the clean actions")
### BEGIN HIDDEN TESTS
for cov in (np.array([[0.2, -0.15], [-0.15, 0.3]]), np.array([[1.0, 1.0], [1.0, 1.0]]) * 0.1):  # the second: rank 1
    executor = checks.quietly(noisy_expert, Expert2D(), cov, np.random.default_rng(11))
    out = checks.to_numpy(checks.quietly(executor, states))
    assert_noise(out - Expert2D()(states), cov, f"hidden: cov {cov.tolist()}")
executor = checks.quietly(noisy_expert, EXPERT, np.array([[0.49]]), np.random.default_rng(12))
assert_noise(checks.to_numpy(checks.quietly(executor, states)) - EXPERT(states), np.array([[0.49]]), "hidden: 1-D")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_noisy_expert_checks", "points": 1}
bad = [(np.eye(3), "shape (3, 3) for a 2-D expert"), (np.array([[1.0, 0.5], [0.0, 1.0]]), "not symmetric"),
       (np.array([[1.0, 2.0], [2.0, 1.0]]), "an eigenvalue -1"), (np.array([[np.nan, 0], [0, 1.0]]), "nan")]
for cov, what in bad:
    assert raises_value_error(lambda cov=cov: noisy_expert(Expert2D(), cov, np.random.default_rng(0))), \
        f"noisy_expert must raise a ValueError for cov {what}"
### BEGIN HIDDEN TESTS
for cov, what in [(np.diag([1.0, -1e-3]), "diag(1, -1e-3)"), (np.ones(2), "shape (2,)"),
                  (np.array([[0.1]]), "shape (1, 1) for a 2-D expert")]:
    assert raises_value_error(lambda cov=cov: noisy_expert(Expert2D(), cov, np.random.default_rng(0))), \
        f"hidden: {what}"
checks.quietly(noisy_expert, Expert2D(), np.diag([1.0, -1e-13]), np.random.default_rng(0))  # rounding is allowed
### END HIDDEN TESTS

# %% [markdown]
# ## 2. Noisy demonstrations with clean labels
#
# `collect(expert, cov, n_labels, seed, rng)` runs demonstrations of at most `DEMO_STEPS` = 50
# steps on the noisy cart-pole (`rollout(POLE_ID, ..., env_kwargs=NOISE, max_steps=DEMO_STEPS)`),
# executed by `noisy_expert(expert, cov, rng)`, and records at every step the observation, the
# **clean** label `expert(state)` (rollout's `expert=` argument does exactly that), the executed
# action and the true state. Episodes use env seeds `seed, seed + 1, seed + 2, ...` in order, each
# once. A demonstration in which the pole falls ends early; then start more episodes (the next
# seeds) until you have **exactly** `n_labels` steps; from the last episode keep only the steps
# you need. Return a `Demos` record.

# %% nbgrader={"grade_id": "demos", "locked": true}
class Demos(NamedTuple):
    """n labelled steps, in the order they were collected."""

    obs: np.ndarray  # (n, 4) float32, the learner's noisy observations
    label: np.ndarray  # (n, 1) float32, expert(state): the clean action
    act: np.ndarray  # (n, 1) float32, the executed action (noisy, clipped to [-1, 1])
    state: np.ndarray  # (n, 4) float64, the true states
    seeds: tuple  # env seeds of the episodes used, in order: seed, seed + 1, ...
    lengths: tuple  # steps taken from each of those episodes (they sum to n)


# %% nbgrader={"grade_id": "collect", "solution": true}
def collect(expert, cov, n_labels: int, seed: int, rng: np.random.Generator) -> Demos:
    """Exactly n_labels steps of noisy demonstrations (at most DEMO_STEPS each) with clean labels."""
    ### BEGIN SOLUTION
    executor = noisy_expert(expert, cov, rng)
    parts, got, next_seed = [], 0, seed
    while got < n_labels:
        n = -(-(n_labels - got) // DEMO_STEPS)
        for traj in rollout(POLE_ID, executor, n, seed=next_seed, expert=expert, max_steps=DEMO_STEPS,
                            env_kwargs=NOISE, num_envs=n):
            take = min(len(traj), n_labels - got)
            if take > 0:
                parts.append((traj.obs[:take], traj.label[:take], traj.act[:take], traj.state[:take], traj.seed, take))
                got += take
        next_seed += n
    obs, label, act, state = (np.concatenate([p[j] for p in parts]) for j in range(4))
    return Demos(obs, label, act, state, tuple(p[4] for p in parts), tuple(p[5] for p in parts))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_collect_labels_and_quota", "points": 2}
def check_demos(d, n, seed, what):
    checks.assert_shape(d.obs, (n, 4), name=f"{what}: obs")
    checks.assert_shape(d.label, (n, 1), name=f"{what}: label")
    checks.assert_shape(d.act, (n, 1), name=f"{what}: act")
    checks.assert_shape(d.state, (n, 4), name=f"{what}: state")
    checks.assert_close(d.label, EXPERT(d.state), rtol=1e-6, atol=1e-6,
                        name=f"{what}: label must be the expert's clean action at the true state")
    assert tuple(d.seeds) == tuple(range(seed, seed + len(d.seeds))), \
        f"{what}: episodes must use env seeds {seed}, {seed + 1}, ... in order, got {d.seeds}"
    assert sum(d.lengths) == n and all(1 <= m <= DEMO_STEPS for m in d.lengths), f"{what}: lengths {d.lengths}"
    starts = np.cumsum((0,) + tuple(d.lengths))[:-1]
    first = rollout(POLE_ID, EXPERT, len(d.seeds), seed=seed, max_steps=1, env_kwargs=NOISE)
    checks.assert_close(d.state[starts], np.stack([t.state[0] for t in first]), rtol=1e-9, atol=1e-12,
                        name=f"{what}: each episode's first state is its env seed's reset state")


small = checks.quietly(collect, EXPERT, np.array([[0.04]]), 230, 7, np.random.default_rng(0))
check_demos(small, 230, 7, "collect(sigma = 0.2, 230 labels)")
rough = checks.quietly(collect, EXPERT, np.array([[6.25]]), 300, 40, np.random.default_rng(1))
check_demos(rough, 300, 40, "collect(sigma = 2.5, 300 labels): demonstrations fail and end early")
assert len(rough.seeds) > 300 // DEMO_STEPS, "with sigma = 2.5 some demonstrations fail: more episodes are needed"
### BEGIN HIDDEN TESTS
d = checks.quietly(collect, EXPERT, np.array([[0.25]]), 101, 3000, np.random.default_rng(5))
check_demos(d, 101, 3000, "hidden: collect(sigma = 0.5, 101 labels)")
d = checks.quietly(collect, EXPERT, np.array([[9.0]]), 149, 61, np.random.default_rng(6))
check_demos(d, 149, 61, "hidden: collect(sigma = 3, 149 labels)")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_collect_noise", "points": 1}
# Where the executed action was not clipped, act - label is the injected noise: N(0, cov).
for cov, n, s in ((np.array([[0.04]]), 1000, 100),):
    d = checks.quietly(collect, EXPERT, cov, n, s, np.random.default_rng(3))
    inside = np.abs(d.act[:, 0]) < 1
    assert inside.mean() > 0.97, "with sigma = 0.2 almost no executed action should reach the clip at +-1"
    assert_noise((d.act - d.label)[inside].astype(np.float64), cov, "executed minus clean actions along the demos")
### BEGIN HIDDEN TESTS
d = checks.quietly(collect, EXPERT, np.array([[0.0225]]), 1200, 4000, np.random.default_rng(8))
inside = np.abs(d.act[:, 0]) < 1
assert_noise((d.act - d.label)[inside].astype(np.float64), np.array([[0.0225]]), "hidden: sigma = 0.15")
### END HIDDEN TESTS

# %% [markdown]
# ## 3. The noise estimate
#
# Laskey et al. set the next round's noise to the learner's error on the demonstrations:
#
# $$\hat\Sigma = \frac1N \sum_{n=1}^{N} r_n r_n^\top, \qquad r_n = a^*_n - \pi_\theta(o_n),$$
#
# the second moment of the residual about **zero** (not its covariance about its mean: a learner
# that is off by a constant should get noise of that size), divided by $N$. Options:
# `diagonal=True` keeps only the diagonal of $\hat\Sigma$ (noise independent per action
# dimension); `alpha` $> 0$ rescales the result to trace $\alpha$, $\hat\Sigma \leftarrow
# \alpha\,\hat\Sigma / \operatorname{tr}\hat\Sigma$ (after taking the diagonal, if asked). Raise a
# `ValueError` if `alpha` is given and is not a positive finite number, or if it is given and the
# trace is 0 (nothing to rescale). Return `(act_dim, act_dim)` float64.

# %% nbgrader={"grade_id": "estimate_cov", "solution": true}
def estimate_cov(policy, obs, labels, alpha=None, diagonal: bool = False) -> np.ndarray:
    """Second moment of labels - policy(obs) (obs (N, obs_dim), labels (N, act_dim)) -> (act_dim, act_dim)."""
    ### BEGIN SOLUTION
    r = np.asarray(labels, dtype=np.float64) - np.asarray(policy(obs), dtype=np.float64)
    S = r.T @ r / len(r)
    if diagonal:
        S = np.diag(np.diag(S))
    if alpha is not None:
        if not np.issubdtype(type(alpha), np.number) or not np.isfinite(alpha) or alpha <= 0:  # bool, str: no
            raise ValueError(f"alpha must be a positive number, got {alpha!r}")
        trace = np.trace(S)
        if trace <= 0:
            raise ValueError("the residual is 0: there is no trace to rescale to alpha")
        S = S * (alpha / trace)
    return S
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_estimate_cov", "points": 2}
def reference(r, alpha=None, diagonal=False):
    """The tests' own closed form, entry by entry: S_ij = sum_n r_ni r_nj / N."""
    N, d = r.shape
    S = np.array([[sum(r[n, i] * r[n, j] for n in range(N)) / N for j in range(d)] for i in range(d)])
    if diagonal:
        S = S * np.eye(d)
    return S if alpha is None else S * alpha / sum(S[i, i] for i in range(d))


rng = np.random.default_rng(0)
obs = rng.normal(size=(6, 3))
gain, bias = rng.normal(size=(3, 2)), np.array([0.5, -0.2])
learner = LinearPolicy(gain, bias)
r = rng.normal(size=(6, 2)) + np.array([0.3, 0.0])  # a residual with a mean: the second moment is not np.cov
labels = learner(obs).astype(np.float64) + r
for kw in ({}, {"diagonal": True}, {"alpha": 2.0}, {"alpha": 0.5, "diagonal": True}):
    est = checks.quietly(estimate_cov, learner, obs, labels, **kw)
    checks.assert_shape(est, (2, 2), name=f"estimate_cov(**{kw})")
    checks.assert_dtype(est, "float64", name=f"estimate_cov(**{kw})")
    checks.assert_close(est, reference(labels - learner(obs), **kw), rtol=1e-6, atol=1e-9, name=f"estimate_cov(**{kw})")
for alpha in (0, -1.0, float("nan"), "1"):
    assert raises_value_error(lambda alpha=alpha: estimate_cov(learner, obs, labels, alpha=alpha)), \
        f"estimate_cov(..., alpha={alpha!r}) must raise a ValueError"
assert raises_value_error(lambda: estimate_cov(learner, obs, learner(obs), alpha=1.0)), "a zero residual and alpha"
### BEGIN HIDDEN TESTS
obs = rng.normal(size=(9, 4))
learner = LinearPolicy(rng.normal(size=(4, 3)), rng.normal(size=3))
labels = learner(obs).astype(np.float64) + rng.normal(size=(9, 3)) * [1.0, 0.1, 2.0] - 0.4
for kw in ({}, {"diagonal": True}, {"alpha": 3}, {"alpha": 0.1, "diagonal": True}):
    est = checks.quietly(estimate_cov, learner, obs, labels, **kw)
    checks.assert_close(est, reference(labels - learner(obs), **kw), rtol=1e-6, atol=1e-9, name=f"hidden: {kw}")
p = LinearPolicy(np.zeros((4, 1)))
checks.assert_close(checks.quietly(estimate_cov, p, obs, np.full((9, 1), 0.3)), [[0.09]], name="hidden: constant error")
### END HIDDEN TESTS

# %% [markdown]
# ## 4. The DART loop
#
# `dart(expert, round_labels, first_cov, seed, rng, alpha=None)`: round $i = 1, \dots, $
# `len(round_labels)` collects `round_labels[i-1]` labels with `collect(expert, cov_i, ...)` from
# env seeds starting at `seed + 1000 (i - 1)`, with `cov_1 = first_cov`; adds them to the
# aggregate of all rounds so far; fits `least_squares` on the aggregate (observations ->
# labels); and sets `cov_{i+1} = estimate_cov(learner, aggregate obs, aggregate labels, alpha)`.
# All noise comes from the one generator `rng`, in round order. Return a `DartResult`; its `policy`
# is the learner after the last round.

# %% nbgrader={"grade_id": "dart_result", "locked": true}
class DartResult(NamedTuple):
    policy: Callable  # the learner after the last round, policies[-1]
    policies: list  # the learner after each round
    covs: list  # the (act_dim, act_dim) noise each round executed: covs[0] = first_cov
    rounds: list  # the Demos of each round
    n_labels: int  # labels in all rounds


# %% nbgrader={"grade_id": "dart", "solution": true}
def dart(expert, round_labels, first_cov, seed: int, rng: np.random.Generator, alpha=None) -> DartResult:
    """The DART loop (see above)."""
    ### BEGIN SOLUTION
    cov = np.asarray(first_cov, dtype=np.float64)
    policies, covs, rounds = [], [], []
    for i, quota in enumerate(round_labels):
        covs.append(cov)
        rounds.append(collect(expert, cov, quota, seed + 1000 * i, rng))
        obs = np.concatenate([d.obs for d in rounds])
        label = np.concatenate([d.label for d in rounds])
        policies.append(least_squares(obs, label))
        cov = estimate_cov(policies[-1], obs, label, alpha)
    return DartResult(policies[-1], policies, covs, rounds, sum(len(d.label) for d in rounds))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_dart_loop", "points": 2}
def check_loop(res, round_labels, first_cov, seed, alpha, what):
    assert len(res.rounds) == len(round_labels) == len(res.covs) == len(res.policies), \
        f"{what}: one Demos, one cov and one policy per round ({len(round_labels)} rounds)"
    assert [len(d.label) for d in res.rounds] == list(round_labels), f"{what}: labels per round"
    assert res.n_labels == sum(round_labels), f"{what}: n_labels"
    checks.assert_close(res.covs[0], first_cov, name=f"{what}: round 1 executes first_cov")
    for i, d in enumerate(res.rounds):
        assert d.seeds[0] == seed + 1000 * i, f"{what}: round {i + 1}'s episodes start at env seed {seed + 1000 * i}"
        checks.assert_close(d.label, EXPERT(d.state), rtol=1e-6, atol=1e-6,
                            name=f"{what}: round {i + 1}'s clean labels")
        obs = np.concatenate([r.obs for r in res.rounds[: i + 1]])
        label = np.concatenate([r.label for r in res.rounds[: i + 1]])
        checks.assert_close(res.policies[i](obs), least_squares(obs, label)(obs), rtol=1e-4, atol=1e-5,
                            name=f"{what}: the learner after round {i + 1} is least squares on rounds 1..{i + 1}")
        if i + 1 < len(res.rounds):
            resid = label.astype(np.float64) - least_squares(obs, label)(obs)
            expected = resid.T @ resid / len(resid)
            if alpha is not None:
                expected = expected * alpha / np.trace(expected)
            checks.assert_close(res.covs[i + 1], expected, rtol=1e-4, atol=1e-9,
                                name=f"{what}: round {i + 2}'s noise is the estimate after round {i + 1}")
    assert res.policy is res.policies[-1], f"{what}: policy is the last learner"


res = checks.quietly(dart, EXPERT, (150, 100, 100), np.array([[0.25]]), 0, np.random.default_rng(0))
check_loop(res, (150, 100, 100), [[0.25]], 0, None, "dart((150, 100, 100), first_cov 0.25)")
res = checks.quietly(dart, EXPERT, (100, 60), np.array([[0.0]]), 500, np.random.default_rng(1), alpha=0.5)
check_loop(res, (100, 60), [[0.0]], 500, 0.5, "dart((100, 60), first_cov 0, alpha 0.5)")
### BEGIN HIDDEN TESTS
res = checks.quietly(dart, EXPERT, (77, 50, 23, 40), np.array([[1.0]]), 9000, np.random.default_rng(2))
check_loop(res, (77, 50, 23, 40), [[1.0]], 9000, None, "hidden: four rounds")
### END HIDDEN TESTS

# %% [markdown]
# ## 5. Does it balance, and what did it learn?
#
# With `first_cov` $= 1$ and `alpha = 1` (in one action dimension the scaled estimate is `alpha`
# itself: $\sigma = 1$ in every round), 1000 labels in four rounds of 250. The test checks success
# over 500 steps on held-out episodes (at least 70%; the reference measured 88-100% over six
# noise and episode seeds, BC 0%), and what the learner learned: its squared error on the
# expert's clean labels at held-out states (the states of noisy demonstrations it never saw),
# where behavior cloning's diluted gain errs far more.

# %% nbgrader={"grade": true, "grade_id": "test_dart_balances", "points": 2}
res = checks.quietly(dart, EXPERT, (250, 250, 250, 250), np.array([[1.0]]), 30_000, np.random.default_rng(4),
                     alpha=1.0)
held = checks.quietly(collect, EXPERT, np.array([[1.0]]), 1000, 60_000, np.random.default_rng(5))
err = float(np.mean((res.policy(held.obs) - held.label) ** 2))
bc = least_squares(*checks.quietly(collect, EXPERT, np.array([[0.0]]), 1000, 30_000, np.random.default_rng(6))[:2])
err_bc = float(np.mean((bc(held.obs) - held.label) ** 2))
print(f"held-out squared error on the expert's labels: DART {err:.4f}, BC {err_bc:.4f}")
assert err < 0.5 * err_bc, f"DART's held-out error {err:.4f} should be well below BC's {err_bc:.4f}"
trajs = rollout(POLE_ID, res.policy, 40, seed=10_000, max_steps=500, env_kwargs=NOISE)
rate = success_at_horizons(trajs, [500])[0]
print(f"DART's success over 40 episodes of 500 steps: {100 * rate:.0f}%")
assert rate >= 0.7, f"DART (sigma = 1, 1000 labels) should balance the pole in >= 70% of episodes, got {rate:.0%}"
### BEGIN HIDDEN TESTS
trajs = rollout(POLE_ID, res.policy, 60, seed=77_000, max_steps=500, env_kwargs=NOISE)
assert success_at_horizons(trajs, [500])[0] >= 0.7, "hidden: success on other episodes"
### END HIDDEN TESTS

# %% [markdown]
# ## Check your work
#
# Save the notebook (Ctrl+S), remove the `# ` in front of the `!` line in the next cell, and run
# the cell: it grades the saved file exactly as the autograder will, hidden tests included.
# The autograder itself never runs that line.

# %%
import os  # noqa: E402
import sys  # noqa: E402, F401  (sys.executable: this notebook's own Python, the course's environment)

if "NBGRADER_EXECUTION" not in os.environ:  # never inside the autograder (it would grade itself)
    print("To grade this notebook: save it, remove the '# ' in front of the next line, run this cell.")
    # !"{sys.executable}" -m il_course grade 05_dart.ipynb
