# %% [markdown]
# # Exercise 04: DAgger, from the mixture policy to a budget you design
#
# Lecture 04 ran DAgger on two cart tasks with fixed settings. Here you build it yourself, on the
# noisy cart-pole of units 02 and 04 (the expert acts on the true state, the learner sees it through
# noise): you implement
#
# 1. `Constant`, `FirstThenZero`, `Exponential`, `Linear`: the $\beta$ schedules, as small objects
#    (the style of the `imitation` library), with their inputs checked;
# 2. `mixture_distance(mdp, expert, learner, beta)` and `distance_bound(beta, horizon)`: how far the
#    per-step mixture $\pi_\beta = \beta\pi^* + (1-\beta)\hat\pi$ takes the state distribution from the
#    learner's own, exactly on a tabular MDP, and the bound behind Ross, Gordon and Bagnell's theorem,
#    which you derive (and compute accurately for tiny $\beta$);
# 3. `dagger(...)`: the DAgger loop: the mixture per round, exactly a quota of expert labels per
#    round, aggregation, the best iterate on validation;
# 4. `design()`: an experiment you design: DAgger settings that balance the pole with **half** the
#    lecture's label budget.
#
# Test cells compare with independent truth: enumeration over the coin flips, Monte Carlo with a
# stated tolerance, high-precision arithmetic, re-run episodes, rollouts on seeds you do not see.
# Run the whole notebook top to bottom; it takes well under 10 s.
#
# Check your work: run every cell; a test cell that finishes without an error has passed. Some tests
# are hidden and run only when the notebook is graded, on other seeds, MDPs and inputs: solve the
# problem, not the examples. To grade the notebook as the autograder will, hidden tests included,
# save it and run `make check NB=work/04_dagger.ipynb` (your copy; in the student edition `NB=exercises/04_dagger/04_dagger.ipynb`) in a terminal in the course
# folder, or use the cell at the very end (in JupyterLab's terminal plain `python` may not be the
# course's environment; those two always are).

# %% nbgrader={"grade_id": "setup", "locked": true}
import math
from collections.abc import Callable
from decimal import Decimal, getcontext
from itertools import product
from typing import NamedTuple

import numpy as np

import il_course  # noqa: F401  (registers the environments, binds the test helpers)
from il_course import checks
from il_course import mdp as M
from il_course.experts import expert_for
from il_course.rollout import flatten, rollout, summarize
from il_course.tasks import POLE, LinearPolicy

POLE_ID, NOISE = POLE.env_id, dict(POLE.env_kwargs)  # il_course/CartPole-v0 with observation noise
EXPERT = expert_for(POLE_ID)  # the LQR expert, acting on the true state (expert.uses_state is True)


def least_squares(obs, labels):
    """The learner of this exercise: a LinearPolicy fitted by least squares, labels ~ obs @ gain + intercept.

    obs (N, 4), labels (N, 1) -> LinearPolicy (a callable (n, 4) -> (n, 1) float32)."""
    coef = np.linalg.lstsq(np.c_[obs, np.ones(len(obs))], labels, rcond=None)[0]
    return LinearPolicy(coef[:-1], coef[-1])


ZERO = LinearPolicy(np.zeros((4, 1)))  # a policy that never pushes: "initialise pi_hat_1 to any policy"


class Round(NamedTuple):
    """The data of one DAgger round: n labelled steps, in the order they were collected."""

    beta: float  # the beta this round executed
    obs: np.ndarray  # (n, 4) float32, what the learner observed at each step
    label: np.ndarray  # (n, 1) float32, the expert's action at the true state of that step
    act: np.ndarray  # (n, 1) float32, the action executed there (clipped to [-1, 1])
    state: np.ndarray  # (n, 4) float64, the true state
    seeds: tuple  # env seeds of the episodes the round used, in order
    lengths: tuple  # labelled steps taken from each of those episodes (they sum to n)


class DaggerResult(NamedTuple):
    policy: Callable  # the chosen learner, policies[best]
    policies: list  # pi_hat_2 .. pi_hat_{N+1}: the learner trained after each of the N rounds
    scores: list  # validate(policies[j]) for each j
    best: int  # index of the chosen learner in policies
    rounds: list  # the N Round records
    n_labels: int  # expert labels used in all rounds


quietly = checks.quietly  # f(*args) with warnings silenced: a harmless warning must not cost a correct answer


def raises_value_error(make) -> bool:
    """True if make() raises a ValueError, False if it returns; another exception fails the test with its name."""
    try:
        with checks.silenced():
            make()
    except ValueError:
        return True
    except Exception as err:  # another exception type is a wrong answer, not a crash of the test
        raise AssertionError(f"expected a ValueError, got {type(err).__name__}: {err}") from None
    return False


def first_then_zero(i):
    """The tests' own schedule (so that part 3 is checked whatever part 1 does): 1 in round 1, then 0."""
    return 1.0 if i == 1 else 0.0


def success(policy, n, seed):
    """Success rate of policy over n episodes of the noisy cart-pole from env seed `seed`."""
    return summarize(rollout(POLE_ID, policy, n, seed=seed, env_kwargs=NOISE)).success_rate


# %% [markdown]
# ## 1. $\beta$ schedules
#
# Round $i = 1, 2, \dots$ of DAgger executes $\pi_i = \beta_i \pi^* + (1 - \beta_i)\hat\pi_i$. A
# schedule is a small object you call with the round: `schedule(i)` returns $\beta_i$ as a float
# in $[0, 1]$. Implement four:
#
# | class | $\beta_i$ |
# |---|---|
# | `Constant(beta)` | $\beta$ in every round |
# | `FirstThenZero()` | 1 in round 1 (expert demonstrations), 0 afterwards |
# | `Exponential(p)` | $p^{\,i-1}$ (so $\beta_1 = 1$) |
# | `Linear(n_rounds)` | $\max(0, 1 - (i-1)/n)$: from 1 in round 1 down to 0 in round $n + 1$ and after |
#
# Each checks its inputs when it is made: `beta` and `p` must be real numbers in $[0, 1]$ and
# `n_rounds` an int $\ge 1$; otherwise raise a `ValueError` that says what was wrong. Calling with
# anything but an int $i \ge 1$ raises a `ValueError` too. "An int" means a Python or numpy integer;
# a bool is not one here (`True` is not a round number, nor a number of rounds), and neither is a
# string. Plain classes with their own `__init__` (as given) or `@dataclass` classes that check
# their inputs in `__post_init__` both work. The grader carries what your answer cells define into
# the tests; the few things it cannot carry (an iterator object, a `@dataclass(slots=True)`, ...)
# are named, with how to rewrite them, in a "note (grader)" that `make check` prints under its
# score table.

