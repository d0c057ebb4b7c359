# %% [markdown]
# # Unit 06 exercise: hindsight relabeling, the horizon it produces, and a goal-conditioned policy
#
# The lecture turned unlabeled play into goal-conditioned demonstrations: for a step $t$ of a
# trajectory $(s_0, a_0, \dots, a_{T-1}, s_T)$ and a later index $t'$, the pair
# $((s_t, g = s_{t'}, h = t' - t), a_t)$ shows one way of being at $g$ in $h$ steps. You implement
#
# 1. `relabel(trajectories, strategy, k=..., rng=..., horizon=...)`: the pairs of the strategies
#    *final*, *future* and *episode*, with **exact semantics**: *future* and *episode* draw their
#    goals **without replacement** (the lecture's version drew with replacement);
# 2. `horizon_pmf(T, strategy, k)`: the distribution of the remaining horizon $h$ that each strategy
#    produces, **derived** in closed form (the reason a small commanded horizon selects the pairs
#    that head for their goal);
# 3. `train_goal_conditioned(trajectories, seed=..., steps=...)`: a goal-conditioned policy trained on
#    your pairs, within a stated CPU budget, that reaches **at least 80% of 100 held-out CartNav goals** and
#    has learned what the player did (checked against the player's own actions on held-out play).
#
# Tests compare with independent truth: enumeration of every valid pair, exact fractions, Monte Carlo
# with stated tolerances, rollouts on seeds you do not see. Run the whole notebook top to bottom;
# it takes about 10 s.
#
# Check your work: run every cell; a test cell that finishes without an error has passed. Some tests
# are hidden and run only when the notebook is graded, on other trajectories, seeds and play: solve the
# problem, not the examples. To grade the notebook as the autograder will, hidden tests included,
# save it and run `make check NB=work/06_hindsight_goals.ipynb` (your copy; in the student edition `NB=exercises/06_hindsight_goals/06_hindsight_goals.ipynb`) in a terminal in the
# course folder, or use the cell at the very end (in JupyterLab's terminal plain `python` may not be the
# course's environment; those two always are).

# %% nbgrader={"grade_id": "setup", "locked": true}
import contextlib
import io
import math
import time
from fractions import Fraction

import numpy as np
import torch
from torch import nn

import il_course  # registers the environments
from il_course import checks
from il_course.data import Trajectory
from il_course.experts import WaypointPDExpert, with_noise
from il_course.goals import goal_policy
from il_course.rollout import evaluate, rollout
from il_course.train import fit, input_scaling, mlp

torch.set_num_threads(1)  # small nets: one thread is faster, and results are reproducible
ENV = "il_course/CartNav-v0"
H_TEST = 20  # the remaining horizon the tests command at every step (1 s)


def play(n_episodes, seed, labels=False):
    """Play on CartNav: the waypoint wanderer of the lecture (5 waypoints, a 10-step stop on each,
    action noise std 0.1), 400 steps per episode. With ``labels=True`` each Trajectory's ``label``
    holds the wanderer's own noise-free action at every visited state (the tests use it)."""
    player = with_noise(WaypointPDExpert(5), 0.1, np.random.default_rng([6, seed]))
    return rollout(ENV, player, n_episodes, seed=100_000 * (seed + 1), max_steps=400,
                   expert=WaypointPDExpert(5) if labels else None)


def toy_trajectory(T, code):
    """A hand-made Trajectory of T steps whose every observation is unique: obs[i] = (code, i,
    code + 0.5, i + 0.25, 0, 0) and act[i] = (i, -code). Lets a test read (trajectory, step) back
    from any row you return."""
    i = np.arange(T + 1, dtype=np.float32)
    obs = np.stack([np.full(T + 1, code), i, np.full(T + 1, code + 0.5), i + 0.25, 0 * i, 0 * i], axis=1)
    obs = obs.astype(np.float32)
    act = np.stack([i[:T], np.full(T, -code)], axis=1).astype(np.float32)
    return Trajectory(obs=obs, state=obs.astype(np.float64), act=act, rew=np.zeros(T), label=None,
                      terminated=False, truncated=True, success=False, collision=None, seed=int(code))


