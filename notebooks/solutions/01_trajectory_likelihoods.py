# %% [markdown]
# # Exercise 01: trajectory likelihoods, and behavior cloning derived
#
# A demonstration is a trajectory $\xi = (s_0, a_0, s_1, a_1, \dots, a_{T-1}, s_T)$. Under a policy
# $\pi$ in an MDP with initial distribution $p_0$ and dynamics $P$ its probability is
#
# $$p_\pi(\xi) = p_0(s_0) \prod_{t=0}^{T-1} \pi_t(a_t \mid s_t)\, P(s_{t+1} \mid s_t, a_t).$$
#
# You implement four functions; the last two rest on short derivations that you do first:
#
# 1. `trajectory_log_likelihood`: $\log p_\pi(\xi)$ of one trajectory or a batch, everything included;
# 2. `bc_counting`: tabular behavior cloning, the maximum-likelihood policy, by counting;
# 3. `bc_expected_kl`: the objective BC minimises, written as an expected KL divergence under the
#    demonstrations' state distribution (derive the decomposition first);
# 4. `softmax_log_likelihood_gradient`: the log-likelihood of a softmax policy and its gradient in
#    closed form (derive it first), the route a neural policy takes to the same answer.
#
# **Conventions** (the same as `il_course.mdp`, see the lecture):
#
# | name | shape | meaning |
# |---|---|---|
# | `mdp.P` | `(S, A, S)` | `P[s, a, s_next]` $= P(s' \mid s, a)$ |
# | `mdp.p0` | `(S,)` | $p_0(s)$ |
# | `mdp.horizon` | int | $T$, the number of actions |
# | `policy` | `(S, A)` | stationary: `policy[s, a]` $= \pi(a \mid s)$ |
# | `policy` | `(T, S, A)` | time-indexed: `policy[t, s, a]` $= \pi_t(a \mid s)$ |
# | `states` | `(T+1,)` or `(n, T+1)` int | one trajectory, or a batch of `n` (`n = 1` is a batch too) |
# | `actions` | `(T,)` or `(n, T)` int | |
#
# Work in log space: a product of a few hundred probabilities underflows to `0.0`. numpy's
# fancy indexing makes a Python loop over trajectories unnecessary (loops are correct too, only
# slower). Warnings: `trajectory_log_likelihood` must return `-inf` for impossible trajectories
# **without a warning** (that is part of its specification, and its test says so); for every other
# function a warning costs nothing.
#
# Check your work: run every cell; a test cell that finishes without an error has passed. Some tests
# are hidden and run only when the notebook is graded, on other MDPs and seeds: solve the problem,
# not the examples. To grade the notebook as the autograder will, hidden tests included, save it and
# run `make check NB=work/01_trajectory_likelihoods.ipynb` (your copy; in the student edition `NB=exercises/01_trajectory_likelihoods/01_trajectory_likelihoods.ipynb`) in a
# terminal in the course folder, or use the cell at the very end (in JupyterLab's terminal plain
# `python` may not be the course's environment; those two always are).

# %% nbgrader={"grade_id": "setup", "locked": true}
import math

import numpy as np

import il_course  # noqa: F401  (binds the test helpers before any answer runs)
from il_course import mdp as M
from il_course.checks import (
    assert_close,
    assert_dtype,
    assert_finite,
    assert_no_warnings,
    assert_probability_vectors,
    assert_shape,
    quietly,
)


def trajectory_index(states, actions, n_states, n_actions):
    """Position of each trajectory in the order of ``M.enumerate_trajectories``: (n,) int."""
    states, actions = np.atleast_2d(states), np.atleast_2d(actions)
    columns = [states[:, 0]]
    for t in range(actions.shape[1]):
        columns += [actions[:, t], states[:, t + 1]]
    dims = (n_states,) + (n_actions, n_states) * actions.shape[1]
    return np.ravel_multi_index(columns, dims)


# A tiny MDP to try your functions on: 2 states, 2 actions, horizon 2.
tiny = M.TabularMDP(
    P=np.array([[[0.9, 0.1],    # P[0, 0, :]: action 0 in state 0
                 [0.2, 0.8]],   # P[0, 1, :]
                [[0.5, 0.5],    # P[1, 0, :]
                 [0.0, 1.0]]]), # P[1, 1, :]: from state 1, action 1 never leads to state 0
    p0=np.array([0.3, 0.7]),
    horizon=2,
)
tiny_pi = np.array([[0.6, 0.4],
                    [0.25, 0.75]])  # tiny_pi[s, a] = pi(a | s)


# %% [markdown]
# ## 1. The log-likelihood of a trajectory
#
# $$\log p_\pi(\xi) = \log p_0(s_0)
#   + \sum_{t=0}^{T-1} \Big[\log \pi_t(a_t \mid s_t) + \log P(s_{t+1} \mid s_t, a_t)\Big]$$
#
# Accept a stationary `(S, A)` policy (then $\pi_t = \pi$ for every $t$) and a time-indexed
# `(T, S, A)` one; one trajectory (result of shape `()`) or a batch (shape `(n,)`, also for
# `n = 1`). An impossible trajectory has log-likelihood `-inf`, computed without a warning:
# `np.log(0.0)` warns "divide by zero", so wrap the logs in `with np.errstate(divide="ignore"):`.
# Hint: fancy indexing `policy[t, states[..., :-1], actions]` picks $\pi_t(a_t \mid s_t)$ for every
# step of every trajectory at once.

# %% nbgrader={"grade_id": "trajectory_log_likelihood", "solution": true}
def trajectory_log_likelihood(mdp, policy, states, actions):
    """log p_pi(xi) of one trajectory or of each trajectory of a batch.

    Args:
        mdp: TabularMDP with P (S, A, S) and p0 (S,).
        policy: (S, A) stationary or (T, S, A) time-indexed; policy[t, s, a] = pi_t(a | s).
        states: (T+1,) or (n, T+1) int.
        actions: (T,) or (n, T) int.

    Returns:
        float64 of shape () for one trajectory, (n,) for a batch (n = 1 included); -inf where
        p_pi(xi) = 0, computed without any warning.
    """
    ### BEGIN SOLUTION
    states, actions, policy = np.asarray(states), np.asarray(actions), np.asarray(policy)
    T = actions.shape[-1]
    pi_t = policy if policy.ndim == 3 else np.broadcast_to(policy, (T,) + policy.shape)  # (T, S, A)
    t = np.arange(T)
    s, s_next = states[..., :-1], states[..., 1:]  # (..., T)
    with np.errstate(divide="ignore"):
        log_p = np.log(mdp.p0[states[..., 0]])
        log_p = log_p + np.log(pi_t[t, s, actions]).sum(axis=-1)
        log_p = log_p + np.log(mdp.P[s, actions, s_next]).sum(axis=-1)
    return log_p
    ### END SOLUTION


