# %% [markdown]
# # Exercise 01: trajectory likelihoods and behavior cloning by counting
#
# A demonstration is a trajectory $\xi = (s_0, a_0, s_1, a_1, \dots, a_{T-1}, s_T)$. Under a policy
# $\pi$ in an MDP with initial distribution $p_0$ and dynamics $P$ its probability is
#
# $$p_\pi(\xi) = p_0(s_0) \prod_{t=0}^{T-1} \pi_t(a_t \mid s_t)\, P(s_{t+1} \mid s_t, a_t).$$
#
# You implement three functions:
#
# 1. `trajectory_log_likelihood`: $\log p_\pi(\xi)$, everything included;
# 2. `policy_log_likelihood`: only the part that depends on the policy, $\sum_t \log \pi_t(a_t \mid s_t)$;
# 3. `bc_counting`: tabular behavior cloning, the policy that maximises the likelihood of the
#    demonstrations, found by counting.
#
# **Conventions** (the same as `il_course.mdp`, see the lecture):
#
# | name | shape | meaning |
# |---|---|---|
# | `mdp.P` | `(S, A, S)` | `P[s, a, s2]` $= P(s_2 \mid s, a)$ |
# | `mdp.p0` | `(S,)` | $p_0(s)$ |
# | `mdp.horizon` | int | $T$, the number of actions |
# | `policy` | `(S, A)` | stationary: `policy[s, a]` $= \pi(a \mid s)$ |
# | `policy` | `(T, S, A)` | time-indexed: `policy[t, s, a]` $= \pi_t(a \mid s)$ |
# | `states` | `(T+1,)` or `(n, T+1)` int | one trajectory, or a batch of `n` |
# | `actions` | `(T,)` or `(n, T)` int | |
#
# Work in log space: a product of a few hundred probabilities underflows to `0.0`. An impossible
# trajectory has log-likelihood `-inf`; compute it without warnings (`np.log(0.0)` warns: use
# `with np.errstate(divide="ignore"):`). The autograder counts a test cell that prints a warning
# as failed. Use numpy, no Python loop over trajectories.
#
# Check your work: run every cell; each test cell that finishes without an error has passed. Some
# tests are hidden and run only when the notebook is graded (`python -m il_course grade
# 01_trajectory_likelihoods.ipynb`), on other MDPs and seeds: solve the problem, not the examples.

# %% locked id=setup
import math
import warnings

import numpy as np

import il_course  # noqa: F401  (binds the test helpers before any answer runs)
from il_course import mdp as M
from il_course.checks import (assert_close, assert_finite, assert_probability_vectors, assert_scalar,
                              assert_shape)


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
# $$\log p_\pi(\xi) = \log p_0(s_0) + \sum_{t=0}^{T-1} \Big[\log \pi_t(a_t \mid s_t) + \log P(s_{t+1} \mid s_t, a_t)\Big]$$
#
# Accept a stationary `(S, A)` policy (then $\pi_t = \pi$ for every $t$) and a time-indexed
# `(T, S, A)` one. Hint: fancy indexing `policy[t, states[..., :-1], actions]` picks
# $\pi_t(a_t \mid s_t)$ for every step of every trajectory at once.

