# %% [markdown]
# # Exercise 08: maximum-entropy inverse reinforcement learning
#
# Inverse RL asks which reward explains the demonstrations. Maximum-entropy IRL (Ziebart et al.,
# 2008; the causal form of Ziebart, Bagnell and Dey, 2010) answers with a model of the expert: it
# acts **soft-optimally** for a reward $r_\theta(s) = \theta^\top \phi(s)$ linear in state features,
# and $\theta$ is fitted by maximum likelihood. You implement the three pieces of that fit:
#
# 1. `soft_value_iteration(mdp, reward)`: the soft-optimal, time-indexed policy of a reward, by a
#    backward pass in log space that stays finite for rewards from -1000 to +1000;
# 2. `state_visitation(mdp, policy, p0=None)`: the expected state visitation, by a forward pass;
# 3. `maxent_gradient(mdp, theta, demo_states)`: the gradient of the demonstrations'
#    log-likelihood, which you derive first.
#
# **Conventions** (the lecture's, stated once and used everywhere):
#
# | name | shape | meaning |
# |---|---|---|
# | `mdp.P` | `(S, A, S)` | `P[s, a, s2]` $= P(s_2 \mid s, a)$ |
# | `mdp.p0` | `(S,)` | $p_0(s)$ |
# | `mdp.horizon` | int | $T$: a trajectory is $s_0, a_0, \dots, a_{T-1}, s_T$ |
# | `mdp.phi` | `(S, K)` | state features $\phi(s)$ |
# | `reward` | `(S,)` or `(S, A)` | $r(s)$ or $r(s, a)$, earned at $(s_t, a_t)$, $t = 0, \dots, T-1$; not at $s_T$ |
# | `Q`, `policy` | `(T, S, A)` | $Q_t(s, a)$, $\pi_t(a \mid s)$ for $t = 0, \dots, T-1$ |
# | `V` | `(T+1, S)` | $V_t(s)$ for $t = 0, \dots, T$, with $V_T = 0$ |
# | visitation `D` | `(T, S)` | $D_t(s) = p(s_t = s)$ for $t = 0, \dots, T-1$: every row sums to 1, all of `D` to $T$ |
# | `demo_states` | `(n, T+1)` int | the states of $n$ demonstrations |
#
# The return of a trajectory is $R(\xi) = \sum_{t=0}^{T-1} r(s_t, a_t)$, and its feature counts
# are $F(\xi) = \sum_{t=0}^{T-1} \phi(s_t)$, so that $R_\theta(\xi) = \theta^\top F(\xi)$. The
# visitation leaves out $s_T$ for the same reason: it earns no reward, so it has no feature count.
#
# Return numpy `float64` arrays. The autograder counts a test cell that prints a warning as failed,
# and some tests turn warnings into errors: compute without overflow, `log(0)` or `0 / 0`.
#
# Check your work: run every cell; a test cell that finishes without an error has passed. Some tests
# are hidden and run only when the notebook is graded, on other MDPs, rewards, horizons and seeds: solve the
# problem, not the examples. To grade the notebook as the autograder will, hidden tests included,
# save it and run `make check NB=work/08_maxent_irl.ipynb` (your copy; in the student edition `NB=exercises/08_maxent_irl/08_maxent_irl.ipynb`) in a terminal in the course
# folder, or use the cell at the very end (in JupyterLab's terminal plain `python` may not be the
# course's environment; those two always are).

# %% nbgrader={"grade_id": "setup", "locked": true}
import dataclasses
import math
import warnings

import numpy as np

import il_course  # noqa: F401  (binds the test helpers before any answer runs)
from il_course import mdp as M
from il_course.checks import assert_close, assert_dtype, assert_finite, assert_probability_vectors, assert_shape


def deterministic_trajectories(mdp):
    """Every trajectory of a deterministic MDP: from every state s0, every one of the A**T action
    sequences, states following from s_{t+1} = argmax P[s_t, a_t].

    Returns states (S * A**T, T+1) int and actions (S * A**T, T) int, grouped by start state.
    """
    assert np.all(mdp.P.max(axis=-1) == 1.0), "this MDP is not deterministic"
    step = mdp.P.argmax(axis=-1)  # (S, A): where each action leads
    _, sequences = M.enumerate_trajectories(1, mdp.n_actions, mdp.horizon)  # (A**T, T)
    actions = np.tile(sequences, (mdp.n_states, 1))
    states = np.empty((len(actions), mdp.horizon + 1), dtype=np.int64)
    states[:, 0] = np.repeat(np.arange(mdp.n_states), len(sequences))
    for t in range(mdp.horizon):
        states[:, t + 1] = step[states[:, t], actions[:, t]]
    return states, actions


def trajectory_probability(mdp, policy, states, actions, p0=None):
    """p(xi) = p0(s0) prod_t pi_t(a_t | s_t) P(s_{t+1} | s_t, a_t) of each trajectory (n,), by the
    product formula; policy (T, S, A)."""
    p0 = mdp.p0 if p0 is None else p0
    t = np.arange(mdp.horizon)
    s, s_next = states[:, :-1], states[:, 1:]
    return p0[states[:, 0]] * np.prod(policy[t, s, actions] * mdp.P[s, actions, s_next], axis=1)


def as_state_action(reward, mdp):
    """A reward (S,) or (S, A) as (S, A)."""
    reward = np.asarray(reward, dtype=float)
    return np.repeat(reward[:, None], mdp.n_actions, axis=1) if reward.ndim == 1 else reward


# Two tiny worlds to try your functions on. `grid` is deterministic (no slip): 7 states, 4 actions,
# horizon 3, features [goal, row, column]. `noisy` is a random 3-state, 2-action MDP, horizon 3.
grid = M.gridworld_from_map(["..#.",
                             "S..G"], horizon=3, features=["goal", "coords"])