# %% nbgrader={"grade_id": "beta_schedules", "solution": true}
def _check_round(i) -> int:
    """i as an int if it is a round number (an int >= 1, not a bool); otherwise a ValueError."""
    ### BEGIN SOLUTION
    # dtype kinds, not isinstance: "i"/"u" are Python and numpy ints; a bool is kind "b", a string "U"
    if np.ndim(i) != 0 or np.asarray(i).dtype.kind not in "iu" or i < 1:
        raise ValueError(f"rounds are numbered 1, 2, ...: got {i!r}")
    return int(i)
    ### END SOLUTION


def _check_probability(x, name: str) -> float:
    """x as a float if it is a real number in [0, 1] (not a bool); otherwise a ValueError naming it."""
    ### BEGIN SOLUTION
    if np.ndim(x) != 0 or np.asarray(x).dtype.kind not in "iuf" or not 0.0 <= x <= 1.0:  # nan fails too
        raise ValueError(f"{name} must be a number in [0, 1], got {x!r}")
    return float(x)
    ### END SOLUTION


class Constant:
    """beta_i = beta in every round."""

    def __init__(self, beta: float):
        ### BEGIN SOLUTION
        self.beta = _check_probability(beta, "beta")
        ### END SOLUTION

    def __call__(self, i: int) -> float:
        ### BEGIN SOLUTION
        _check_round(i)
        return self.beta
        ### END SOLUTION


class FirstThenZero:
    """beta_1 = 1, then beta_i = 0."""

    def __call__(self, i: int) -> float:
        ### BEGIN SOLUTION
        return 1.0 if _check_round(i) == 1 else 0.0
        ### END SOLUTION


class Exponential:
    """beta_i = p ** (i - 1)."""

    def __init__(self, p: float):
        ### BEGIN SOLUTION
        self.p = _check_probability(p, "p")
        ### END SOLUTION

    def __call__(self, i: int) -> float:
        ### BEGIN SOLUTION
        return float(self.p ** (_check_round(i) - 1))
        ### END SOLUTION


class Linear:
    """beta_i = max(0, 1 - (i - 1) / n_rounds)."""

    def __init__(self, n_rounds: int):
        ### BEGIN SOLUTION
        if np.ndim(n_rounds) != 0 or np.asarray(n_rounds).dtype.kind not in "iu" or n_rounds < 1:
            raise ValueError(f"n_rounds must be an int >= 1, got {n_rounds!r}")
        self.n_rounds = int(n_rounds)
        ### END SOLUTION

    def __call__(self, i: int) -> float:
        ### BEGIN SOLUTION
        return max(0.0, 1.0 - (_check_round(i) - 1) / self.n_rounds)
        ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_beta_schedules_values", "points": 2}
def values(schedule, n=6):
    out = [schedule(i) for i in range(1, n + 1)]
    for i, b in enumerate(out, start=1):
        assert isinstance(b, float), f"{schedule!r}({i}) must return a float, got {type(b).__name__}"
    return out


checks.assert_close(values(Constant(0.3)), [0.3] * 6, name="Constant(0.3)(1..6)")
checks.assert_close(values(FirstThenZero()), [1, 0, 0, 0, 0, 0], name="FirstThenZero()(1..6)")
checks.assert_close(values(Exponential(0.5)), [1, 0.5, 0.25, 0.125, 0.0625, 0.03125],
                    name="Exponential(0.5)(1..6): p ** (i - 1), so beta_1 = 1")
checks.assert_close(values(Linear(4)), [1, 0.75, 0.5, 0.25, 0, 0],
                    name="Linear(4)(1..6): 1 - (i - 1) / 4, never below 0")
### BEGIN HIDDEN TESTS
checks.assert_close(values(Constant(1), 3), [1.0] * 3, name="hidden: Constant(1)")
checks.assert_close(values(Constant(0.0), 3), [0.0] * 3, name="hidden: Constant(0.0)")
checks.assert_close(values(Exponential(0.0), 4), [1, 0, 0, 0], name="hidden: Exponential(0.0)")
checks.assert_close(values(Exponential(1.0), 3), [1, 1, 1], name="hidden: Exponential(1.0)")
checks.assert_close([Exponential(0.9)(i) for i in (1, 11, 101)], [1, 0.9**10, 0.9**100], rtol=1e-12,
                    name="hidden: Exponential(0.9) at i = 1, 11, 101")
checks.assert_close(values(Linear(1), 3), [1, 0, 0], name="hidden: Linear(1)")
checks.assert_close([Linear(7)(i) for i in (1, 2, 7, 8, 9, 1000)], [1, 6 / 7, 1 / 7, 0, 0, 0], rtol=1e-12,
                    name="hidden: Linear(7)")
checks.assert_close([FirstThenZero()(i) for i in (1, 2, 50)], [1, 0, 0], name="hidden: FirstThenZero at 1, 2, 50")
checks.assert_close(Constant(0.25)(np.int64(3)), 0.25, name="hidden: a numpy int round")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_beta_schedules_check_inputs", "points": 1}
for make, what in [(lambda: Constant(1.5), "Constant(1.5)"), (lambda: Constant(-0.1), "Constant(-0.1)"),
                   (lambda: Exponential(2), "Exponential(2)"), (lambda: Linear(0), "Linear(0)"),
                   (lambda: Linear(2.5), "Linear(2.5)"), (lambda: FirstThenZero()(0), "FirstThenZero()(0)"),
                   (lambda: Exponential(0.5)(0), "Exponential(0.5)(0): rounds start at 1"),
                   (lambda: Constant(0.5)(1.5), "Constant(0.5)(1.5)"), (lambda: Constant("0.3"), "Constant('0.3')"),
                   (lambda: Linear(True), "Linear(True)"), (lambda: Constant(0.5)(True), "Constant(0.5)(True)")]:
    assert raises_value_error(make), f"{what} must raise a ValueError"
