# %% [markdown]
# # Exercise 03: compounding errors, exactly
#
# The lecture computed state distributions and costs for **stationary** policies and measured how
# the cost of a slipping learner grows with the horizon. Here you compute them for
# **time-indexed** policies, construct the **worst** learner among all those with a given error on
# the expert's states, and derive the tightrope's cost in **closed form**. You implement
#
# 1. `state_marginals(mdp, policy)`: $p_t(s \mid \pi)$ for $t = 0, \dots, T$, exactly;
# 2. `expected_cost(mdp, policy, cost)`: $J(\pi) = \sum_{t=0}^{T-1} \mathbb{E}\, c_t(s_t, a_t)$, exactly;
# 3. `worst_case_learner(mdp, expert, eps)`: the learner with error exactly $\varepsilon$ on the
#    expert's state distribution at every step that makes the most mistakes (a derivation, then
#    backward induction);
# 4. `tightrope_cost(eps, horizon, recovery=..., eps_off=...)`: the tightrope's expected number of
#    mistakes in closed form (a derivation), for horizons up to $10^{12}$.
#
# **Conventions** (`il_course.mdp`, as in exercise 01):
#
# | name | shape | meaning |
# |---|---|---|
# | `mdp.P` | `(S, A, S)` | `P[s, a, s2]` $= P(s_2 \mid s, a)$ |
# | `mdp.p0` | `(S,)` | $p_0(s)$ |
# | `mdp.horizon` | int | $T$, the number of actions |
# | `policy` | `(S, A)` or `(T, S, A)` | stationary $\pi(a \mid s)$, or time-indexed $\pi_t(a \mid s)$ |
# | `cost` | `(S, A)` or `(T, S, A)` | $c(s, a)$ or $c_t(s, a)$, in $[0, 1]$ |
# | `expert` | `(S, A)` or `(T, S, A)`, one-hot rows | a deterministic expert $\pi^*_t$ |
#
# The imitation cost of a deterministic expert is `M.imitation_cost(expert)` $= 1 - $ `expert`:
# 1 for every action but the expert's. Use numpy; no Python loop over states or actions is
# needed (a loop over $t$ is fine, except in part 4).
#
# Check your work: run every cell; a test cell that finishes without an error has passed. Some tests
# are hidden and run only when the notebook is graded, on other MDPs, policies and parameters: solve the
# problem, not the examples. To grade the notebook as the autograder will, hidden tests included,
# save it and run `make check NB=work/03_compounding_errors.ipynb` (your copy; in the student edition `NB=exercises/03_compounding_errors/03_compounding_errors.ipynb`) in a terminal in the course
# folder, or use the cell at the very end (in JupyterLab's terminal plain `python` may not be the
# course's environment; those two always are).

# %% nbgrader={"grade_id": "setup", "locked": true}
import math
import time
import warnings
from itertools import product

import numpy as np

import il_course  # noqa: F401  (binds the test helpers before any answer runs)
from il_course import mdp as M
from il_course.checks import assert_close, assert_finite, assert_probability_vectors, assert_scalar, assert_shape

# A tiny MDP to try your functions on: 2 states, 2 actions, horizon 2 (exercise 01's).
tiny = M.TabularMDP(
    P=np.array([[[0.9, 0.1],    # P[0, 0, :]: action 0 in state 0
                 [0.2, 0.8]],   # P[0, 1, :]
                [[0.5, 0.5],    # P[1, 0, :]
                 [0.0, 1.0]]]), # P[1, 1, :]
    p0=np.array([0.3, 0.7]),
    horizon=2,
)
tiny_pi = np.array([[0.6, 0.4],
                    [0.25, 0.75]])  # tiny_pi[s, a] = pi(a | s)


def brute_force_cost(mdp, policy, cost):
    """J by enumerating every trajectory: the sum over xi of p(xi) * sum_t c_t(s_t, a_t).

    Exponential in the horizon (S^(T+1) A^T trajectories): a check for tiny MDPs, not an answer.
    """
    T = mdp.horizon
    pi = policy if np.ndim(policy) == 3 else np.broadcast_to(policy, (T,) + np.shape(policy))
    c = cost if np.ndim(cost) == 3 else np.broadcast_to(cost, (T,) + np.shape(cost))
    states, actions = M.enumerate_trajectories(mdp.n_states, mdp.n_actions, T)
    s, s_next, t = states[:, :-1], states[:, 1:], np.arange(T)
    p = mdp.p0[states[:, 0]] * np.prod(pi[t, s, actions] * mdp.P[s, actions, s_next], axis=1)
    return float(p @ c[t, s, actions].sum(axis=1))


def expert_support(mdp, expert):
    """(T, S) bool: where the expert can be at each step t (p_t(s | expert) > 0), found by
    enumerating its trajectories. Tiny MDPs only."""
    T = mdp.horizon
    ex = expert if np.ndim(expert) == 3 else np.broadcast_to(expert, (T,) + np.shape(expert))
    states, actions = M.enumerate_trajectories(mdp.n_states, mdp.n_actions, T)
    s, t = states[:, :-1], np.arange(T)
    p = mdp.p0[states[:, 0]] * np.prod(ex[t, s, actions] * mdp.P[s, actions, states[:, 1:]], axis=1)
    support = np.zeros((T, mdp.n_states), bool)
    for step in range(T):
        support[step, np.unique(states[p > 0, step])] = True
    return support


