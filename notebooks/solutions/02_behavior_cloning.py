# %% [markdown]
# # Unit 02 exercise: behavior cloning with a Gaussian policy
#
# Behavior cloning (BC) fits a policy $\pi_\theta(a \mid o)$ to expert labels by maximum
# likelihood: minimise the negative log-likelihood (NLL) of the expert's actions,
#
# $$\mathcal{L}(\theta) = -\frac{1}{B} \sum_{i=1}^{B} \log \pi_\theta(a^*_i \mid o_i).$$
#
# Here $\pi_\theta$ is a diagonal Gaussian whose network outputs a mean $\mu_\theta(o)$ and a
# log standard deviation $\log\sigma_\theta(o)$ per action dimension. You implement
#
# 1. `gaussian_nll(mean, log_std, act)`: the NLL of a diagonal Gaussian, numerically stable;
# 2. `bc_loss(model, obs, act)`: the BC loss of a Gaussian policy on a batch;
# 3. `train_bc(demos, seed=...)`: a BC training run that reaches **at least 80% success on
#    `il_course/CartNav-v0` over 100 held-out episodes** from 20 labelled episodes.
#
# Test cells check your code against independent truth (`torch.distributions.Normal` in float64,
# closed-form gradients, rollouts on seeds you do not see). Run the whole notebook top to
# bottom; it should take well under 20 s.

# %% locked id=setup
import math

import numpy as np
import torch

import il_course  # registers the environments
from il_course import checks
from il_course.experts import expert_for
from il_course.rollout import evaluate, flatten, rollout
from il_course.train import fit, gaussian_mlp, input_scaling

torch.set_num_threads(1)  # small nets: one thread is faster, and results are reproducible
ENV = "il_course/CartNav-v0"
EXPERT = expert_for(ENV)  # a PD controller to the goal, acting on the true state


def normal_nll_float64(mean, log_std, act):
    """The truth the tests compare with: -log N(act; mean, exp(log_std)^2) summed over the last
    axis, by torch.distributions.Normal in float64 (where nothing here over- or underflows)."""
    mean, log_std, act = (torch.as_tensor(x).double() for x in (mean, log_std, act))
    return -torch.distributions.Normal(mean, log_std.exp()).log_prob(act).sum(-1)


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
# Write it in terms of `log_std` directly. Computing the variance first,
# `var = torch.exp(log_std) ** 2`, overflows float32 to `inf` for `log_std` above about 44 and
# underflows to (nearly) 0 below about -44; `torch.distributions.Normal` squares the scale in the
# same way. The tests use float32 inputs with `log_std` as extreme as $\pm 50$, where the
# true NLL is a perfectly ordinary number.