noisy = M.random_mdp(3, 2, horizon=3, rng=np.random.default_rng(8))


# %% [markdown]
# ## 1. Soft value iteration
#
# The soft-optimal policy replaces the hard maximum of value iteration by a "soft maximum",
# $\log \sum \exp$. With $V_T = 0$ and, for $t = T-1, \dots, 0$,
#
# $$Q_t(s, a) = r(s, a) + \sum_{s'} P(s' \mid s, a)\, V_{t+1}(s'), \qquad
#   V_t(s) = \log \sum_a \exp Q_t(s, a), \qquad
#   \pi_t(a \mid s) = \exp\big(Q_t(s, a) - V_t(s)\big).$$
#
# **Derive first** (on paper, it is what the tests check):
#
# - *Deterministic dynamics* $s_{t+1} = f(s_t, a_t)$: show by induction on $t$ that
#   $\exp V_t(s_t) = \sum_{a_t, \dots, a_{T-1}} \exp \sum_{k=t}^{T-1} r(s_k, a_k)$, and that
#   $\prod_{t} \pi_t(a_t \mid s_t) = \exp\big(R(\xi) - V_0(s_0)\big)$. So this policy makes
#   $p(\xi \mid s_0) \propto \exp R(\xi)$, the maximum-entropy distribution over trajectories,
#   with normaliser $Z(s_0) = e^{V_0(s_0)}$.
# - *Stochastic dynamics*: show that this $\pi$ maximises the return plus the (causal) entropy,
#   $J(\pi) = \mathbb{E}_\pi\big[\sum_{t=0}^{T-1} r(s_t, a_t) - \log \pi_t(a_t \mid s_t)\big]$,
#   and that the maximum is $\sum_s p_0(s) V_0(s)$. (Per state and step, $\max_q \sum_a q_a (Q_a -
#   \log q_a) = \log \sum_a e^{Q_a}$, reached at $q = \mathrm{softmax}(Q)$.) Here the expectation
#   over $s'$ stays *outside* the log; putting it inside, $\log \sum_{s'} P e^{V}$, gives a policy
#   that bets on lucky transitions (the lecture measures how much).
#
# **Stable in log space.** `np.exp(Q)` overflows for $Q > 709$, and rewards of $\pm 1000$ make
# $Q_t$ as large as $1000\,T$. Use $\log \sum_a e^{Q_a} = m + \log \sum_a e^{Q_a - m}$ with
# $m = \max_a Q_a$ (then every exponent is $\le 0$). The tests use rewards anywhere in
# $[-1000, 1000]$ and turn warnings into errors.

# %% nbgrader={"grade_id": "soft_value_iteration", "solution": true}
def soft_value_iteration(mdp, reward):
    """Soft (maximum-entropy) value iteration over the finite horizon T = mdp.horizon.

    Args:
        mdp: TabularMDP with P (S, A, S).
        reward: (S,) state reward r(s) or (S, A) reward r(s, a), earned at t = 0 .. T-1.

    Returns:
        Q: (T, S, A) float64, Q[t, s, a] = r(s, a) + sum_s' P(s' | s, a) V[t + 1, s'].
        V: (T + 1, S) float64, V[t, s] = log sum_a exp Q[t, s, a], and V[T] = 0.
        policy: (T, S, A) float64, policy[t, s, a] = exp(Q[t, s, a] - V[t, s]); rows sum to 1.
        All finite, without warnings, for rewards in [-1000, 1000].
    """
    ### BEGIN SOLUTION
    S, A, T = mdp.n_states, mdp.n_actions, mdp.horizon
    r = np.asarray(reward, dtype=np.float64)
    if r.shape == (S,):
        r = np.repeat(r[:, None], A, axis=1)
    Q = np.empty((T, S, A))
    V = np.zeros((T + 1, S))
    for t in range(T - 1, -1, -1):
        Q[t] = r + mdp.P @ V[t + 1]  # (S, A, S) @ (S,) -> (S, A)
        m = Q[t].max(axis=1)
        V[t] = m + np.log(np.exp(Q[t] - m[:, None]).sum(axis=1))
    policy = np.exp(Q - V[:-1, :, None])
    return Q, V, policy
    ### END SOLUTION


# %%
# Try it: the soft values of the tiny grid at t = 0 for a reward that grows to the right.
Q, V, policy = soft_value_iteration(grid, grid.phi @ np.array([2.0, -1.0, 0.5]))
print("V_0 =", np.round(V[0], 3))
print("pi_0(. | start) =", np.round(policy[0, grid.grid.state(1, 0)], 3), "(up, right, down, left)")

# %% nbgrader={"grade": true, "grade_id": "test_soft_value_iteration_shapes_and_recursion", "points": 2}
# Shapes, float64, V_T = 0, policy rows sum to 1; a state reward (S,) is the (S, A) reward with
# equal columns; V[t] is the value with T - t steps to go; the recursion holds.
rng = np.random.default_rng(0)
mdp = M.random_mdp(4, 3, horizon=5, rng=rng)
r_s = rng.normal(size=4)
Q, V, policy = soft_value_iteration(mdp, r_s)
for x, shape, name in ((Q, (5, 4, 3), "Q (T, S, A)"), (V, (6, 4), "V (T+1, S)"),
                       (policy, (5, 4, 3), "policy (T, S, A)")):
    assert_shape(x, shape, name=name)
    assert_dtype(x, "float64", name=name)