def brute_force_worst_cost(mdp, expert, eps):
    """The largest J over the extreme points of part 3's constraint: every learner that puts
    1 - eps on the expert's action and eps on ONE mistake where the expert can be, and all its
    mass on one action elsewhere, each J found by enumerating trajectories. Tiny MDPs only (the
    number of such learners grows exponentially with T * S)."""
    T, S, A = mdp.horizon, mdp.n_states, mdp.n_actions
    ex = expert if np.ndim(expert) == 3 else np.broadcast_to(expert, (T, S, A))
    support = expert_support(mdp, ex)
    states, actions = M.enumerate_trajectories(S, A, T)
    s, t = states[:, :-1], np.arange(T)
    dynamics = mdp.p0[states[:, 0]] * np.prod(mdp.P[s, actions, states[:, 1:]], axis=1)
    s, actions, dynamics = s[dynamics > 0], actions[dynamics > 0], dynamics[dynamics > 0]
    mistakes = (1.0 - ex)[t, s, actions].sum(axis=1)  # imitation cost of each trajectory
    cells = list(product(range(T), range(S)))
    choices = [[a for a in range(A) if ex[i, j, a] == 0] if support[i, j] else list(range(A)) for i, j in cells]
    best = 0.0
    for pick in product(*choices):
        pi = np.where(support[:, :, None], (1 - eps) * ex, 0.0)
        for (i, j), a in zip(cells, pick):
            pi[i, j, a] += eps if support[i, j] else 1.0
        best = max(best, float((dynamics * np.prod(pi[t, s, actions], axis=1)) @ mistakes))
    return best


def sampled_cost(mdp, policy, cost, n, rng):
    """Monte Carlo: the mean total cost of n sampled episodes and its standard error."""
    T = mdp.horizon
    c = cost if np.ndim(cost) == 3 else np.broadcast_to(cost, (T,) + np.shape(cost))
    s, a = M.sample_trajectories(mdp, policy, n, rng)
    total = c[np.arange(T), s[:, :-1], a].sum(axis=1)
    return total.mean(), total.std(ddof=1) / math.sqrt(n)


# %% [markdown]
# ## 1. State distributions of a time-indexed policy
#
# $$p_0(s) = p_0(s), \qquad p_{t+1}(s') = \sum_{s, a} p_t(s)\, \pi_t(a \mid s)\, P(s' \mid s, a), \quad t = 0, \dots, T-1.$$
#
# Return all $T + 1$ of them, row $t$ = $p_t$. A stationary `(S, A)` policy means
# $\pi_t = \pi$ for every $t$. Hint: `np.einsum("s,sa,sap->p", p_t, pi_t, mdp.P)` is one step.

# %% nbgrader={"grade_id": "state_marginals", "solution": true}
def state_marginals(mdp, policy):
    """p_t(s | pi) for t = 0 .. T, exactly.

    Args:
        mdp: TabularMDP with P (S, A, S), p0 (S,), horizon T.
        policy: (S, A) stationary or (T, S, A) time-indexed; policy[t, s, a] = pi_t(a | s).

    Returns:
        (T+1, S) float64; row t is the distribution of s_t (row 0 is mdp.p0), each row sums to 1.
    """
    ### BEGIN SOLUTION
    policy = np.asarray(policy, dtype=float)
    T, S = mdp.horizon, mdp.n_states
    pi = policy if policy.ndim == 3 else np.broadcast_to(policy, (T,) + policy.shape)  # (T, S, A)
    d = np.empty((T + 1, S))
    d[0] = mdp.p0
    for t in range(T):
        d[t + 1] = np.einsum("s,sa,sap->p", d[t], pi[t], mdp.P)
    return d
    ### END SOLUTION


# %%
# Try it on the tiny MDP.
state_marginals(tiny, tiny_pi)

# %% nbgrader={"grade": true, "grade_id": "test_state_marginals_hand_example", "points": 2}
# By hand: under tiny_pi the state chain is K[0] = 0.6 P[0, 0] + 0.4 P[0, 1] = [0.62, 0.38] and
# K[1] = 0.25 P[1, 0] + 0.75 P[1, 1] = [0.125, 0.875]; p_1 = p_0 K, p_2 = p_1 K.
got = state_marginals(tiny, tiny_pi)
assert_shape(got, (3, 2), name="state_marginals(tiny, tiny_pi): (T+1, S)")
p1 = [0.3 * 0.62 + 0.7 * 0.125, 0.3 * 0.38 + 0.7 * 0.875]
p2 = [p1[0] * 0.62 + p1[1] * 0.125, p1[0] * 0.38 + p1[1] * 0.875]
assert_close(got, [[0.3, 0.7], p1, p2], name="state_marginals(tiny, tiny_pi)")
# a time-indexed policy: pi_0 = tiny_pi, pi_1 = always action 1 (which never leaves state 1)
pi_t = np.stack([tiny_pi, [[0.0, 1.0], [0.0, 1.0]]])
assert_close(state_marginals(tiny, pi_t), [[0.3, 0.7], p1, [p1[0] * 0.2, p1[0] * 0.8 + p1[1]]],
             name="state_marginals(tiny, time-indexed policy)")
### BEGIN HIDDEN TESTS
def _marginals_oracle(mdp, pi):  # p_t(s) by enumerating every trajectory, in plain Python
    T = mdp.horizon
    pi_t = pi if pi.ndim == 3 else np.broadcast_to(pi, (T,) + pi.shape)
    out = np.zeros((T + 1, mdp.n_states))
    for s, a in zip(*(x.tolist() for x in M.enumerate_trajectories(mdp.n_states, mdp.n_actions, T))):
        p = mdp.p0[s[0]]
        for t in range(T):
            p *= pi_t[t, s[t], a[t]] * mdp.P[s[t], a[t], s[t + 1]]
        for t in range(T + 1):
            out[t, s[t]] += p
    return out

for _seed, (_S, _A, _T), _ti in [(101, (3, 2, 3), True), (102, (4, 3, 2), False), (103, (2, 3, 4), True)]:
    _rng = np.random.default_rng(_seed)
    _mdp = M.random_mdp(_S, _A, horizon=_T, rng=_rng, zero_fraction=0.4)
    _pi = M.random_policy(_mdp, rng=_rng, time_indexed=_ti, zero_fraction=0.3)
    assert_close(state_marginals(_mdp, _pi), _marginals_oracle(_mdp, _pi), rtol=1e-10, atol=1e-12,
                 name=f"hidden: enumeration of every trajectory (seed {_seed})")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_state_marginals_monte_carlo", "points": 2}