# %% solution id=gaussian_nll
def gaussian_nll(mean: torch.Tensor, log_std: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """Negative log-density of ``act`` under N(mean, diag(exp(log_std))^2), per sample.

    Args:
        mean: (B, act_dim) tensor.
        log_std: (B, act_dim) tensor (or (act_dim,), broadcast over the batch).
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


# %% tests id=test_gaussian_nll_matches_normal points=2
gen = torch.Generator().manual_seed(0)
mean = torch.randn(5, 2, generator=gen)
log_std = torch.rand(5, 2, generator=gen) * 3 - 2  # in [-2, 1]
act = mean + torch.randn(5, 2, generator=gen) * log_std.exp()
nll = gaussian_nll(mean, log_std, act)
checks.assert_shape(nll, (5,), name="gaussian_nll (one value per sample, summed over action dims)")
checks.assert_close(nll, normal_nll_float64(mean, log_std, act), rtol=1e-5, atol=1e-5, name="gaussian_nll")
# one sample at its mean with unit std: the NLL is d/2 log(2 pi), here d = 2
checks.assert_close(gaussian_nll(torch.zeros(1, 2), torch.zeros(1, 2), torch.zeros(1, 2)),
                    torch.tensor([math.log(2 * math.pi)]), rtol=1e-6, name="gaussian_nll at the mean, std 1")
### BEGIN HIDDEN TESTS
for seed, (B, d) in [(11, (7, 3)), (12, (4, 1)), (13, (64, 2))]:
    gen = torch.Generator().manual_seed(seed)
    mean = torch.randn(B, d, generator=gen) * 2
    log_std = torch.rand(B, d, generator=gen) * 5 - 3  # in [-3, 2]
    act = mean + torch.randn(B, d, generator=gen) * 2 * log_std.exp()
    nll = gaussian_nll(mean, log_std, act)
    checks.assert_shape(nll, (B,), name=f"gaussian_nll with B={B}, act_dim={d}")
    checks.assert_close(nll, normal_nll_float64(mean, log_std, act), rtol=1e-5, atol=1e-5,
                        name=f"gaussian_nll with B={B}, act_dim={d}")
# a state-independent log_std of shape (act_dim,), broadcast over the batch
gen = torch.Generator().manual_seed(14)
mean, act = torch.randn(6, 3, generator=gen), torch.randn(6, 3, generator=gen)
ls = torch.tensor([-1.0, 0.5, 0.0])
checks.assert_close(gaussian_nll(mean, ls, act), normal_nll_float64(mean, ls.expand(6, 3), act),
                    rtol=1e-5, atol=1e-5, name="gaussian_nll with log_std of shape (act_dim,)")
### END HIDDEN TESTS

# %% tests id=test_gaussian_nll_extreme_log_std points=2
# Rows with tiny and huge standard deviations, in float32. act - mean = z * std with z = 0.5,
# so the exact NLL of each row is 0.125 + log_std + log(2 pi) / 2, an ordinary number.
log_std = torch.tensor([[-50.0], [-20.0], [10.0], [50.0]])
std64 = log_std.double().exp()
mean = (0.3 * std64).float()
act = (0.8 * std64).float()
nll = gaussian_nll(mean, log_std, act)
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
nll = gaussian_nll(mean, log_std, act)
checks.assert_finite(nll, name="gaussian_nll for log_std in [-50, 50]")
checks.assert_close(nll, normal_nll_float64(mean, log_std, act), rtol=1e-5, atol=1e-3,
                    name="gaussian_nll for log_std in [-50, 50]")
### END HIDDEN TESTS

# %% tests id=test_gaussian_nll_gradients points=1
# Closed forms: d nll / d mean_j = -(a_j - mean_j) / sigma_j^2 and d nll / d log_std_j = 1 - z_j^2.
gen = torch.Generator().manual_seed(1)
mean = torch.randn(6, 2, generator=gen).requires_grad_()
log_std = (torch.rand(6, 2, generator=gen) - 0.5).requires_grad_()
act = torch.randn(6, 2, generator=gen)
gaussian_nll(mean, log_std, act).sum().backward()
checks.assert_finite(mean.grad, name="d nll / d mean (is the result differentiable?)")
with torch.no_grad():
    z = (act - mean) / log_std.exp()
    checks.assert_close(mean.grad, -z / log_std.exp(), rtol=1e-4, atol=1e-5, name="d nll / d mean")
    checks.assert_close(log_std.grad, 1 - z**2, rtol=1e-4, atol=1e-5, name="d nll / d log_std")
### BEGIN HIDDEN TESTS
gen = torch.Generator().manual_seed(31)
mean = (torch.randn(9, 3, generator=gen) * 3).requires_grad_()
log_std = (torch.rand(9, 3, generator=gen) * 4 - 2).requires_grad_()
act = torch.randn(9, 3, generator=gen)
gaussian_nll(mean, log_std, act).sum().backward()
checks.assert_finite(log_std.grad, name="d nll / d log_std")
with torch.no_grad():
    z = (act - mean) / log_std.exp()
    checks.assert_close(mean.grad, -z / log_std.exp(), rtol=1e-4, atol=1e-5, name="d nll / d mean")
    checks.assert_close(log_std.grad, 1 - z**2, rtol=1e-4, atol=1e-5, name="d nll / d log_std")
### END HIDDEN TESTS

# %% [markdown]
# ## 2. The BC loss of a Gaussian policy
#
# A Gaussian policy is a network whose `forward(obs)` returns `(mean, log_std)`, each
# `(B, act_dim)`, such as `il_course.train.gaussian_mlp`. The BC loss of a batch is the NLL of the
# expert's labels averaged over the batch (so the loss, and a good learning rate, do not depend on
# the batch size). Use your `gaussian_nll`.

# %% solution id=bc_loss
def bc_loss(model: torch.nn.Module, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of ``gaussian_nll`` of the labels ``act`` under ``model(obs)``.

    Args:
        model: ``model(obs)`` returns ``(mean, log_std)``, each (B, act_dim).
        obs: (B, obs_dim) float32 tensor.
        act: (B, act_dim) float32 tensor, the expert's labels.

    Returns:
        A scalar tensor, differentiable with respect to the model's parameters (both heads).
    """
    ### BEGIN SOLUTION
    mean, log_std = model(obs)
    return gaussian_nll(mean, log_std, act).mean()
    ### END SOLUTION


# %% tests id=test_bc_loss_value points=2
model = gaussian_mlp(3, 2, hidden=(16,), seed=0)
gen = torch.Generator().manual_seed(2)
obs, act = torch.randn(32, 3, generator=gen), torch.randn(32, 2, generator=gen)
loss = bc_loss(model, obs, act)
checks.assert_scalar(loss, name="bc_loss (a single number for the batch)")
with torch.no_grad():
    mean, log_std = model(obs)
checks.assert_close(loss, normal_nll_float64(mean, log_std, act).mean(), rtol=1e-5, atol=1e-6,
                    name="bc_loss (the batch mean of the NLL)")
### BEGIN HIDDEN TESTS
for seed, (B, d_obs, d_act) in [(41, (10, 6, 2)), (42, (3, 4, 1)), (43, (100, 2, 3))]:
    model = gaussian_mlp(d_obs, d_act, hidden=(8, 8), seed=seed)
    gen = torch.Generator().manual_seed(seed)
    obs, act = torch.randn(B, d_obs, generator=gen) * 2, torch.randn(B, d_act, generator=gen)
    loss = bc_loss(model, obs, act)
    checks.assert_scalar(loss, name=f"bc_loss with B={B}")
    with torch.no_grad():
        mean, log_std = model(obs)
    checks.assert_close(loss, normal_nll_float64(mean, log_std, act).mean(), rtol=1e-5, atol=1e-6,
                        name=f"bc_loss with B={B}, obs_dim={d_obs}, act_dim={d_act}")
### END HIDDEN TESTS

# %% tests id=test_bc_loss_gradients points=1
# The gradient with respect to every parameter, mean head and log-std head alike, must match the
# gradient of torch's own Gaussian log-likelihood.
def reference_grads(model, obs, act):
    model.zero_grad()
    mean, log_std = model(obs)
    (-torch.distributions.Normal(mean, log_std.exp()).log_prob(act).sum(-1).mean()).backward()
    return [p.grad.clone() for p in model.parameters()]


def student_grads(model, obs, act):
    model.zero_grad()
    loss = bc_loss(model, obs, act)
    if not (isinstance(loss, torch.Tensor) and loss.requires_grad):
        raise AssertionError("bc_loss must return a tensor that is differentiable w.r.t. the model's parameters")
    loss.backward()
    return [torch.zeros_like(p) if p.grad is None else p.grad.clone() for p in model.parameters()]


model = gaussian_mlp(3, 2, hidden=(16,), seed=1)
gen = torch.Generator().manual_seed(3)
obs, act = torch.randn(20, 3, generator=gen), torch.randn(20, 2, generator=gen)
for (name, _), g, want in zip(model.named_parameters(), student_grads(model, obs, act), reference_grads(model, obs, act)):
    checks.assert_close(g, want, rtol=1e-4, atol=1e-6, name=f"d bc_loss / d {name}")
### BEGIN HIDDEN TESTS
model = gaussian_mlp(5, 3, hidden=(8, 8), seed=51)
gen = torch.Generator().manual_seed(52)
obs, act = torch.randn(40, 5, generator=gen), torch.randn(40, 3, generator=gen) * 0.3
with torch.no_grad():
    model.net[-1].bias[3:] = -1.0  # a confident policy: std about 0.37
for (name, _), g, want in zip(model.named_parameters(), student_grads(model, obs, act), reference_grads(model, obs, act)):
    checks.assert_close(g, want, rtol=1e-4, atol=1e-6, name=f"d bc_loss / d {name}")
### END HIDDEN TESTS

# %% [markdown]
# ## 3. A BC training run
#
# The demonstrations below were recorded the way DAgger (unit 04) records them: a **novice**
# drove the cart (a PD controller with the wrong sign of damping: it overshoots the goal more and
# more and never stops on it) while the **expert labelled every visited state**. In a
# `Trajectory`, `act` holds what was executed and `label` what the expert would have done there.
# Behavior cloning must learn the expert, not the novice.

# %% locked id=novice_demos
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

# %% [markdown]
# Implement `train_bc`: build a Gaussian policy (`gaussian_mlp`, with `input_scaling` of the
# training observations), train it with your `bc_loss` (`il_course.train.fit` runs minibatch Adam
# for you; pass `progress=False` and `seed=seed`), and return it. It must reach **at least 80%
# success over 100 held-out episodes** (the tests evaluate on seeds you do not see, from other
# demonstrations and other training seeds) and run in a few seconds: a 2x64 network, 1000 Adam
# steps of batch 256 at `lr=1e-3` take about a second.

# %% solution id=train_bc
def train_bc(demos: list, *, seed: int) -> torch.nn.Module:
    """Behavior cloning: a Gaussian policy fit to the expert's labels in ``demos``.

    Args:
        demos: list of ``il_course.data.Trajectory`` with expert labels (``label`` not None).
        seed: seeds the network's initial weights and the minibatch order.

    Returns:
        The trained policy: a torch module whose ``forward(obs (B, obs_dim))`` returns
        ``(mean, log_std)``, each (B, act_dim). It acts with its mean.
    """
    ### BEGIN SOLUTION
    obs, act = flatten(demos)  # the expert's labels at the visited states
    shift, scale = input_scaling(obs)
    model = gaussian_mlp(obs.shape[1], act.shape[1], in_shift=shift, in_scale=scale, seed=seed)
    fit(model, (obs, act), bc_loss, steps=1000, batch_size=256, lr=1e-3, seed=seed, progress=False)
    return model
    ### END SOLUTION


# %% tests id=test_train_bc_learns_the_expert_from_novice_demos points=3
policy = train_bc(demos, seed=0)
assert isinstance(policy, torch.nn.Module), f"train_bc must return a torch module, got {type(policy).__name__}"
result = evaluate(ENV, policy, 100, seed=200_000)
print("BC:", result)
assert result.success_rate >= 0.8, (
    f"BC reached {100 * result.success_rate:.0f}% success, needs >= 80%. Does it train on the "
    "expert's labels (not the novice's executed actions), long enough, with bc_loss?")
### BEGIN HIDDEN TESTS
hidden_demos = rollout(ENV, NOVICE, 20, seed=7_000, expert=EXPERT)
result = evaluate(ENV, train_bc(hidden_demos, seed=5), 100, seed=300_000)
assert result.success_rate >= 0.8, f"on other demonstrations and seeds BC reached {100 * result.success_rate:.0f}% success, needs >= 80%"
### END HIDDEN TESTS

# %% tests id=test_train_bc_is_a_gaussian_policy points=2
expert_demos = rollout(ENV, EXPERT, 20, seed=1_000, expert=EXPERT)
policy = train_bc(expert_demos, seed=1)
obs, _ = flatten(expert_demos)
with torch.no_grad():
    out = policy(torch.as_tensor(obs))
assert isinstance(out, tuple) and len(out) == 2, "the policy's forward must return (mean, log_std)"
checks.assert_shape(out[0], (len(obs), 2), name="mean")
checks.assert_shape(out[1], (len(obs), 2), name="log_std")
result = evaluate(ENV, policy, 100, seed=400_000)
assert result.success_rate >= 0.8, f"BC on expert demonstrations reached {100 * result.success_rate:.0f}% success, needs >= 80%"
### BEGIN HIDDEN TESTS
expert_demos = rollout(ENV, EXPERT, 20, seed=9_000, expert=EXPERT)
result = evaluate(ENV, train_bc(expert_demos, seed=9), 100, seed=500_000)
assert result.success_rate >= 0.8, f"on other expert demonstrations BC reached {100 * result.success_rate:.0f}% success, needs >= 80%"
### END HIDDEN TESTS