# %%
# Try it: the trajectory s0=1, a0=0, s1=0, a1=1, s2=1 of the tiny MDP.
trajectory_log_likelihood(tiny, tiny_pi, np.array([1, 0, 1]), np.array([0, 1]))

# %% nbgrader={"grade": true, "grade_id": "test_trajectory_log_likelihood_hand_example", "points": 2}
# By hand: p0(1) pi(0|1) P(0|1,0) pi(1|0) P(1|0,1) = 0.7 * 0.25 * 0.5 * 0.4 * 0.8 = 0.028 exactly.
# One trajectory gives shape (), float64; a batch of 2 gives (2,); a batch of ONE gives (1,).
expected = math.log(0.7 * 0.25 * 0.5 * 0.4 * 0.8)
got = quietly(trajectory_log_likelihood, tiny, tiny_pi, np.array([1, 0, 1]), np.array([0, 1]))
assert_shape(got, (), name="log-likelihood of one trajectory (a 0-d array or a float)")
assert_dtype(got, "float64", name="log-likelihood of one trajectory")
assert_close(got, expected, rtol=1e-12, name="trajectory_log_likelihood(tiny, tiny_pi, [1, 0, 1], [0, 1])")
batch = quietly(trajectory_log_likelihood, tiny, tiny_pi, np.array([[1, 0, 1], [0, 0, 0]]), np.array([[0, 1], [0, 0]]))
assert_shape(batch, (2,), name="log-likelihoods of a batch of 2 trajectories")
assert_close(batch, [expected, math.log(0.3 * 0.6 * 0.9 * 0.6 * 0.9)], rtol=1e-12, name="batch")
one = quietly(trajectory_log_likelihood, tiny, tiny_pi, np.array([[1, 0, 1]]), np.array([[0, 1]]))
assert_shape(one, (1,), name="log-likelihoods of a batch of ONE trajectory, states (1, T+1)")
assert_close(one, [expected], rtol=1e-12, name="batch of one")
# a time-indexed policy (T, S, A): pi_0 = tiny_pi, pi_1 = its rows swapped
tiny_pi_t = np.stack([tiny_pi, tiny_pi[::-1]])
got_t = quietly(trajectory_log_likelihood, tiny, tiny_pi_t, np.array([1, 0, 1]), np.array([0, 1]))
assert_close(got_t, math.log(0.7 * 0.25 * 0.5 * 0.75 * 0.8), rtol=1e-12, name="time-indexed: pi_1(1 | 0) = 0.75")
### BEGIN HIDDEN TESTS
def _oracle(mdp, pi, states, actions):  # log p(xi) one term at a time, in plain Python
    pi_t = pi if pi.ndim == 3 else np.broadcast_to(pi, (mdp.horizon,) + pi.shape)
    out = []
    for s, a in zip(np.atleast_2d(states).tolist(), np.atleast_2d(actions).tolist()):
        terms = [mdp.p0[s[0]]] + [pi_t[t, s[t], a[t]] * mdp.P[s[t], a[t], s[t + 1]] for t in range(len(a))]
        out.append(sum(math.log(x) if x > 0 else -math.inf for x in terms))
    return np.array(out)

for _seed, (_S, _A, _T) in [(101, (4, 3, 5)), (102, (6, 2, 8))]:
    _rng = np.random.default_rng(_seed)
    _mdp = M.random_mdp(_S, _A, horizon=_T, rng=_rng)
    _pi = M.random_policy(_mdp, rng=_rng, time_indexed=_seed == 102)
    _s, _a = M.sample_trajectories(_mdp, _pi, 40, _rng)
    assert_close(quietly(trajectory_log_likelihood, _mdp, _pi, _s, _a), _oracle(_mdp, _pi, _s, _a), rtol=1e-10,
                 name=f"hidden: random MDP (seed {_seed})")
    _one = quietly(trajectory_log_likelihood, _mdp, _pi, _s[3], _a[3])
    assert_shape(_one, (), name="hidden: one trajectory")
    assert_close(_one, _oracle(_mdp, _pi, _s[3], _a[3])[0], rtol=1e-10, name=f"hidden: one trajectory (seed {_seed})")
    _b1 = quietly(trajectory_log_likelihood, _mdp, _pi, _s[3:4], _a[3:4])
    assert_shape(_b1, (1,), name="hidden: a batch of one")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_trajectory_log_likelihood_sums_to_one", "points": 2}
# p_pi is a distribution over trajectories: over ALL 3^4 * 2^3 = 648 sequences of a random MDP with
# S = 3, A = 2, T = 3, the probabilities exp(log p) must sum to 1. Here P, p0 and a time-indexed
# policy have zeros, so many sequences are impossible (log p = -inf, exp = 0).
rng = np.random.default_rng(0)
mdp = M.random_mdp(3, 2, horizon=3, rng=rng, zero_fraction=0.3)
pi = M.random_policy(mdp, rng=rng, time_indexed=True, zero_fraction=0.3)
all_states, all_actions = M.enumerate_trajectories(3, 2, 3)  # (648, 4), (648, 3)
log_p = quietly(trajectory_log_likelihood, mdp, pi, all_states, all_actions)
assert_shape(log_p, (len(all_states),), name="log-likelihoods of all trajectories")
assert_close(np.exp(log_p).sum(), 1.0, rtol=1e-9, name="sum over all trajectories of p(xi)")
assert np.isneginf(log_p).any(), "some of these trajectories are impossible: their log-likelihood is -inf"
### BEGIN HIDDEN TESTS
def _oracle(mdp, pi, states, actions):  # log p(xi) one term at a time, in plain Python
    pi_t = pi if pi.ndim == 3 else np.broadcast_to(pi, (mdp.horizon,) + pi.shape)
    out = []
    for s, a in zip(np.atleast_2d(states).tolist(), np.atleast_2d(actions).tolist()):
        terms = [mdp.p0[s[0]]] + [pi_t[t, s[t], a[t]] * mdp.P[s[t], a[t], s[t + 1]] for t in range(len(a))]
        out.append(sum(math.log(x) if x > 0 else -math.inf for x in terms))
    return np.array(out)