# 20 000 sampled episodes of a time-indexed policy on a random MDP with zero transitions: the
# frequency of each state at each step within 5 standard errors (+ 0.002) of p_t(s).
rng = np.random.default_rng(0)
mdp = M.random_mdp(5, 3, horizon=6, rng=rng, zero_fraction=0.5)
pi = M.random_policy(mdp, rng=rng, time_indexed=True)  # (T, S, A): another policy at each step
p = state_marginals(mdp, pi)
assert_shape(p, (7, 5), name="state_marginals: (T+1, S)")
assert_probability_vectors(p, name="state_marginals rows p_t")
n = 20_000
states, _ = M.sample_trajectories(mdp, pi, n, rng)
frequency = np.stack([np.bincount(states[:, t], minlength=5) / n for t in range(7)])
tolerance = 5 * np.sqrt(p * (1 - p) / n) + 2e-3
t, s = np.unravel_index(np.argmax(np.abs(frequency - p) - tolerance), p.shape)
assert abs(frequency[t, s] - p[t, s]) <= tolerance[t, s], (
    f"state {s} at step {t}: sampled frequency {frequency[t, s]:.4f}, state_marginals says {p[t, s]:.4f}. "
    f"Is pi_t used at step t (not pi_0 at every step)? Is P read as P[s, a, s_next]?")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(201)
_mdp = M.random_mdp(4, 2, horizon=5, rng=_rng, zero_fraction=0.6)
_pi = M.random_policy(_mdp, rng=_rng, zero_fraction=0.2)  # stationary this time
_p = state_marginals(_mdp, _pi)
_s, _ = M.sample_trajectories(_mdp, _pi, n, _rng)
_f = np.stack([np.bincount(_s[:, t], minlength=4) / n for t in range(6)])
assert (np.abs(_f - _p) <= 5 * np.sqrt(_p * (1 - _p) / n) + 2e-3).all(), "hidden: Monte Carlo, stationary policy"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_state_marginals_time_indexed", "points": 1}
# On a chain (LEFT=0, RIGHT=1, no slip, start in state 0) the policy right, left, right visits
# the states 0, 1, 0, 1 for sure.
chain = M.chain(3, horizon=3)
pi = np.zeros((3, 3, 2))
pi[0, :, 1] = pi[1, :, 0] = pi[2, :, 1] = 1.0
assert_close(state_marginals(chain, pi), np.eye(3)[[0, 1, 0, 1]], name="right, left, right on the chain")
### BEGIN HIDDEN TESTS
_chain = M.chain(4, horizon=4, start=1)
_pi = np.zeros((4, 4, 2))
_pi[[0, 1, 2, 3], :, [1, 1, 0, 1]] = 1.0  # right, right, left, right from state 1
assert_close(state_marginals(_chain, _pi), np.eye(4)[[1, 2, 3, 2, 3]], name="hidden: right, right, left, right")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_state_marginals_long_horizon", "points": 1}
# 1000 steps on the tightrope with a learner that slips with probability 0.003: it is still on
# the rope at step t with probability (1 - 0.003)^t (one slip and it is fallen for good).
rope = M.tightrope(1000)
p = state_marginals(rope, np.array([[0.997, 0.003], [0.5, 0.5]]))
assert_shape(p, (1001, 2), name="state_marginals on the tightrope")
assert_close(p[:, M.ROPE], 0.997 ** np.arange(1001), rtol=1e-9, name="p_t(on the rope)")


# %% [markdown]
# ## 2. The expected cost
#
# $$J(\pi) = \sum_{t=0}^{T-1} \sum_{s} p_t(s) \sum_a \pi_t(a \mid s)\, c_t(s, a).$$
#
# The last state $s_T$ takes no action and costs nothing. You may call your `state_marginals`.

# %% nbgrader={"grade_id": "expected_cost", "solution": true}
def expected_cost(mdp, policy, cost):
    """J(pi) = sum_{t<T} E[c_t(s_t, a_t)] under pi, exactly.

    Args:
        mdp: TabularMDP (horizon T; any T up to a few thousand, so no enumeration).
        policy: (S, A) stationary or (T, S, A) time-indexed.
        cost: (S, A) (the same at every step) or (T, S, A) (c_t).

    Returns:
        float: the expected total cost.
    """
    ### BEGIN SOLUTION
    policy, cost = np.asarray(policy, dtype=float), np.asarray(cost, dtype=float)
    T = mdp.horizon
    pi = policy if policy.ndim == 3 else np.broadcast_to(policy, (T,) + policy.shape)
    c = cost if cost.ndim == 3 else np.broadcast_to(cost, (T,) + cost.shape)
    d = state_marginals(mdp, pi)  # (T+1, S)
    return float(np.einsum("ts,tsa,tsa->", d[:T], pi, c))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_expected_cost_hand_example", "points": 2}