checks.assert_close(Exponential(0.5)(np.int64(2)), 0.5, name="Exponential(0.5)(np.int64(2)): a numpy int is a round")
### BEGIN HIDDEN TESTS
for make, what in [(lambda: Constant(float("nan")), "Constant(nan)"),
                   (lambda: Exponential(-1e-9), "Exponential(-1e-9)"), (lambda: Constant("0.5"), "Constant('0.5')"),
                   (lambda: Linear(True), "Linear(True)"),
                   (lambda: Linear(3)(-2), "Linear(3)(-2)"), (lambda: Linear(3)(True), "Linear(3)(True)"),
                   (lambda: Constant(True), "Constant(True)")]:
    assert raises_value_error(make), f"hidden: {what} must raise a ValueError"
### END HIDDEN TESTS

# %% [markdown]
# ## 2. How far the mixture drifts: exactly, and the bound
#
# Ross, Gordon and Bagnell's theorem rests on one fact: the data of round $i$ come from the states
# of the *executed* mixture $\pi_i$, and those are close to the learner's own when $\beta_i$ is
# small. Make it exact. On a tabular MDP (unit 01's conventions: `mdp.P` $(S, A, S)$, `mdp.p0`,
# `mdp.horizon` $= T$; policies $(S, A)$ or time-indexed $(T, S, A)$), the mixture flips a coin
# at **every step**, independently: with probability $\beta$ it takes the expert's action, else
# the learner's.
#
# **Derive** (write it in the markdown cell below; it is not graded, the code is):
#
# 1. that this coin-flipping policy has the same state distributions $p_t(\cdot \mid \pi_\beta)$
#    as a single policy, which one, and why that needs the coin to be independent of the state
#    and of the past. (Which distribution would a coin flipped once per *episode* give?)
# 2. that $\| p_t(\cdot \mid \pi_\beta) - p_t(\cdot \mid \hat\pi) \|_1 \le 2\,\big(1 - (1 - \beta)^t\big)$
#    for every $t = 0, \dots, T$. Hint: on the event "the coin chose the learner at steps
#    $0, \dots, t-1$" the two processes have the same distribution.
# 3. that the bound is attained: construct an MDP, expert and learner where it holds with equality
#    for every $t$ (a test builds its own such MDP; yours is for you).
#
# Then implement `mixture_distance` (exact, for stationary or time-indexed policies) and
# `distance_bound`. The bound must be accurate to a relative $10^{-10}$ even for
# $\beta = 10^{-12}$ and $t$ up to $10^{6}$, where $1 - (1 - \beta)^t$ computed as written loses
# most of its digits (think about what `1 - 1e-12` rounds to); and exactly right at $\beta = 0$
# and $\beta = 1$, $t = 0$ included.

# %% [markdown]
# *Your derivation here.*

# %% nbgrader={"grade_id": "mixture_distance", "solution": true}
def mixture_distance(mdp, expert, learner, beta: float) -> np.ndarray:
    """||p_t(. | pi_beta) - p_t(. | learner)||_1 for t = 0 .. T, exactly.

    Args:
        mdp: TabularMDP with P (S, A, S), p0 (S,), horizon T.
        expert, learner: (S, A) stationary or (T, S, A) time-indexed policies (either may be either).
        beta: the probability that the mixture takes the expert's action, at every step, in [0, 1].

    Returns:
        (T+1,) float64, the L1 distance between the two state distributions at each step (0 at t = 0).
    """
    ### BEGIN SOLUTION
    T = mdp.horizon

    def time_indexed(pi):
        pi = np.asarray(pi, dtype=float)
        return pi if pi.ndim == 3 else np.broadcast_to(pi, (T,) + pi.shape)

    ex, le = time_indexed(expert), time_indexed(learner)
    mix = beta * ex + (1.0 - beta) * le  # the per-step coin is this one (time-indexed) policy
    p_mix, p_learner = np.empty((T + 1, mdp.n_states)), np.empty((T + 1, mdp.n_states))
    p_mix[0] = p_learner[0] = mdp.p0
    for t in range(T):
        p_mix[t + 1] = np.einsum("s,sa,sap->p", p_mix[t], mix[t], mdp.P)
        p_learner[t + 1] = np.einsum("s,sa,sap->p", p_learner[t], le[t], mdp.P)
    return np.abs(p_mix - p_learner).sum(axis=1)
    ### END SOLUTION