for _seed, (_S, _A, _T) in [(201, (2, 3, 3)), (202, (4, 2, 2))]:
    _rng = np.random.default_rng(_seed)
    _mdp = M.random_mdp(_S, _A, horizon=_T, rng=_rng, zero_fraction=0.4)
    _pi = M.random_policy(_mdp, rng=_rng, time_indexed=_seed == 201, zero_fraction=0.3)
    _all_s, _all_a = M.enumerate_trajectories(_S, _A, _T)
    _log_p = quietly(trajectory_log_likelihood, _mdp, _pi, _all_s, _all_a)
    assert_close(np.exp(_log_p).sum(), 1.0, rtol=1e-9, name=f"hidden: sum of p(xi), zeros allowed (seed {_seed})")
    assert_close(_log_p, _oracle(_mdp, _pi, _all_s, _all_a), rtol=1e-10, name=f"hidden: every log p (seed {_seed})")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_trajectory_log_likelihood_monte_carlo", "points": 2}
# Sample 20 000 trajectories with a TIME-INDEXED policy and compare how often each of the
# 32 possible sequences occurs with exp(log p). Tolerance: 5 standard errors + 0.001.
rng = np.random.default_rng(1)
mdp = M.random_mdp(2, 2, horizon=2, rng=rng)
pi = M.random_policy(mdp, rng=rng, time_indexed=True)  # (T, S, A): a different policy at each step
n = 20_000
states, actions = M.sample_trajectories(mdp, pi, n, rng)
all_states, all_actions = M.enumerate_trajectories(2, 2, 2)
p = np.exp(quietly(trajectory_log_likelihood, mdp, pi, all_states, all_actions))
frequency = np.bincount(trajectory_index(states, actions, 2, 2), minlength=len(p)) / n
tolerance = 5 * np.sqrt(p * (1 - p) / n) + 1e-3
worst = int(np.argmax(np.abs(frequency - p) - tolerance))
assert abs(frequency[worst] - p[worst]) <= tolerance[worst], (
    f"trajectory states={all_states[worst].tolist()} actions={all_actions[worst].tolist()}: sampled "
    f"frequency {frequency[worst]:.4f}, but exp(log p) = {p[worst]:.4f}. Is pi_t used at each step t?")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(301)
_mdp = M.random_mdp(3, 2, horizon=2, rng=_rng, zero_fraction=0.3)
_pi = M.random_policy(_mdp, rng=_rng, time_indexed=True)
_s, _a = M.sample_trajectories(_mdp, _pi, n, _rng)
_all_s, _all_a = M.enumerate_trajectories(3, 2, 2)
_p = np.exp(quietly(trajectory_log_likelihood, _mdp, _pi, _all_s, _all_a))
_f = np.bincount(trajectory_index(_s, _a, 3, 2), minlength=len(_p)) / n
assert (np.abs(_f - _p) <= 5 * np.sqrt(_p * (1 - _p) / n) + 1e-3).all(), "hidden: Monte Carlo frequencies"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_trajectory_log_likelihood_impossible_without_warnings", "points": 2}
# Impossible trajectories have log-likelihood -inf, computed WITHOUT any warning (the specification;
# a warning fails this test with its own text). Trajectory 0 starts where p0 = 0, 1 takes an action
# pi gives probability 0, 2 makes a transition P forbids; 3 is possible. Then a deterministic
# time-indexed policy on a chain: exactly one trajectory is possible.
mdp = M.TabularMDP(P=tiny.P, p0=np.array([1.0, 0.0]), horizon=2)
pi = np.array([[1.0, 0.0], [0.5, 0.5]])
states = np.array([[1, 0, 0],    # p0(1) = 0
                   [0, 0, 0],    # pi(1 | 0) = 0 at t = 1
                   [0, 1, 0],    # P(0 | 1, 1) = 0 at t = 1
                   [0, 0, 1]])   # possible: 1 * 0.9 * 1 * 0.1
actions = np.array([[0, 0], [0, 1], [0, 1], [0, 0]])
got = assert_no_warnings(trajectory_log_likelihood, mdp, pi, states, actions, name="trajectory_log_likelihood")
assert_shape(got, (4,), name="log-likelihoods")
assert_close(got[:3], -np.inf, name="impossible trajectories")
assert_close(got[3], math.log(0.9 * 0.1), rtol=1e-12, name="the possible trajectory")
chain = M.chain(3, horizon=3)  # LEFT = 0, RIGHT = 1, no slip, start in state 0
right_left_right = np.zeros((3, 3, 2))
right_left_right[0, :, 1] = right_left_right[1, :, 0] = right_left_right[2, :, 1] = 1.0
got = assert_no_warnings(trajectory_log_likelihood, chain, right_left_right,
                         np.array([[0, 1, 0, 1], [0, 1, 2, 2]]), np.array([[1, 0, 1], [1, 1, 1]]),
                         name="trajectory_log_likelihood")
assert_close(got, [0.0, -np.inf], name="[the only possible trajectory (log 1 = 0), a1 = RIGHT under pi_1 = LEFT]")
### BEGIN HIDDEN TESTS
_lrl = 1.0 - right_left_right  # left, right, left
_got = assert_no_warnings(trajectory_log_likelihood, chain, _lrl, np.array([[0, 0, 1, 0], [0, 1, 0, 1]]),
                          np.array([[0, 1, 0], [1, 0, 1]]), name="trajectory_log_likelihood (hidden)")
assert_close(_got, [0.0, -np.inf], name="hidden: left, right, left")
_rng = np.random.default_rng(401)
_mdp = M.random_mdp(4, 3, horizon=4, rng=_rng, zero_fraction=0.5)
_pi = M.random_policy(_mdp, rng=_rng, time_indexed=True, zero_fraction=0.5)
_all_s, _all_a = M.enumerate_trajectories(4, 3, 4)
_lp = assert_no_warnings(trajectory_log_likelihood, _mdp, _pi, _all_s[:3000], _all_a[:3000],
                         name="trajectory_log_likelihood (hidden)")