def decode(x, act, trajs):
    """The (trajectory, t, trajectory of the goal, t', h) of every row of toy pairs, (M, 5) int.
    Raises AssertionError when a row does not come from those trajectories or is misaligned."""
    x, act = checks.to_numpy(x, "inputs"), checks.to_numpy(act, "actions")
    codes = {int(t.obs[0, 0]): j for j, t in enumerate(trajs)}
    rows = []
    for r in range(len(x)):
        j, t, jg, tg = codes.get(int(x[r, 0]), -1), int(x[r, 1]), codes.get(int(x[r, 4]), -1), int(x[r, 5])
        assert j >= 0 and jg >= 0, f"row {r}: state or goal does not come from the trajectories given"
        assert 0 <= t < len(trajs[j]) and 0 <= tg <= len(trajs[jg]), f"row {r}: t = {t} or t' = {tg} out of range"
        assert np.array_equal(x[r, 0:4], trajs[j].obs[t, 0:4]), f"row {r}: the state is not obs[t, 0:4]"
        assert np.array_equal(x[r, 4:8], trajs[jg].obs[tg, 0:4]), f"row {r}: the goal is not obs[t', 0:4]"
        assert np.array_equal(act[r], trajs[j].act[t]), f"row {r}: the action is not act[t] of the state's step t"
        h = int(x[r, 8]) if x.shape[1] == 9 else tg - t
        rows.append((j, t, jg, tg, h))
    return np.array(rows, dtype=np.int64).reshape(-1, 5)


def quietly(fn, *args, **kwargs):
    """``checks.quietly``, and stderr (a progress bar) swallowed too: neither costs points here."""
    with contextlib.redirect_stderr(io.StringIO()):
        return checks.quietly(fn, *args, **kwargs)


# %% [markdown]
# ## 1. Relabeling with exact semantics
#
# A `Trajectory` of $T$ steps (`len(traj)`) has observations `traj.obs` $(T + 1, 6)$, the CartNav
# layout $(x, y, v_x, v_y, g_x, g_y)$, and actions `traj.act` $(T, 2)$. Its state at index $i$ is
# `traj.obs[i, 0:4]`; the env's goal `obs[:, 4:6]` means nothing for play and is not used. For every
# step $t = 0, \dots, T - 1$ the goal indices $t'$ are
#
# | strategy | goals of step $t$, drawn uniformly **without replacement** (distinct) |
# |---|---|
# | `"final"` | the one index $t' = T$ |
# | `"future"` | $\min(k, T - t)$ indices from $\{t + 1, \dots, T\}$ |
# | `"episode"` | $\min(k, T + 1)$ indices from $\{0, \dots, T\}$: the past and $t$ itself included, as in HER |
#
# and each goal gives one row of inputs, in the layout of `il_course.goals` (9 columns; 8 with
# `horizon=False`),
#
# $$x = [\,\texttt{obs}[t, 0{:}4],\ \texttt{obs}[t', 0{:}4],\ t' - t\,],$$
#
# with the action row `act[t]`. Without replacement matters at the end of a trajectory: with
# replacement, a step with one future state left would get that same pair $k$ times, over-weighting
# the last steps. The order of the rows is yours to choose (inputs and actions aligned). Draw every
# random number from `rng`; `rng.choice(n, size=m, replace=False)` draws `m` distinct integers of
# `range(n)` uniformly.