# The tiny MDP with cost 1 for action 1 in state 0 and for action 0 in state 1:
# step t costs p_t(0) pi(1 | 0) + p_t(1) pi(0 | 1) = 0.4 p_t(0) + 0.25 p_t(1).
cost = np.array([[0.0, 1.0], [1.0, 0.0]])
got = expected_cost(tiny, tiny_pi, cost)
assert_scalar(got, name="expected_cost(tiny, tiny_pi, cost)")
p1 = [0.3 * 0.62 + 0.7 * 0.125, 0.3 * 0.38 + 0.7 * 0.875]
assert_close(got, (0.4 * 0.3 + 0.25 * 0.7) + (0.4 * p1[0] + 0.25 * p1[1]), name="expected_cost(tiny, tiny_pi, cost)")
assert_close(got, brute_force_cost(tiny, tiny_pi, cost), name="expected_cost against enumeration")
### BEGIN HIDDEN TESTS
for _seed, (_S, _A, _T) in [(301, (3, 2, 3)), (302, (2, 3, 4)), (303, (4, 2, 2))]:
    _rng = np.random.default_rng(_seed)
    _mdp = M.random_mdp(_S, _A, horizon=_T, rng=_rng, zero_fraction=0.4)
    _pi = M.random_policy(_mdp, rng=_rng, time_indexed=_seed != 302)
    _c = _rng.random((_T, _S, _A)) if _seed != 303 else _rng.random((_S, _A))
    assert_close(expected_cost(_mdp, _pi, _c), brute_force_cost(_mdp, _pi, _c), rtol=1e-10,
                 name=f"hidden: enumeration (seed {_seed})")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_expected_cost_monte_carlo", "points": 2}
# A time-indexed policy and a time-indexed cost on a random MDP: exact J against 20 000
# sampled episodes, within 4 standard errors.
rng = np.random.default_rng(1)
mdp = M.random_mdp(6, 3, horizon=8, rng=rng, zero_fraction=0.5)
pi = M.random_policy(mdp, rng=rng, time_indexed=True)
cost = rng.random((8, 6, 3))  # c_t(s, a), different at every step
got = expected_cost(mdp, pi, cost)
assert_scalar(got, name="expected_cost")
mean, se = sampled_cost(mdp, pi, cost, 20_000, rng)
assert abs(got - mean) <= 4 * se, (
    f"expected_cost = {got:.4f}, but 20 000 sampled episodes average {mean:.4f} +- {se:.4f}. Are pi_t and "
    f"c_t used at step t, and only the steps t = 0 .. T-1 counted?")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(401)
_mdp = M.random_mdp(5, 2, horizon=40, rng=_rng, zero_fraction=0.3)
_pi = M.random_policy(_mdp, rng=_rng, time_indexed=True)
_c = _rng.random((40, 5, 2))
_m, _se = sampled_cost(_mdp, _pi, _c, 20_000, _rng)
assert abs(expected_cost(_mdp, _pi, _c) - _m) <= 4 * _se, "hidden: Monte Carlo over 40 steps"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_expected_cost_imitation", "points": 2}
# The imitation cost 1 - expert: the expert makes no mistakes, and a learner that errs with
# probability eps in EVERY state (spreading its mistakes over the other actions) makes exactly
# eps T mistakes in expectation, whatever the dynamics. Time-indexed expert, T = 500.
rng = np.random.default_rng(2)
grid = M.gridworld_from_map(["S...", ".#..", "...G"], horizon=500, slip=0.2)
expert = M.expert_policy(grid)  # (T, S, A) one-hot
cost = M.imitation_cost(expert)
assert_close(expected_cost(grid, expert, cost), 0.0, atol=1e-12, name="the expert's imitation cost")
eps = 0.03
learner = (1 - eps) * expert + eps * cost / (grid.n_actions - 1)
assert_close(expected_cost(grid, learner, cost), eps * 500, rtol=1e-9, name="a learner with error eps everywhere")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(501)
_mdp = M.random_mdp(7, 4, horizon=300, rng=_rng, zero_fraction=0.6)
_ex = M.expert_policy(_mdp)
_c = M.imitation_cost(_ex)
_eps = _rng.uniform(0.01, 0.2, size=(300, 7, 1))  # a different error in every (t, s)
_wrong = _rng.dirichlet(np.ones(4), size=(300, 7)) * _c
_wrong /= _wrong.sum(-1, keepdims=True)
_learner = (1 - _eps) * _ex + _eps * _wrong
_d = np.zeros((301, 7))  # the oracle: propagate one step at a time with explicit loops over s, a
_d[0] = _mdp.p0
for _t in range(300):
    for _s in range(7):
        for _a in range(4):
            _d[_t + 1] += _d[_t, _s] * _learner[_t, _s, _a] * _mdp.P[_s, _a]
assert_close(expected_cost(_mdp, _learner, _c), float((_d[:300] * _eps[..., 0]).sum()), rtol=1e-9,
             name="hidden: state-dependent errors over 300 steps")
_c2 = _rng.random((7, 4))  # a stationary policy and cost: the same loops with pi_t = pi, c_t = c
_d = np.zeros((301, 7))
_d[0] = _mdp.p0
_J = 0.0
for _t in range(300):
    for _s in range(7):
        for _a in range(4):
            _d[_t + 1] += _d[_t, _s] * _learner[0, _s, _a] * _mdp.P[_s, _a]
            _J += _d[_t, _s] * _learner[0, _s, _a] * _c2[_s, _a]
assert_close(expected_cost(_mdp, _learner[0], _c2), _J, rtol=1e-9, name="hidden: stationary policy and cost")
### END HIDDEN TESTS