assert np.isneginf(_lp).any()
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_trajectory_log_likelihood_long_horizon", "points": 1}
# 2000 steps, every probability 0.5: p(xi) = 0.5^4000 is far below the smallest float64 (1e-308),
# but its log is just 4000 log(0.5). A product of probabilities would give log(0) = -inf.
mdp = M.chain(2, horizon=2000, slip=0.5)  # every transition probability is 0.5
pi = np.full((2, 2), 0.5)
states, actions = M.sample_trajectories(mdp, pi, 3, np.random.default_rng(2))
got = quietly(trajectory_log_likelihood, mdp, pi, states, actions)
assert_finite(got, name="log-likelihood of 2000-step trajectories")
assert_close(got, 4000 * math.log(0.5), rtol=1e-10, name="log-likelihood of 2000-step trajectories")
### BEGIN HIDDEN TESTS
def _oracle(mdp, pi, states, actions):  # log p(xi) one term at a time, in plain Python
    pi_t = pi if pi.ndim == 3 else np.broadcast_to(pi, (mdp.horizon,) + pi.shape)
    out = []
    for s, a in zip(np.atleast_2d(states).tolist(), np.atleast_2d(actions).tolist()):
        terms = [mdp.p0[s[0]]] + [pi_t[t, s[t], a[t]] * mdp.P[s[t], a[t], s[t + 1]] for t in range(len(a))]
        out.append(sum(math.log(x) if x > 0 else -math.inf for x in terms))
    return np.array(out)

_rng = np.random.default_rng(601)
_mdp = M.random_mdp(5, 3, horizon=1000, rng=_rng)
_pi = M.random_policy(_mdp, rng=_rng)
_s, _a = M.sample_trajectories(_mdp, _pi, 5, _rng)
assert_close(quietly(trajectory_log_likelihood, _mdp, _pi, _s, _a), _oracle(_mdp, _pi, _s, _a), rtol=1e-10,
             name="hidden: 1000 steps on a random MDP")
### END HIDDEN TESTS

# %% [markdown]
# ## 2. Behavior cloning by counting
#
# Of the three kinds of terms in $\log p_\pi(\xi)$ only $\sum_t \log \pi_t(a_t \mid s_t)$ depends on
# the policy, so behavior cloning maximises $\sum_{\xi \in \mathcal D} \sum_t \log \pi(a_t \mid s_t)
# = \sum_{s, a} N(s, a) \log \pi(a \mid s)$, where $N(s, a)$ counts how often action $a$ was taken
# in state $s$ (at any $t < T$; the final states take no action). For each state the maximiser is
# the empirical frequency (part 3 proves it):
#
# $$\hat\pi(a \mid s) = \frac{N(s, a)}{\sum_{a'} N(s, a')}.$$
#
# **Rule for unvisited states** ($\sum_{a'} N(s, a') = 0$): the data say nothing there, every
# choice has the same likelihood; return the uniform distribution $1 / A$.
#
# With `time_indexed=True`, count separately for every time step: $N_t(s, a)$ and
# $\hat\pi_t(a \mid s)$, shape `(T, S, A)`, with the same rule for unvisited $(t, s)$.
#
# Hint: `np.add.at(counts, (s, a), 1)` counts repeated index pairs correctly; `counts[s, a] += 1`
# does not. Dividing by a zero count gives a warning and `nan` (0/0 is an "invalid value", not a
# "divide by zero"); `np.errstate(divide="ignore", invalid="ignore")` silences both, and
# `np.where` replaces the `nan` rows. A warning costs no points here.

# %% nbgrader={"grade_id": "bc_counting", "solution": true}
def bc_counting(states, actions, n_states, n_actions, *, time_indexed=False):
    """Tabular behavior cloning: the maximum-likelihood policy, by counting.

    Args:
        states: (n, T+1) or (T+1,) int, the demonstrations' states.
        actions: (n, T) or (T,) int, the actions taken.
        n_states, n_actions: S and A.
        time_indexed: count each time step separately.

    Returns:
        (S, A) float64, or (T, S, A) with time_indexed; rows sum to 1; uniform 1 / A in
        states (or time steps and states) with no data.
    """
    ### BEGIN SOLUTION
    states, actions = np.atleast_2d(states), np.atleast_2d(actions)
    n, T = actions.shape
    s = states[:, :-1]  # (n, T): the state each action was taken in
    if time_indexed:
        counts = np.zeros((T, n_states, n_actions))
        np.add.at(counts, (np.broadcast_to(np.arange(T), (n, T)), s, actions), 1.0)
    else:
        counts = np.zeros((n_states, n_actions))
        np.add.at(counts, (s, actions), 1.0)
    visits = counts.sum(axis=-1, keepdims=True)
    return np.where(visits > 0, counts / np.maximum(visits, 1.0), 1.0 / n_actions)
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_bc_counting_hand_example", "points": 2}
# Two demonstrations in a 3-state, 2-action MDP. (state, action) pairs taken:
#   (0, 1), (1, 0)  and  (0, 0), (0, 1)    -- the final states take no action
# so pi(.|0) = [1/3, 2/3], pi(.|1) = [1, 0], state 2 is never visited: uniform [1/2, 1/2].
states = np.array([[0, 1, 1], [0, 0, 1]])
actions = np.array([[1, 0], [0, 1]])
got = quietly(bc_counting, states, actions, 3, 2)
assert_shape(got, (3, 2), name="bc_counting policy (S, A)")
assert_dtype(got, "float64", name="bc_counting policy")
assert_close(got, [[1 / 3, 2 / 3], [1.0, 0.0], [0.5, 0.5]], rtol=1e-12, atol=1e-15,
             name="counted policy of the two demonstrations")
# one trajectory (T+1,), (T,) and a batch of one (1, T+1), (1, T) give the same policy
for s_one, a_one in ((np.array([0, 1, 1]), np.array([1, 0])), (np.array([[0, 1, 1]]), np.array([[1, 0]]))):
    assert_close(quietly(bc_counting, s_one, a_one, 3, 2), [[0, 1], [1, 0], [0.5, 0.5]], rtol=1e-12,
                 name=f"counted policy of one demonstration given as states of shape {s_one.shape}")
### BEGIN HIDDEN TESTS
def _count_oracle(states, actions, S, A, time_indexed=False):
    T = np.atleast_2d(actions).shape[1]
    counts = np.zeros((T, S, A)) if time_indexed else np.zeros((S, A))
    for s, a in zip(np.atleast_2d(states).tolist(), np.atleast_2d(actions).tolist()):
        for t in range(T):
            if time_indexed:
                counts[t, s[t], a[t]] += 1
            else:
                counts[s[t], a[t]] += 1
    out = np.full(counts.shape, 1.0 / A)
    seen = counts.sum(-1) > 0
    out[seen] = counts[seen] / counts[seen].sum(-1, keepdims=True)
    return out