# %% nbgrader={"grade_id": "relabel", "solution": true}
def relabel(trajectories, strategy: str, *, k: int = 1, rng: np.random.Generator,
            horizon: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Hindsight pairs from trajectories without goal labels.

    Args:
        trajectories: a list of ``il_course.data.Trajectory`` (obs (T+1, 6), act (T, 2)).
        strategy: ``"final"``, ``"future"`` or ``"episode"`` (table above).
        k: goals per step for ``"future"`` and ``"episode"``, an int >= 1 (``"final"`` ignores it).
        rng: the ``numpy.random.Generator`` every draw comes from.
        horizon: append the remaining horizon ``t' - t`` as the last column.

    Returns:
        x: (M, 9) float32 rows ``[obs[t, 0:4], obs[t', 0:4], t' - t]`` ((M, 8) without horizon);
        act: (M, 2) float32, ``act[t]`` of each row's step. M is the total number of goals.

    Raises:
        ValueError: unknown strategy, or k not an int >= 1.
        TypeError: rng is not a numpy.random.Generator.
    """
    ### BEGIN SOLUTION
    if strategy not in ("final", "future", "episode"):
        raise ValueError(f"strategy must be 'final', 'future' or 'episode', got {strategy!r}")
    if type(k) is bool or not np.issubdtype(type(k), np.integer) or k < 1:
        raise ValueError(f"k must be an int >= 1, got {k!r}")
    if not issubclass(type(rng), np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), got {type(rng).__name__}")
    xs, acts = [], []
    for traj in trajectories:
        T = len(traj)
        steps, goals = [], []
        for t in range(T):
            if strategy == "final":
                g = np.array([T])
            elif strategy == "future":
                g = t + 1 + rng.choice(T - t, size=min(k, T - t), replace=False)
            else:
                g = rng.choice(T + 1, size=min(k, T + 1), replace=False)
            steps.append(np.full(len(g), t))
            goals.append(g)
        t_idx, g_idx = np.concatenate(steps), np.concatenate(goals)
        cols = [traj.obs[t_idx, 0:4], traj.obs[g_idx, 0:4]]
        if horizon:
            cols.append((g_idx - t_idx)[:, None])
        xs.append(np.concatenate(cols, axis=1).astype(np.float32))
        acts.append(traj.act[t_idx].astype(np.float32))
    return np.concatenate(xs), np.concatenate(acts)
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_relabel_final_and_layout", "points": 2}
toy = toy_trajectory(3, code=7)
x, act = relabel([toy], "final", rng=np.random.default_rng(0))
checks.assert_shape(x, (3, 9), name="relabel final inputs (one row per step, 9 columns)")
checks.assert_shape(act, (3, 2), name="relabel final actions")
checks.assert_dtype(x, "float32", name="relabel inputs")
checks.assert_dtype(act, "float32", name="relabel actions")
pairs = decode(x, act, [toy])
assert sorted(map(tuple, pairs[:, [1, 3, 4]].tolist())) == [(0, 3, 3), (1, 3, 2), (2, 3, 1)], (
    f"'final' pairs every step t = 0, 1, 2 with the last state t' = T = 3 and h = T - t; got (t, t', h) = "
    f"{sorted(map(tuple, pairs[:, [1, 3, 4]].tolist()))}")
x8, act8 = relabel([toy], "final", rng=np.random.default_rng(0), horizon=False)
checks.assert_shape(x8, (3, 8), name="relabel with horizon=False (no horizon column)")
checks.assert_close(np.sort(x8, axis=0), np.sort(x[:, :8], axis=0), rtol=0, atol=0,
                    name="horizon=False drops only the last column")
### BEGIN HIDDEN TESTS
trajs = [toy_trajectory(T, code=c) for T, c in ((1, 3), (6, 11), (4, 2))]
x, act = relabel(trajs, "final", k=5, rng=np.random.default_rng(1))
pairs = decode(x, act, trajs)
want = sorted((j, t, j, len(tr), len(tr) - t) for j, tr in enumerate(trajs) for t in range(len(tr)))
assert sorted(map(tuple, pairs)) == want, "'final': one pair per step with t' = T of the same trajectory, k ignored"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_relabel_future_and_episode_semantics", "points": 3}
toy = toy_trajectory(4, code=5)
# k at least the number of candidates: no randomness left, the pairs are exactly the valid ones
x, act = relabel([toy], "future", k=10, rng=np.random.default_rng(0))
got = sorted(map(tuple, decode(x, act, [toy])[:, [1, 3, 4]].tolist()))
want = [(t, tg, tg - t) for t in range(4) for tg in range(t + 1, 5)]
assert got == want, f"'future' with k >= T - t takes every later index once: want (t, t', h) = {want}, got {got}"
x, act = relabel([toy], "episode", k=10, rng=np.random.default_rng(0))
got = sorted(map(tuple, decode(x, act, [toy])[:, [1, 3, 4]].tolist()))
want = [(t, tg, tg - t) for t in range(4) for tg in range(0, 5)]
assert got == want, "'episode' with k >= T + 1 takes every index 0..T once for every step, the past included"
# several trajectories: every goal comes from the trajectory of its step
two = [toy_trajectory(2, code=8), toy_trajectory(3, code=9)]
x, act = relabel(two, "future", k=10, rng=np.random.default_rng(0))
got = sorted(map(tuple, decode(x, act, two)[:, :4].tolist()))
want = [(j, t, j, tg) for j, tr in enumerate(two) for t in range(len(tr)) for tg in range(t + 1, len(tr) + 1)]
assert got == want, f"'future' on two trajectories: want (trajectory, t, goal's trajectory, t') = {want}, got {got}"
# k smaller: min(k, T - t) distinct later goals per step
x, act = relabel([toy], "future", k=2, rng=np.random.default_rng(1))
pairs = decode(x, act, [toy])
counts = np.bincount(pairs[:, 1], minlength=4)
assert counts.tolist() == [2, 2, 2, 1], (
    f"'future', T = 4, k = 2: min(k, T - t) goals per step t = [2, 2, 2, 1], got {counts.tolist()}")
assert np.all(pairs[:, 3] > pairs[:, 1]), "'future' goals come strictly after the step (t' > t): no goal from the past"
assert len(set(map(tuple, pairs[:, [1, 3]]))) == len(pairs), (
    "'future' goals of one step are distinct (drawn without replacement)")
### BEGIN HIDDEN TESTS
gen = np.random.default_rng(123)
trajs = [toy_trajectory(int(T), code=c) for c, T in enumerate(gen.integers(1, 13, size=6), start=1)]
for strategy in ("future", "episode"):
    for k in (1, 3, 20):
        x, act = relabel(trajs, strategy, k=k, rng=np.random.default_rng(k))
        pairs = decode(x, act, trajs)
        assert np.all(pairs[:, 0] == pairs[:, 2]), f"{strategy}: a goal comes from the trajectory of its step"
        assert np.all(pairs[:, 4] == pairs[:, 3] - pairs[:, 1]), f"{strategy}: h = t' - t"
        assert len(set(map(tuple, pairs[:, :4]))) == len(pairs), (
            f"{strategy}, k = {k}: duplicate pairs (draw without replacement)")
        for j, tr in enumerate(trajs):
            T = len(tr)
            mine = pairs[pairs[:, 0] == j]
            n_valid = (T - np.arange(T)) if strategy == "future" else np.full(T, T + 1)
            assert np.bincount(mine[:, 1], minlength=T).tolist() == np.minimum(k, n_valid).tolist(), (
                f"{strategy}, k = {k}, T = {T}: wrong number of goals per step")
            if strategy == "future":
                assert np.all(mine[:, 3] > mine[:, 1]) and np.all(mine[:, 3] <= T)
            else:
                assert np.all((mine[:, 3] >= 0) & (mine[:, 3] <= T))
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_relabel_draws_uniformly_from_rng", "points": 2}
def goal_counts(T, strategy, k, n_rep, gen):
    """counts[t, t']: how often step t got goal t' in n_rep calls on a toy trajectory (read from
    the toy encoding: column 1 of a row is t, column 5 is t')."""
    toy, counts = toy_trajectory(T, code=1), np.zeros((T, T + 1))
    decode(*relabel([toy], strategy, k=k, rng=np.random.default_rng(0)), [toy])  # rows well formed
    for _ in range(n_rep):
        x = checks.to_numpy(relabel([toy], strategy, k=k, rng=gen)[0], "inputs")
        np.add.at(counts, (x[:, 1].astype(int), x[:, 5].astype(int)), 1)
    return counts


def assert_uniform(counts, p_of, n_rep, what):
    # a binomial count of n_rep draws stays within 5 standard deviations of its mean except with
    # probability below 1e-6 per pair
    for t, tg in zip(*np.nonzero(np.ones_like(counts))):
        p = p_of(t, tg)
        sd = math.sqrt(n_rep * p * (1 - p))
        assert abs(counts[t, tg] - n_rep * p) <= 5 * sd + 1e-9, (
            f"{what}, step t = {t}: goal t' = {tg} drawn {int(counts[t, tg])} times in {n_rep} calls, expected "
            f"{n_rep * p:.0f} +- {5 * sd:.0f}")


T, k, n = 5, 2, 1200
gen = np.random.default_rng(2024)
assert_uniform(goal_counts(T, "future", k, n, gen), lambda t, tg: min(k, T - t) / (T - t) if tg > t else 0.0, n,
               "'future' (uniform among t + 1, ..., T, without replacement)")
assert_uniform(goal_counts(T, "episode", k, n, gen), lambda t, tg: k / (T + 1), n,
               "'episode' (uniform among 0, ..., T, without replacement)")
# the horizons 'future' (k = 1) produces follow the closed form P(h) = (H_T - H_{h-1}) / T of section 2
# (over 400 relabelings of a 6-step trajectory; tolerance 5 standard deviations of a proportion)
def harmonic(n):
    return sum(Fraction(1, m) for m in range(1, n + 1))


toy6 = toy_trajectory(6, code=3)
hs = np.concatenate([checks.to_numpy(relabel([toy6], "future", k=1, rng=gen)[0], "inputs")[:, 8] for _ in range(400)])
freq = np.bincount(hs.astype(int), minlength=7)[1:] / len(hs)
p = np.array([float((harmonic(6) - harmonic(h - 1)) / 6) for h in range(1, 7)])
assert np.all(np.abs(freq - p) <= 5 * np.sqrt(p * (1 - p) / len(hs))), (
    f"'future', k = 1: the share of each horizon h = 1..6 is {freq.round(3)}, expected {p.round(3)}")
# the same generator state gives the same pairs, other generators other pairs; np.random plays no part
toy = toy_trajectory(12, code=2)
a = relabel([toy], "future", k=1, rng=np.random.default_rng(9))[0]
np.random.seed(0)
b = relabel([toy], "future", k=1, rng=np.random.default_rng(9))[0]
c = relabel([toy], "future", k=1, rng=np.random.default_rng(10))[0]
checks.assert_close(a, b, rtol=0, atol=0, name="relabel is reproducible from rng alone")
assert not np.array_equal(np.sort(a, axis=0), np.sort(c, axis=0)), "relabel must draw its goals from rng"
### BEGIN HIDDEN TESTS
T, k, n = 4, 3, 1200
gen = np.random.default_rng(77)
assert_uniform(goal_counts(T, "future", k, n, gen), lambda t, tg: min(k, T - t) / (T - t) if tg > t else 0.0, n,
               "'future'")
assert_uniform(goal_counts(T, "episode", k, n, gen), lambda t, tg: k / (T + 1), n, "'episode'")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_relabel_input_errors", "points": 1}
def assert_raises(kind, kwargs):
    try:
        relabel([toy_trajectory(2, code=1)], **{"k": 1, "rng": np.random.default_rng(0), **kwargs})
    except kind:
        return
    raise AssertionError(f"relabel with {kwargs} must raise {kind.__name__} saying how to fix the input")


for bad, kind in ((dict(strategy="last"), ValueError), (dict(strategy="future", k=0), ValueError),
                  (dict(strategy="future", k=1.5), ValueError), (dict(strategy="episode", k=True), ValueError),
                  (dict(strategy="future", rng=0), TypeError)):
    assert_raises(kind, bad)
### BEGIN HIDDEN TESTS
for bad, kind in ((dict(strategy="Future"), ValueError), (dict(strategy="episode", k=-2), ValueError),
                  (dict(strategy="final", rng=np.random.RandomState(0)), TypeError)):
    assert_raises(kind, bad)
### END HIDDEN TESTS

# %% [markdown]
# ## 2. The distribution of the remaining horizon
#
# For a trajectory of $T$ steps, let $P(h)$ be the expected fraction of a strategy's pairs whose
# remaining horizon is $t' - t = h$ (the number of pairs of each step is fixed, so this is the
# probability that a pair drawn uniformly from all of them has horizon $h$).
#
# **Derive** $P(h)$ for each strategy, before you code it. Hints: under *future*, a given later
# index $t + h$ is among the $\min(k, T - t)$ distinct goals of step $t$ with probability
# $\min(k, T - t) / (T - t)$; sum over the steps that can reach it and divide by the total number
# of pairs. For $k = 1$ the sum is a tail of the harmonic series: you should find
# $P(h) = (H_T - H_{h-1}) / T$ with $H_n = \sum_{m=1}^{n} 1/m$, so that *future* puts most of its
# pairs at small $h$ while *final* spreads them uniformly over $1, \dots, T$. (The lecture's horizon
# command $h = 20$ relies on pairs near $h = 20$: for $T = 400$ the tests check how many each
# strategy has.)
#
# Implement the general formula for all three strategies and any $k$.

# %% nbgrader={"grade_id": "horizon_pmf", "solution": true}
def horizon_pmf(T: int, strategy: str, k: int = 1) -> np.ndarray:
    """P(h) of the remaining horizon h = t' - t of relabeled pairs from one trajectory of T steps.

    Args:
        T: the number of steps, an int >= 1.
        strategy: ``"final"``, ``"future"`` or ``"episode"``, with the semantics of ``relabel``.
        k: goals per step (``"future"``, ``"episode"``), an int >= 1.

    Returns:
        pmf: (2T + 1,) float64 with ``pmf[h + T]`` = P(h) for h = -T, ..., T; sums to 1.
    """
    ### BEGIN SOLUTION
    pmf = np.zeros(2 * T + 1)
    for t in range(T):
        if strategy == "final":
            pmf[T - t + T] += 1.0
        elif strategy == "future":
            n = T - t
            pmf[T + 1 : T + n + 1] += min(k, n) / n  # h = 1, ..., T - t
        elif strategy == "episode":
            pmf[T - t : 2 * T - t + 1] += min(k, T + 1) / (T + 1)  # h = -t, ..., T - t
        else:
            raise ValueError(f"strategy must be 'final', 'future' or 'episode', got {strategy!r}")
    return pmf / pmf.sum()
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_horizon_pmf_closed_forms", "points": 2}
def harmonic(n):
    return sum(Fraction(1, m) for m in range(1, n + 1))


T = 12
pmf = horizon_pmf(T, "future", k=1)
checks.assert_shape(pmf, (2 * T + 1,), name="horizon_pmf (one entry for each h = -T, ..., T)")
want = np.array([0.0] * (T + 1) + [float((harmonic(T) - harmonic(h - 1)) / T) for h in range(1, T + 1)])
checks.assert_close(pmf, want, rtol=1e-12, atol=1e-15, name="future, k = 1: P(h) = (H_T - H_{h-1}) / T")
checks.assert_close(horizon_pmf(T, "final"), np.r_[np.zeros(T + 1), np.full(T, 1 / T)], rtol=1e-12, atol=1e-15,
                    name="final: h uniform on 1, ..., T")
# the share of pairs with h <= 20 when T = 400: (20 / T)(1 + H_T - H_20) for future (k = 1), 20 / T for final
T, H = 400, 20
share_future = horizon_pmf(T, "future")[T + 1 : T + H + 1].sum()
share_final = horizon_pmf(T, "final")[T + 1 : T + H + 1].sum()
print(f"T = 400: pairs with h <= 20: future {100 * share_future:.1f}%, final {100 * share_final:.1f}%")
checks.assert_close(share_future, float(Fraction(H, T) * (1 + harmonic(T) - harmonic(H))), rtol=1e-10,
                    name="share of future pairs with h <= 20")
checks.assert_close(share_final, H / T, rtol=1e-10, name="share of final pairs with h <= 20")
### BEGIN HIDDEN TESTS
for T in (1, 2, 7, 31):
    want = np.array([0.0] * (T + 1) + [float((harmonic(T) - harmonic(h - 1)) / T) for h in range(1, T + 1)])
    checks.assert_close(horizon_pmf(T, "future", 1), want, rtol=1e-12, atol=1e-15, name=f"future, k = 1, T = {T}")
    checks.assert_close(horizon_pmf(T, "final", 3), np.r_[np.zeros(T + 1), np.full(T, 1 / T)], rtol=1e-12,
                        atol=1e-15, name=f"final, T = {T} (k ignored)")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_horizon_pmf_enumeration", "points": 2}
def enumerated_pmf(T, strategy, k):
    """Exact P(h) by enumerating every step and every candidate goal with its inclusion probability."""
    mass, total = {}, Fraction(0)
    for t in range(T):
        candidates = [T] if strategy == "final" else (range(t + 1, T + 1) if strategy == "future" else range(T + 1))
        n = len(candidates)
        m = 1 if strategy == "final" else min(k, n)
        total += m
        for tg in candidates:
            mass[tg - t] = mass.get(tg - t, Fraction(0)) + Fraction(m, n)
    return np.array([float(mass.get(h, Fraction(0)) / total) for h in range(-T, T + 1)])


for T, strategy, k in ((6, "future", 2), (6, "episode", 2), (5, "episode", 1), (9, "future", 4)):
    checks.assert_close(horizon_pmf(T, strategy, k), enumerated_pmf(T, strategy, k), rtol=1e-12, atol=1e-15,
                        name=f"horizon_pmf({T}, {strategy!r}, k={k})")
### BEGIN HIDDEN TESTS
for T, strategy, k in ((11, "future", 3), (8, "episode", 20), (3, "future", 7), (10, "episode", 4), (4, "final", 2)):
    checks.assert_close(horizon_pmf(T, strategy, k), enumerated_pmf(T, strategy, k), rtol=1e-12, atol=1e-15,
                        name=f"horizon_pmf({T}, {strategy!r}, k={k})")
    checks.assert_close(horizon_pmf(T, strategy, k).sum(), 1.0, rtol=1e-12, name="horizon_pmf sums to 1")
### END HIDDEN TESTS

# %% [markdown]
# ## 3. A goal-conditioned policy from play
#
# Below are 100 episodes of play (40,000 steps) and, for the tests, 30 held-out episodes that also
# record the player's own noise-free action (`label`) at every visited state.

# %% nbgrader={"grade_id": "play_data", "locked": true}
PLAY = play(100, seed=0)
HELD_OUT = play(30, seed=99, labels=True)
print(f"{len(PLAY)} play episodes, {sum(len(t) for t in PLAY)} steps; the first: {PLAY[0]}")


# %% [markdown]
# Implement `train_goal_conditioned`: relabel the play with your `relabel`, build a network on the
# inputs $[s, g, h]$ (9 columns) and fit it to the executed actions with `steps` Adam steps. The
# design is yours (the lecture's recipe works: *future* goals with $k = 2$; the goal *relative to
# the cart*, $(v, g_{xy} - p, g_v, h)$, computed inside the module; a 2x64 tanh MLP; MSE; 1000 steps
# of 128 pairs at lr 3e-3; `il_course.train.fit` with `progress=False`). The tests run your module
# through `goal_policy(model, horizon=20)`: at every step of a CartNav episode it gets the cart's
# state, the goal $(g_x, g_y, 0, 0)$ ("at rest on the goal") and $h = 20$. They check that
#
# - **budget**: one call on the 100 play episodes with the default `steps=1000` takes at most
#   **12 s of CPU** (the lecture's recipe takes about 2 s; minibatches of 128 to 256 pairs are
#   plenty);
# - **seed and steps**: the same `seed` gives the same policy, another seed another one, and `steps`
#   is the number of Adam steps (the test passes small ones, on a few episodes);
#
# and that the policy
#
# - reaches at least 80% of 100 held-out goals (and of other goals, from a policy trained on other
#   play);
# - has learned what the player did: on near-future pairs ($h \le 20$, cart moving) of the held-out
#   play its squared error against the player's noise-free actions is less than half of what
#   predicting zero gets;
# - uses the horizon (its action depends on $h$), pushes towards a goal 1 m away from a standing
#   start, and stays put at rest on its goal.

# %% nbgrader={"grade_id": "train_goal_conditioned", "solution": true}
def train_goal_conditioned(trajectories, *, seed: int, steps: int = 1000) -> nn.Module:
    """A goal-conditioned policy fit to hindsight pairs of ``trajectories``.

    Args:
        trajectories: list of ``il_course.data.Trajectory`` without goal labels (play).
        seed: seeds everything random (the relabeling, the initial weights and the minibatch order):
            the same seed gives the same policy.
        steps: the number of Adam steps. With the default, one call on 100 play episodes takes at
            most 12 s of CPU.

    Returns:
        A torch module: ``model(x)`` with ``x`` (B, 9) float32 ``[s, g, h]`` returns the actions
        (B, 2) (or a tuple whose first element they are).
    """
    ### BEGIN SOLUTION
    class RelativeGoal(nn.Module):
        """[s, g, h] -> [v, g_xy - p, g_v, h]: the goal as seen from the cart."""

        def forward(self, x):
            return torch.cat([x[:, 2:4], x[:, 4:6] - x[:, 0:2], x[:, 6:]], dim=1)

    x, act = relabel(trajectories, "future", k=2, rng=np.random.default_rng(seed))
    features = RelativeGoal()
    with torch.no_grad():
        f = features(torch.as_tensor(x)).numpy()
    shift, scale = input_scaling(f)
    model = nn.Sequential(features, mlp(f.shape[1], 2, in_shift=shift, in_scale=scale, seed=seed))
    fit(model, (x, act), steps=steps, batch_size=128, lr=3e-3, seed=seed, progress=False)
    return model
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_train_goal_conditioned_seed_and_steps", "points": 1}
def act_of(model, x):
    with torch.no_grad():
        out = model(torch.as_tensor(x, dtype=torch.float32))
    return checks.to_numpy(out[0] if isinstance(out, tuple) else out, "actions")


# short runs on 4 episodes: cheap, and enough to see whether seed and steps are used
few = PLAY[:4]
probe = np.concatenate([PLAY[5].obs[0:50:5, 0:4], PLAY[5].obs[50:100:5, 0:4], np.full((10, 1), 20.0)], axis=1)
probe = probe.astype(np.float32)  # 10 inputs [s, g, h] from an episode the short runs do not see
runs = {(s, n): quietly(act_of, quietly(train_goal_conditioned, few, seed=s, steps=n), probe)
        for s, n in ((3, 20), (4, 20), (3, 40))}
checks.assert_shape(runs[3, 20], (10, 2), name="the policy's actions for 10 inputs [s, g, h]")
first = quietly(act_of, quietly(train_goal_conditioned, few, seed=3, steps=20), probe)
checks.assert_close(first, runs[3, 20], rtol=0, atol=0, name="the same seed twice: the same policy (seed everything "
                    "random from seed: relabeling, weights, minibatches)")
assert not np.allclose(runs[3, 20], runs[4, 20]), "seed=3 and seed=4 gave the same policy: use seed"
assert not np.allclose(runs[3, 20], runs[3, 40]), "steps=20 and steps=40 gave the same policy: train for `steps` steps"

# %% nbgrader={"grade": true, "grade_id": "test_train_goal_conditioned_reaches_goals", "points": 3}
start = time.process_time()
policy = quietly(train_goal_conditioned, PLAY, seed=0)
cpu = time.process_time() - start
assert isinstance(policy, nn.Module), f"train_goal_conditioned must return a torch module, got {type(policy).__name__}"
with torch.no_grad():
    out = policy(torch.zeros(5, 9))
out = out[0] if isinstance(out, tuple) else out
checks.assert_shape(out, (5, 2), name="the policy's actions for a batch of 5 inputs [s, g, h]")
result = quietly(evaluate, ENV, goal_policy(policy, horizon=H_TEST), 100, seed=500_000)
print("goal-conditioned policy:", result)
assert result.success_rate >= 0.8, (
    f"the policy reached {100 * result.success_rate:.0f}% of the held-out goals, needs >= 80%. Are the goals "
    "later states of the same trajectory ('future'), is the goal seen relative to the cart, is it trained long enough?")
assert cpu <= 12.0, f"train_goal_conditioned took {cpu:.1f} s of CPU, the budget is 12 s: fewer steps, a smaller net"
### BEGIN HIDDEN TESTS
policy_b = quietly(train_goal_conditioned, play(100, seed=1), seed=1)
result_b = quietly(evaluate, ENV, goal_policy(policy_b, horizon=H_TEST), 100, seed=600_000)
assert result_b.success_rate >= 0.8, (
    f"trained on other play, the policy reached {100 * result_b.success_rate:.0f}% of other goals, needs >= 80%")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_train_goal_conditioned_learned_the_play", "points": 2}
# near-future pairs of the held-out play, labelled with the player's noise-free actions; relabeled
# here by enumeration (every step t with every t' = t + 1, ..., t + 20), independent of your relabel
rows, labels = [], []
for traj in HELD_OUT:
    T = len(traj)
    for h in range(1, 21):
        t = np.arange(0, T - h + 1)  # t' = t + h <= T
        moving = np.hypot(traj.obs[t, 2], traj.obs[t, 3]) > 0.1
        t = t[moving]
        rows.append(np.concatenate([traj.obs[t, 0:4], traj.obs[t + h, 0:4], np.full((len(t), 1), h)], axis=1))
        labels.append(traj.label[t])
x_ho, a_ho = np.concatenate(rows).astype(np.float32), np.concatenate(labels)
err = float(((quietly(act_of, policy, x_ho) - a_ho) ** 2).sum(1).mean())
zero = float((a_ho**2).sum(1).mean())
print(f"held-out near-future pairs: squared error {err:.3f} (predicting zero: {zero:.3f})")
assert err < 0.5 * zero, (f"the policy's error on held-out near-future pairs, {err:.3f}, must be below half of what "
                          f"predicting zero gets ({zero:.3f}): does it fit the actions that lead to the goal?")
# at rest on its goal it stays; away from it, the horizon changes what it does
ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
ring = np.c_[np.cos(ang), np.sin(ang)]  # 8 places 1 m from the origin
on_goal = np.c_[ring, np.zeros((8, 2)), ring, np.zeros((8, 2)), np.full(8, 20.0)]
stay = np.abs(quietly(act_of, policy, on_goal)).max()
assert stay < 0.1, f"at rest on its goal the policy should stay (|action| < 0.1), it pushes {stay:.2f}"
away = np.c_[np.zeros((8, 4)), np.cos(ang), np.sin(ang), np.zeros((8, 2)), np.full(8, 20.0)]
later = away.copy()
later[:, 8] = 100.0
change = np.abs(quietly(act_of, policy, away) - quietly(act_of, policy, later)).sum(1).mean()
assert change > 0.05, (f"the action 1 m from the goal hardly depends on the horizon (h = 20 vs 100: {change:.3f}): "
                       "train with the remaining-horizon column")
pushes = quietly(act_of, policy, away)
toward = (pushes * away[:, 4:6]).sum(1) / np.maximum(np.linalg.norm(pushes, axis=1), 1e-9)
assert toward.min() > 0.5, "at rest 1 m from the goal, the policy must push towards it (in every direction)"
### BEGIN HIDDEN TESTS
if "policy_b" not in globals():  # the previous cell stopped before training it
    policy_b = quietly(train_goal_conditioned, play(100, seed=1), seed=1)
err_b = float(((quietly(act_of, policy_b, x_ho) - a_ho) ** 2).sum(1).mean())
assert err_b < 0.5 * zero, f"trained on other play: held-out error {err_b:.3f} vs zero predictor {zero:.3f}"
assert np.abs(quietly(act_of, policy_b, on_goal)).max() < 0.1, "trained on other play: at rest on the goal, stay"
change_b = np.abs(quietly(act_of, policy_b, away) - quietly(act_of, policy_b, later)).sum(1).mean()
pushes_b = quietly(act_of, policy_b, away)
toward_b = (pushes_b * away[:, 4:6]).sum(1) / np.maximum(np.linalg.norm(pushes_b, axis=1), 1e-9)
assert change_b > 0.05 and toward_b.min() > 0.5, "trained on other play: uses the horizon, pushes towards the goal"
### END HIDDEN TESTS

# %%
# Your experiments (not graded): for example, other features, strategies or budgets, over several seeds.

# %% [markdown]
# ## Check your work
#
# Save the notebook (Ctrl+S), remove the `# ` in front of the `!` line in the next cell, and run
# the cell: it grades the saved file exactly as the autograder will, hidden tests included where
# the course has them (about a minute). The autograder itself never runs that line.

# %%
import os  # noqa: E402
import sys  # noqa: E402, F401  (sys.executable: this notebook's own Python, the course's environment)

if "NBGRADER_EXECUTION" not in os.environ:  # never inside the autograder (it would grade itself)
    print("To grade this notebook: save it, remove the '# ' in front of the next line, run this cell.")
    # !"{sys.executable}" -m il_course grade 06_hindsight_goals.ipynb
