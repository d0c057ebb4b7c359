# %% [markdown]
# # Unit 02 exercise: behavior cloning, and a privileged teacher diagnosed
#
# Behavior cloning (BC) fits a policy $\pi_\theta(a \mid o)$ to expert labels by maximum
# likelihood. Part 1 and 2 build a Gaussian BC learner and check it on **what it learned** (the
# held-out likelihood of the expert's labels), not only on whether the cart reaches its goal.
# Part 3 and 4 take on the failure of lecture 02, section 7: the expert acts on the true state of a
# cart-pole, the learner sees it through noise, and least squares fits a gain shrunk towards zero.
# You derive the correction, then design the demonstrations that make it reliable within a budget.
#
# You implement
#
# 1. `gaussian_nll(mean, log_std, act)`: the NLL of a diagonal Gaussian, accurate for any `log_std`;
# 2. `train_bc(demos, seed=..., steps=...)`: a BC training run that learns the expert from labels
#    recorded along a novice's episodes, within a CPU budget;
# 3. `corrected_fit(obs, labels, noise)`: least squares corrected for noise in the inputs
#    (errors-in-variables), derived from moments;
# 4. `collect_demos(seed)`: an experiment you design: at most **500 labels** from which your
#    corrected fit balances the noisy cart-pole in **at least 90% of the episodes**, on the visible
#    seed and on at least two of three hidden ones.
#
# Test cells check your code against independent truth: `torch.distributions.Normal` in float64,
# closed-form gradients, exact moments of hand-made data, Monte Carlo with a stated tolerance, and
# rollouts on seeds you do not see. The whole notebook runs in about 10 s.
#
# **Check your work** as the grader will, hidden tests included: save the notebook, then in a
# terminal in the course folder run `make check NB=work/02_behavior_cloning.ipynb` (your copy; in the student edition `NB=exercises/02_behavior_cloning/02_behavior_cloning.ipynb`)
# (or use the cell at the very end). In JupyterLab's terminal, plain `python` may not be the
# course's environment: `make check` and that cell always use the right one.

# %% nbgrader={"grade_id": "setup", "locked": true}
import math
import time

import numpy as np
import torch

import il_course  # registers the environments; binds the test helpers before any answer runs
from il_course import checks
from il_course.experts import expert_for
from il_course.rollout import evaluate, flatten, rollout
from il_course.train import fit, gaussian_mlp, input_scaling

torch.set_num_threads(1)  # small nets: one thread is faster, and results are reproducible
ENV = "il_course/CartNav-v0"
EXPERT = expert_for(ENV)  # a PD controller to the goal, acting on the true state
POLE = "il_course/CartPole-v0"
EXPERT_POLE = expert_for(POLE)  # an LQR, a* = clip(-K s), acting on the true state
NOISE_STD = np.array([0.02, 0.05, 0.02, 0.05])  # the cart-pole sensor's noise std on (x, x_dot, theta, theta_dot)
NOISE = {"obs_noise": tuple(NOISE_STD)}  # env_kwargs of the noisy cart-pole


def normal_nll_float64(mean, log_std, act):
    """The truth the tests compare with: -log N(act; mean, exp(log_std)^2) summed over the last
    axis, by torch.distributions.Normal in float64 (where nothing here over- or underflows)."""
    mean, log_std, act = (torch.as_tensor(x).double() for x in (mean, log_std, act))
    return -torch.distributions.Normal(mean, log_std.exp()).log_prob(act).sum(-1)


class LinearPolicy:
    """act = obs @ gain.T + bias: obs (N, obs_dim) -> act (N, act_dim), for rollout and evaluate."""

    def __init__(self, gain, bias):
        self.gain, self.bias = np.asarray(gain, np.float64), np.asarray(bias, np.float64)

    def __call__(self, obs):
        return (np.asarray(obs, np.float64) @ self.gain.T + self.bias).astype(np.float32)


# %% [markdown]
# ## 1. The negative log-likelihood of a diagonal Gaussian
#
# For one action $a \in \mathbb{R}^d$ with mean $\mu$ and standard deviations
# $\sigma_j = e^{\ell_j}$ ($\ell$ = `log_std`),
#
# $$-\log \mathcal{N}(a; \mu, \operatorname{diag}\sigma^2)
#   = \sum_{j=1}^{d} \Big[ \tfrac12 z_j^2 + \ell_j + \tfrac12 \log 2\pi \Big],
#   \qquad z_j = (a_j - \mu_j)\, e^{-\ell_j}.$$
#
# Derive its gradients before you code it; the tests check them:
# $\partial / \partial \mu_j = -z_j e^{-\ell_j}$ and $\partial / \partial \ell_j = 1 - z_j^2$.
#
# Write it in terms of `log_std` directly. Computing the variance first,
# `var = torch.exp(log_std) ** 2`, overflows float32 to `inf` for `log_std` above about 44 and
# underflows to 0 below about -52 (`torch.distributions.Normal` squares the scale the same way).
# The tests use float32 inputs with `log_std` as extreme as $\pm 50$, where the true NLL is an
# ordinary number.