# %% solution id=trajectory_log_likelihood
def trajectory_log_likelihood(mdp, policy, states, actions):
    """log p_pi(xi) of one trajectory or of each trajectory of a batch.

    Args:
        mdp: TabularMDP with P (S, A, S) and p0 (S,).
        policy: (S, A) stationary or (T, S, A) time-indexed; policy[t, s, a] = pi_t(a | s).
        states: (T+1,) or (n, T+1) int.
        actions: (T,) or (n, T) int.

    Returns:
        float64 of shape () for one trajectory, (n,) for a batch; -inf where p_pi(xi) = 0
        (without a warning).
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

# %% tests id=test_trajectory_log_likelihood_hand_example points=2
# By hand: p0(1) pi(0|1) P(0|1,0) pi(1|0) P(1|0,1) = 0.7 * 0.25 * 0.5 * 0.4 * 0.8
expected = math.log(0.7) + math.log(0.25) + math.log(0.5) + math.log(0.4) + math.log(0.8)
got = trajectory_log_likelihood(tiny, tiny_pi, np.array([1, 0, 1]), np.array([0, 1]))
assert_scalar(got, name="log-likelihood of one trajectory")
assert_close(got, expected, name="trajectory_log_likelihood(tiny, tiny_pi, [1, 0, 1], [0, 1])")
# A batch of trajectories (n, T+1), (n, T) gives one log-likelihood each, shape (n,).
batch = trajectory_log_likelihood(tiny, tiny_pi, np.array([[1, 0, 1], [0, 0, 0]]), np.array([[0, 1], [0, 0]]))
assert_shape(batch, (2,), name="log-likelihoods of a batch of 2 trajectories")
assert_close(batch, [expected, math.log(0.3) + 2 * math.log(0.6) + 2 * math.log(0.9)], name="batch")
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
    assert_close(trajectory_log_likelihood(_mdp, _pi, _s, _a), _oracle(_mdp, _pi, _s, _a), rtol=1e-10,
                 name=f"hidden: random MDP (seed {_seed})")
    assert_close(trajectory_log_likelihood(_mdp, _pi, _s[3], _a[3]), _oracle(_mdp, _pi, _s[3], _a[3])[0],
                 rtol=1e-10, name=f"hidden: one trajectory (seed {_seed})")
### END HIDDEN TESTS

# %% tests id=test_trajectory_log_likelihood_sums_to_one points=2
# p_pi is a distribution over trajectories: over ALL 3^4 * 2^3 = 648 sequences of a random
# MDP with S = 3, A = 2, T = 3, the probabilities exp(log p) must sum to 1.
rng = np.random.default_rng(0)
mdp = M.random_mdp(3, 2, horizon=3, rng=rng)
pi = M.random_policy(mdp, rng=rng)
all_states, all_actions = M.enumerate_trajectories(3, 2, 3)  # (648, 4), (648, 3)
log_p = trajectory_log_likelihood(mdp, pi, all_states, all_actions)
assert_shape(log_p, (len(all_states),), name="log-likelihoods of all trajectories")
assert_close(np.exp(log_p).sum(), 1.0, rtol=1e-9, name="sum over all trajectories of p(xi)")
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
    _pi = M.random_policy(_mdp, rng=_rng, time_indexed=True, zero_fraction=0.3)
    _all_s, _all_a = M.enumerate_trajectories(_S, _A, _T)
    _log_p = trajectory_log_likelihood(_mdp, _pi, _all_s, _all_a)
    assert_close(np.exp(_log_p).sum(), 1.0, rtol=1e-9, name=f"hidden: sum of p(xi), zeros allowed (seed {_seed})")
    assert_close(_log_p, _oracle(_mdp, _pi, _all_s, _all_a), rtol=1e-10, name=f"hidden: every log p (seed {_seed})")
### END HIDDEN TESTS

# %% tests id=test_trajectory_log_likelihood_monte_carlo points=2
# Sample 20 000 trajectories with a TIME-INDEXED policy and compare how often each of the
# 32 possible sequences occurs with exp(log p). Tolerance: 5 standard errors + 0.001.
rng = np.random.default_rng(1)
mdp = M.random_mdp(2, 2, horizon=2, rng=rng)
pi = M.random_policy(mdp, rng=rng, time_indexed=True)  # (T, S, A): a different policy at each step
n = 20_000
states, actions = M.sample_trajectories(mdp, pi, n, rng)
all_states, all_actions = M.enumerate_trajectories(2, 2, 2)
p = np.exp(trajectory_log_likelihood(mdp, pi, all_states, all_actions))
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
_p = np.exp(trajectory_log_likelihood(_mdp, _pi, _all_s, _all_a))
_f = np.bincount(trajectory_index(_s, _a, 3, 2), minlength=len(_p)) / n
assert (np.abs(_f - _p) <= 5 * np.sqrt(_p * (1 - _p) / n) + 1e-3).all(), "hidden: Monte Carlo frequencies"
### END HIDDEN TESTS

# %% tests id=test_trajectory_log_likelihood_time_indexed points=1
# A chain (actions LEFT=0, RIGHT=1, no slip, start in state 0) and a time-indexed policy that
# goes right, then left, then right: exactly one trajectory is possible, with probability 1.
chain = M.chain(3, horizon=3)
pi = np.zeros((3, 3, 2))
pi[0, :, 1] = pi[1, :, 0] = pi[2, :, 1] = 1.0
assert_close(trajectory_log_likelihood(chain, pi, np.array([0, 1, 0, 1]), np.array([1, 0, 1])), 0.0,
             name="the only possible trajectory (log 1 = 0)")
assert_close(trajectory_log_likelihood(chain, pi, np.array([0, 1, 2, 2]), np.array([1, 1, 1])), -np.inf,
             name="a1 = RIGHT has probability 0 under pi_1")
### BEGIN HIDDEN TESTS
_pi2 = 1.0 - pi  # left, right, left
assert_close(trajectory_log_likelihood(chain, _pi2, np.array([0, 0, 1, 0]), np.array([0, 1, 0])), 0.0,
             name="hidden: left, right, left")
assert_close(trajectory_log_likelihood(chain, _pi2, np.array([0, 1, 0, 1]), np.array([1, 0, 1])), -np.inf,
             name="hidden: impossible under left, right, left")
### END HIDDEN TESTS

# %% tests id=test_trajectory_log_likelihood_impossible points=1
# Impossible trajectories have log-likelihood -inf, computed WITHOUT warnings (warnings are
# errors here). Trajectory 0 starts where p0 = 0, 1 takes an action pi gives probability 0,
# 2 makes a transition P forbids; 3 is possible.
mdp = M.TabularMDP(P=tiny.P, p0=np.array([1.0, 0.0]), horizon=2)
pi = np.array([[1.0, 0.0], [0.5, 0.5]])
states = np.array([[1, 0, 0],    # p0(1) = 0
                   [0, 0, 0],    # pi(1 | 0) = 0 at t = 1
                   [0, 1, 0],    # P(0 | 1, 1) = 0 at t = 1
                   [0, 0, 1]])   # possible: 1 * 0.9 * 1 * 0.1
actions = np.array([[0, 0], [0, 1], [0, 1], [0, 0]])
with warnings.catch_warnings():
    warnings.simplefilter("error")  # a RuntimeWarning (such as from np.log(0.0)) fails this test
    got = trajectory_log_likelihood(mdp, pi, states, actions)
assert_shape(got, (4,), name="log-likelihoods")
assert_close(got[:3], -np.inf, name="impossible trajectories")
assert_close(got[3], math.log(0.9) + math.log(0.1), name="the possible trajectory")

# %% tests id=test_trajectory_log_likelihood_long_horizon points=1
# 2000 steps, every probability 0.5: p(xi) = 0.5^4000 is far below the smallest float64 (1e-308),
# but its log is just 4000 log(0.5). A product of probabilities would give log(0) = -inf.
mdp = M.chain(2, horizon=2000, slip=0.5)  # every transition probability is 0.5
pi = np.full((2, 2), 0.5)
states, actions = M.sample_trajectories(mdp, pi, 3, np.random.default_rng(2))
got = trajectory_log_likelihood(mdp, pi, states, actions)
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
assert_close(trajectory_log_likelihood(_mdp, _pi, _s, _a), _oracle(_mdp, _pi, _s, _a), rtol=1e-10,
             name="hidden: 1000 steps on a random MDP")
### END HIDDEN TESTS

# %% [markdown]
# ## 2. The policy's part of the log-likelihood
#
# Of the three kinds of terms in $\log p_\pi(\xi)$ only one depends on the policy:
# $\log p_0(s_0)$ and $\log P(s_{t+1} \mid s_t, a_t)$ are the same for every $\pi$. Write the
# part that does:
#
# $$\ell(\pi; \xi) = \sum_{t=0}^{T-1} \log \pi_t(a_t \mid s_t).$$
#
# It needs no MDP: this is why behavior cloning never needs to know the dynamics.

# %% solution id=policy_log_likelihood
def policy_log_likelihood(policy, states, actions):
    """sum_t log pi_t(a_t | s_t) of one trajectory or of each trajectory of a batch.

    Args:
        policy: (S, A) stationary or (T, S, A) time-indexed.
        states: (T+1,) or (n, T+1) int (the last state takes no action and is not used).
        actions: (T,) or (n, T) int.

    Returns:
        float64 of shape () or (n,); -inf where an action has probability 0 (without a warning).
    """
    ### BEGIN SOLUTION
    states, actions, policy = np.asarray(states), np.asarray(actions), np.asarray(policy)
    T = actions.shape[-1]
    pi_t = policy if policy.ndim == 3 else np.broadcast_to(policy, (T,) + policy.shape)  # (T, S, A)
    with np.errstate(divide="ignore"):
        return np.log(pi_t[np.arange(T), states[..., :-1], actions]).sum(axis=-1)
    ### END SOLUTION


# %% tests id=test_policy_log_likelihood_hand_example points=1
# pi(0 | 1) pi(1 | 0) = 0.25 * 0.4 for s = [1, 0, 1], a = [0, 1]
got = policy_log_likelihood(tiny_pi, np.array([1, 0, 1]), np.array([0, 1]))
assert_scalar(got, name="policy log-likelihood of one trajectory")
assert_close(got, math.log(0.25) + math.log(0.4), name="policy_log_likelihood(tiny_pi, [1, 0, 1], [0, 1])")
batch = policy_log_likelihood(tiny_pi, np.array([[1, 0, 1], [0, 0, 0]]), np.array([[0, 1], [0, 0]]))
assert_shape(batch, (2,), name="a batch of 2")
assert_close(batch, [math.log(0.25) + math.log(0.4), 2 * math.log(0.6)], name="batch")
### BEGIN HIDDEN TESTS
def _policy_oracle(pi, states, actions):
    states, actions = np.atleast_2d(states), np.atleast_2d(actions)
    pi_t = pi if pi.ndim == 3 else np.broadcast_to(pi, (actions.shape[1],) + pi.shape)
    return np.array([sum(math.log(pi_t[t, s[t], a[t]]) if pi_t[t, s[t], a[t]] > 0 else -math.inf
                         for t in range(len(a))) for s, a in zip(states.tolist(), actions.tolist())])

for _seed, _ti in [(701, False), (702, True)]:
    _rng = np.random.default_rng(_seed)
    _mdp = M.random_mdp(5, 4, horizon=6, rng=_rng)
    _pi = M.random_policy(_mdp, rng=_rng, time_indexed=_ti)
    _s, _a = M.sample_trajectories(_mdp, _pi, 30, _rng)
    assert_close(policy_log_likelihood(_pi, _s, _a), _policy_oracle(_pi, _s, _a), rtol=1e-10,
                 name=f"hidden: random policy (seed {_seed})")
    assert_close(policy_log_likelihood(_pi, _s[0], _a[0]), _policy_oracle(_pi, _s[0], _a[0])[0], rtol=1e-10,
                 name=f"hidden: one trajectory (seed {_seed})")
### END HIDDEN TESTS

# %% tests id=test_policy_log_likelihood_sums_to_one_over_actions points=2
# For a fixed state sequence, sum over ALL action sequences of prod_t pi(a_t | s_t) is
# prod_t sum_a pi(a | s_t) = 1. Here S = 3, A = 3, T = 4: 81 action sequences.
rng = np.random.default_rng(3)
pi = rng.dirichlet(np.ones(3), size=3)  # (S, A)
fixed_states = np.array([2, 0, 0, 1, 2])
all_actions = M.enumerate_trajectories(1, 3, 4)[1]  # (81, 4): every action sequence (one state, S = 1)
log_p = policy_log_likelihood(pi, np.broadcast_to(fixed_states, (81, 5)), all_actions)
assert_shape(log_p, (81,), name="one value per action sequence")
assert_close(np.exp(log_p).sum(), 1.0, rtol=1e-9, name="sum over all action sequences")
### BEGIN HIDDEN TESTS
def _policy_oracle(pi, states, actions):
    states, actions = np.atleast_2d(states), np.atleast_2d(actions)
    pi_t = pi if pi.ndim == 3 else np.broadcast_to(pi, (actions.shape[1],) + pi.shape)
    return np.array([sum(math.log(pi_t[t, s[t], a[t]]) if pi_t[t, s[t], a[t]] > 0 else -math.inf
                         for t in range(len(a))) for s, a in zip(states.tolist(), actions.tolist())])

_rng = np.random.default_rng(801)
_pi = _rng.dirichlet(np.ones(2), size=(3, 4))  # (T, S, A), time-indexed
_all_a = M.enumerate_trajectories(1, 2, 3)[1]
_s = np.broadcast_to(np.array([3, 1, 1, 0]), (len(_all_a), 4))
_lp = policy_log_likelihood(_pi, _s, _all_a)
assert_close(np.exp(_lp).sum(), 1.0, rtol=1e-9, name="hidden: sum over action sequences, time-indexed")
assert_close(_lp, _policy_oracle(_pi, _s, _all_a), rtol=1e-10, name="hidden: time-indexed, every sequence")
### END HIDDEN TESTS

# %% tests id=test_policy_log_likelihood_time_indexed points=1
# right, left, right on the chain: log 1 = 0 for the consistent actions, -inf otherwise
pi = np.zeros((3, 3, 2))
pi[0, :, 1] = pi[1, :, 0] = pi[2, :, 1] = 1.0
assert_close(policy_log_likelihood(pi, np.array([0, 1, 0, 1]), np.array([1, 0, 1])), 0.0,
             name="actions the time-indexed policy takes")
assert_close(policy_log_likelihood(pi, np.array([0, 1, 0, 1]), np.array([1, 1, 1])), -np.inf,
             name="a1 = RIGHT, which pi_1 never takes")
### BEGIN HIDDEN TESTS
_pi = np.zeros((4, 2, 3))
_pi[np.arange(4), :, [2, 0, 1, 2]] = 1.0
assert_close(policy_log_likelihood(_pi, np.array([[0, 1, 1, 0, 1]] * 2), np.array([[2, 0, 1, 2], [2, 0, 1, 1]])),
             [0.0, -np.inf], name="hidden: 4-step time-indexed deterministic policy")
### END HIDDEN TESTS

# %% tests id=test_policy_log_likelihood_impossible_and_long points=1
# -inf without warnings for an action of probability 0; finite for 1000 steps of probability 1/4.
pi = np.array([[1.0, 0.0, 0.0, 0.0], [0.25, 0.25, 0.25, 0.25]])
with warnings.catch_warnings():
    warnings.simplefilter("error")  # a RuntimeWarning (such as from np.log(0.0)) fails this test
    got = policy_log_likelihood(pi, np.array([[0, 1, 0], [0, 1, 0]]), np.array([[1, 2], [0, 3]]))
assert_close(got, [-np.inf, math.log(0.25)], name="[impossible, possible]")
long_states = np.ones(1001, dtype=int)
long_actions = np.arange(1000) % 4
assert_close(policy_log_likelihood(pi, long_states, long_actions), 1000 * math.log(0.25), rtol=1e-10,
             name="1000 steps at probability 1/4 (a product would underflow to 0)")

# %% [markdown]
# ## 3. Behavior cloning by counting
#
# Given demonstrations $\mathcal D$, behavior cloning maximises
# $\sum_{\xi \in \mathcal D} \log p_\pi(\xi)$ over $\pi$: by part 2, the same as maximising
# $\sum_{\xi} \ell(\pi; \xi) = \sum_{s, a} N(s, a) \log \pi(a \mid s)$, where $N(s, a)$ counts
# how often action $a$ was taken in state $s$ (at any $t < T$; the final states take no action).
# For each state this is maximised by the empirical frequencies (the lecture shows why):
#
# $$\hat\pi(a \mid s) = \frac{N(s, a)}{\sum_{a'} N(s, a')}.$$
#
# **Rule for unvisited states** ($\sum_{a'} N(s, a') = 0$): the data say nothing there, every
# choice has the same likelihood; return the uniform distribution $1 / A$.
#
# With `time_indexed=True`, count separately for every time step: $N_t(s, a)$ and
# $\hat\pi_t(a \mid s)$, shape `(T, S, A)`, with the same rule for unvisited $(t, s)$.
#
# Hint: `np.add.at(counts, (s, a), 1)` counts repeated index pairs correctly;
# `counts[s, a] += 1` does not.

# %% solution id=bc_counting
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


# %% tests id=test_bc_counting_hand_example points=2
# Two demonstrations in a 3-state, 2-action MDP. (state, action) pairs taken:
#   (0, 1), (1, 0)  and  (0, 0), (0, 1)    -- the final states take no action
# so pi(.|0) = [1/3, 2/3], pi(.|1) = [1, 0], state 2 is never visited: uniform [1/2, 1/2].
states = np.array([[0, 1, 1], [0, 0, 1]])
actions = np.array([[1, 0], [0, 1]])
got = bc_counting(states, actions, 3, 2)
assert_shape(got, (3, 2), name="bc_counting policy (S, A)")
assert_close(got, [[1 / 3, 2 / 3], [1.0, 0.0], [0.5, 0.5]], name="counted policy of the two demonstrations")
# one trajectory (T+1,), (T,) works too
assert_close(bc_counting(np.array([0, 1, 1]), np.array([1, 0]), 3, 2), [[0, 1], [1, 0], [0.5, 0.5]],
             name="counted policy of one demonstration")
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
assert_close(bc_counting(_s, _a, 7, 3), _count_oracle(_s, _a, 7, 3), name="hidden: random demonstrations")
### END HIDDEN TESTS

# %% tests id=test_bc_counting_rows_and_unvisited points=1
# Few demonstrations on a gridworld leave most states unvisited: every row must still be a
# probability vector, and unvisited states get exactly the uniform distribution.
grid = M.gridworld_from_map(["S....",
                             ".##..",
                             "....G"], horizon=8, slip=0.1)
expert = M.expert_policy(grid)
states, actions = M.sample_trajectories(grid, expert, 3, np.random.default_rng(4))
got = bc_counting(states, actions, grid.n_states, grid.n_actions)
assert_shape(got, (grid.n_states, grid.n_actions), name="bc_counting policy")
assert_probability_vectors(got, name="bc_counting policy rows pi(. | s)")
unvisited = np.setdiff1d(np.arange(grid.n_states), states[:, :-1])
assert len(unvisited) > 0
assert_close(got[unvisited], 0.25, name="rows of unvisited states")
### BEGIN HIDDEN TESTS
_rng = np.random.default_rng(1001)
_mdp = M.random_mdp(9, 5, horizon=3, rng=_rng, zero_fraction=0.7)
_s, _a = M.sample_trajectories(_mdp, M.random_policy(_mdp, rng=_rng), 4, _rng)
_got = bc_counting(_s, _a, 9, 5)
assert_probability_vectors(_got, name="hidden: rows, S = 9, A = 5")
_unv = np.setdiff1d(np.arange(9), _s[:, :-1])
assert len(_unv) > 0
assert_close(_got[_unv], 0.2, name="hidden: unvisited rows, A = 5")
_got_t = bc_counting(_s, _a, 9, 5, time_indexed=True)
assert_probability_vectors(_got_t, name="hidden: time-indexed rows")
_unv_t0 = np.setdiff1d(np.arange(9), _s[:, 0])
assert_close(_got_t[0, _unv_t0], 0.2, name="hidden: unvisited (t=0, s) rows")
### END HIDDEN TESTS

# %% tests id=test_bc_counting_maximises_likelihood points=2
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
pi_hat = bc_counting(states, actions, 4, 3)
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
_hat = bc_counting(_s, _a, 6, 4)
_best = data_log_likelihood(_hat, _s, _a)
for _i in range(100):
    _other = _rng.dirichlet(np.ones(4), size=6) if _i % 2 else 0.9 * _hat + 0.1 * _rng.dirichlet(np.ones(4), size=6)
    assert _best >= data_log_likelihood(_other, _s, _a), "hidden: a perturbation beats the counted policy"
### END HIDDEN TESTS

# %% tests id=test_bc_counting_time_indexed points=1
# time_indexed=True counts each step separately: shape (T, S, A).
# Step 0 saw (0, 1) and (0, 0); step 1 saw (1, 0) and (0, 1).
states = np.array([[0, 1, 1], [0, 0, 1]])
actions = np.array([[1, 0], [0, 1]])
got = bc_counting(states, actions, 3, 2, time_indexed=True)
assert_shape(got, (2, 3, 2), name="time-indexed bc_counting policy (T, S, A)")
assert_close(got[0], [[0.5, 0.5], [0.5, 0.5], [0.5, 0.5]], name="step 0 (state 0: one of each; 1, 2 unvisited)")
assert_close(got[1], [[0.0, 1.0], [1.0, 0.0], [0.5, 0.5]], name="step 1")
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
assert_close(bc_counting(_s, _a, 5, 3, time_indexed=True), _count_oracle(_s, _a, 5, 3, time_indexed=True),
             name="hidden: time-indexed counts of random demonstrations")
### END HIDDEN TESTS