assert_close(V[5], 0.0, name="V[T]: nothing is earned after the last action")
assert_probability_vectors(policy, name="policy rows pi_t(. | s)")
Q2, V2, policy2 = soft_value_iteration(mdp, np.repeat(r_s[:, None], 3, axis=1))
assert_close(V2, V, rtol=1e-12, name="V for the (S, A) form of the same reward")
assert_close(policy2, policy, rtol=1e-12, name="policy for the (S, A) form of the same reward")
_, V_short, _ = soft_value_iteration(dataclasses.replace(mdp, horizon=2), r_s)
assert_close(V_short, V[3:], rtol=1e-12, name="V of horizon 2 vs V[3:] of horizon 5 (2 steps to go)")
assert_close(Q, as_state_action(r_s, mdp)[None] + np.einsum("sap,tp->tsa", mdp.P, V[1:]), rtol=1e-12,
             name="Q[t] = r + P V[t+1]")
assert_close(V[:5], np.logaddexp.reduce(Q, axis=2), rtol=1e-12, name="V[t] = log sum_a exp Q[t]")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(1001)
_mdp = M.random_mdp(6, 2, horizon=7, rng=_rng, zero_fraction=0.5)
_r = _rng.normal(size=(6, 2)) * 3
_Q, _V, _pi = soft_value_iteration(_mdp, _r)
assert_shape(_Q, (7, 6, 2), name="hidden: Q")
assert_shape(_V, (8, 6), name="hidden: V")
assert_probability_vectors(_pi, name="hidden: policy rows")
assert_close(_V[7], 0.0, name="hidden: V[T]")
assert_close(_Q, _r[None] + np.einsum("sap,tp->tsa", _mdp.P, _V[1:]), rtol=1e-12, name="hidden: Q recursion")
assert_close(_V[:7], np.logaddexp.reduce(_Q, axis=2), rtol=1e-12, name="hidden: V = logsumexp Q")
assert_close(_pi, np.exp(_Q - _V[:7, :, None]), rtol=1e-12, atol=1e-15, name="hidden: policy = exp(Q - V)")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_soft_value_iteration_deterministic_enumeration", "points": 3}
# Deterministic dynamics: V_0(s0) = log sum over every action sequence from s0 of exp R(xi), and
# the policy gives each trajectory the probability exp(R(xi)) / Z(s0). Every trajectory of the
# tiny grid is enumerated: 7 start states x 4^3 action sequences.
theta = np.array([2.0, -1.0, 0.5])
r = grid.phi @ theta  # (S,): a state reward
Q, V, policy = soft_value_iteration(grid, r)
states, actions = deterministic_trajectories(grid)
R = r[states[:, :-1]].sum(axis=1)  # rewards at t = 0 .. T-1; s_T earns nothing
log_Z = np.array([np.logaddexp.reduce(R[states[:, 0] == s0]) for s0 in range(grid.n_states)])
assert_close(V[0], log_Z, rtol=1e-10, name="V_0(s0) vs log sum_xi exp R(xi) over the trajectories from s0")
p_policy = np.prod(policy[np.arange(3), states[:, :-1], actions], axis=1)  # prod_t pi_t(a_t | s_t)
assert_close(p_policy, np.exp(R - log_Z[states[:, 0]]), rtol=1e-9, atol=1e-15,
             name="prod_t pi_t(a_t | s_t) vs exp(R(xi)) / Z(s0) (a time-indexed policy: pi_t depends on t)")
### BEGIN HIDDEN TESTS
_chain = M.chain(4, horizon=5)
_r = np.random.default_rng(1002).normal(size=(4, 2)) * 4  # a state-action reward
_Q, _V, _pi = soft_value_iteration(_chain, _r)
_s, _a = deterministic_trajectories(_chain)
_R = _r[_s[:, :-1], _a].sum(axis=1)
_logZ = np.array([np.logaddexp.reduce(_R[_s[:, 0] == s0]) for s0 in range(4)])
assert_close(_V[0], _logZ, rtol=1e-10, name="hidden: chain, V_0 = log Z")
assert_close(np.prod(_pi[np.arange(5), _s[:, :-1], _a], axis=1), np.exp(_R - _logZ[_s[:, 0]]), rtol=1e-9,
             atol=1e-15, name="hidden: chain, p(xi | s0) = exp(R) / Z")
_g = M.gridworld_from_map(["S.#", "..G"], horizon=4, features="coords")
_r = _g.phi @ np.array([-3.0, 1.5])
_Q, _V, _pi = soft_value_iteration(_g, _r)
_s, _a = deterministic_trajectories(_g)
_R = _r[_s[:, :-1]].sum(axis=1)
_logZ = np.array([np.logaddexp.reduce(_R[_s[:, 0] == s0]) for s0 in range(_g.n_states)])
assert_close(_V[0], _logZ, rtol=1e-10, name="hidden: grid, horizon 4, V_0 = log Z")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_soft_value_iteration_maximises_entropy_regularised_return", "points": 2}
# Stochastic dynamics: the policy maximises J(pi) = E[sum_t r(s_t, a_t) - log pi_t(a_t | s_t)],
# and the maximum is p0 . V_0. J is computed exactly by enumerating all 3^4 * 2^3 = 648 sequences.
rng = np.random.default_rng(2)
r = rng.normal(size=(3, 2))
states, actions = M.enumerate_trajectories(3, 2, 3)


def entropy_regularised_return(mdp, reward, policy, p0=None):
    """J(pi) by enumeration: sum over every sequence of p(xi) [R(xi) - sum_t log pi_t(a_t | s_t)]."""
    p = trajectory_probability(mdp, policy, states, actions, p0)
    t = np.arange(mdp.horizon)
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = reward[states[:, :-1], actions].sum(axis=1) - np.log(policy[t, states[:, :-1], actions]).sum(axis=1)
        return float(np.sum(np.where(p > 0, p * gain, 0.0)))