_rng = np.random.default_rng(901)
_mdp = M.random_mdp(7, 3, horizon=6, rng=_rng, zero_fraction=0.5)
_pi = M.random_policy(_mdp, rng=_rng, zero_fraction=0.3)
_s, _a = M.sample_trajectories(_mdp, _pi, 25, _rng)
assert_close(quietly(bc_counting, _s, _a, 7, 3), _count_oracle(_s, _a, 7, 3), rtol=1e-12,
             name="hidden: random demonstrations")
assert_close(quietly(bc_counting, _s[4], _a[4], 7, 3), _count_oracle(_s[4], _a[4], 7, 3), rtol=1e-12,
             name="hidden: one random demonstration")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_bc_counting_rows_and_unvisited", "points": 1}
# Few demonstrations on a gridworld leave most states unvisited: every row must still be a
# probability vector, and unvisited states get exactly the uniform distribution, stationary and
# time-indexed.
grid = M.gridworld_from_map(["S....",
                             ".##..",
                             "....G"], horizon=8, slip=0.1)
expert = M.expert_policy(grid)
states, actions = M.sample_trajectories(grid, expert, 3, np.random.default_rng(4))
got = quietly(bc_counting, states, actions, grid.n_states, grid.n_actions)
assert_shape(got, (grid.n_states, grid.n_actions), name="bc_counting policy")
assert_probability_vectors(got, name="bc_counting policy rows pi(. | s)")
unvisited = np.setdiff1d(np.arange(grid.n_states), states[:, :-1])
assert len(unvisited) > 0
assert_close(got[unvisited], 0.25, name="rows of unvisited states")
got_t = quietly(bc_counting, states, actions, grid.n_states, grid.n_actions, time_indexed=True)
assert_shape(got_t, (8, grid.n_states, grid.n_actions), name="time-indexed bc_counting policy (T, S, A)")
assert_probability_vectors(got_t, name="time-indexed rows pi_t(. | s)")
assert_close(got_t[0, np.setdiff1d(np.arange(grid.n_states), states[:, 0])], 0.25, name="unvisited (t=0, s) rows")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(1001)
_mdp = M.random_mdp(9, 5, horizon=3, rng=_rng, zero_fraction=0.7)
_s, _a = M.sample_trajectories(_mdp, M.random_policy(_mdp, rng=_rng), 4, _rng)
_got = quietly(bc_counting, _s, _a, 9, 5)
assert_probability_vectors(_got, name="hidden: rows, S = 9, A = 5")
_unv = np.setdiff1d(np.arange(9), _s[:, :-1])
assert len(_unv) > 0
assert_close(_got[_unv], 0.2, name="hidden: unvisited rows, A = 5")
_got_t = quietly(bc_counting, _s, _a, 9, 5, time_indexed=True)
assert_probability_vectors(_got_t, name="hidden: time-indexed rows")
_unv_t0 = np.setdiff1d(np.arange(9), _s[:, 0])
assert_close(_got_t[0, _unv_t0], 0.2, name="hidden: unvisited (t=0, s) rows")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_bc_counting_maximises_likelihood", "points": 2}
# Maximum likelihood: no other policy explains the demonstrations better. Compare the counted
# policy with the policy that generated the data and with 200 random perturbations of it.
def data_log_likelihood(pi, states, actions):
    """sum over the demonstrations of sum_t log pi(a_t | s_t), for a stationary (S, A) pi"""
    return sum(math.log(pi[s, a]) if pi[s, a] > 0 else -math.inf
               for s, a in zip(states[:, :-1].ravel().tolist(), actions.ravel().tolist()))

rng = np.random.default_rng(5)
mdp = M.random_mdp(4, 3, horizon=5, rng=rng)
true_pi = M.random_policy(mdp, rng=rng)
states, actions = M.sample_trajectories(mdp, true_pi, 30, rng)
pi_hat = np.asarray(quietly(bc_counting, states, actions, 4, 3))
assert_probability_vectors(pi_hat, name="bc_counting policy")
best = data_log_likelihood(pi_hat, states, actions)
assert best >= data_log_likelihood(true_pi, states, actions), "the true policy explains the data better"
for i in range(200):
    weight = rng.uniform(0.01, 0.5)
    other = (1 - weight) * pi_hat + weight * rng.dirichlet(np.ones(3), size=4)
    assert best >= data_log_likelihood(other, states, actions), (
        f"perturbation {i} has a higher likelihood ({data_log_likelihood(other, states, actions):.4f} "
        f"> {best:.4f}): the counted policy is not the maximum-likelihood one")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(1101)
_mdp = M.random_mdp(6, 4, horizon=4, rng=_rng)
_s, _a = M.sample_trajectories(_mdp, M.random_policy(_mdp, rng=_rng), 15, _rng)
_hat = np.asarray(quietly(bc_counting, _s, _a, 6, 4))
_best = data_log_likelihood(_hat, _s, _a)
for _i in range(100):
    _other = _rng.dirichlet(np.ones(4), size=6) if _i % 2 else 0.9 * _hat + 0.1 * _rng.dirichlet(np.ones(4), size=6)
    assert _best >= data_log_likelihood(_other, _s, _a), "hidden: a perturbation beats the counted policy"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_bc_counting_time_indexed", "points": 1}
# time_indexed=True counts each step separately: shape (T, S, A).
# Step 0 saw (0, 1) and (0, 0); step 1 saw (1, 0) and (0, 1).
states = np.array([[0, 1, 1], [0, 0, 1]])
actions = np.array([[1, 0], [0, 1]])
got = quietly(bc_counting, states, actions, 3, 2, time_indexed=True)
assert_shape(got, (2, 3, 2), name="time-indexed bc_counting policy (T, S, A)")
assert_close(got[0], [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]], rtol=1e-12,
             name="step 0 (state 0: one of each; 1, 2 unvisited)")
assert_close(got[1], [[0.0, 1.0], [1.0, 0.0], [0.5, 0.5]], rtol=1e-12, name="step 1")
got_one = quietly(bc_counting, states[1], actions[1], 3, 2, time_indexed=True)
assert_close(got_one, [[[1, 0], [0.5, 0.5], [0.5, 0.5]], [[0, 1], [0.5, 0.5], [0.5, 0.5]]], rtol=1e-12,
             name="time-indexed, one trajectory (T+1,)")