# %% nbgrader={"grade_id": "distance_bound", "solution": true}
def distance_bound(beta: float, horizon: int) -> np.ndarray:
    """2 (1 - (1 - beta)^t) for t = 0 .. horizon.

    Args:
        beta: in [0, 1].
        horizon: T >= 0.

    Returns:
        (horizon + 1,) float64; accurate to a relative 1e-10 for any beta in [0, 1] and t up to 1e6.
    """
    ### BEGIN SOLUTION
    t = np.arange(horizon + 1, dtype=float)
    if beta == 1.0:  # log1p(-1) = -inf, and 0 * -inf is nan: the coin picks the expert at step 0
        return np.where(t == 0, 0.0, 2.0)
    return -2.0 * np.expm1(t * np.log1p(-beta))  # (1 - beta)^t = exp(t log(1 - beta)), without cancellation
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_mixture_distance_by_hand", "points": 1}
# Two states, horizon 1: p1 of the mixture is p0 K_mix with K_mix = beta K_expert + (1 - beta) K_learner.
two = M.TabularMDP(P=np.array([[[1.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [0.0, 1.0]]]), p0=np.array([1.0, 0.0]), horizon=1)
d = quietly(mixture_distance, two, np.array([[0.0, 1.0], [0.0, 1.0]]), np.array([[1.0, 0.0], [1.0, 0.0]]), 0.3)
checks.assert_shape(d, (2,), name="mixture_distance on a 2-state MDP with horizon 1: (T+1,)")
checks.assert_close(d, [0.0, 0.6], name="mixture_distance: expert always moves to state 1, learner stays; beta = 0.3")
### BEGIN HIDDEN TESTS
_to_1, _stay = np.array([[0.0, 1.0], [0.0, 1.0]]), np.array([[1.0, 0.0], [1.0, 0.0]])
_half = np.array([[0.5, 0.5], [1.0, 0.0]])
checks.assert_close(quietly(mixture_distance, two, _to_1, _stay, 0.0), [0.0, 0.0],
                    name="hidden: beta = 0 is the learner itself")
checks.assert_close(quietly(mixture_distance, two, _to_1, _half, 1.0), [0.0, 1.0],
                    name="hidden: beta = 1 is the expert")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_mixture_distance_against_the_coins", "points": 2}
# Independent truth: enumerate every sequence of coin flips c_0 .. c_{T-1} (probability
# beta^(#expert) (1 - beta)^(#learner)); each sequence is a time-indexed policy whose state
# distributions we propagate exactly.
def by_coins(mdp, expert, learner, beta):
    T = mdp.horizon
    ex = np.broadcast_to(expert, (T,) + np.shape(expert)[-2:]) if np.ndim(expert) == 2 else expert
    le = np.broadcast_to(learner, (T,) + np.shape(learner)[-2:]) if np.ndim(learner) == 2 else learner
    total = np.zeros((T + 1, mdp.n_states))
    for coins in product((0, 1), repeat=T):
        weight = math.prod(beta if c else 1 - beta for c in coins)
        p = mdp.p0.copy()
        total[0] += weight * p
        for t, c in enumerate(coins):
            p = np.einsum("s,sa,sap->p", p, ex[t] if c else le[t], mdp.P)
            total[t + 1] += weight * p
    p = mdp.p0.copy()
    own = [p]
    for t in range(T):
        p = np.einsum("s,sa,sap->p", p, le[t], mdp.P)
        own.append(p)
    return np.abs(total - np.array(own)).sum(axis=1)


rng = np.random.default_rng(0)
mdp = M.random_mdp(4, 3, horizon=5, rng=rng, zero_fraction=0.4)
expert, learner = M.random_policy(mdp, rng=rng), M.random_policy(mdp, rng=rng)
got = quietly(mixture_distance, mdp, expert, learner, 0.3)
checks.assert_shape(got, (6,), name="mixture_distance: (T+1,)")
checks.assert_close(got, by_coins(mdp, expert, learner, 0.3), rtol=1e-9, atol=1e-12,
                    name="mixture_distance against every sequence of coin flips (beta = 0.3)")
learner_t = M.random_policy(mdp, rng=rng, time_indexed=True)  # (T, S, A): another policy at every step
checks.assert_close(quietly(mixture_distance, mdp, expert, learner_t, 0.6), by_coins(mdp, expert, learner_t, 0.6),
                    rtol=1e-9, atol=1e-12, name="mixture_distance with a time-indexed learner (beta = 0.6)")
### BEGIN HIDDEN TESTS
for _seed, _beta, _ti in [(11, 0.7, (True, False)), (12, 0.05, (False, True)), (13, 0.5, (True, True))]:
    _rng = np.random.default_rng(_seed)
    _mdp = M.random_mdp(3, 2, horizon=6, rng=_rng, zero_fraction=0.3)
    _ex = M.random_policy(_mdp, rng=_rng, time_indexed=_ti[0])
    _le = M.random_policy(_mdp, rng=_rng, time_indexed=_ti[1])
    checks.assert_close(quietly(mixture_distance, _mdp, _ex, _le, _beta), by_coins(_mdp, _ex, _le, _beta), rtol=1e-9,
                        atol=1e-12, name=f"hidden: against the coins, seed {_seed}, beta {_beta}, time-indexed {_ti}")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_distance_bound_holds_and_is_tight", "points": 2}
# On random MDPs the exact distance never exceeds the bound; on a "trapdoor" (the expert's
# action drops into a state the learner never reaches) it equals the bound at every step.
b = quietly(distance_bound, 0.1, 8)
checks.assert_shape(b, (9,), name="distance_bound(0.1, 8): (horizon + 1,)")
checks.assert_close(b, [2 * (1 - 0.9**t) for t in range(9)], rtol=1e-12, name="distance_bound(0.1, 8)")
checks.assert_close(quietly(distance_bound, 1.0, 3), [0, 2, 2, 2], name="distance_bound(1, 3): 0 at t = 0")
checks.assert_close(quietly(distance_bound, 0.0, 2), [0, 0, 0], name="distance_bound(0, 2)")
checks.assert_shape(quietly(distance_bound, 0.5, 0), (1,), name="distance_bound(0.5, 0): horizon 0")
rng = np.random.default_rng(1)
for _ in range(20):
    mdp = M.random_mdp(5, 3, horizon=12, rng=rng, zero_fraction=0.5)
    beta = rng.uniform(0, 0.5)
    exact = quietly(mixture_distance, mdp, M.random_policy(mdp, rng=rng), M.random_policy(mdp, rng=rng), beta)
    assert np.all(exact <= quietly(distance_bound, beta, 12) + 1e-12), \
        f"the exact distance exceeds the bound at beta = {beta:.3f}"
trap = np.zeros((2, 2, 2))
trap[0, 0, 0] = trap[0, 1, 1] = trap[1, :, 1] = 1.0  # state 0: action 0 stays, action 1 falls into state 1 for good
trapdoor = M.TabularMDP(P=trap, p0=np.array([1.0, 0.0]), horizon=10)
falls, stays = np.array([[0.0, 1.0], [0.0, 1.0]]), np.array([[1.0, 0.0], [1.0, 0.0]])
checks.assert_close(quietly(mixture_distance, trapdoor, falls, stays, 0.2), quietly(distance_bound, 0.2, 10),
                    rtol=1e-12, atol=1e-15, name="the trapdoor: the distance equals the bound")
### BEGIN HIDDEN TESTS
checks.assert_close(quietly(distance_bound, 0.0, 5), np.zeros(6), name="hidden: beta = 0")
checks.assert_close(quietly(distance_bound, 1.0, 4), [0, 2, 2, 2, 2], name="hidden: beta = 1 (0 at t = 0)")
checks.assert_shape(quietly(distance_bound, 0.3, 0), (1,), name="hidden: horizon 0")
checks.assert_close(quietly(mixture_distance, M.TabularMDP(P=trap, p0=np.array([1.0, 0.0]), horizon=30), falls, stays,
                            0.03), quietly(distance_bound, 0.03, 30), rtol=1e-12, atol=1e-15,
                    name="hidden: the trapdoor, beta = 0.03, T = 30")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_distance_bound_tiny_beta", "points": 2}
# The truth in 50-digit decimal arithmetic: 2 (1 - exp(t ln(1 - beta))), beta and t exact.
getcontext().prec = 50


def bound_decimal(beta, t):
    return float(2 * (1 - (t * (1 - Decimal(beta)).ln()).exp())) if t else 0.0


t = np.array([0, 1, 10, 1000, 10**5, 10**6])
got = quietly(distance_bound, 1e-12, 10**6)[t]
checks.assert_close(got, [bound_decimal(1e-12, int(s)) for s in t], rtol=1e-10, atol=0,
                    name="distance_bound(1e-12, 1e6) at t = 0, 1, 10, 1e3, 1e5, 1e6")
### BEGIN HIDDEN TESTS
for _beta in (3e-15, 2.5e-9, 0.37, 1 - 1e-9):
    _t = np.array([0, 1, 7, 12345, 200_000])
    checks.assert_close(quietly(distance_bound, _beta, 200_000)[_t], [bound_decimal(_beta, int(s)) for s in _t],
                        rtol=1e-10, atol=1e-300, name=f"hidden: distance_bound({_beta}, 200 000)")
### END HIDDEN TESTS

# %% [markdown]
# ## 3. The DAgger loop
#
# Implement `dagger` for a learner fitted by `fit(obs, labels) -> policy` (here `least_squares`).
# With $N$ = `len(round_labels)`, for rounds $i = 1, \dots, N$:
#
# 1. $\beta_i$ = `schedule(i)`; a value outside $[0, 1]$ is a `ValueError` naming the round;
# 2. run episodes of the mixture of the expert and the current learner $\hat\pi_i$ (round 1's
#    learner is `initial_policy`) on `env_id` with `env_kwargs`, each at most `episode_steps`
#    steps, with the expert labelling every visited state:
#    `rollout(env_id, learner, n, seed=..., expert=expert, beta=beta_i, max_steps=episode_steps,
#    env_kwargs=env_kwargs)`;
# 3. keep **exactly** `round_labels[i-1]` labelled steps: whole episodes in the order of their
#    seeds, the last one cut where the quota is reached. An episode can end early (the pole
#    falls): then run more. Env seeds start at `seed` and are never used twice, in this round or
#    any other;
# 4. aggregate: $\hat\pi_{i+1}$ = `fit(obs, labels)` on the data of rounds $1..i$ together, in the
#    order collected;
# 5. score $\hat\pi_{i+1}$ with `validate(policy)` (a float, higher is better), exactly once.
#
# Return a `DaggerResult` (defined in the setup cell): the learner with the highest score among
# $\hat\pi_2, \dots, \hat\pi_{N+1}$ (ties go to the **later** one, trained on more data), all of
# them, their scores, the chosen index, one `Round` per round and the total number of labels.
# `round_labels` must be a non-empty list of ints $\ge 1$ and `episode_steps` an int $\ge 1$
# (`ValueError` otherwise).

# %% nbgrader={"grade_id": "dagger", "solution": true}
def dagger(expert, fit, schedule, round_labels, *, validate, seed: int, initial_policy, episode_steps: int,
           env_id: str = POLE_ID, env_kwargs: dict | None = None) -> DaggerResult:
    """DAgger with a quota of expert labels per round and the best iterate on validation.

    Args:
        expert: labels every visited state (and acts with probability beta_i).
        fit: fit(obs (n, obs_dim), labels (n, act_dim)) -> a learner policy.
        schedule: schedule(i) -> beta_i in [0, 1], for rounds i = 1 .. N.
        round_labels: the N quotas of expert labels, ints >= 1.
        validate: validate(policy) -> float, higher is better.
        seed: the first env seed; every episode gets a new one.
        initial_policy: pi_hat_1.
        episode_steps: the cap on every episode's length.
        env_id, env_kwargs: the environment (default: the noisy cart-pole, NOISE if env_kwargs is None).

    Returns:
        DaggerResult(policy, policies, scores, best, rounds, n_labels).
    """
    ### BEGIN SOLUTION
    env_kwargs = NOISE if env_kwargs is None else env_kwargs
    quotas = list(round_labels)
    def is_count(n):  # an int >= 1 (Python or numpy; not a bool, a float or a string)
        return np.ndim(n) == 0 and np.asarray(n).dtype.kind in "iu" and n >= 1

    if not quotas or not all(is_count(q) for q in quotas):
        raise ValueError(f"round_labels must be a non-empty list of ints >= 1, got {round_labels!r}")
    if not is_count(episode_steps):
        raise ValueError(f"episode_steps must be an int >= 1, got {episode_steps!r}")
    learner, next_seed = initial_policy, seed
    rounds, policies, scores, data = [], [], [], []
    for i, quota in enumerate(quotas, start=1):
        beta = schedule(i)
        if not 0.0 <= beta <= 1.0:
            raise ValueError(f"schedule({i}) = {beta!r}: beta must be in [0, 1]")
        parts, seeds, lengths, got = [], [], [], 0
        while got < quota:
            n = max(1, -(-(quota - got) // episode_steps))  # as many episodes as a full-length run needs
            for traj in rollout(env_id, learner, n, seed=next_seed, expert=expert, beta=beta,
                                max_steps=episode_steps, env_kwargs=env_kwargs):
                take = min(len(traj), quota - got)
                if take > 0:
                    parts.append((traj.obs[:take], traj.label[:take], traj.act[:take], traj.state[:take]))
                    seeds.append(traj.seed)
                    lengths.append(take)
                    got += take
            next_seed += n
        obs, label, act, state = (np.concatenate(x) for x in zip(*parts))
        rounds.append(Round(float(beta), obs, label, act, state, tuple(seeds), tuple(lengths)))
        data.append((obs, label))
        learner = fit(np.concatenate([o for o, _ in data]), np.concatenate([a for _, a in data]))
        policies.append(learner)
        scores.append(float(validate(learner)))
    best = len(scores) - 1 - int(np.argmax(scores[::-1]))
    return DaggerResult(policies[best], policies, scores, best, rounds, sum(len(r.label) for r in rounds))
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_dagger_labels_learner_states_and_aggregates", "points": 2}
# A recording fit: it keeps a copy of every data set it is given.
calls = []


def recording_fit(obs, labels):
    calls.append((np.array(obs), np.array(labels)))
    return least_squares(obs, labels)


result = quietly(dagger, EXPERT, recording_fit, first_then_zero, [100, 60, 60], validate=lambda p: 0.0, seed=1000,
                 initial_policy=ZERO, episode_steps=50)
assert isinstance(result, DaggerResult), f"dagger must return a DaggerResult, got {type(result).__name__}"
assert len(result.rounds) == 3 and len(result.policies) == 3 and len(calls) == 3, (
    f"3 rounds: 3 Round records, 3 learners, 3 calls of fit; got {len(result.rounds)}, {len(result.policies)}, "
    f"{len(calls)}")
for i, r in enumerate(result.rounds, start=1):
    checks.assert_close(r.label, EXPERT(r.state), rtol=1e-6, atol=1e-7, name=f"round {i}: labels = expert(true state)")
    seen = np.concatenate([x.obs for x in result.rounds[:i]]), np.concatenate([x.label for x in result.rounds[:i]])
    checks.assert_close(calls[i - 1][0], seen[0], name=f"fit's observations after round {i} (rounds 1..{i}, in order)")
    checks.assert_close(calls[i - 1][1], seen[1], name=f"fit's labels after round {i} (rounds 1..{i}, in order)")
checks.assert_close(result.rounds[0].act, np.clip(result.rounds[0].label, -1, 1), rtol=1e-6, atol=1e-7,
                    name="round 1 (beta_1 = 1): the expert's actions are executed")
assert all(n <= 50 for r in result.rounds for n in r.lengths), "episodes are capped at episode_steps = 50"
for i in (2, 3):  # beta = 0: the learner trained after round i - 1 drove
    r, driver = result.rounds[i - 1], result.policies[i - 2]
    checks.assert_close(r.act, np.clip(driver(r.obs), -1, 1), rtol=1e-5, atol=1e-6,
                        name=f"round {i} (beta = 0): executed = the learner pi_hat_{i}'s action at what it observed")
    residual = (r.obs - r.state).std(axis=0) / POLE.env_kwargs["obs_noise"]
    assert np.all((residual > 0.7) & (residual < 1.3)), f"round {i}: the learner must observe through the noise (NOISE)"
### BEGIN HIDDEN TESTS
calls.clear()
_r = quietly(dagger, EXPERT, recording_fit, lambda i: 0.0, [70, 70], validate=lambda p: 0.0, seed=2_000_000,
             initial_policy=LinearPolicy([[0.5], [1.0], [6.0], [2.0]]), episode_steps=30)
checks.assert_close(_r.rounds[0].act, np.clip(LinearPolicy([[0.5], [1.0], [6.0], [2.0]])(_r.rounds[0].obs), -1, 1),
                    rtol=1e-5, atol=1e-6, name="hidden: round 1 with beta = 0 is driven by initial_policy")
checks.assert_close(calls[1][0], np.concatenate([_r.rounds[0].obs, _r.rounds[1].obs]), name="hidden: aggregation")
assert all(n <= 30 for n in _r.rounds[0].lengths), "hidden: episodes are capped at episode_steps"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_dagger_beta_one_is_behavior_cloning", "points": 1}
# beta = 1 in every round: the expert drives, the data are expert demonstrations, the same as
# rollout(env, EXPERT, ...) from the same seeds records.
result = quietly(dagger, EXPERT, least_squares, lambda i: 1.0, [80, 50], validate=lambda p: 0.0, seed=3000,
                 initial_policy=ZERO, episode_steps=40)
for i, r in enumerate(result.rounds, start=1):
    checks.assert_close(r.act, np.clip(r.label, -1, 1), rtol=1e-6, atol=1e-7,
                        name=f"round {i}: beta = 1, the expert acts")
demos = [rollout(POLE_ID, EXPERT, 1, seed=s, expert=EXPERT, max_steps=40, env_kwargs=NOISE)[0]
         for s in result.rounds[0].seeds]
demo_obs = np.concatenate([t.obs[:n] for t, n in zip(demos, result.rounds[0].lengths)])
checks.assert_close(result.rounds[0].obs, demo_obs, rtol=1e-6, atol=1e-7,
                    name="round 1 with beta = 1 = expert demonstrations from the same env seeds")

# %% nbgrader={"grade": true, "grade_id": "test_dagger_executes_the_mixture_per_step", "points": 2}
# One round with beta = 0.3 and a learner that never pushes: the executed action is the expert's on
# a fraction beta of the steps (2000 steps: within 4 standard errors), and the coin is flipped at
# every step, so every episode of 20 steps or more has steps of both kinds.
result = quietly(dagger, EXPERT, least_squares, lambda i: 0.3, [2000], validate=lambda p: 0.0, seed=4000,
                 initial_policy=ZERO, episode_steps=50)
r = result.rounds[0]
expert_acted = np.abs(r.act[:, 0] - np.clip(r.label[:, 0], -1, 1)) < 1e-6
tolerance = 4 * math.sqrt(0.3 * 0.7 / len(expert_acted))
assert abs(expert_acted.mean() - 0.3) <= tolerance, (
    f"the expert acted at {100 * expert_acted.mean():.1f}% of the steps, expected 30% +- {100 * tolerance:.1f}%: pass "
    "beta to rollout (it flips the coin at every step)")
starts = np.cumsum((0,) + r.lengths)
for a, b in zip(starts[:-1], starts[1:]):
    if b - a >= 20:
        assert 0 < expert_acted[a:b].sum() < b - a, \
            "a whole episode of one kind: the coin must be flipped at every step"
### BEGIN HIDDEN TESTS
_r = quietly(dagger, EXPERT, least_squares, lambda i: 0.75, [1500], validate=lambda p: 0.0, seed=5_000_000,
             initial_policy=ZERO, episode_steps=25).rounds[0]
_f = (np.abs(_r.act[:, 0] - np.clip(_r.label[:, 0], -1, 1)) < 1e-6).mean()
assert abs(_f - 0.75) <= 4 * math.sqrt(0.75 * 0.25 / 1500), f"hidden: beta = 0.75, the expert acted at {100 * _f:.1f}%"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_dagger_counts_the_labels", "points": 2}
# A learner that always pushes right drops the pole within about half a second: every round needs
# several episodes, and keeps exactly its quota; all but the last are used whole.
push = LinearPolicy(np.zeros((4, 1)), 1.0)
result = quietly(dagger, EXPERT, lambda o, a: push, lambda i: 0.0, [150, 90], validate=lambda p: 0.0, seed=6000,
                 initial_policy=push, episode_steps=50)
assert result.n_labels == 240, f"n_labels must be the labels used, 150 + 90 = 240, got {result.n_labels}"
all_seeds = []
for r, quota in zip(result.rounds, (150, 90)):
    assert len(r.label) == len(r.obs) == len(r.act) == len(r.state) == quota, \
        f"a round with quota {quota} must keep exactly {quota} labelled steps, got {len(r.label)}"
    assert sum(r.lengths) == quota and len(r.lengths) == len(r.seeds) >= 3, \
        f"the round's episodes: lengths {r.lengths} must sum to {quota}, one per seed, and several are needed"
    full = [len(rollout(POLE_ID, push, 1, seed=s, max_steps=50, env_kwargs=NOISE)[0]) for s in r.seeds[:-1]]
    assert list(r.lengths[:-1]) == full, \
        f"all but the last episode are used whole: lengths {r.lengths[:-1]}, episodes {full}"
    all_seeds += list(r.seeds)
assert len(set(all_seeds)) == len(all_seeds) and min(all_seeds) >= 6000, \
    f"env seeds must start at seed = 6000 and never repeat, got {all_seeds}"
assert all_seeds == sorted(all_seeds), "episodes are taken in the order of their seeds"
### BEGIN HIDDEN TESTS
_r = quietly(dagger, EXPERT, lambda o, a: push, lambda i: 0.0, [37, 1, 64], validate=lambda p: 0.0, seed=7_000_000,
             initial_policy=push, episode_steps=10)
assert [len(x.label) for x in _r.rounds] == [37, 1, 64] and _r.n_labels == 102, "hidden: quotas 37, 1, 64"
_s = [s for x in _r.rounds for s in x.seeds]
assert len(set(_s)) == len(_s) and min(_s) >= 7_000_000, "hidden: seeds never repeat"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_dagger_returns_the_best_on_validation", "points": 2}
class Scores:
    """validate() returning preset scores in call order, and recording what it was called with."""

    def __init__(self, scores):
        self.scores, self.seen = list(scores), []

    def __call__(self, policy):
        self.seen.append(policy)
        return self.scores[len(self.seen) - 1]


v = Scores([0.2, 0.9, 0.9, 0.1])
result = quietly(dagger, EXPERT, least_squares, first_then_zero, [40, 20, 20, 20], validate=v, seed=8000,
                 initial_policy=ZERO, episode_steps=20)
assert len(v.seen) == 4 and all(a is b for a, b in zip(v.seen, result.policies)), \
    "validate must be called once on each trained learner pi_hat_2 .. pi_hat_5, in order"
assert result.best == 2 and result.policy is result.policies[2], \
    f"scores 0.2, 0.9, 0.9, 0.1: the best is index 2 (ties go to the later learner), got best = {result.best}"
checks.assert_close(result.scores, [0.2, 0.9, 0.9, 0.1], name="result.scores")
### BEGIN HIDDEN TESTS
for _scores, _best in (([0.5, 0.1, 0.5], 2), ([1.0, 0.0], 0), ([0.3], 0), ([0.0, 0.2, 0.1], 1)):
    _r = quietly(dagger, EXPERT, least_squares, first_then_zero, [30] * len(_scores), validate=Scores(_scores),
                 seed=9_000_000, initial_policy=ZERO, episode_steps=30)
    assert _r.best == _best and _r.policy is _r.policies[_best], \
        f"hidden: scores {_scores}: best must be {_best}, got {_r.best}"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_dagger_checks_its_inputs", "points": 1}
def dagger_raises(seed, round_labels=(50,), episode_steps=50, schedule=first_then_zero):
    return raises_value_error(lambda: dagger(EXPERT, least_squares, schedule, list(round_labels),
                                             validate=lambda p: 0.0, seed=seed, initial_policy=ZERO,
                                             episode_steps=episode_steps))


for kwargs, what in (({"round_labels": []}, "round_labels = []"), ({"round_labels": [50, 0]}, "a quota of 0"),
                     ({"round_labels": [30.0]}, "a float quota"), ({"episode_steps": 0}, "episode_steps = 0"),
                     ({"schedule": lambda i: 1.5}, "a schedule giving 1.5"),
                     ({"schedule": lambda i: 1.0 if i == 1 else -0.5, "round_labels": [20, 20]}, "beta_2 = -0.5")):
    assert dagger_raises(10_000, **kwargs), f"dagger with {what} must raise a ValueError"
### BEGIN HIDDEN TESTS
for kwargs, what in (({"round_labels": [2.5]}, "a float quota"), ({"schedule": lambda i: -0.01}, "beta = -0.01"),
                     ({"schedule": lambda i: 1.0 if i == 1 else 2.0, "round_labels": [20, 20]}, "beta_2 = 2")):
    assert dagger_raises(11_000, **kwargs), f"hidden: {what} must raise"
### END HIDDEN TESTS

# %% [markdown]
# ### Does your DAgger balance the pole?
#
# The lecture's settings: 400 labels of expert demonstrations, then three rounds of 200 labels
# from the learner's own 50-step episodes ($\beta$ = 1, 0, 0, 0), least squares on the aggregate,
# validation by the success rate over 10 episodes. The test asks for **at least 90% success over
# 100 held-out episodes**, and checks what the chosen learner learned: its squared error against
# the expert's labels **on the states it visits itself** must be well below BC's on BC's own states
# (BC: the same least squares on 1000 labels of 20 expert demonstrations).

# %% nbgrader={"grade": true, "grade_id": "test_dagger_balances_the_pole", "points": 3}
def run_lecture_settings(seed, val_seed):
    return quietly(dagger, EXPERT, least_squares, first_then_zero, [400, 200, 200, 200],
                   validate=lambda p: success(p, 10, val_seed), seed=seed, initial_policy=ZERO, episode_steps=50)


lecture_run = run_lecture_settings(100_000, 20_000)
rate = success(lecture_run.policy, 100, 30_000)
print(f"DAgger with the lecture's settings: {100 * rate:.0f}% success over 100 held-out episodes; "
      f"validation scores {lecture_run.scores}, chosen learner {lecture_run.best}")
assert lecture_run.n_labels == 1000, f"the lecture's settings use 1000 labels, got {lecture_run.n_labels}"
assert rate >= 0.9, f"{100 * rate:.0f}% success, needs >= 90%"
### BEGIN HIDDEN TESTS
_run = run_lecture_settings(40_000_000, 41_000_000)
_rate = success(_run.policy, 100, 42_000_000)
assert _rate >= 0.9, f"hidden: on other seeds DAgger reached {100 * _rate:.0f}%, needs >= 90%"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_dagger_learned_the_expert_on_its_own_states", "points": 2}
def error_on_own_states(policy, seed):
    obs, labels = flatten(rollout(POLE_ID, policy, 20, seed=seed, expert=EXPERT, env_kwargs=NOISE))
    return float(np.mean((np.clip(policy(obs), -1, 1) - np.clip(labels, -1, 1)) ** 2))


bc = least_squares(*flatten(rollout(POLE_ID, EXPERT, 20, seed=50_000, expert=EXPERT, max_steps=50, env_kwargs=NOISE)))
dagger_error, bc_error = error_on_own_states(lecture_run.policy, 60_000), error_on_own_states(bc, 60_000)
print(f"squared error on its own states: DAgger {dagger_error:.4f}, BC {bc_error:.4f}")
assert dagger_error < 0.2 * bc_error, (
    f"DAgger's error on the states it visits ({dagger_error:.4f}) should be far below BC's on its own ({bc_error:.4f})")


# %% [markdown]
# ## 4. An experiment you design: half the labels
#
# The lecture spent 1000 labels. Choose DAgger's settings so that it balances the noisy pole with
# **at most 500 expert labels**. `design()` returns a dict with
#
# - `"schedule"`: a callable $i \mapsto \beta_i$ (one of your classes, or your own);
# - `"round_labels"`: the list of quotas (at most 500 in total, at most 10 rounds);
# - `"episode_steps"`: the cap on each episode's length (at most 500).
#
# The test runs your `dagger` with `least_squares`, `initial_policy=ZERO` and validation by the
# success over 10 episodes, on the visible seed and on three hidden ones, and counts a run as a
# success when the chosen learner balances in **at least 90% of 30 held-out episodes**. It needs
# the visible run and **at least two of the three hidden runs**. A design that works once by luck
# will not do: think about which states teach the gain (lecture 04, section 7; unit 02), measure
# your design over several seeds before you commit (the cell after the tests is yours), and write
# down why it works.

# %% nbgrader={"grade_id": "design", "solution": true}
def design() -> dict:
    """DAgger settings for the noisy cart-pole with at most 500 expert labels.

    Returns:
        {"schedule": callable i -> beta_i, "round_labels": list of ints (sum <= 500, at most 10),
         "episode_steps": int <= 500}.
    """
    ### BEGIN SOLUTION
    # One round of short expert demonstrations is enough to start from; what teaches the gain are
    # the learner's own episodes in the early rounds, when it still drops the pole and its states
    # swing far beyond the noise. Short episodes (a second) from many random starts keep the labels
    # on those swings instead of on a balanced, noise-dominated pole.
    return {"schedule": FirstThenZero(), "round_labels": [100, 100, 100, 100, 100], "episode_steps": 50}
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_design_follows_the_rules", "points": 1}
settings = design()
assert isinstance(settings, dict) and {"schedule", "round_labels", "episode_steps"} <= settings.keys(), \
    "design() must return a dict with schedule, round_labels and episode_steps"
quotas = list(settings["round_labels"])
assert 1 <= len(quotas) <= 10 and sum(quotas) <= 500, f"at most 10 rounds and 500 labels, got {quotas} ({sum(quotas)})"
assert isinstance(settings["episode_steps"], int) and 1 <= settings["episode_steps"] <= 500, \
    f"episode_steps must be an int in [1, 500], got {settings['episode_steps']!r}"
betas = [settings["schedule"](i) for i in range(1, len(quotas) + 1)]
assert all(0.0 <= b <= 1.0 for b in betas), f"the schedule's betas must be in [0, 1], got {betas}"
print(f"your design: rounds {quotas} ({sum(quotas)} labels), betas {betas}, episodes of at most "
      f"{settings['episode_steps']} steps")


# %% nbgrader={"grade": true, "grade_id": "test_design_balances_the_pole", "points": 3}
def design_balances(seed) -> float:
    s = design()
    run = quietly(dagger, EXPERT, least_squares, s["schedule"], s["round_labels"],
                  validate=lambda p: success(p, 10, seed + 1), seed=seed, initial_policy=ZERO,
                  episode_steps=s["episode_steps"])
    assert run.n_labels <= 500, f"the design used {run.n_labels} labels, at most 500"
    return success(run.policy, 30, seed + 2)


rate = design_balances(200_000)
print(f"your design: {100 * rate:.0f}% of 30 held-out episodes")
assert rate >= 0.9, f"your design balanced {100 * rate:.0f}% of the episodes, needs >= 90%"
### BEGIN HIDDEN TESTS
_rates = [design_balances(_s) for _s in (60_000_000, 70_000_000, 80_000_000)]
assert sum(_r >= 0.9 for _r in _rates) >= 2, \
    f"hidden: {[f'{100 * _r:.0f}%' for _r in _rates]}; two of three need >= 90%"
### END HIDDEN TESTS

# %%
# Your experiments (not graded): for example, try your design over several seeds.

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
    # !"{sys.executable}" -m il_course grade 04_dagger.ipynb