# %% nbgrader={"grade_id": "gaussian_nll", "solution": true}
def gaussian_nll(mean: torch.Tensor, log_std: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """Negative log-density of ``act`` under N(mean, diag(exp(log_std))^2), per sample.

    Args:
        mean: (B, act_dim) tensor.
        log_std: (B, act_dim) tensor, or (act_dim,) broadcast over the batch.
        act: (B, act_dim) tensor of actions.

    Returns:
        nll: (B,) tensor, summed over the action dimensions (not averaged), differentiable with
        respect to ``mean`` and ``log_std``; finite and accurate in float32 for any log_std in
        [-50, 50].
    """
    ### BEGIN SOLUTION
    z = (act - mean) * torch.exp(-log_std)
    return (0.5 * z**2 + log_std + 0.5 * math.log(2 * math.pi)).sum(-1)
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_gaussian_nll_matches_normal", "points": 2}
# Against torch.distributions.Normal in float64: a batch (B, d), a batch of one, and a log_std of
# shape (d,) shared by the batch; d = 2 and d = 3.
gen = torch.Generator().manual_seed(0)
mean = torch.randn(5, 2, generator=gen)
log_std = torch.rand(5, 2, generator=gen) * 3 - 2  # in [-2, 1]
act = mean + torch.randn(5, 2, generator=gen) * log_std.exp()
nll = checks.quietly(gaussian_nll, mean, log_std, act)
checks.assert_shape(nll, (5,), name="gaussian_nll (one value per sample, summed over action dims)")
checks.assert_close(nll, normal_nll_float64(mean, log_std, act), rtol=1e-5, atol=1e-5, name="gaussian_nll")
checks.assert_close(checks.quietly(gaussian_nll, mean[:1], log_std[:1], act[:1]),
                    normal_nll_float64(mean[:1], log_std[:1], act[:1]), rtol=1e-5, atol=1e-5,
                    name="gaussian_nll of a batch of one, shape (1,)")
shared = torch.tensor([-1.0, 0.5, 0.0])
mean3, act3 = torch.randn(4, 3, generator=gen), torch.randn(4, 3, generator=gen)
checks.assert_close(checks.quietly(gaussian_nll, mean3, shared, act3),
                    normal_nll_float64(mean3, shared.expand(4, 3), act3),
                    rtol=1e-5, atol=1e-5, name="gaussian_nll with log_std of shape (act_dim,) = (3,)")
# one sample at its mean with unit std: the NLL is d/2 log(2 pi), here d = 2
checks.assert_close(checks.quietly(gaussian_nll, torch.zeros(1, 2), torch.zeros(1, 2), torch.zeros(1, 2)),
                    [math.log(2 * math.pi)], rtol=1e-6, name="gaussian_nll at the mean, std 1")
### BEGIN HIDDEN TESTS
for seed, (B, d) in [(11, (7, 3)), (12, (4, 1)), (13, (64, 2))]:
    gen = torch.Generator().manual_seed(seed)
    mean = torch.randn(B, d, generator=gen) * 2
    log_std = torch.rand(B, d, generator=gen) * 5 - 3  # in [-3, 2]
    act = mean + torch.randn(B, d, generator=gen) * 2 * log_std.exp()
    nll = checks.quietly(gaussian_nll, mean, log_std, act)
    checks.assert_shape(nll, (B,), name=f"gaussian_nll with B={B}, act_dim={d}")
    checks.assert_close(nll, normal_nll_float64(mean, log_std, act), rtol=1e-5, atol=1e-5,
                        name=f"gaussian_nll with B={B}, act_dim={d}")
gen = torch.Generator().manual_seed(14)
mean, act = torch.randn(6, 2, generator=gen), torch.randn(6, 2, generator=gen)
ls = torch.tensor([0.7, -2.0])
checks.assert_close(checks.quietly(gaussian_nll, mean, ls, act), normal_nll_float64(mean, ls.expand(6, 2), act),
                    rtol=1e-5, atol=1e-5, name="gaussian_nll with log_std of shape (act_dim,)")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_gaussian_nll_extreme_log_std", "points": 2}
# Rows with tiny and huge standard deviations, in float32. act - mean = z * std with z = 0.5,
# so the exact NLL of each row is 0.125 + log_std + log(2 pi) / 2, an ordinary number.
log_std = torch.tensor([[-50.0], [-20.0], [10.0], [50.0]])
std64 = log_std.double().exp()
mean = (0.3 * std64).float()
act = (0.8 * std64).float()
nll = checks.quietly(gaussian_nll, mean, log_std, act)
checks.assert_finite(nll, name="gaussian_nll at log_std = -50, -20, 10, 50 (work in log space)")
checks.assert_close(nll, normal_nll_float64(mean, log_std, act), rtol=1e-5, atol=1e-4,
                    name="gaussian_nll at log_std = -50, -20, 10, 50")
### BEGIN HIDDEN TESTS
gen = torch.Generator().manual_seed(21)
log_std = torch.rand(50, 2, generator=gen) * 100 - 50  # anywhere in [-50, 50]
std64 = log_std.double().exp()
z = torch.randn(50, 2, generator=gen).double() * 2
mean = (torch.randn(50, 2, generator=gen).double() * std64).float()
act = (mean.double() + z * std64).float()
nll = checks.quietly(gaussian_nll, mean, log_std, act)
checks.assert_finite(nll, name="gaussian_nll for log_std in [-50, 50]")
checks.assert_close(nll, normal_nll_float64(mean, log_std, act), rtol=1e-5, atol=1e-3,
                    name="gaussian_nll for log_std in [-50, 50]")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_gaussian_nll_gradients", "points": 1}
# The closed forms derived above: d nll / d mean_j = -z_j / sigma_j and d nll / d log_std_j = 1 - z_j^2.
def check_gradients(seed, B, d):
    gen = torch.Generator().manual_seed(seed)
    mean = (torch.randn(B, d, generator=gen) * 2).requires_grad_()
    log_std = (torch.rand(B, d, generator=gen) * 3 - 1.5).requires_grad_()
    act = torch.randn(B, d, generator=gen)
    out = checks.quietly(gaussian_nll, mean, log_std, act)
    if not (isinstance(out, torch.Tensor) and out.requires_grad):
        raise AssertionError("gaussian_nll must return a tensor that is differentiable w.r.t. mean and log_std")
    out.sum().backward()
    checks.assert_finite(mean.grad if mean.grad is not None else np.nan, name="d nll / d mean")
    checks.assert_finite(log_std.grad if log_std.grad is not None else np.nan, name="d nll / d log_std")
    with torch.no_grad():
        z = (act - mean) / log_std.exp()
        checks.assert_close(mean.grad, -z / log_std.exp(), rtol=1e-4, atol=1e-5, name="d nll / d mean")
        checks.assert_close(log_std.grad, 1 - z**2, rtol=1e-4, atol=1e-5, name="d nll / d log_std")


check_gradients(1, 6, 2)
### BEGIN HIDDEN TESTS
check_gradients(31, 9, 3)
check_gradients(32, 1, 1)
### END HIDDEN TESTS

# %% [markdown]
# ## 2. A BC training run, checked on what it learned
#
# The demonstrations below were recorded by letting a **novice** drive the cart (a PD controller
# with the wrong sign of damping: it overshoots the goal more and more and never stops on it) while
# the **expert labelled every visited state**. In a `Trajectory`, `act` holds what was executed and
# `label` what the expert would have done there. Note what kind of data this is: the states come
# from the novice's distribution, not the expert's, so this is not behavior cloning as the source
# decks define it (pairs from the expert's own state distribution); it is the data of **DAgger's
# first iteration** (unit 04), with the novice as the first policy. Supervised learning does not
# care: fit the expert's labels, and you learn the expert.
#
# Implement `train_bc`: build a Gaussian policy (`gaussian_mlp`; `input_scaling` of the training
# observations helps), train it by the mean of your `gaussian_nll` over each minibatch
# (`il_course.train.fit` runs minibatch Adam; pass `progress=False`), and return it. Requirements,
# each tested:
#
# - **what it learned**: on held-out states of other novice episodes, the mean NLL of the expert's
#   labels under your policy is at most **-2.0 nats** per state (a policy that fits the means but
#   not the spread, or the wrong pairs, scores far worse), and the policy acting with its mean
#   reaches **at least 80% success** over 50 held-out episodes;
# - **budget**: one call on 20 episodes takes at most **5 s of CPU** (a 2x64 network, 500 Adam steps
#   of batch 128 at `lr=2e-3` take about half a second);
# - **seed**: `seed` fixes everything random in the run (initial weights and minibatch order): the
#   same seed gives identical weights, another seed other weights;
# - **steps**: the number of Adam steps (the seed test passes a small one).

# %% nbgrader={"grade_id": "novice_demos", "locked": true}
class Novice:
    """Pushes towards the goal, and *with* its velocity instead of against it (the wrong sign of
    damping), so it overshoots more and more. Acts on the true state, like the expert."""

    uses_state = True

    def __call__(self, state):  # (N, 6) -> (N, 2)
        push = 3.0 * (state[:, 4:6] - state[:, 0:2]) + 0.3 * state[:, 2:4]
        return np.clip(push, -1.0, 1.0).astype(np.float32)


NOVICE = Novice()
demos = rollout(ENV, NOVICE, 20, seed=0, expert=EXPERT)
print(f"{len(demos)} episodes, {sum(len(d) for d in demos)} labelled steps")
print("the novice:", evaluate(ENV, NOVICE, 100, seed=100_000))
print("the expert:", evaluate(ENV, EXPERT, 100, seed=100_000))


def held_out_nll(policy, held_out) -> float:
    """Mean over the held-out states of -log pi(a* | o) for the expert's labels a* (float64 truth)."""
    obs, labels = flatten(held_out)
    with torch.no_grad():
        out = policy(torch.as_tensor(obs))
    if not (isinstance(out, tuple) and len(out) == 2):
        raise AssertionError("the policy's forward must return (mean, log_std)")
    return float(normal_nll_float64(out[0], out[1], labels).mean())


# %% nbgrader={"grade_id": "train_bc", "solution": true}
def train_bc(demos: list, *, seed: int, steps: int = 500) -> torch.nn.Module:
    """Behavior cloning: a Gaussian policy fit to the expert's labels in ``demos``.

    Args:
        demos: list of ``il_course.data.Trajectory`` with expert labels (``label`` not None).
        seed: fixes the initial weights and the minibatch order.
        steps: the number of Adam steps.

    Returns:
        The trained policy: a torch module whose ``forward(obs (B, obs_dim))`` returns
        ``(mean, log_std)``, each (B, act_dim). It acts with its mean. One call on 20 episodes
        takes at most 5 s of CPU.
    """
    ### BEGIN SOLUTION
    obs, act = flatten(demos)  # the expert's labels at the visited states
    shift, scale = input_scaling(obs)
    model = gaussian_mlp(obs.shape[1], act.shape[1], in_shift=shift, in_scale=scale, seed=seed)

    def bc_loss(model, obs, act):
        mean, log_std = model(obs)
        return gaussian_nll(mean, log_std, act).mean()

    fit(model, (obs, act), bc_loss, steps=steps, batch_size=128, lr=2e-3, seed=seed, progress=False)
    return model
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_train_bc_learns_the_expert", "points": 3}
# What the policy learned (held-out NLL of the expert's labels), what it does (success), and the
# CPU budget. Held-out states: 10 other novice episodes, labelled by the expert.
held_out = rollout(ENV, NOVICE, 10, seed=60_000, expert=EXPERT)
start = time.process_time()
policy = checks.quietly(train_bc, demos, seed=0)
cpu = time.process_time() - start
assert isinstance(policy, torch.nn.Module), f"train_bc must return a torch module, got {type(policy).__name__}"
nll = held_out_nll(policy, held_out)
result = checks.quietly(evaluate, ENV, policy, 50, seed=200_000)
print(f"held-out NLL of the expert's labels {nll:.3f} nats; BC: {result}")  # (CPU time varies: not printed)
assert nll <= -2.0, (
    f"held-out NLL {nll:.3f} > -2.0 nats: the policy has not learned the expert's labels and their spread. "
    "Does it train on the labels (not the executed actions), on the right (obs, label) pairs, with your "
    "gaussian_nll, long enough?")
assert result.success_rate >= 0.8, (
    f"BC reached {100 * result.success_rate:.0f}% success, needs >= 80%. Does it train on the expert's labels?")
assert cpu <= 5.0, f"train_bc took {cpu:.1f} s of CPU, the budget is 5 s: fewer steps or a smaller network"
### BEGIN HIDDEN TESTS
hidden_demos = rollout(ENV, NOVICE, 20, seed=7_000, expert=EXPERT)
start = time.process_time()
hidden_policy = checks.quietly(train_bc, hidden_demos, seed=5)
cpu = time.process_time() - start
nll = held_out_nll(hidden_policy, rollout(ENV, NOVICE, 10, seed=61_000, expert=EXPERT))
result = checks.quietly(evaluate, ENV, hidden_policy, 50, seed=300_000)
assert nll <= -2.0, f"on other demonstrations and seeds: held-out NLL {nll:.3f} > -2.0 nats"
assert result.success_rate >= 0.8, \
    f"on other demonstrations and seeds BC reached {100 * result.success_rate:.0f}% success"
assert cpu <= 5.0, f"on other demonstrations train_bc took {cpu:.1f} s of CPU, the budget is 5 s"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_train_bc_contract", "points": 2}
# The module's outputs for a batch of B states and for a batch of one; what the seed does.
obs, _ = flatten(demos[:3])
for batch in (obs, obs[:1]):
    with torch.no_grad():
        out = policy(torch.as_tensor(batch))
    assert isinstance(out, tuple) and len(out) == 2, "the policy's forward must return (mean, log_std)"
    checks.assert_shape(out[0], (len(batch), 2), name=f"mean for {len(batch)} observations")
    checks.assert_shape(out[1], (len(batch), 2), name=f"log_std for {len(batch)} observations")


def weights(model):
    return [p.detach().clone() for p in model.parameters()]


def same(a, b):
    return len(a) == len(b) and all(x.shape == y.shape and torch.equal(x, y) for x, y in zip(a, b))


first = weights(checks.quietly(train_bc, demos[:2], seed=3, steps=5))
again = weights(checks.quietly(train_bc, demos[:2], seed=3, steps=5))
other = weights(checks.quietly(train_bc, demos[:2], seed=4, steps=5))
assert same(first, again), "train_bc with the same seed must give identical weights: pass seed to gaussian_mlp and fit"
assert not same(first, other), "train_bc with another seed must give other weights"
### BEGIN HIDDEN TESTS
first = weights(checks.quietly(train_bc, demos[5:7], seed=11, steps=4))
assert same(first, weights(checks.quietly(train_bc, demos[5:7], seed=11, steps=4))), "hidden: same seed, same weights"
assert not same(first, weights(checks.quietly(train_bc, demos[5:7], seed=12, steps=4))), \
    "hidden: other seed, other weights"
### END HIDDEN TESTS

# %% [markdown]
# ## 3. Least squares corrected for noisy inputs
#
# The noisy cart-pole of lecture 02: the expert's label is a linear function of the true state,
# $a^* = G s + b$ (the expert's clip is almost never active on the states you will record), but the
# learner observes $o = s + \varepsilon$ with noise $\varepsilon \sim \mathcal{N}(0, \Sigma_\varepsilon)$
# independent of $s$, and $\Sigma_\varepsilon$ known (the sensor's data sheet).
#
# **Derive** the estimator from moments. Let $\bar o, \bar a$ be the sample means over the $N$
# pairs and $S_{oo} = \frac1N \sum_i (o_i - \bar o)(o_i - \bar o)^\top$,
# $S_{ao} = \frac1N \sum_i (a_i - \bar a)(o_i - \bar o)^\top$ the sample covariances (with $1/N$).
# Show that in expectation $S_{ao} \approx G \Sigma_s$ and $S_{oo} \approx \Sigma_s + \Sigma_\varepsilon$,
# where plain least squares, $S_{ao} S_{oo}^{-1}$, would give $G \Sigma_s (\Sigma_s + \Sigma_\varepsilon)^{-1}$:
# shrunk. Solve for $G$:
#
# $$\hat G = S_{ao} (S_{oo} - \Sigma_\varepsilon)^{-1}, \qquad \hat b = \bar a - \hat G \bar o.$$
#
# Implement it for any number of action dimensions. `noise` is either the noise's standard deviation
# per observation dimension, shape `(obs_dim,)` (then $\Sigma_\varepsilon$ is diagonal), or its full
# covariance matrix, shape `(obs_dim, obs_dim)`. When $S_{oo} - \Sigma_\varepsilon$ is not positive
# definite (the data vary *less* than the noise in some direction, and no covariance of the states
# can explain them), raise a `ValueError` that says so: the correction has nothing to invert.

# %% nbgrader={"grade_id": "corrected_fit", "solution": true}
def corrected_fit(obs: np.ndarray, labels: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Errors-in-variables least squares: labels ~ gain @ s + bias, from obs = s + noise.

    Args:
        obs: (N, obs_dim) noisy observations.
        labels: (N, act_dim) labels, exact linear functions of the true states.
        noise: (obs_dim,) noise std per dimension, or (obs_dim, obs_dim) noise covariance.

    Returns:
        gain (act_dim, obs_dim) float64 and bias (act_dim,) float64, from the moments with 1/N.

    Raises:
        ValueError: when S_oo - Sigma_eps is not positive definite.
    """
    ### BEGIN SOLUTION
    obs, labels = np.asarray(obs, np.float64), np.asarray(labels, np.float64)
    noise = np.asarray(noise, np.float64)
    sigma_eps = np.diag(noise**2) if noise.ndim == 1 else noise
    o_mean, a_mean = obs.mean(0), labels.mean(0)
    o_c, a_c = obs - o_mean, labels - a_mean
    s_oo, s_ao = o_c.T @ o_c / len(obs), a_c.T @ o_c / len(obs)
    signal = s_oo - sigma_eps
    if np.linalg.eigvalsh(signal).min() <= 0:
        raise ValueError("S_oo - Sigma_eps is not positive definite: the observations vary less than the noise "
                         "in some direction, so there is no state covariance to invert")
    gain = np.linalg.solve(signal, s_ao.T).T  # signal is symmetric: (S_ao signal^-1)^T = signal^-1 S_ao^T
    return gain, a_mean - gain @ o_mean
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_corrected_fit_exact_moments", "points": 2}
# Hand-made data whose moments are exact: obs = +-1 on each axis (mean 0, S_oo = diag(1/2, 1/2)),
# labels = 3 + 2 o_0 - o_1 (S_ao = [1, -1/2]). With noise std (1/2, 1/2), S_oo - Sigma_eps = diag(1/4, 1/4),
# so gain = S_ao (S_oo - Sigma_eps)^-1 = [4, -2] and bias = 3 exactly.
obs = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
labels = 3.0 + obs @ np.array([[2.0], [-1.0]])  # (4, 1)
gain, bias = checks.quietly(corrected_fit, obs, labels, np.array([0.5, 0.5]))
checks.assert_shape(gain, (1, 2), name="gain (act_dim, obs_dim)")
checks.assert_shape(bias, (1,), name="bias (act_dim,)")
checks.assert_dtype(gain, "float64", name="gain")
checks.assert_dtype(bias, "float64", name="bias")
checks.assert_close(gain, [[4.0, -2.0]], rtol=1e-12, atol=1e-12, name="gain of the hand example (moments with 1/N)")
checks.assert_close(bias, [3.0], rtol=1e-12, atol=1e-12, name="bias of the hand example")
# the same noise as a covariance matrix, and a second action dimension
labels2 = np.c_[labels, -obs[:, 0]]  # (4, 2): the second label is -o_0
gain, bias = checks.quietly(corrected_fit, obs, labels2, np.diag([0.25, 0.25]))
checks.assert_close(gain, [[4.0, -2.0], [-2.0, 0.0]], rtol=1e-12, atol=1e-12,
                    name="gain with a covariance and act_dim = 2")
checks.assert_close(bias, [3.0, 0.0], rtol=1e-12, atol=1e-12, name="bias with act_dim = 2")
# no noise: exactly ordinary least squares with an intercept
rng = np.random.default_rng(0)
x = rng.normal(size=(40, 3)) + [1.0, -2.0, 0.5]
y = rng.normal(size=(40, 2))
coef = np.linalg.lstsq(np.c_[x, np.ones(40)], y, rcond=None)[0]
gain, bias = checks.quietly(corrected_fit, x, y, np.zeros(3))
checks.assert_close(gain, coef[:3].T, rtol=1e-9, atol=1e-12, name="gain with zero noise (= least squares)")
checks.assert_close(bias, coef[3], rtol=1e-9, atol=1e-12, name="bias with zero noise (= least squares)")
### BEGIN HIDDEN TESTS
_obs = np.array([[2.0, 0.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0],
                 [0.0, 0.0, -1.0]])
_obs = _obs + [1.0, 2.0, 3.0]  # a non-zero mean: the bias must absorb it
_g = np.array([[1.0, 2.0, -3.0], [0.5, 0.0, 1.0]])
_labels = (_obs - [1.0, 2.0, 3.0]) @ _g.T + [-1.0, 4.0]
# S_oo = diag(4/3, 1/3, 1/3); noise var (1/3, 1/12, 1/12): S_oo - Sigma_eps = diag(1, 1/4, 1/4)
_gain, _bias = checks.quietly(corrected_fit, _obs, _labels, np.sqrt([1 / 3, 1 / 12, 1 / 12]))
_s_ao = _g @ np.diag([4 / 3, 1 / 3, 1 / 3])
checks.assert_close(_gain, _s_ao @ np.diag([1.0, 4.0, 4.0]), rtol=1e-12, atol=1e-12, name="hidden: gain, 3 dims")
checks.assert_close(_bias, [-1.0, 4.0] - _gain @ np.array([1.0, 2.0, 3.0]), rtol=1e-12, atol=1e-12, name="hidden: bias")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_corrected_fit_recovers_the_gain", "points": 2}
# Monte Carlo: 200 000 Gaussian states with a correlated covariance (eigenvalues 1 to 0.5), noise of
# variance 0.3, labels = G s + b exactly. Plain least squares is off by about 0.7; the corrected fit
# must recover every entry of G and b within 0.05 (its sampling error here is about 0.005, at most
# 0.03 over 40 seeds of this generator).
def gaussian_data(seed, n, obs_dim, act_dim, noise_cov):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(obs_dim, obs_dim)))
    sigma_s = q @ np.diag(np.linspace(1.0, 0.5, obs_dim)) @ q.T
    states = rng.multivariate_normal(rng.normal(size=obs_dim), sigma_s, size=n)
    g, b = rng.normal(size=(act_dim, obs_dim)), rng.normal(size=act_dim)
    obs = states + rng.multivariate_normal(np.zeros(obs_dim), noise_cov, size=n)
    return obs, states @ g.T + b, g, b


obs, labels, g_true, b_true = gaussian_data(1, 200_000, 4, 1, np.diag(np.full(4, 0.3)))
gain, bias = checks.quietly(corrected_fit, obs, labels, np.sqrt(np.full(4, 0.3)))
ols = np.linalg.lstsq(np.c_[obs, np.ones(len(obs))], labels, rcond=None)[0][:4].T
print(f"true gain {g_true.round(2)}; least squares {ols.round(2)}; corrected {np.asarray(gain).round(2)}")
checks.assert_close(gain, g_true, rtol=0, atol=0.05, name="corrected gain (4 obs dims, 1 action)")
checks.assert_close(bias, b_true, rtol=0, atol=0.05, name="corrected bias")
### BEGIN HIDDEN TESTS
_cov = np.array([[0.3, 0.1, 0.0], [0.1, 0.2, 0.05], [0.0, 0.05, 0.25]])
_obs, _labels, _g, _b = gaussian_data(2, 200_000, 3, 2, _cov)
_gain, _bias = checks.quietly(corrected_fit, _obs, _labels, _cov)
checks.assert_close(_gain, _g, rtol=0, atol=0.05, name="hidden: corrected gain, correlated noise, 2 actions")
checks.assert_close(_bias, _b, rtol=0, atol=0.05, name="hidden: corrected bias, correlated noise, 2 actions")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_corrected_fit_refuses_uninformative_data", "points": 1}
# Observations that vary less than the stated noise in one direction: S_oo - Sigma_eps has a
# negative eigenvalue, and corrected_fit must raise a ValueError.
rng = np.random.default_rng(3)
obs = rng.normal(size=(500, 2)) * [1.0, 0.1]  # the second coordinate varies by 0.1 ...
labels = obs[:, :1].copy()
try:
    checks.quietly(corrected_fit, obs, labels, np.array([0.2, 0.5]))  # ... but its noise std is 0.5
except ValueError:
    pass
else:
    raise AssertionError("corrected_fit must raise ValueError when S_oo - Sigma_eps is not positive definite")
### BEGIN HIDDEN TESTS
try:
    checks.quietly(corrected_fit, obs, labels, np.array([[0.5, 0.0], [0.0, 0.5]]))
except ValueError:
    pass
else:
    raise AssertionError("hidden: corrected_fit must raise ValueError for a covariance larger than the data's spread")
### END HIDDEN TESTS

# %% [markdown]
# ## 4. An experiment you design: demonstrations that make the correction reliable
#
# In lecture 02 the corrected fit on 1000 labels (20 demonstrations of 50 steps) balanced the pole
# on some draws of demonstrations and not on others, because the expert brings the pole to rest
# quickly and then its states vary less than the noise. Design the recording so that it works
# reliably, with **half** the labels.
#
# `collect_demos(seed)` returns demonstrations recorded with `il_course.rollout.rollout` under
# these rules (each is checked):
#
# - the expert `EXPERT_POLE` drives (it executes its own actions) and labels them
#   (`expert=EXPERT_POLE`), in the noisy env (`env_kwargs=NOISE`);
# - episodes use env seeds from `seed` on (`seed=seed` in `rollout`), so other seeds give other
#   demonstrations;
# - at most **500 labelled steps** in total.
#
# What you choose: how many episodes and how long each is (`max_steps`). The test fits
# `corrected_fit(*flatten(demos), NOISE_STD)`, deploys `LinearPolicy(gain, bias)` on the noisy
# cart-pole, and counts a seed as balanced when **at least 90% of 30 held-out episodes** last the
# full 10 s. It needs the visible seed balanced and **at least two of three hidden seeds**. A design
# that works on one seed by luck will not do: think about where in an episode the states vary most,
# and measure your design over many seeds before you commit (the cell after the tests is yours).

# %% nbgrader={"grade_id": "collect_demos", "solution": true}
def collect_demos(seed: int) -> list:
    """At most 500 labelled steps of the expert on the noisy cart-pole, designed so that the
    corrected fit of part 3 balances the pole.

    Args:
        seed: the first env seed of the episodes.

    Returns:
        list of ``il_course.data.Trajectory`` from ``rollout(POLE, EXPERT_POLE, ..., seed=seed,
        expert=EXPERT_POLE, env_kwargs=NOISE, ...)``.
    """
    ### BEGIN SOLUTION
    # The pole's state varies most at the start of an episode (a random initial state); within a
    # second the expert has it at rest and the noise dominates. Many short episodes keep only the
    # informative part. Measured over 40 seeds: 250 episodes of 2 steps balanced on all 40, 100 of 5
    # on 38, 500 of 1 on 32, 10 of 50 on 16.
    return rollout(POLE, EXPERT_POLE, 250, seed=seed, expert=EXPERT_POLE, env_kwargs=NOISE, max_steps=2)
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_collect_demos_follows_the_rules", "points": 2}
def check_rules(demos, seed):
    demos = list(demos)
    assert demos and all(isinstance(t, il_course.data.Trajectory) for t in demos), \
        "collect_demos must return a list of Trajectory objects from rollout"
    n_labels = sum(len(t) for t in demos)
    assert n_labels <= 500, f"{n_labels} labelled steps: the budget is 500"
    seeds = [t.seed for t in demos]
    assert len(set(seeds)) == len(seeds) and min(seeds) >= seed and max(seeds) < seed + 100_000, \
        f"episodes must use distinct env seeds from seed={seed} on (rollout(..., seed=seed)), got " \
        f"{sorted(seeds)[:5]}..."
    for t in demos:
        assert t.label is not None, "record the expert's labels: rollout(..., expert=EXPERT_POLE)"
        checks.assert_close(t.label, EXPERT_POLE(t.state[:-1]), rtol=1e-5, atol=1e-6,
                            name="labels (the expert's action at each true state)")
        checks.assert_close(t.act, np.clip(t.label, -1, 1), rtol=1e-5, atol=1e-6,
                            name="executed actions (the expert drives its own demonstrations)")
    residual = np.concatenate([t.obs[:-1] - t.state[:-1] for t in demos])
    ratio = residual.std(0) / NOISE_STD
    assert np.all((ratio > 0.7) & (ratio < 1.3)), (
        f"the observations' noise std is {residual.std(0).round(4)}, the sensor's is {NOISE_STD}: record in the "
        "noisy env, rollout(..., env_kwargs=NOISE)")
    return n_labels


n_labels = check_rules(collect_demos(1), seed=1)
print(f"collect_demos(1): {n_labels} labelled steps, rules kept")
### BEGIN HIDDEN TESTS
for _seed in (20_000_000, 30_000_000, 40_000_000):
    check_rules(collect_demos(_seed), seed=_seed)
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_collect_demos_corrected_fit_balances", "points": 3}
def balanced(seed) -> float:
    demos = collect_demos(seed)
    assert sum(len(t) for t in demos) <= 500, "at most 500 labelled steps"
    gain, bias = checks.quietly(corrected_fit, *flatten(demos), NOISE_STD)
    return checks.quietly(evaluate, POLE, LinearPolicy(gain, bias), 30, seed=900_000, env_kwargs=NOISE).success_rate


rate = balanced(1)
print(f"corrected fit on collect_demos(1): balanced in {100 * rate:.0f}% of 30 episodes")
assert rate >= 0.9, f"the corrected fit balanced {100 * rate:.0f}% of the episodes, needs >= 90%"
### BEGIN HIDDEN TESTS
_rates = [balanced(_seed) for _seed in (20_000_000, 30_000_000, 40_000_000)]
assert sum(_r >= 0.9 for _r in _rates) >= 2, (
    f"hidden seeds: the corrected fit balanced {[f'{100 * _r:.0f}%' for _r in _rates]} of the episodes; "
    "at least two of the three need >= 90%")
### END HIDDEN TESTS

# %%
# Your experiments (not graded): for example, compare designs over several seeds.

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
    # !"{sys.executable}" -m il_course grade 02_behavior_cloning.ipynb