### BEGIN HIDDEN TESTS
def _count_oracle(states, actions, S, A, time_indexed=False):
    T = np.atleast_2d(actions).shape[1]
    counts = np.zeros((T, S, A)) if time_indexed else np.zeros((S, A))
    for s, a in zip(np.atleast_2d(states).tolist(), np.atleast_2d(actions).tolist()):
        for t in range(T):
            if time_indexed:
                counts[t, s[t], a[t]] += 1
            else:
                counts[s[t], a[t]] += 1
    out = np.full(counts.shape, 1.0 / A)
    seen = counts.sum(-1) > 0
    out[seen] = counts[seen] / counts[seen].sum(-1, keepdims=True)
    return out

_rng = np.random.default_rng(1201)
_mdp = M.random_mdp(5, 3, horizon=4, rng=_rng)
_pi = M.random_policy(_mdp, rng=_rng, time_indexed=True)
_s, _a = M.sample_trajectories(_mdp, _pi, 40, _rng)
assert_close(quietly(bc_counting, _s, _a, 5, 3, time_indexed=True), _count_oracle(_s, _a, 5, 3, time_indexed=True),
             rtol=1e-12, name="hidden: time-indexed counts of random demonstrations")
### END HIDDEN TESTS

# %% [markdown]
# ## 3. Derivation: behavior cloning minimises an expected KL divergence
#
# Let the demonstrations contain $M$ (state, action) pairs, $N(s, a)$ of them with state $s$ and
# action $a$, $N(s) = \sum_a N(s, a)$. Write $\hat d(s) = N(s) / M$ for the demonstrations' **state
# distribution** (the fraction of the steps spent in $s$) and $q_s(a) = N(s, a) / N(s)$ for the
# demonstrations' action frequencies in a visited state $s$.
#
# **Derive**, for any stationary policy $\pi$, that the average negative log-likelihood of the
# demonstrations splits into a part that does not depend on $\pi$ and an expected KL divergence:
#
# $$-\frac{1}{M} \sum_{i, t} \log \pi(a^i_t \mid s^i_t)
#   = \underbrace{\sum_s \hat d(s)\, H(q_s)}_{\text{no } \pi}
#   + \underbrace{\sum_s \hat d(s)\, \mathrm{KL}\big(q_s \,\|\, \pi(\cdot \mid s)\big)}_{\text{the expected KL}},
#   \qquad \mathrm{KL}(q \,\|\, p) = \sum_a q(a) \log \frac{q(a)}{p(a)}.$$
#
# (Group the sum by state, then by action; add and subtract $\sum_a q_s(a) \log q_s(a)$.) Since a
# KL divergence is $\ge 0$ and zero only when its arguments agree, the expected KL is minimised, to
# 0, by $\pi(\cdot \mid s) = q_s$ on every visited state: that is why counting is maximum
# likelihood. For a time-indexed policy the same holds with $(t, s)$ in place of $s$:
# $\hat d(t, s) = N_t(s) / M$ and $q_{t, s}(a) = N_t(s, a) / N_t(s)$.
#
# Implement the expected KL, in nats. Conventions: a term with $q_s(a) = 0$ contributes 0 (also where
# $\pi(a \mid s) = 0$: $0 \log 0 = 0$); a demonstrated action to which $\pi$ gives probability 0 makes
# the expected KL $+\infty$; unvisited states contribute nothing. A warning costs nothing here.

# %% nbgrader={"grade_id": "bc_expected_kl", "solution": true}
def bc_expected_kl(policy, states, actions):
    """sum_s d(s) KL(q_s || pi(. | s)) over the demonstrations' states (or (t, s) pairs).

    Args:
        policy: (S, A) stationary, or (T, S, A) time-indexed (then per (t, s) pair).
        states: (T+1,) or (n, T+1) int, the demonstrations' states.
        actions: (T,) or (n, T) int, the actions taken.

    Returns:
        A float >= 0 (nats): 0 for the counted policy, +inf if the policy gives probability 0 to a
        demonstrated action.
    """
    ### BEGIN SOLUTION
    policy = np.asarray(policy, dtype=np.float64)
    states, actions = np.atleast_2d(states), np.atleast_2d(actions)
    n, T = actions.shape
    if policy.ndim == 3:
        counts = np.zeros(policy.shape)
        np.add.at(counts, (np.broadcast_to(np.arange(T), (n, T)), states[:, :-1], actions), 1.0)
    else:
        counts = np.zeros(policy.shape)
        np.add.at(counts, (states[:, :-1], actions), 1.0)
    visits = counts.sum(-1, keepdims=True)
    q = counts / np.maximum(visits, 1.0)
    d = visits / counts.sum()  # (..., S, 1): the demonstrations' state distribution
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(q > 0, q * (np.log(q) - np.log(policy)), 0.0)
    return float((d * terms).sum())
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_bc_expected_kl_hand_example", "points": 2}
# The demonstrations of part 2's hand example: pairs (0, 1), (1, 0), (0, 0), (0, 1); M = 4.
# d = [3/4, 1/4, 0]; q_0 = [1/3, 2/3], q_1 = [1, 0]. For pi = [[1/2, 1/2], [1/4, 3/4], [1, 0]]:
# KL(q_0 || pi_0) = 1/3 log(2/3) + 2/3 log(4/3), KL(q_1 || pi_1) = log 4, state 2 contributes nothing.
states = np.array([[0, 1, 1], [0, 0, 1]])
actions = np.array([[1, 0], [0, 1]])
pi = np.array([[0.5, 0.5], [0.25, 0.75], [1.0, 0.0]])
expected = 0.75 * (math.log(2 / 3) / 3 + 2 * math.log(4 / 3) / 3) + 0.25 * math.log(4)
got = quietly(bc_expected_kl, pi, states, actions)
assert_shape(got, (), name="the expected KL (one number)")
assert_close(got, expected, rtol=1e-12, name="bc_expected_kl of the hand example")
# 0 log 0 = 0: pi_1 = [1, 0] puts no mass where q_1 has none, so state 1 now contributes KL = 0
pi_zero = np.array([[0.5, 0.5], [1.0, 0.0], [0.5, 0.5]])
assert_close(quietly(bc_expected_kl, pi_zero, states, actions), 0.75 * (math.log(2 / 3) / 3 + 2 * math.log(4 / 3) / 3),
             rtol=1e-12, name="a policy with zeros only where the data have none (0 log 0 = 0)")