Q, V, policy = soft_value_iteration(noisy, r)
best = entropy_regularised_return(noisy, r, policy)
assert_close(best, noisy.p0 @ V[0], rtol=1e-9, name="J(your policy) vs p0 . V_0 (the soft value is what it earns)")
for i in range(100):
    w = rng.uniform(0.01, 1.0)
    other = (1 - w) * policy + w * rng.dirichlet(np.ones(2), size=(3, 3))
    assert entropy_regularised_return(noisy, r, other) <= best + 1e-12, (
        f"perturbation {i} (weight {w:.2f}) earns more return + entropy than your policy: it is not soft-optimal. "
        f"Is the expectation over s' outside the log?")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(1003)
_mdp = M.random_mdp(3, 2, horizon=3, rng=_rng, zero_fraction=0.3)
_r = _rng.normal(size=3) * 2
_Q, _V, _pi = soft_value_iteration(_mdp, _r)
_r_sa = as_state_action(_r, _mdp)
for _s0 in range(3):  # the soft value of every start state
    _e = np.eye(3)[_s0]
    assert_close(entropy_regularised_return(_mdp, _r_sa, _pi, _e), _V[0, _s0], rtol=1e-9,
                 name=f"hidden: J from state {_s0} vs V_0")
_best = entropy_regularised_return(_mdp, _r_sa, _pi)
for _i in range(60):
    _noise = _rng.dirichlet(np.ones(2), size=(3, 3))
    _other = _noise if _i % 2 else 0.95 * _pi + 0.05 * _noise
    assert entropy_regularised_return(_mdp, _r_sa, _other) <= _best + 1e-12, "hidden: a policy beats the soft one"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_soft_value_iteration_extreme_rewards", "points": 2}
# Rewards of +-1000: finite, no warnings (warnings are errors here), still exact.
rng = np.random.default_rng(3)
mdp = M.random_mdp(5, 3, horizon=6, rng=rng)
with warnings.catch_warnings():
    warnings.simplefilter("error")  # a RuntimeWarning (overflow in exp, log(0)) fails this test
    for c in (1000.0, -1000.0):
        # a constant reward: every action is as good as any other, V_t = (T - t)(c + log A) exactly
        Q, V, policy = soft_value_iteration(mdp, np.full(5, c))
        for x, name in ((Q, "Q"), (V, "V"), (policy, "policy")):
            assert_finite(x, name=f"{name} for a constant reward {c:+g}")
        assert_close(V, np.repeat((6 - np.arange(7.0))[:, None] * (c + math.log(3)), 5, axis=1), rtol=1e-12,
                     name=f"V for a constant reward {c:+g}")
        assert_close(policy, 1 / 3, rtol=1e-12, name=f"policy for a constant reward {c:+g} (uniform)")
    # rewards anywhere in [-1000, 1000] on the deterministic grid: V_0 = log Z, by enumeration
    r = rng.uniform(-1000, 1000, size=(grid.n_states, 4))
    Q, V, policy = soft_value_iteration(grid, r)
assert_finite(V, name="V for rewards in [-1000, 1000]")
assert_probability_vectors(policy, name="policy rows for rewards in [-1000, 1000]")
states, actions = deterministic_trajectories(grid)
R = r[states[:, :-1], actions].sum(axis=1)
log_Z = np.array([np.logaddexp.reduce(R[states[:, 0] == s0]) for s0 in range(grid.n_states)])
assert_close(V[0], log_Z, rtol=1e-12, name="V_0 vs log Z for rewards in [-1000, 1000]")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(1004)
_mdp = M.random_mdp(4, 4, horizon=9, rng=_rng, zero_fraction=0.4)
with warnings.catch_warnings():
    warnings.simplefilter("error")
    _r = _rng.choice([-1000.0, 1000.0], size=(4, 4))
    _Q, _V, _pi = soft_value_iteration(_mdp, _r)
    _Q2, _V2, _pi2 = soft_value_iteration(_mdp, _rng.uniform(-1000, 1000, size=4))
for _x in (_Q, _V, _pi, _Q2, _V2, _pi2):
    assert_finite(_x, name="hidden: extreme rewards, finite")
assert_probability_vectors(_pi, name="hidden: extreme rewards, policy rows")
assert_probability_vectors(_pi2, name="hidden: extreme state rewards, policy rows")
assert_close(_V[:9], np.logaddexp.reduce(_Q, axis=2), rtol=1e-12, name="hidden: extreme rewards, V = logsumexp Q")
assert_close(_Q, _r[None] + np.einsum("sap,tp->tsa", _mdp.P, _V[1:]), rtol=1e-12, name="hidden: extreme, Q recursion")
_chain = M.chain(3, horizon=6)
with warnings.catch_warnings():
    warnings.simplefilter("error")
    _Q, _V, _pi = soft_value_iteration(_chain, np.array([-1000.0, 0.0, 1000.0]))
_s, _a = deterministic_trajectories(_chain)
_R = np.array([-1000.0, 0.0, 1000.0])[_s[:, :-1]].sum(axis=1)
assert_close(_V[0], [np.logaddexp.reduce(_R[_s[:, 0] == s0]) for s0 in range(3)], rtol=1e-12,
             name="hidden: chain with rewards -1000, 0, 1000")
### END HIDDEN TESTS

# %% [markdown]
# ## 2. The expected state visitation
#
# A forward pass pushes the start distribution through the policy and the dynamics:
#
# $$D_0 = p_0, \qquad D_{t+1}(s') = \sum_{s, a} D_t(s)\, \pi_t(a \mid s)\, P(s' \mid s, a),
#   \qquad t = 0, \dots, T-2.$$
#
# Return $D_0, \dots, D_{T-1}$, shape `(T, S)`: the states at which rewards are earned. Each row
# is a distribution (sums to 1); all of `D` sums to $T$. Accept a stationary `(S, A)` policy
# (the same $\pi$ at every step) or a time-indexed `(T, S, A)` one, and a start distribution `p0`
# that replaces `mdp.p0` when given. Hint: `np.einsum("s,sa,sap->p", D_t, pi_t, mdp.P)` is one
# step.