# %% [markdown]
# ## 3. The worst learner with a given error on the expert's states
#
# The lecture's bound: a learner whose error on the expert's distribution is $\varepsilon$ at every
# step makes at most $\sum_{t<T} \sum_{i \le t} \varepsilon = \varepsilon T(T+1)/2$ mistakes in
# expectation. Which learner makes the most? Fix the constraint: at every step $t$ and every
# state the expert can be in ($p_t(s \mid \pi^*) > 0$), the learner takes the expert's action with
# probability exactly $1 - \varepsilon$ (how it spreads the remaining $\varepsilon$ over the other
# actions is its choice); in every other $(t, s)$ it may do anything. Then its error on the
# expert's distribution is exactly $\varepsilon$ at every step, and we look for
#
# $$\pi^{\text{worst}} = \arg\max_{\pi \text{ satisfying the constraint}} J(\pi), \qquad c_t(s, a) = \mathbb{1}[a \ne \pi^*_t(s)].$$
#
# **Derive** (in a markdown cell of your own, not graded):
#
# 1. The constraint is a separate set of allowed action distributions for each $(t, s)$, so the
#    maximum is found by backward induction: $V_T = 0$,
#    $Q_t(s, a) = c_t(s, a) + \sum_{s'} P(s' \mid s, a) V_{t+1}(s')$, and $V_t(s)$ the maximum of
#    $\sum_a \pi(a) Q_t(s, a)$ over the allowed $\pi(\cdot)$ at $(t, s)$. Why is that the maximum of $J$?
# 2. On the expert's states, the best use of the $\varepsilon$ is to put all of it on the single
#    worst mistake, $\arg\max_{a \ne \pi^*_t(s)} Q_t(s, a)$; elsewhere all the mass goes to
#    $\arg\max_a Q_t(s, a)$ (which need not be a mistake!). Why?
#
# Then **implement** it. Ties between equally bad actions may be broken any way you like: the
# tests check the value $J(\pi^{\text{worst}})$ and the constraint, not which action you picked.
# Use your `state_marginals` for the expert's support.

# %% nbgrader={"grade_id": "worst_case_learner", "solution": true}
def worst_case_learner(mdp, expert, eps):
    """The time-indexed learner with error exactly eps on the expert's states that maximises J.

    Args:
        mdp: TabularMDP with horizon T.
        expert: (S, A) or (T, S, A) deterministic (one-hot rows) expert.
        eps: float in [0, 1], the learner's error at every (t, s) with p_t(s | expert) > 0.

    Returns:
        (T, S, A) float64 policy, rows summing to 1: where p_t(s | expert) > 0, probability
        1 - eps on the expert's action and eps on the mistakes; it maximises the expected number
        of mistakes J(policy) with the imitation cost 1 - expert among all such policies.
        Horizons of hundreds of steps are tested: no search over policies.
    """
    ### BEGIN SOLUTION
    expert = np.asarray(expert, dtype=float)
    T, S, A = mdp.horizon, mdp.n_states, mdp.n_actions
    ex = expert if expert.ndim == 3 else np.broadcast_to(expert, (T, S, A))
    on_support = state_marginals(mdp, ex)[:T] > 0  # (T, S): where the expert can be at step t
    cost = 1.0 - ex  # the imitation cost
    rows = np.arange(S)
    learner = np.zeros((T, S, A))
    V = np.zeros(S)  # V_{t+1}: the most mistakes still to come, from each state
    for t in range(T - 1, -1, -1):
        Q = cost[t] + mdp.P @ V  # (S, A)
        a_star = ex[t].argmax(axis=1)
        worst_mistake = np.where(ex[t] == 1.0, -np.inf, Q).argmax(axis=1)
        worst_action = Q.argmax(axis=1)
        on = on_support[t]
        learner[t, rows[~on], worst_action[~on]] = 1.0
        learner[t, rows[on], a_star[on]] = 1.0 - eps
        learner[t, rows[on], worst_mistake[on]] += eps
        V = (learner[t] * Q).sum(axis=1)
    return learner
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_worst_case_learner_tightrope", "points": 2}
# On the tightrope (3 actions: 0 the expert's, 1 and 2 slips) the expert is always on the rope.
# The worst learner slips with probability eps on the rope, and once fallen always errs.
eps = 0.1
learner = worst_case_learner(M.tightrope(6, n_actions=3), M.expert_policy(M.tightrope(6, n_actions=3)), eps)
assert_shape(learner, (6, 2, 3), name="worst_case_learner: (T, S, A)")
assert_probability_vectors(learner, name="worst_case_learner rows")
assert_close(learner[:, M.ROPE, 0], 1 - eps, name="on the rope: the expert's action with probability 1 - eps")
assert_close(learner[:, M.FALLEN, 0], 0.0, name="fallen: never the expert's action")
### BEGIN HIDDEN TESTS
for _T, _eps, _A in [(1, 0.3, 2), (25, 0.02, 4), (200, 0.005, 2)]:
    _rope = M.tightrope(_T, n_actions=_A)
    _l = worst_case_learner(_rope, M.expert_policy(_rope), _eps)
    _x, _J = 1.0, 0.0  # the oracle: the two-state chain, step by step (slips once, errs ever after)
    for _t in range(_T):
        _J += _eps * _x + (1 - _x)
        _x *= 1 - _eps
    assert_close(expected_cost(_rope, _l, M.imitation_cost(M.expert_policy(_rope))), _J, rtol=1e-9,
                 name=f"hidden: the worst learner's cost on the tightrope (T={_T}, eps={_eps})")
    assert_close(_l[:, M.ROPE, 0], 1 - _eps, name="hidden: on the rope, 1 - eps on the expert's action")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_worst_case_learner_picks_the_worst_mistake", "points": 2}