# a demonstrated action of probability 0: +inf
assert_close(quietly(bc_expected_kl, np.array([[1.0, 0.0], [1.0, 0.0], [0.5, 0.5]]), states, actions), np.inf,
             name="pi(1 | 0) = 0 although (0, 1) was demonstrated")
# the counted policy: exactly 0; one trajectory (T+1,), (T,) works too
assert_close(quietly(bc_expected_kl, np.array([[1 / 3, 2 / 3], [1.0, 0.0], [0.5, 0.5]]), states, actions), 0.0,
             atol=1e-15, name="the counted policy")
assert_close(quietly(bc_expected_kl, pi, states[0], actions[0]), 0.5 * math.log(2) + 0.5 * math.log(4), rtol=1e-12,
             name="one trajectory: pairs (0, 1), (1, 0)")
# time-indexed (T, S, A): per (t, s) pair. t = 0 saw (0, 1), (0, 0); t = 1 saw (1, 0), (0, 1).
pi_t = np.array([pi, pi])
expected_t = 0.5 * (0.5 * math.log(1.0) + 0.5 * math.log(1.0)) + 0.25 * math.log(4) + 0.25 * math.log(2)
assert_close(quietly(bc_expected_kl, pi_t, states, actions), expected_t, rtol=1e-12,
             name="time-indexed: q_{0,0} = [1/2, 1/2], q_{1,1} = [1, 0], q_{1,0} = [0, 1]")
### BEGIN HIDDEN TESTS
_states = np.array([[2, 2, 0, 1], [2, 0, 0, 0], [1, 2, 2, 2]])
_actions = np.array([[0, 2, 1], [1, 1, 2], [2, 0, 0]])
# pairs: (2,0),(2,2),(0,1),(2,1),(0,1),(0,2),(1,2),(2,0),(2,0); M = 9
_pi = np.array([[0.2, 0.3, 0.5], [0.1, 0.1, 0.8], [0.5, 0.25, 0.25]])
_exp = (3 / 9) * ((2 / 3) * math.log((2 / 3) / 0.3) + (1 / 3) * math.log((1 / 3) / 0.5)) \
    + (1 / 9) * math.log(1 / 0.8) \
    + (5 / 9) * ((3 / 5) * math.log((3 / 5) / 0.5) + (1 / 5) * math.log((1 / 5) / 0.25)
                 + (1 / 5) * math.log((1 / 5) / 0.25))
assert_close(quietly(bc_expected_kl, _pi, _states, _actions), _exp, rtol=1e-12, name="hidden: a 3-state hand example")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_bc_expected_kl_is_the_nll_minus_its_minimum", "points": 2}
# The derivation, checked against enumeration: for random policies pi, the expected KL equals
# (NLL(pi) - NLL(counted policy)) / M, with the NLLs summed term by term in plain Python.
def nll_terms(pi, states, actions):
    """-sum_{i,t} log pi_t(a_t | s_t) in plain Python (time-indexed if pi has 3 axes)."""
    total = 0.0
    for s, a in zip(np.atleast_2d(states).tolist(), np.atleast_2d(actions).tolist()):
        for t in range(len(a)):
            p = pi[t, s[t], a[t]] if pi.ndim == 3 else pi[s[t], a[t]]
            total -= math.log(p) if p > 0 else -math.inf
    return total


def counted(states, actions, S, A, time_indexed):
    """The maximum-likelihood policy by plain counting (uniform where unvisited)."""
    T = np.atleast_2d(actions).shape[1]
    c = np.zeros((T, S, A) if time_indexed else (S, A))
    for s, a in zip(np.atleast_2d(states).tolist(), np.atleast_2d(actions).tolist()):
        for t in range(T):
            c[(t, s[t], a[t]) if time_indexed else (s[t], a[t])] += 1
    rows = c.sum(-1, keepdims=True)
    return np.where(rows > 0, c / np.where(rows > 0, rows, 1), 1 / A)


def check_decomposition(seed, S, A, T, time_indexed):
    rng = np.random.default_rng(seed)
    mdp = M.random_mdp(S, A, horizon=T, rng=rng)
    states, actions = M.sample_trajectories(mdp, M.random_policy(mdp, rng=rng, time_indexed=time_indexed), 20, rng)
    m = actions.size
    floor = nll_terms(counted(states, actions, S, A, time_indexed), states, actions)
    for _ in range(5):
        pi = M.random_policy(mdp, rng=rng, time_indexed=time_indexed)
        got = quietly(bc_expected_kl, pi, states, actions)
        assert_close(got, (nll_terms(pi, states, actions) - floor) / m, rtol=1e-9, atol=1e-12,
                     name=f"expected KL = (NLL(pi) - NLL(counted)) / M "
                          f"({'time-indexed' if time_indexed else 'stationary'})")


check_decomposition(0, 4, 3, 5, time_indexed=False)
check_decomposition(1, 3, 2, 4, time_indexed=True)
### BEGIN HIDDEN TESTS
check_decomposition(1301, 6, 4, 3, time_indexed=False)
check_decomposition(1302, 5, 3, 6, time_indexed=True)
### END HIDDEN TESTS

# %% [markdown]
# ## 4. Derivation: the gradient of the likelihood of a softmax policy
#
# A neural policy cannot count; it follows the gradient of the log-likelihood. Take the simplest
# such policy, one free logit per (state, action), $\pi_\theta(a \mid s) = e^{\theta_{s,a}} / \sum_b e^{\theta_{s,b}}$,
# and the average log-likelihood of the demonstrations,
#
# $$L(\theta) = \frac{1}{M} \sum_{i, t} \log \pi_\theta(a^i_t \mid s^i_t).$$
#
# **Derive** its gradient in closed form. You should find
# $\partial L / \partial \theta_{s,b} = \big(N(s, b) - N(s)\, \pi_\theta(b \mid s)\big) / M$: it is zero
# exactly where $\pi_\theta(\cdot \mid s) = q_s$ on every visited state, which is counting again, and
# it is zero for unvisited states.
#
# Implement $L$ and its gradient. It must be accurate for logits of any size, say $\pm 1000$:
# $e^{1000}$ overflows, so compute the log-softmax as $\theta_{s,a} - \max_b \theta_{s,b} -
# \log \sum_b e^{\theta_{s,b} - \max_b \theta_{s,b}}$. The tests compare with finite differences.