# %% nbgrader={"grade_id": "state_visitation", "solution": true}
def state_visitation(mdp, policy, p0=None):
    """Expected state visitation D[t, s] = p(s_t = s) for t = 0 .. T-1 (s_T is not included).

    Args:
        mdp: TabularMDP with P (S, A, S), p0 (S,), horizon T.
        policy: (S, A) stationary or (T, S, A) time-indexed; rows sum to 1.
        p0: (S,) start distribution; None means mdp.p0.

    Returns:
        (T, S) float64; D[0] = p0, each row sums to 1, the whole array sums to T.
    """
    ### BEGIN SOLUTION
    S, T = mdp.n_states, mdp.horizon
    policy = np.asarray(policy, dtype=np.float64)
    pi = policy if policy.ndim == 3 else np.broadcast_to(policy, (T,) + policy.shape)
    D = np.empty((T, S))
    D[0] = mdp.p0 if p0 is None else p0
    for t in range(T - 1):
        D[t + 1] = np.einsum("s,sa,sap->p", D[t], pi[t], mdp.P)
    return D
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_state_visitation_invariants", "points": 2}
# Shape (T, S), float64, D[0] = p0, rows sum to 1, total T; a stationary policy is the same
# policy at every step; p0= replaces mdp.p0, and D is linear in it.
rng = np.random.default_rng(4)
mdp = M.random_mdp(5, 3, horizon=6, rng=rng)
pi_t = M.random_policy(mdp, rng=rng, time_indexed=True)
D = state_visitation(mdp, pi_t)
assert_shape(D, (6, 5), name="visitation (T, S): s_0 .. s_{T-1}, not s_T")
assert_dtype(D, "float64", name="visitation")
assert_close(D[0], mdp.p0, name="D[0] = p0")
assert_probability_vectors(D, name="each row D[t] is the distribution of s_t")
assert_close(D.sum(), 6.0, rtol=1e-12, name="D sums to T")
pi_s = M.random_policy(mdp, rng=rng)
assert_close(state_visitation(mdp, pi_s), state_visitation(mdp, np.broadcast_to(pi_s, (6, 5, 3)).copy()),
             rtol=1e-12, name="a stationary (S, A) policy = the same policy at every step")
start = np.array([0.0, 0.0, 1.0, 0.0, 0.0])
D2 = state_visitation(mdp, pi_t, p0=start)
assert_close(D2[0], start, name="D[0] with p0= given")
mix = 0.3 * state_visitation(mdp, pi_t, p0=np.eye(5)[1]) + 0.7 * D2
assert_close(state_visitation(mdp, pi_t, p0=0.3 * np.eye(5)[1] + 0.7 * start), mix, rtol=1e-12,
             name="visitation is linear in p0")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(2001)
_mdp = M.random_mdp(7, 2, horizon=4, rng=_rng, zero_fraction=0.5)
_pi = M.random_policy(_mdp, rng=_rng, zero_fraction=0.3)
_D = state_visitation(_mdp, _pi)
assert_shape(_D, (4, 7), name="hidden: visitation shape")
assert_probability_vectors(_D, name="hidden: rows")
assert_close(_D[0], _mdp.p0, name="hidden: D[0]")
_p0 = _rng.dirichlet(np.ones(7))
assert_close(state_visitation(_mdp, _pi, p0=_p0)[0], _p0, name="hidden: D[0] with p0=")
_one = M.random_mdp(3, 2, horizon=1, rng=_rng)
assert_shape(state_visitation(_one, M.uniform_policy(_one)), (1, 3), name="hidden: horizon 1")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_state_visitation_enumeration", "points": 2}
# Against brute force: D_t(s) = sum over every sequence xi of p(xi) [s_t = s], for a time-indexed
# policy on a stochastic MDP (648 sequences).
rng = np.random.default_rng(5)
pi_t = M.random_policy(noisy, rng=rng, time_indexed=True)
states, actions = M.enumerate_trajectories(3, 2, 3)
p = trajectory_probability(noisy, pi_t, states, actions)
expected = np.stack([np.bincount(states[:, t], weights=p, minlength=3) for t in range(3)])  # (T, S)
assert_close(state_visitation(noisy, pi_t), expected, rtol=1e-10, atol=1e-14,
             name="visitation vs enumeration (pi_t changes with t: use pi[t] at step t)")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(2002)
_mdp = M.random_mdp(2, 3, horizon=4, rng=_rng, zero_fraction=0.3)
_pi = M.random_policy(_mdp, rng=_rng, time_indexed=True)
_s, _a = M.enumerate_trajectories(2, 3, 4)
_p0 = np.array([0.8, 0.2])
_p = trajectory_probability(_mdp, _pi, _s, _a, _p0)
assert_close(state_visitation(_mdp, _pi, p0=_p0), np.stack([np.bincount(_s[:, t], _p, minlength=2) for t in range(4)]),
             rtol=1e-10, atol=1e-14, name="hidden: enumeration, other MDP, p0=")
_pis = M.random_policy(_mdp, rng=_rng)
_p = trajectory_probability(_mdp, np.broadcast_to(_pis, (4, 2, 3)), _s, _a)
assert_close(state_visitation(_mdp, _pis), np.stack([np.bincount(_s[:, t], _p, minlength=2) for t in range(4)]),
             rtol=1e-10, atol=1e-14, name="hidden: enumeration, stationary policy")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_state_visitation_closed_form", "points": 1}