# A 3-state MDP with 3 actions, start in state 0, the expert always takes action 0:
#   state 0 (the expert's): action 0 stays, action 1 leads to state 1, action 2 to state 2;
#   state 1 (a puddle): every action leads back to state 0;
#   state 2 (a trap): every action stays there.
# At step 0 the worst learner puts its eps on action 2 in state 0 (the trap: every later step a
# mistake), not on action 1. Its cost is the largest over ALL learners with the constraint:
# by hand (backward induction), (1 - eps)(3 eps - eps^2) + 3 eps; and by brute force over the
# extreme points of the constraint (see the setup cell).
P = np.zeros((3, 3, 3))
P[0, 0, 0] = P[0, 1, 1] = P[0, 2, 2] = 1.0
P[1, :, 0] = P[2, :, 2] = 1.0
mdp = M.TabularMDP(P=P, p0=np.array([1.0, 0.0, 0.0]), horizon=3)
expert = np.tile([1.0, 0.0, 0.0], (3, 1))  # (S, A): action 0 everywhere
cost = M.imitation_cost(expert)
eps = 0.2
learner = worst_case_learner(mdp, expert, eps)
assert_shape(learner, (3, 3, 3), name="worst_case_learner: (T, S, A)")
assert_probability_vectors(learner, name="worst_case_learner rows")
assert_close(learner[:, 0, 0], 1 - eps, name="state 0 (the only one the expert visits): the expert's action")
assert_close(learner[0, 0], [1 - eps, 0.0, eps], name="state 0 at step 0: eps on the trap")
J = brute_force_cost(mdp, learner, cost)
assert_close(J, (1 - eps) * (3 * eps - eps**2) + 3 * eps, name="J of worst_case_learner, by hand")
assert_close(J, brute_force_worst_cost(mdp, expert, eps), name="J of worst_case_learner vs the brute-force maximum")
# hundreds of steps: the structure on the tightrope (a search over policies could not finish)
rope = M.tightrope(300, n_actions=3)
learner = worst_case_learner(rope, M.expert_policy(rope), 0.01)
assert_shape(learner, (300, 2, 3), name="worst_case_learner on a 300-step tightrope")
assert_close(learner[:, :, 0], np.array([[0.99, 0.0]] * 300), name="the expert's action on the rope and fallen")
### BEGIN HIDDEN TESTS
for _seed, (_S, _A, _T) in [(601, (3, 3, 2)), (602, (3, 2, 3)), (603, (3, 3, 2))]:
    _rng = np.random.default_rng(_seed)
    _P = np.eye(_S)[_rng.integers(_S, size=(_S, _A))]  # deterministic dynamics: narrow supports
    if _seed == 602:
        _P = 0.5 * _P + 0.5 * np.eye(_S)[_rng.integers(_S, size=(_S, _A))]
    _mdp = M.TabularMDP(P=_P, p0=np.eye(_S)[0], horizon=_T, r=_rng.random((_S, _A)))
    _ex = M.expert_policy(_mdp)  # (T, S, A), time-indexed
    _eps = 0.15
    _sup = expert_support(_mdp, _ex)
    _l = worst_case_learner(_mdp, _ex, _eps)
    _c = M.imitation_cost(_ex)
    assert_probability_vectors(_l, name=f"hidden: rows (seed {_seed})")
    assert_close(_l[_sup] * _ex[_sup], (1 - _eps) * _ex[_sup],
                 name=f"hidden: 1 - eps on the expert's states (seed {_seed})")
    assert_close(brute_force_cost(_mdp, _l, _c), brute_force_worst_cost(_mdp, _ex, _eps), rtol=1e-10,
                 name=f"hidden: J of worst_case_learner vs the brute-force maximum (seed {_seed})")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_worst_case_learner_time_indexed_support", "points": 2}
# The expert walks right along a chain: at step t it is in state t, nowhere else. A learner that
# slips left at step 0 is in state 0 at step 1, where the expert never is AT THAT STEP: there it
# is unconstrained. The worst learner's error on the expert's distribution is eps at every step,
# and its cost reaches the bound eps T (T + 1) / 2 no more than the tightrope does.
chain = M.chain(4, horizon=3)
expert = np.zeros((3, 4, 2))
expert[..., 1] = 1.0  # always right, (T, S, A)
eps = 0.05
learner = worst_case_learner(chain, expert, eps)
assert_shape(learner, (3, 4, 2), name="worst_case_learner on the chain")
on_path = learner[np.arange(3), np.arange(3)]  # (T, A): the expert's state at each step
assert_close(on_path, [[eps, 1 - eps]] * 3, name="rows at the expert's state t at step t")
J = brute_force_cost(chain, learner, M.imitation_cost(expert))
assert J <= eps * 3 * 4 / 2 + 1e-12, f"J = {J:.6f} exceeds the bound eps T (T+1) / 2 = {eps * 6:.6f}"
assert J > eps * 3 + 1e-9, f"J = {J:.6f}: the worst learner must do worse off the expert's path than eps T"
assert_close(J, brute_force_worst_cost(chain, expert, eps), name="J of worst_case_learner vs the brute-force maximum")
### BEGIN HIDDEN TESTS
_chain = M.chain(4, horizon=3, slip=0.1)
_ex = np.zeros((3, 4, 2))
_ex[[0, 1, 2], :, [1, 1, 0]] = 1.0  # right, right, left
_sup = expert_support(_chain, _ex)
_l = worst_case_learner(_chain, _ex, 0.1)
_c = M.imitation_cost(_ex)
assert_close(brute_force_cost(_chain, _l, _c), brute_force_worst_cost(_chain, _ex, 0.1), rtol=1e-10,
             name="hidden: chain with slip, brute force")
_l0 = worst_case_learner(_chain, _ex, 0.0)
assert_close(_l0[_sup], _ex[_sup], name="hidden: eps = 0 is the expert on its states")
### END HIDDEN TESTS