# %% nbgrader={"grade_id": "softmax_log_likelihood_gradient", "solution": true}
def softmax_log_likelihood_gradient(logits, states, actions):
    """The average log-likelihood of the demonstrations under a softmax policy, and its gradient.

    Args:
        logits: (S, A) float, theta; pi(a | s) = softmax(theta[s])[a].
        states: (T+1,) or (n, T+1) int.
        actions: (T,) or (n, T) int.

    Returns:
        (L, grad): L a float, grad (S, A) float64, dL / dtheta; both finite for any finite logits.
    """
    ### BEGIN SOLUTION
    logits = np.asarray(logits, dtype=np.float64)
    states, actions = np.atleast_2d(states), np.atleast_2d(actions)
    shifted = logits - logits.max(axis=1, keepdims=True)
    log_pi = shifted - np.log(np.exp(shifted).sum(axis=1, keepdims=True))  # (S, A), stable log-softmax
    counts = np.zeros(logits.shape)
    np.add.at(counts, (states[:, :-1], actions), 1.0)
    m = counts.sum()
    value = float((counts * log_pi).sum() / m)
    grad = (counts - counts.sum(axis=1, keepdims=True) * np.exp(log_pi)) / m
    return value, grad
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_softmax_gradient_finite_differences", "points": 2}
# Central finite differences of L in float64 (step 1e-5), entry by entry, at random logits; and L
# itself against a plain-Python sum of log-softmax terms. A batch of one and one trajectory too.
def log_likelihood_by_hand(logits, states, actions):
    total, m = 0.0, 0
    for s, a in zip(np.atleast_2d(states).tolist(), np.atleast_2d(actions).tolist()):
        for t in range(len(a)):
            row = logits[s[t]]
            top = max(row)
            total += row[a[t]] - top - math.log(sum(math.exp(v - top) for v in row))
            m += 1
    return total / m


def check_gradient(seed, S, A, T, n):
    rng = np.random.default_rng(seed)
    mdp = M.random_mdp(S, A, horizon=T, rng=rng)
    states, actions = M.sample_trajectories(mdp, M.random_policy(mdp, rng=rng), n, rng)
    logits = rng.normal(size=(S, A)) * 2
    value, grad = quietly(softmax_log_likelihood_gradient, logits, states, actions)
    assert_shape(grad, (S, A), name="gradient (S, A)")
    assert_close(value, log_likelihood_by_hand(logits, states, actions), rtol=1e-12, name="L(theta)")
    numeric = np.zeros((S, A))
    for s in range(S):
        for a in range(A):
            step = np.zeros((S, A))
            step[s, a] = 1e-5
            up = log_likelihood_by_hand(logits + step, states, actions)
            down = log_likelihood_by_hand(logits - step, states, actions)
            numeric[s, a] = (up - down) / 2e-5
    assert_close(grad, numeric, rtol=1e-6, atol=1e-8, name="dL/dtheta against finite differences")


check_gradient(0, 3, 2, 4, 10)
check_gradient(1, 4, 3, 3, 1)  # a batch of one
value, grad = quietly(softmax_log_likelihood_gradient, np.zeros((3, 2)), np.array([0, 1, 1]), np.array([1, 0]))
assert_shape(value, (), name="L (one number)")
assert_dtype(grad, "float64", name="gradient")
assert_close(value, math.log(0.5), rtol=1e-12, name="one trajectory, uniform policy: L = log 1/2")
assert_close(grad, [[-0.25, 0.25], [0.25, -0.25], [0.0, 0.0]], rtol=1e-12, name="one trajectory: (N(s,b) - N(s)/2) / 2")
### BEGIN HIDDEN TESTS
check_gradient(1401, 5, 4, 6, 15)
check_gradient(1402, 2, 5, 3, 7)
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_softmax_gradient_stationary_and_stable", "points": 2}
# (1) At the logits of the counted policy (log of its probabilities) the gradient vanishes; (2) every
# row of the gradient sums to 0 (adding a constant to a row of logits changes nothing); (3) with
# logits of size 1000 the result is finite and exact: pi = [1, e^-1000, ...] to float precision.
rng = np.random.default_rng(7)
mdp = M.random_mdp(4, 3, horizon=5, rng=rng)
states, actions = M.sample_trajectories(mdp, M.random_policy(mdp, rng=rng), 12, rng)
c = np.zeros((4, 3))
np.add.at(c, (states[:, :-1], actions), 1)
with np.errstate(divide="ignore", invalid="ignore"):
    counted_logits = np.where(c > 0, np.log(c / np.maximum(c.sum(1, keepdims=True), 1)), -40.0)
_, grad = quietly(softmax_log_likelihood_gradient, counted_logits, states, actions)
assert_close(grad, 0.0, atol=1e-12, name="gradient at the counted policy (its maximum)")
_, grad = quietly(softmax_log_likelihood_gradient, rng.normal(size=(4, 3)), states, actions)
assert_close(grad.sum(axis=1), 0.0, atol=1e-12, name="row sums of the gradient")
big = np.array([[1000.0, 0.0], [-1000.0, 1000.0]])
value, grad = quietly(softmax_log_likelihood_gradient, big, np.array([[0, 0, 1, 1]]), np.array([[0, 1, 0]]))
# pairs (0,0), (0,1), (1,0): log pi = 0, -1000, -2000 (to within e^-1000); M = 3
assert_finite(grad, name="gradient at logits +-1000")
assert_close(value, -1000.0, rtol=1e-12, name="L at logits +-1000: (0 - 1000 - 2000) / 3")
assert_close(grad, [[-1 / 3, 1 / 3], [1 / 3, -1 / 3]], rtol=1e-12, name="gradient at logits +-1000")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(1501)
_logits = _rng.normal(size=(5, 4)) * 700
_mdp = M.random_mdp(5, 4, horizon=4, rng=_rng)
_s, _a = M.sample_trajectories(_mdp, M.random_policy(_mdp, rng=_rng), 10, _rng)
_value, _grad = quietly(softmax_log_likelihood_gradient, _logits, _s, _a)
assert_finite(_grad, name="hidden: gradient at logits of size 700")
assert_close(_value, log_likelihood_by_hand(_logits, _s, _a), rtol=1e-12, name="hidden: L at logits of size 700")
assert_close(_grad.sum(axis=1), 0.0, atol=1e-12, name="hidden: row sums")
_unv = np.setdiff1d(np.arange(5), _s[:, :-1])
assert_close(_grad[_unv], 0.0, atol=0, name="hidden: unvisited states have zero gradient")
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
    # !"{sys.executable}" -m il_course grade 01_trajectory_likelihoods.ipynb