# A chain without slip, starting in state 0, always moving right: s_t = min(t, S - 1).
chain = M.chain(4, horizon=6)
right = np.tile([0.0, 1.0], (4, 1))  # (S, A): always RIGHT
assert_close(state_visitation(chain, right), np.eye(4)[[0, 1, 2, 3, 3, 3]], name="always right on a 4-state chain")
### BEGIN HIDDEN TESTS
_left_then_right = np.zeros((6, 4, 2))
_left_then_right[:3, :, 0] = 1.0
_left_then_right[3:, :, 1] = 1.0
assert_close(state_visitation(chain, _left_then_right, p0=np.eye(4)[2]), np.eye(4)[[2, 1, 0, 0, 1, 2]],
             name="hidden: left 3 times, then right, from state 2")
### END HIDDEN TESTS

# %% [markdown]
# ## 3. The gradient of the demonstrations' log-likelihood
#
# The reward is linear in the features, $r_\theta(s) = \theta^\top \phi(s)$ (`mdp.phi @ theta`),
# earned at $t = 0, \dots, T-1$, so $R_\theta(\xi) = \theta^\top F(\xi)$.
#
# **Derive first.** With deterministic dynamics part 1 gives
# $\log p_\theta(\xi) = \log p_0(s_0) + \theta^\top F(\xi) - V^\theta_0(s_0)$. Show that
# $\nabla_\theta V^\theta_0(s_0) = \mathbb{E}_{p_\theta}[F(\xi) \mid s_0] = \sum_t \sum_s D_t(s \mid s_0)\,\phi(s)$,
# the expected feature counts of the soft-optimal policy from $s_0$. Hence the gradient of the
# mean log-likelihood of $n$ demonstrations is
#
# $$g(\theta) = \frac1n \sum_{i=1}^n F(\xi_i) \;-\; \sum_{t=0}^{T-1} \sum_s D_t(s)\, \phi(s),$$
#
# expert feature counts minus those of the **soft-optimal policy of the current reward** $r_\theta$,
# where $D$ starts from the **demonstrations' own start distribution**
# $\hat p_0(s) = \frac1n \#\{i : s^i_0 = s\}$. (Why not `mdp.p0`? Which term of
# $\log p_\theta(\xi_i)$ brings $s^i_0$ in?)
#
# With stochastic dynamics implement the same formula. It is then the gradient of
# $L(\theta) = \frac1n \sum_i \big[\theta^\top F(\xi_i) - V^\theta_0(s^i_0)\big]$, the maximum
# causal entropy objective; $\log \prod_t \pi^\theta_t(a^i_t \mid s^i_t)$ differs from it by terms
# $\mathbb{E}[V_{t+1} \mid s_t, a_t] - V_{t+1}(s_{t+1})$ that average to zero under the true
# dynamics, so $g$ is an unbiased estimate of the gradient of the expected log-likelihood.
#
# Requirements: the mean over demonstrations (not the sum); $s_T$ has no feature count; finite and
# silent for rewards up to $\pm 1000$. Use your two functions above.

# %% nbgrader={"grade_id": "maxent_gradient", "solution": true}
def maxent_gradient(mdp, theta, demo_states):
    """Gradient of the MaxEnt IRL log-likelihood of the demonstrations, for r(s) = phi(s) . theta.

    Args:
        mdp: TabularMDP with P (S, A, S), horizon T and features phi (S, K).
        theta: (K,) reward weights.
        demo_states: (n, T+1) int, the states of n demonstrations (s_0 .. s_T).

    Returns:
        (K,) float64: mean over demonstrations of sum_{t<T} phi(s_t), minus the expected feature
        counts sum_t sum_s D_t(s) phi(s) of the soft-optimal policy for r, with D started from
        the demonstrations' start distribution.
    """
    ### BEGIN SOLUTION
    demo_states = np.atleast_2d(demo_states)
    T, phi = mdp.horizon, mdp.phi
    expert_counts = phi[demo_states[:, :T]].sum(axis=1).mean(axis=0)  # (K,): s_0 .. s_{T-1}
    start = np.bincount(demo_states[:, 0], minlength=mdp.n_states) / len(demo_states)
    _, _, policy = soft_value_iteration(mdp, phi @ np.asarray(theta, dtype=np.float64))
    D = state_visitation(mdp, policy, p0=start)
    return expert_counts - D.sum(axis=0) @ phi
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_maxent_gradient_finite_differences", "points": 3}
# Deterministic grid: central finite differences of the mean log-likelihood of 12 demonstrations,
# computed by enumeration (log p(xi) = log p0(s0) + R(xi) - log Z(s0), no soft VI needed). The
# demonstrations start in several states, unlike grid.p0 (which starts in "S" only).
rng = np.random.default_rng(6)
starts = np.zeros(grid.n_states)
starts[[grid.grid.state(1, 0), grid.grid.state(0, 0), grid.grid.state(0, 1)]] = [0.5, 0.25, 0.25]
demo_states, _ = M.sample_trajectories(dataclasses.replace(grid, p0=starts), M.uniform_policy(grid), 12, rng)
all_states, _ = deterministic_trajectories(grid)


def mean_log_likelihood(theta):
    """(1/n) sum_i [R(xi_i) - log Z(s0_i)] by enumeration (log p0(s0_i) does not depend on theta)."""
    r = grid.phi @ theta
    R_all = r[all_states[:, :-1]].sum(axis=1)
    log_Z = np.array([np.logaddexp.reduce(R_all[all_states[:, 0] == s0]) for s0 in range(grid.n_states)])
    return float(np.mean(r[demo_states[:, :-1]].sum(axis=1) - log_Z[demo_states[:, 0]]))