# %% [markdown]
# ## 4. The tightrope in closed form
#
# On the tightrope (`M.tightrope`), consider a learner that slips with probability $\varepsilon$
# on the rope and errs with probability $\varepsilon_{\text{off}}$ once fallen, with a net that
# puts a fallen walker back on the rope with probability $r$ per step whatever it does
# (`M.tightrope(T, recovery=r)`). With $\varepsilon_{\text{off}} = 1$ and $r = 0$ it is part 3's
# worst learner; with $\varepsilon_{\text{off}} = \varepsilon$ it errs equally everywhere.
#
# **Derive** (in a markdown cell of your own, not graded) $J(\varepsilon, T; r, \varepsilon_{\text{off}})$,
# the expected number of mistakes in $T$ steps, in closed form:
#
# 1. Let $x_t$ = the probability of being on the rope at step $t$ ($x_0 = 1$). Write $x_{t+1}$ in
#    terms of $x_t$, and solve the recursion: find its fixed point $x_\infty$ and how fast
#    $x_t - x_\infty$ shrinks.
# 2. The expected cost at step $t$ is $\varepsilon x_t + \varepsilon_{\text{off}} (1 - x_t)$.
#    Sum it over $t = 0, \dots, T-1$ (a geometric series).
# 3. Check your formula: $T = 1$; $\varepsilon = 0$ and $r = 0$ (nothing ever happens: what must
#    $J$ be, and does your formula divide by zero there?); $\varepsilon_{\text{off}} = \varepsilon$;
#    the limit $\varepsilon T \to 0$ with $r = 0$, $\varepsilon_{\text{off}} = 1$ (compare with
#    $\varepsilon T(T+1)/2$); and $J / T$ as $T \to \infty$ for $r > 0$: linear, with which slope?
#
# Then **implement** it without any loop over $t$: the tests call it with horizons up to
# $10^{12}$ and a time limit. Return a Python float, without warnings for any valid input.

# %% nbgrader={"grade_id": "tightrope_cost", "solution": true}
def tightrope_cost(eps, horizon, *, recovery=0.0, eps_off=1.0):
    """Expected number of mistakes in `horizon` steps on the tightrope, in closed form.

    Args:
        eps: probability in [0, 1] that the learner slips (errs) on the rope.
        horizon: T >= 1 steps (an int, up to 10**12).
        recovery: probability in [0, 1] per step that a fallen walker is put back on the rope.
        eps_off: probability in [0, 1] that the learner errs while fallen.

    Returns:
        float: J = sum_{t<T} [eps x_t + eps_off (1 - x_t)], x_t = P(on the rope at step t), x_0 = 1,
        to a relative accuracy of 1e-7 at any horizon; computed in O(1) time (no loop over t),
        without warnings.
    """
    ### BEGIN SOLUTION
    rate = eps + recovery  # x_{t+1} - x_inf = (1 - rate) (x_t - x_inf)
    if rate == 0.0:  # never slips, never recovers: on the rope at every step, no mistake
        return 0.0
    x_inf = recovery / rate
    lam = 1.0 - rate
    geometric = (1.0 - lam**horizon) / rate  # sum_{t<T} lam^t
    return float(eps_off * horizon - (eps_off - eps) * (horizon * x_inf + (1.0 - x_inf) * geometric))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_tightrope_cost_small_cases", "points": 2}
# By hand: T = 1 costs eps (the walker starts on the rope). T = 2 without a net, erring for sure
# once fallen: eps at step 0, then eps (1 - eps) + 1 * eps at step 1: 3 eps - eps^2.
assert_scalar(tightrope_cost(0.1, 1), name="tightrope_cost(0.1, 1)")
assert_close(tightrope_cost(0.1, 1), 0.1, name="tightrope_cost(0.1, 1)")
assert_close(tightrope_cost(0.1, 2), 3 * 0.1 - 0.1**2, name="tightrope_cost(0.1, 2)")
# with a net (r = 0.5) and eps_off = 0.5, T = 3: x = 1, 0.9, 0.9 * 0.9 + 0.1 * 0.5
x = [1.0, 0.9, 0.9 * 0.9 + 0.1 * 0.5]
assert_close(tightrope_cost(0.1, 3, recovery=0.5, eps_off=0.5), sum(0.1 * xt + 0.5 * (1 - xt) for xt in x),
             name="tightrope_cost(0.1, 3, recovery=0.5, eps_off=0.5)")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(701)
for _ in range(30):
    _eps, _r, _eo = _rng.uniform(0, 1), _rng.choice([0.0, _rng.uniform(0, 1)]), _rng.uniform(0, 1)
    _T = int(_rng.integers(1, 300))
    _x, _J = 1.0, 0.0  # the oracle: the recursion, step by step
    for _t in range(_T):
        _J += _eps * _x + _eo * (1 - _x)
        _x = _x * (1 - _eps) + (1 - _x) * _r
    assert_close(tightrope_cost(_eps, _T, recovery=_r, eps_off=_eo), _J, rtol=1e-8, atol=1e-10,
                 name=f"hidden: eps={_eps:.3f}, T={_T}, recovery={_r:.3f}, eps_off={_eo:.3f}")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_tightrope_cost_monte_carlo", "points": 2}
# The tightrope MDP itself, 20 000 sampled episodes, within 4 standard errors.
rng = np.random.default_rng(3)
for eps, T, r, eps_off in [(0.02, 60, 0.0, 1.0), (0.05, 40, 0.3, 1.0), (0.1, 30, 0.2, 0.4)]:
    rope = M.tightrope(T, recovery=r)
    learner = np.array([[1 - eps, eps], [1 - eps_off, eps_off]])
    mean, se = sampled_cost(rope, learner, M.imitation_cost(M.expert_policy(rope)), 20_000, rng)
    got = tightrope_cost(eps, T, recovery=r, eps_off=eps_off)
    assert abs(got - mean) <= 4 * se, (
        f"tightrope_cost({eps}, {T}, recovery={r}, eps_off={eps_off}) = {got:.4f}, but sampled episodes "
        f"average {mean:.4f} +- {se:.4f}")