for theta in (np.array([0.0, 0.0, 0.0]), np.array([2.0, -1.0, 0.5])):
    g = maxent_gradient(grid, theta, demo_states)
    assert_shape(g, (3,), name="gradient (K,)")
    assert_dtype(g, "float64", name="gradient")
    h = 1e-5
    fd = np.array([(mean_log_likelihood(theta + h * e) - mean_log_likelihood(theta - h * e)) / (2 * h)
                   for e in np.eye(3)])
    assert_close(g, fd, rtol=1e-6, atol=1e-7,
                 name=f"gradient vs finite differences of the mean log-likelihood at theta={theta.tolist()} "
                      f"(mean, not sum; D from the demonstrations' starts; s_T not counted)")
### BEGIN HIDDEN TESTS
_g = M.gridworld_from_map(["S..", ".#G"], horizon=4, features=["goal", "coords", "wall_adjacent"])
_rng = np.random.default_rng(3001)
_st = np.zeros(_g.n_states)
_st[:3] = [0.2, 0.5, 0.3]
_ds, _ = M.sample_trajectories(dataclasses.replace(_g, p0=_st), M.uniform_policy(_g), 9, _rng)
_all, _ = deterministic_trajectories(_g)


def _mll(theta):
    _r = _g.phi @ theta
    _R = _r[_all[:, :-1]].sum(axis=1)
    _lz = np.array([np.logaddexp.reduce(_R[_all[:, 0] == s0]) for s0 in range(_g.n_states)])
    return float(np.mean(_r[_ds[:, :-1]].sum(axis=1) - _lz[_ds[:, 0]]))


for _theta in (np.array([1.0, -2.0, 0.5, 0.3]), np.array([-0.5, 0.0, 3.0, -1.0])):
    _fd = np.array([(_mll(_theta + 1e-5 * e) - _mll(_theta - 1e-5 * e)) / 2e-5 for e in np.eye(4)])
    assert_close(maxent_gradient(_g, _theta, _ds), _fd, rtol=1e-6, atol=1e-7, name="hidden: finite differences")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_maxent_gradient_feature_counts", "points": 2}
# The same gradient in closed form, by enumeration: expert counts minus sum over start states of
# p_hat(s0) E[F | s0] under p(xi | s0) = exp(R) / Z. With one-hot features (one per state, so the
# features of every state sum to 1) the gradient's entries sum to T - T = 0: a constant added to
# the reward changes nothing, and the gradient is orthogonal to that direction.
theta = np.array([1.0, 0.5, -0.5])
r = grid.phi @ theta
R_all = r[all_states[:, :-1]].sum(axis=1)
F_all = grid.phi[all_states[:, :-1]].sum(axis=1)  # (N, K)
expected_F = np.zeros((grid.n_states, 3))
for s0 in range(grid.n_states):
    mine = all_states[:, 0] == s0
    w = np.exp(R_all[mine] - np.logaddexp.reduce(R_all[mine]))
    expected_F[s0] = w @ F_all[mine]
p_hat = np.bincount(demo_states[:, 0], minlength=grid.n_states) / len(demo_states)
truth = grid.phi[demo_states[:, :-1]].sum(axis=1).mean(axis=0) - p_hat @ expected_F
assert_close(maxent_gradient(grid, theta, demo_states), truth, rtol=1e-9, atol=1e-12,
             name="gradient vs expert counts - expected counts (by enumeration, from the demonstrations' starts)")
onehot = dataclasses.replace(grid, phi=np.eye(grid.n_states))
g = maxent_gradient(onehot, rng.normal(size=grid.n_states), demo_states)
assert_shape(g, (grid.n_states,), name="gradient with one-hot features (K = S)")
assert_close(g.sum(), 0.0, atol=1e-12, name="sum of the gradient with one-hot features (T - T)")
### BEGIN HIDDEN TESTS
_theta = np.array([-1.0, 2.0, 1.0])
_r = grid.phi @ _theta
_R = _r[all_states[:, :-1]].sum(axis=1)
_EF = np.zeros((grid.n_states, 3))
for _s0 in range(grid.n_states):
    _m = all_states[:, 0] == _s0
    _EF[_s0] = np.exp(_R[_m] - np.logaddexp.reduce(_R[_m])) @ F_all[_m]
_one = demo_states[:1]  # a single demonstration, (1, T+1)
assert_close(maxent_gradient(grid, _theta, _one), grid.phi[_one[0, :-1]].sum(axis=0) - _EF[_one[0, 0]], rtol=1e-9,
             atol=1e-12, name="hidden: one demonstration")
assert_close(maxent_gradient(grid, _theta, demo_states),
             grid.phi[demo_states[:, :-1]].sum(axis=1).mean(axis=0) - p_hat @ _EF, rtol=1e-9, atol=1e-12,
             name="hidden: closed form at another theta")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_maxent_gradient_stochastic", "points": 2}
# A stochastic MDP (4 states, 2 actions, 3 features, horizon 4). (a) Demonstrations sampled from
# the soft-optimal policy of theta0 itself match its feature counts: the gradient at theta0 is 0
# up to sampling noise (tolerance 5 standard errors). (b) It is the gradient of
# L(theta) = mean_i [R(xi_i) - V_0(s0_i)], finite differences with your soft_value_iteration.
rng = np.random.default_rng(7)
mdp = dataclasses.replace(M.random_mdp(4, 2, horizon=4, rng=rng), phi=rng.normal(size=(4, 3)))
theta0 = np.array([0.5, -1.0, 0.3])
_, _, policy0 = soft_value_iteration(mdp, mdp.phi @ theta0)
n = 20_000
demos, _ = M.sample_trajectories(mdp, policy0, n, rng)
g = maxent_gradient(mdp, theta0, demos)
F = mdp.phi[demos[:, :-1]].sum(axis=1)  # (n, K) feature counts of each demonstration
tolerance = 5 * F.std(axis=0) / math.sqrt(n)
assert np.all(np.abs(g) <= tolerance), (
    f"at the demonstrator's own theta the gradient should vanish up to noise, got {np.round(g, 4).tolist()} "
    f"(tolerance {np.round(tolerance, 4).tolist()})")


def objective(theta, states):
    _, V, _ = soft_value_iteration(mdp, mdp.phi @ theta)
    return float(np.mean((mdp.phi[states[:, :-1]] @ theta).sum(axis=1) - V[0][states[:, 0]]))


few = demos[:25]
theta = np.array([-1.0, 0.8, 2.0])
fd = np.array([(objective(theta + 1e-5 * e, few) - objective(theta - 1e-5 * e, few)) / 2e-5 for e in np.eye(3)])
assert_close(maxent_gradient(mdp, theta, few), fd, rtol=1e-6, atol=1e-7,
             name="gradient vs finite differences of mean_i [R(xi_i) - V_0(s0_i)] (stochastic dynamics)")
### BEGIN HIDDEN TESTS
def _soft_vi_oracle(mdp, r_s):
    """Soft value iteration in plain Python: V (T+1, S) and the policy (T, S, A)."""
    S, A, T = mdp.n_states, mdp.n_actions, mdp.horizon
    V = [[0.0] * S for _ in range(T + 1)]
    pi = np.zeros((T, S, A))
    for t in range(T - 1, -1, -1):
        for s in range(S):
            q = [r_s[s] + sum(mdp.P[s, a, s2] * V[t + 1][s2] for s2 in range(S)) for a in range(A)]
            m = max(q)
            V[t][s] = m + math.log(sum(math.exp(x - m) for x in q))
            pi[t, s] = [math.exp(x - V[t][s]) for x in q]
    return np.array(V), pi


_rng = np.random.default_rng(3002)
_mdp = dataclasses.replace(M.random_mdp(5, 3, horizon=3, rng=_rng), phi=_rng.normal(size=(5, 2)))
_theta0 = np.array([1.0, -0.5])
_V0, _pi0 = _soft_vi_oracle(_mdp, _mdp.phi @ _theta0)
_d, _ = M.sample_trajectories(_mdp, _pi0, 20_000, _rng)
_F = _mdp.phi[_d[:, :-1]].sum(axis=1)
assert np.all(np.abs(maxent_gradient(_mdp, _theta0, _d)) <= 5 * _F.std(axis=0) / math.sqrt(20_000)), \
    "hidden: zero gradient at the demonstrator's theta"


def _obj(theta, states):
    _V, _ = _soft_vi_oracle(_mdp, _mdp.phi @ theta)
    return float(np.mean((_mdp.phi[states[:, :-1]] @ theta).sum(axis=1) - _V[0][states[:, 0]]))


_few = _d[:15]
_th = np.array([0.3, 1.2])
_fd = np.array([(_obj(_th + 1e-5 * e, _few) - _obj(_th - 1e-5 * e, _few)) / 2e-5 for e in np.eye(2)])
assert_close(maxent_gradient(_mdp, _th, _few), _fd, rtol=1e-6, atol=1e-7, name="hidden: finite differences, stochastic")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_maxent_gradient_extreme_rewards", "points": 1}
# Rewards up to +-1000 (theta large): finite, no warnings, and still the enumeration's answer.
theta = np.array([300.0, -400.0, 250.0])  # rewards from -400 to +250 per step on the grid
with warnings.catch_warnings():
    warnings.simplefilter("error")
    g = maxent_gradient(grid, theta, demo_states)
assert_finite(g, name="gradient for rewards of hundreds")
r = grid.phi @ theta
R_all = r[all_states[:, :-1]].sum(axis=1)
for s0 in range(grid.n_states):
    mine = all_states[:, 0] == s0
    expected_F[s0] = np.exp(R_all[mine] - np.logaddexp.reduce(R_all[mine])) @ F_all[mine]
assert_close(g, grid.phi[demo_states[:, :-1]].sum(axis=1).mean(axis=0) - p_hat @ expected_F, rtol=1e-9, atol=1e-9,
             name="gradient for rewards of hundreds vs enumeration")
### BEGIN HIDDEN TESTS
with warnings.catch_warnings():
    warnings.simplefilter("error")
    _g2 = maxent_gradient(grid, np.array([1000.0, -1000.0, 1000.0]), demo_states)
    _g3 = maxent_gradient(mdp, np.array([-1000.0, 1000.0, 500.0]) / 3, demos[:50])
assert_finite(_g2, name="hidden: gradient at rewards of +-1000")
assert_finite(_g3, name="hidden: gradient at extreme rewards, stochastic")
### END HIDDEN TESTS

# %% [markdown]
# ## 4. Put together (not graded)
#
# Gradient ascent on $\theta$ recovers a reward from demonstrations: here 500 demonstrations of
# the soft-optimal expert for $\theta^* = (2, -1, 0.5)$ on a 3 x 4 grid with horizon 8. At the
# maximum the gradient vanishes, so the expert's feature counts are matched; $\hat\theta$ differs
# from $\theta^*$ by sampling noise. The lecture does this on larger worlds, transfers the reward
# to a world with moved walls, and measures the traps.

# %%
world = M.gridworld_from_map(["S...",
                              ".#..",
                              "...G"], horizon=8, features=["goal", "coords"])
theta_true = np.array([2.0, -1.0, 0.5])
_, _, expert = soft_value_iteration(world, world.phi @ theta_true)
demos, _ = M.sample_trajectories(world, expert, 500, np.random.default_rng(9))
theta = np.zeros(3)
for step in range(3000):
    g = maxent_gradient(world, theta, demos)
    if np.abs(g).max() < 1e-6:
        break
    theta = theta + 0.2 * g
print(f"{step} steps: theta = {np.round(theta, 3)} (true {theta_true}), largest |feature gap| {np.abs(g).max():.1e}")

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
    # !"{sys.executable}" -m il_course grade 08_maxent_irl.ipynb