### BEGIN HIDDEN TESTS
for _eps, _T, _r, _eo in [(0.2, 500, 0.0, 1.0), (0.01, 300, 0.05, 0.7), (0.3, 100, 0.9, 1.0), (0.0, 50, 0.4, 1.0)]:
    _rope = M.tightrope(_T, recovery=_r)
    _learner = np.array([[1 - _eps, _eps], [1 - _eo, _eo]])
    _d = np.zeros((_T, 2))  # the oracle: exact propagation through the MDP's own matrices
    _d[0] = _rope.p0
    for _t in range(_T - 1):
        _d[_t + 1] = _d[_t] @ np.einsum("sa,sap->sp", _learner, _rope.P)
    _J = float((_d @ (_learner * M.imitation_cost(M.expert_policy(_rope))[0]).sum(-1)).sum())
    assert_close(tightrope_cost(_eps, _T, recovery=_r, eps_off=_eo), _J, rtol=1e-9, atol=1e-12,
                 name=f"hidden: exact propagation (eps={_eps}, T={_T}, recovery={_r}, eps_off={_eo})")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_tightrope_cost_limits", "points": 2}
# Edge cases, without warnings (warnings are errors here): nothing ever happens (eps = r = 0);
# certain slip; equal errors everywhere (eps T); and the bounds of the lecture without a net:
# the worst learner's cost is below eps T (T+1) / 2 and T, and close to eps T (T+1) / 2 when eps T is small.
with warnings.catch_warnings():
    warnings.simplefilter("error")
    assert_close(tightrope_cost(0.0, 100), 0.0, atol=1e-12, name="tightrope_cost(0, 100): never slips")
    assert_close(tightrope_cost(0.0, 100, recovery=0.3), 0.0, atol=1e-12, name="eps = 0 with a net")
    assert_close(tightrope_cost(1.0, 50), 50.0, name="tightrope_cost(1, 50): falls at once")
    assert_close(tightrope_cost(0.2, 70, recovery=0.4, eps_off=0.2), 0.2 * 70, name="eps_off = eps: eps T")
    for eps, T in [(1e-4, 10), (1e-3, 300), (0.05, 2000)]:
        J = tightrope_cost(eps, T)
        assert J <= min(T, eps * T * (T + 1) / 2) + 1e-9, f"tightrope_cost({eps}, {T}) = {J} above the bound"
        assert J >= 0.5 * min(T, eps * T * (T + 1) / 2), f"tightrope_cost({eps}, {T}) = {J} far below the bound"
    assert tightrope_cost(1e-4, 10) >= 0.99 * 1e-4 * 10 * 11 / 2
### BEGIN HIDDEN TESTS
with warnings.catch_warnings():
    warnings.simplefilter("error")
    assert_close(tightrope_cost(0.0, 1), 0.0, atol=1e-12, name="hidden: eps = 0, T = 1")
    assert_close(tightrope_cost(0.0, 7, recovery=1.0, eps_off=0.3), 0.0, atol=1e-12, name="hidden: eps = 0, r = 1")
    assert_close(tightrope_cost(0.7, 9, recovery=0.6, eps_off=0.7), 0.7 * 9, name="hidden: eps_off = eps, eps + r > 1")
    assert_close(tightrope_cost(1.0, 6, recovery=1.0), 6.0, name="hidden: eps = r = 1")
    assert_close(tightrope_cost(0.5, 4, recovery=0.5, eps_off=0.0), 0.5 * (1 + 0.5 + 0.5 + 0.5),
                 name="hidden: eps = r = 0.5, eps_off = 0")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_tightrope_cost_huge_horizon", "points": 2}
# Horizons up to 10**12 in O(1): 200 calls in well under a second, finite, 0 <= J <= T, and with a
# net the cost grows linearly for large T (equal increments from T to 2T and from 2T to 3T).
start = time.perf_counter()
for _ in range(50):
    for eps, r in [(1e-3, 0.0), (1e-3, 0.2), (0.3, 0.9), (1e-6, 1e-3)]:
        J = tightrope_cost(eps, 10**12, recovery=r)
elapsed = time.perf_counter() - start
assert elapsed < 1.0, f"200 calls with horizon 10**12 took {elapsed:.1f} s: use the closed form, no loop over t"
for eps, r in [(1e-3, 0.2), (0.3, 0.9)]:
    J1, J2, J3 = (tightrope_cost(eps, k * 10**12, recovery=r) for k in (1, 2, 3))
    assert_finite(np.array([J1, J2, J3]), name="tightrope_cost at T = 10**12")
    assert 0 <= J1 <= 10**12, J1
    assert_close(J3 - J2, J2 - J1, rtol=1e-6, name=f"linear growth for large T (eps={eps}, recovery={r})")
### BEGIN HIDDEN TESTS
def _chain_cost(eps, T, r, eo):  # the oracle: (x_t, 1 - x_t, J_t) by 3 x 3 matrix powers in 60-digit decimals
    import decimal
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        e, r, eo = decimal.Decimal(eps), decimal.Decimal(r), decimal.Decimal(eo)
        step = [[1 - e, e, e], [r, 1 - r, eo], [decimal.Decimal(0), decimal.Decimal(0), decimal.Decimal(1)]]

        def mul(x, y):
            return [[sum(x[i][k] * y[k][j] for k in range(3)) for j in range(3)] for i in range(3)]

        power = [[decimal.Decimal(int(i == j)) for j in range(3)] for i in range(3)]
        while T:  # repeated squaring: O(log T) products
            if T & 1:
                power = mul(power, step)
            step, T = mul(step, step), T >> 1
        return float(power[0][2])  # from "on the rope, J = 0": the J entry

for _eps, _r, _eo, _T in [(1e-3, 0.0, 1.0, 10**12), (1e-3, 0.2, 1.0, 10**12), (0.3, 0.9, 0.5, 10**11),
                          (1e-4, 0.0, 1.0, 5000), (0.01, 0.05, 0.8, 123_456_789)]:
    assert_close(tightrope_cost(_eps, _T, recovery=_r, eps_off=_eo), _chain_cost(_eps, _T, _r, _eo), rtol=1e-7,
                 name=f"hidden: eps={_eps}, recovery={_r}, eps_off={_eo}, T={_T}")
### END HIDDEN TESTS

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
    # !"{sys.executable}" -m il_course grade 03_compounding_errors.ipynb
