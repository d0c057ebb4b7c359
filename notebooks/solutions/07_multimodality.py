# %% [markdown]
# # Unit 07 exercise: a mixture density network policy
#
# The expert of `il_course/CartNavObstacle-v0` goes round the obstacle left or right, half the
# time each: at the start, one state has two good actions. A mixture density network (MDN) policy
# models that with $K$ diagonal Gaussians,
#
# $$\pi_\theta(a \mid o) = \sum_{k=1}^K w_k\, \mathcal{N}\big(a;\, \mu_k, \operatorname{diag}\sigma_k^2\big),
#   \qquad w = \operatorname{softmax}(\ell),\quad \sigma_k = e^{\log\sigma_k},$$
#
# where the network outputs the logits $\ell(o) \in \mathbb{R}^K$, the means $\mu_k(o)$ and the log
# standard deviations $\log\sigma_k(o)$ (each in $\mathbb{R}^d$). You implement
#
# 1. `mdn_nll`: its negative log-likelihood, in log space, exact for extreme inputs;
# 2. `mdn_sample`: sampling with a temperature;
# 3. `MDNHead`: the network layer that outputs a mixture;
# 4. `train_mdn_policy`: behavior cloning of the two-way expert, within a budget, that must
#    get round the obstacle.
#
# Test cells compare with independent truth: `torch.distributions.MixtureSameFamily` in float64,
# closed-form gradients, chi-square tests of sampled frequencies, rollouts on seeds you do not
# see. Each visible test shows what its hidden part checks on other inputs and seeds. The whole
# notebook runs in well under 20 s.
#
# Check your work: run every cell; a test cell that finishes without an error has passed. Some tests
# are hidden and run only when the notebook is graded, on other inputs, demonstrations and seeds:
# solve the problem, not the examples. To grade the notebook as the autograder will, hidden tests
# included, save it and run `make check NB=work/07_multimodality.ipynb` (your copy; in the student edition `NB=exercises/07_multimodality/07_multimodality.ipynb`) in a
# terminal in the course folder, or use the cell at the very end (in JupyterLab's terminal plain
# `python` may not be the course's environment; those two always are).

# %% nbgrader={"grade_id": "setup", "locked": true}
import math
import time
import warnings

import numpy as np
import torch
from torch import nn

import il_course  # registers the environments
from il_course import checks
from il_course.experts import TwoWayObstacleExpert
from il_course.obstacle import passing_side, switch_summary
from il_course.rollout import flatten, rollout, summarize
from il_course.stochastic import StochasticPolicy, per_row
from il_course.train import fit, input_scaling, mlp

torch.set_num_threads(1)  # small nets: one thread is faster, and results are reproducible
# nbgrader fails a test cell that writes anything to stderr; a harmless warning in a correct answer
# (say, numpy's DeprecationWarning for np.array(tensor, dtype=...)) must not cost its points
warnings.simplefilter("ignore")
ENV = "il_course/CartNavObstacle-v0"
EXPERT = TwoWayObstacleExpert(lead=0.5, kd=1.0)  # the lecture's expert: left or right, per episode


def mixture_float64(logits, mean, log_std):
    """The truth the tests compare with: the mixture as torch.distributions, in float64."""
    logits, mean, log_std = (torch.as_tensor(x).double() for x in (logits, mean, log_std))
    D = torch.distributions
    return D.MixtureSameFamily(D.Categorical(logits=logits), D.Independent(D.Normal(mean, log_std.exp()), 1))


def chi_square_p_value(counts, probs):
    """p-value of Pearson's chi-square test of counts (K,) against probabilities (K,), K - 1 dof."""
    counts, probs = np.asarray(counts, dtype=np.float64), np.asarray(probs, dtype=np.float64)
    expected = counts.sum() * probs
    stat = ((counts - expected) ** 2 / expected).sum()
    return torch.special.gammaincc(torch.tensor((len(counts) - 1) / 2, dtype=torch.float64),
                                   torch.tensor(stat / 2, dtype=torch.float64)).item()


def sampling_policy(model, temperature):
    """A rollout policy that samples your MDN with your mdn_sample, each episode from its own
    generator (il_course.stochastic): the same episodes on every run, however they are batched."""
    def act(obs, streams):
        with torch.no_grad():
            logits, mean, log_std = model(torch.as_tensor(obs))
        return per_row(mdn_sample, (logits, mean, log_std), streams, temperature=temperature)

    return StochasticPolicy(act)


# %% [markdown]
# ## 1. The negative log-likelihood, in log space
#
# For one sample, with $\log w_k = \ell_k - \operatorname{logsumexp}_j \ell_j$,
#
# $$-\log \pi(a) = -\operatorname{logsumexp}_{k}\Big[\log w_k + \log \mathcal{N}(a; \mu_k, \sigma_k)\Big],
#   \qquad \log \mathcal{N}(a; \mu_k, \sigma_k) = -\sum_{j=1}^{d}\Big[\tfrac12 z_{kj}^2 + \log\sigma_{kj}
#   + \tfrac12\log 2\pi\Big],\quad z_{kj} = \frac{a_j - \mu_{kj}}{\sigma_{kj}}.$$
#
# Computing $\sum_k w_k \mathcal{N}_k$ first and then its log does not work: every
# $\mathcal{N}_k$ underflows to 0 in float32 once $\log \mathcal{N}_k < -104$ (an action a few
# standard deviations from every mean, or a tiny $\sigma$), and $\log 0 = -\infty$ poisons the
# gradients with NaN. Work with $\log w_k + \log \mathcal{N}_k$ and `torch.logsumexp`. Write
# $\log \mathcal{N}_k$ in terms of $\log\sigma$ directly: `torch.distributions.Normal` (like
# any formula with $\sigma^2$) squares the scale, which overflows float32 to `inf` for $\log\sigma$
# above about 44 and underflows below about -44. The tests use float32 inputs with $\log\sigma$
# at $\pm 10$ and actions 1000 away from every mean, and at $\pm 50$, where the true NLL is an
# ordinary number.
#
# **Derive** the gradient with respect to the logits before you code: show that
#
# $$\frac{\partial (-\log \pi(a))}{\partial \ell_k} = w_k - r_k, \qquad
#   r_k = \frac{w_k \mathcal{N}(a; \mu_k, \sigma_k)}{\sum_j w_j \mathcal{N}(a; \mu_j, \sigma_j)},$$
#
# the prior weight minus the posterior *responsibility* of component $k$ for $a$, and, by the same
# argument, $\partial(-\log \pi(a)) / \partial \mu_{kj} = -r_k (a_j - \mu_{kj}) / \sigma_{kj}^2$: each
# component is pulled towards the actions it is responsible for. Gradient descent moves weight
# towards the components that explain the data. The tests check your autograd gradients against
# these closed forms.

# %% nbgrader={"grade_id": "mdn_nll", "solution": true}
def mdn_nll(logits: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """Negative log-likelihood of ``act`` under a mixture of K diagonal Gaussians, per sample.

    Args:
        logits: (B, K) unnormalised log-weights, any real numbers (the weights are softmax(logits)).
        mean: (B, K, D) component means.
        log_std: (B, K, D) component log standard deviations.
        act: (B, D) actions.

    Returns:
        nll: (B,) tensor, ``-log sum_k w_k N(act; mean_k, diag exp(log_std_k)^2)``, differentiable
        with respect to logits, mean and log_std. Finite, in value and gradient, and accurate in
        float32 for log_std anywhere in [-50, 50] and actions far from every mean, as long as each
        z = (act - mean) / std is small enough for z^2 to fit in float32 (|z| < 1e19).
    """
    ### BEGIN SOLUTION
    z = (act.unsqueeze(-2) - mean) * torch.exp(-log_std)  # (B, K, D)
    log_normal = -(0.5 * z**2 + log_std + 0.5 * math.log(2 * math.pi)).sum(-1)  # (B, K)
    return -torch.logsumexp(torch.log_softmax(logits, dim=-1) + log_normal, dim=-1)
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_mdn_nll_matches_torch_distributions", "points": 2}
gen = torch.Generator().manual_seed(0)
B, K, D = 6, 3, 2
logits, mean = 2 * torch.randn(B, K, generator=gen), torch.randn(B, K, D, generator=gen)
log_std, act = torch.rand(B, K, D, generator=gen) - 1.0, 2 * torch.randn(B, D, generator=gen)
nll = mdn_nll(logits, mean, log_std, act)
checks.assert_shape(nll, (B,), name="mdn_nll (one value per sample)")
checks.assert_close(nll, -mixture_float64(logits, mean, log_std).log_prob(act.double()), rtol=1e-5, atol=1e-5,
                    name="mdn_nll vs torch.distributions.MixtureSameFamily")
# the logits are unnormalised: adding a constant to a row changes nothing
checks.assert_close(mdn_nll(logits + 7.0, mean, log_std, act), nll, rtol=1e-5, atol=1e-5,
                    name="mdn_nll with logits + 7 (softmax normalises the weights)")
### BEGIN HIDDEN TESTS
for seed, (B, K, D) in [(11, (5, 1, 1)), (12, (9, 7, 3)), (13, (64, 2, 2)), (14, (1, 4, 5))]:
    gen = torch.Generator().manual_seed(seed)
    logits, mean = 3 * torch.randn(B, K, generator=gen), 2 * torch.randn(B, K, D, generator=gen)
    log_std, act = 2 * torch.rand(B, K, D, generator=gen) - 1.5, 2 * torch.randn(B, D, generator=gen)
    nll = mdn_nll(logits, mean, log_std, act)
    checks.assert_shape(nll, (B,), name=f"mdn_nll with B={B}, K={K}, D={D}")
    checks.assert_close(nll, -mixture_float64(logits, mean, log_std).log_prob(act.double()), rtol=1e-5, atol=1e-5,
                        name=f"mdn_nll with B={B}, K={K}, D={D}")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_mdn_nll_extreme_inputs", "points": 2}
# log_std at -10 and +10, actions up to 1000 away from every mean, in float32: the true NLL is
# a large but ordinary number, and so are its gradients. Then log_std at -50 and +50.
log_std = torch.tensor([[[-10.0, -10.0], [10.0, 10.0]], [[-10.0, 10.0], [-10.0, -10.0]], [[10.0, -10.0], [0.0, 0.0]]])
mean = torch.tensor([[[0.0, 0.0], [1.0, 1.0]], [[3.0, -3.0], [0.5, 0.5]], [[0.0, 1.0], [2.0, 2.0]]])
act = torch.tensor([[1000.0, -1000.0], [0.0, 0.001], [30.0, -5.0]])
logits = torch.tensor([[0.0, 2.0], [-3.0, 3.0], [1.0, 0.0]]).requires_grad_()
mean.requires_grad_()
log_std.requires_grad_()
nll = mdn_nll(logits, mean, log_std, act)
checks.assert_finite(nll, name="mdn_nll at log_std = +-10 and far-away actions (work in log space)")
checks.assert_close(nll, -mixture_float64(logits.detach(), mean.detach(), log_std.detach()).log_prob(act.double()),
                    rtol=1e-5, atol=1e-4, name="mdn_nll at log_std = +-10 and far-away actions")
nll.sum().backward()
for name, p in (("logits", logits), ("mean", mean), ("log_std", log_std)):
    checks.assert_finite(p.grad, name=f"d mdn_nll / d {name} at extreme inputs (no NaN, no inf)")
# log_std = -50 and +50 (beyond what any formula with sigma^2 survives in float32); each action
# sits z = 0.5 standard deviations from component 0's mean
log_std = torch.tensor([[[-50.0], [0.0]], [[50.0], [0.0]], [[-30.0], [40.0]]])
std64 = log_std[:, 0].double().exp()
mean = torch.cat([(0.3 * std64).float().unsqueeze(1), torch.ones(3, 1, 1)], dim=1)
act = (0.8 * std64).float()
logits = torch.tensor([[1.0, 0.0], [0.0, 0.0], [0.0, -1.0]])
nll = mdn_nll(logits, mean, log_std, act)
checks.assert_finite(nll, name="mdn_nll at log_std = -50 and +50 (write log N in terms of log_std, no sigma^2)")
checks.assert_close(nll, -mixture_float64(logits, mean, log_std).log_prob(act.double()), rtol=1e-5, atol=1e-4,
                    name="mdn_nll at log_std = -50 and +50")
### BEGIN HIDDEN TESTS
gen = torch.Generator().manual_seed(21)
B, K, D = 40, 4, 2
logits = 5 * torch.randn(B, K, generator=gen)
mean = 3 * torch.randn(B, K, D, generator=gen)
log_std = torch.where(torch.rand(B, K, D, generator=gen) < 0.5, -10.0, 10.0) + 0.1 * torch.randn(B, K, D, generator=gen)
act = mean[:, 0] + torch.where(torch.rand(B, D, generator=gen) < 0.5, 1.0, 500.0) * torch.randn(B, D, generator=gen)
logits, mean, log_std = (x.clone().requires_grad_() for x in (logits, mean, log_std))
nll = mdn_nll(logits, mean, log_std, act)
checks.assert_finite(nll, name="mdn_nll for log_std near +-10 and actions up to ~1000 away")
checks.assert_close(nll, -mixture_float64(logits.detach(), mean.detach(), log_std.detach()).log_prob(act.double()),
                    rtol=1e-5, atol=1e-3, name="mdn_nll for log_std near +-10")
nll.sum().backward()
for name, p in (("logits", logits), ("mean", mean), ("log_std", log_std)):
    checks.assert_finite(p.grad, name=f"d mdn_nll / d {name} at extreme inputs")
# each row at its own scale anywhere in [-50, 50], components within a factor e of it
log_std = (torch.rand(B, 1, 1, generator=gen) * 98 - 49 + torch.rand(B, K, D, generator=gen) * 2 - 1).requires_grad_()
std64 = log_std.detach().double().exp()
mean = (torch.randn(B, K, D, generator=gen).double() * std64).float()
act = (mean[:, 1].double() + 2 * torch.randn(B, D, generator=gen).double() * std64[:, 1]).float()
nll = mdn_nll(logits.detach(), mean, log_std, act)
checks.assert_finite(nll, name="mdn_nll for log_std anywhere in [-50, 50]")
checks.assert_close(nll, -mixture_float64(logits.detach(), mean, log_std.detach()).log_prob(act.double()),
                    rtol=1e-5, atol=1e-3, name="mdn_nll for log_std anywhere in [-50, 50]")
nll.sum().backward()
checks.assert_finite(log_std.grad, name="d mdn_nll / d log_std for log_std in [-50, 50]")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_mdn_nll_gradient_is_weights_minus_responsibilities", "points": 2}
# The closed form you derived: d(-log pi) / d logits_k = w_k - r_k.
gen = torch.Generator().manual_seed(1)
logits = torch.randn(8, 3, generator=gen).requires_grad_()
mean = torch.randn(8, 3, 2, generator=gen).requires_grad_()
log_std, act = 0.5 * torch.randn(8, 3, 2, generator=gen), torch.randn(8, 2, generator=gen)
nll = mdn_nll(logits, mean, log_std, act)
nll.sum().backward()
checks.assert_finite(logits.grad, name="d mdn_nll / d logits (is the result differentiable?)")
mix = mixture_float64(logits.detach(), mean.detach(), log_std)
log_normal = mix.component_distribution.log_prob(act.double().unsqueeze(1))  # (B, K)
log_joint = torch.log_softmax(logits.detach().double(), -1) + log_normal
responsibilities = torch.softmax(log_joint, -1)
checks.assert_close(logits.grad, torch.softmax(logits.detach().double(), -1) - responsibilities, rtol=1e-4, atol=1e-6,
                    name="d mdn_nll / d logits (should be w - r)")
# and for the means, by the same argument: d(-log pi) / d mean_kj = -r_k (a_j - mean_kj) / sigma_kj^2
residual = act.double().unsqueeze(1) - mean.detach().double()
want = -responsibilities.unsqueeze(-1) * residual / torch.exp(2 * log_std.double())
checks.assert_close(mean.grad, want, rtol=1e-4, atol=1e-6,
                    name="d mdn_nll / d mean (should be -r (a - mean) / sigma^2)")
### BEGIN HIDDEN TESTS
gen = torch.Generator().manual_seed(31)
logits = (3 * torch.randn(20, 5, generator=gen)).requires_grad_()
mean = (2 * torch.randn(20, 5, 3, generator=gen)).requires_grad_()
log_std, act = torch.randn(20, 5, 3, generator=gen), torch.randn(20, 3, generator=gen)
mdn_nll(logits, mean, log_std, act).sum().backward()
mix = mixture_float64(logits.detach(), mean.detach(), log_std)
log_normal = mix.component_distribution.log_prob(act.double().unsqueeze(1))
log_joint = torch.log_softmax(logits.detach().double(), -1) + log_normal
r = torch.softmax(log_joint, -1)
checks.assert_close(logits.grad, torch.softmax(logits.detach().double(), -1) - r, rtol=1e-4, atol=1e-6,
                    name="d mdn_nll / d logits")
# and for the means: d(-log pi) / d mean_kj = -r_k (a_j - mean_kj) / sigma_kj^2
want = -r.unsqueeze(-1) * (act.double().unsqueeze(1) - mean.detach().double()) / torch.exp(2 * log_std.double())
checks.assert_close(mean.grad, want, rtol=1e-4, atol=1e-6, name="d mdn_nll / d mean")
### END HIDDEN TESTS

# %% [markdown]
# ## 2. Sampling with a temperature
#
# To act, sample a component $k$ with probability $w_k$, then
# $a \sim \mathcal{N}(\mu_k, \operatorname{diag}\sigma_k^2)$: one component for the whole action
# vector (all $d$ dimensions), one draw per row. A **temperature** $\tau > 0$ changes two things
# and nothing else:
#
# - the weights become $w_k(\tau) = \operatorname{softmax}(\ell / \tau)_k \propto w_k^{1/\tau}$;
# - every standard deviation becomes $\sqrt{\tau}\,\sigma_k$; the means stay.
#
# **Derive** why the spread scales with $\sqrt\tau$: show that for one Gaussian,
# $\mathcal{N}(a; \mu, \sigma^2)^{1/\tau}$, renormalised, is $\mathcal{N}(a; \mu, \tau\sigma^2)$. So
# $\tau < 1$ concentrates the policy on its likeliest component and narrows it; $\tau = 1$ is the
# model itself.
#
# `rng` is a `numpy.random.Generator` and the **only** source of randomness: the same generator
# state must give the same samples (no `np.random.*` module functions, no torch global seed).
# The inputs may be torch tensors (as a network returns them) or numpy arrays.

# %% nbgrader={"grade_id": "mdn_sample", "solution": true}
def mdn_sample(logits, mean, log_std, *, temperature: float = 1.0, rng: np.random.Generator) -> np.ndarray:
    """Draw one action per row from the mixture at temperature ``temperature``.

    Args:
        logits: (B, K) unnormalised log-weights; mean, log_std: (B, K, D). Torch tensors or numpy arrays.
        temperature: tau > 0. Weights softmax(logits / tau), standard deviations sqrt(tau) * exp(log_std).
        rng: numpy.random.Generator, the only source of randomness.

    Returns:
        (B, D) numpy array of floats: row b drawn from row b's mixture, with one component for all
        D dimensions.

    Raises:
        ValueError: if temperature is not a finite number > 0.
    """
    ### BEGIN SOLUTION
    if not (isinstance(temperature, (int, float, np.floating)) and math.isfinite(temperature) and temperature > 0):
        raise ValueError(f"temperature must be a finite number > 0, got {temperature!r}")
    logits, mean, log_std = (np.asarray(x, dtype=np.float64) for x in (logits, mean, log_std))
    z = logits / temperature
    w = np.exp(z - z.max(-1, keepdims=True))
    cdf = np.cumsum(w, -1) / w.sum(-1, keepdims=True)  # (B, K)
    k = np.minimum((rng.random(len(cdf))[:, None] >= cdf).sum(-1), cdf.shape[-1] - 1)  # inverse CDF
    rows = np.arange(len(cdf))
    eps = rng.standard_normal(mean.shape[::2])  # (B, D)
    return mean[rows, k] + math.sqrt(temperature) * np.exp(log_std[rows, k]) * eps
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_mdn_sample_shapes_and_reproducibility", "points": 1}
logits, mean, log_std = torch.zeros(4, 3), torch.randn(4, 3, 2), torch.zeros(4, 3, 2)
a = mdn_sample(logits, mean, log_std, temperature=1.0, rng=np.random.default_rng(0))
checks.assert_shape(a, (4, 2), name="mdn_sample (one action per row)")
checks.assert_finite(a, name="mdn_sample")
np.random.seed(123), torch.manual_seed(123)  # the global generators must not matter
b = mdn_sample(logits, mean, log_std, temperature=1.0, rng=np.random.default_rng(0))
checks.assert_close(b, a, rtol=0, atol=0, name="mdn_sample twice from the same rng state (draw only from rng)")
checks.assert_shape(mdn_sample(logits.numpy(), mean.numpy(), log_std.numpy(), rng=np.random.default_rng(1)), (4, 2),
                    name="mdn_sample with numpy inputs and the default temperature")
for bad in (0.0, -1.0, float("nan"), float("inf")):
    try:
        mdn_sample(logits, mean, log_std, temperature=bad, rng=np.random.default_rng(0))
    except ValueError:
        pass
    else:
        raise AssertionError(f"mdn_sample(temperature={bad}) must raise ValueError: "
                             "the temperature is a finite number > 0")
### BEGIN HIDDEN TESTS
for seed, (B, K, D) in [(41, (1, 1, 1)), (42, (7, 5, 3))]:
    gen = torch.Generator().manual_seed(seed)
    args = (torch.randn(B, K, generator=gen), torch.randn(B, K, D, generator=gen), torch.randn(B, K, D, generator=gen))
    a = mdn_sample(*args, temperature=0.7, rng=np.random.default_rng(seed))
    checks.assert_shape(a, (B, D), name=f"mdn_sample with B={B}, K={K}, D={D}")
    checks.assert_close(mdn_sample(*args, temperature=0.7, rng=np.random.default_rng(seed)), a, rtol=0, atol=0,
                        name="mdn_sample twice from the same rng state")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_mdn_sample_statistics_at_temperature_one", "points": 2}
# Well-separated components in 2-D (each sample belongs to the component whose mean is nearest):
# the component frequencies must pass a chi-square test against softmax(logits), and each
# component's samples must have its mean and its standard deviations (5-sigma tolerances).
def check_sampling(w, centres, stds, temperature, n, seed, label):
    K, D = centres.shape
    logits = torch.log(torch.tensor(w)).expand(n, K)
    mean = torch.tensor(centres).expand(n, K, D)
    log_std = torch.log(torch.tensor(stds)).expand(n, K, D)
    a = checks.to_numpy(mdn_sample(logits, mean, log_std, temperature=temperature, rng=np.random.default_rng(seed)),
                        name="mdn_sample").astype(np.float64)
    checks.assert_shape(a, (n, D), name="mdn_sample")
    nearest = np.linalg.norm(a[:, None, :] - centres[None], axis=-1).argmin(-1)
    counts = np.bincount(nearest, minlength=K)
    probs = np.asarray(w) ** (1 / temperature) / (np.asarray(w) ** (1 / temperature)).sum()
    p = chi_square_p_value(counts, probs)
    assert p > 1e-4, (f"{label}: component frequencies {np.round(counts / n, 3)} but softmax(logits / tau) = "
                      f"{np.round(probs, 3)} (chi-square p = {p:.1e}). Sample the component from the tempered weights.")
    want_std = math.sqrt(temperature) * np.asarray(stds)
    for k in range(K):
        x = a[nearest == k]
        if len(x) < 200:
            continue
        se = want_std[k] / math.sqrt(len(x))
        checks.assert_close(x.mean(0), centres[k], rtol=0, atol=5 * float(se.max()),
                            name=f"{label}: mean of component {k}'s samples")
        checks.assert_close(x.std(0), want_std[k], rtol=5 / math.sqrt(2 * len(x)), atol=0,
                            name=f"{label}: std of component {k}'s samples (should be sqrt(tau) * exp(log_std))")


centres = np.array([[-4.0, 4.0], [0.0, 0.0], [4.0, -4.0]])
stds = np.array([[0.3, 0.1], [0.2, 0.2], [0.1, 0.4]])
check_sampling([0.5, 0.3, 0.2], centres, stds, 1.0, 20_000, seed=2, label="tau = 1")
# one component for both dimensions: no sample mixes one component's x with another's y
a = checks.to_numpy(mdn_sample(torch.zeros(5000, 2), torch.tensor([[[3.0, 3.0], [-3.0, -3.0]]]).expand(5000, 2, 2),
                               torch.full((5000, 2, 2), math.log(0.1)), rng=np.random.default_rng(3)))
mixed = np.mean(np.sign(a[:, 0]) != np.sign(a[:, 1]))
assert mixed == 0, f"{100 * mixed:.1f}% of the samples take x from one component and y from another: draw one k per row"
# every row has its own mixture: even rows put almost all weight on component 0, odd rows on 1
logits = torch.tensor([[6.0, -6.0], [-6.0, 6.0]]).repeat(500, 1)
a = checks.to_numpy(mdn_sample(logits, torch.tensor([[[-3.0], [3.0]]]).expand(1000, 2, 1),
                               torch.full((1000, 2, 1), -2.0), rng=np.random.default_rng(4)))[:, 0]
assert np.mean(a[0::2] < 0) > 0.98 and np.mean(a[1::2] > 0) > 0.98, \
    "row b must be drawn from row b's own weights (even rows favour component 0, odd rows component 1)"
### BEGIN HIDDEN TESTS
check_sampling([0.1, 0.6, 0.3], centres, stds, 1.0, 30_000, seed=52, label="tau = 1, other weights")
check_sampling([0.25, 0.25, 0.25, 0.25], np.array([[-6.0], [-2.0], [2.0], [6.0]]),
               np.array([[0.3], [0.1], [0.5], [0.2]]), 1.0, 20_000, seed=53, label="tau = 1, K = 4, D = 1")
# every row has its own mixture: rows 0 mod 2 favour component 0, the others component 1
n = 20_000
logits = torch.tensor([[2.0, -2.0], [-2.0, 2.0]]).repeat(n // 2, 1)
a = checks.to_numpy(mdn_sample(logits, torch.tensor([[[-3.0], [3.0]]]).expand(n, 2, 1), torch.full((n, 2, 1), -2.0),
                               rng=np.random.default_rng(54)))[:, 0]
w0 = 1 / (1 + math.exp(-4))
for r, want in ((0, w0), (1, 1 - w0)):
    frac = np.mean(a[r::2] < 0)
    assert abs(frac - want) < 5 * math.sqrt(want * (1 - want) / (n // 2)), (
        f"rows {r} mod 2: {100 * frac:.1f}% from component 0, expected {100 * want:.1f}%: use each row's own logits")
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_mdn_sample_temperature", "points": 2}
# tau = 0.5 and tau = 2: frequencies proportional to w^(1/tau), spreads sqrt(tau) * sigma, means unchanged.
check_sampling([0.5, 0.3, 0.2], centres, stds, 0.5, 20_000, seed=4, label="tau = 0.5")
check_sampling([0.5, 0.3, 0.2], centres, stds, 2.0, 20_000, seed=5, label="tau = 2")
# tau -> 0: the likeliest component's mean, almost surely
a = checks.to_numpy(mdn_sample(torch.log(torch.tensor([[0.4, 0.35, 0.25]])).expand(2000, 3),
                               torch.tensor(centres).expand(2000, 3, 2),
                               torch.log(torch.tensor(stds)).expand(2000, 3, 2),
                               temperature=0.01, rng=np.random.default_rng(6)))
checks.assert_close(np.median(a, 0), centres[0], rtol=0, atol=0.02,
                    name="tau = 0.01: median sample (the likeliest mean)")
### BEGIN HIDDEN TESTS
check_sampling([0.1, 0.6, 0.3], centres, stds, 0.3, 30_000, seed=62, label="tau = 0.3")
check_sampling([0.1, 0.6, 0.3], centres, stds, 3.0, 30_000, seed=63, label="tau = 3")
check_sampling([0.7, 0.3], np.array([[-5.0], [5.0]]), np.array([[0.5], [1.0]]), 0.5, 20_000, seed=64,
               label="tau = 0.5, D = 1")
### END HIDDEN TESTS

# %% [markdown]
# ## 3. The head
#
# `MDNHead` turns features $h \in \mathbb{R}^{\text{in\_dim}}$ (a trunk network's last hidden layer)
# into the three outputs, with **one linear layer** of $K(1 + 2d)$ outputs, split and reshaped:
# logits $(B, K)$, means $(B, K, d)$, log standard deviations $(B, K, d)$. The logits and means are
# unconstrained (affine in $h$). Keep `log_std` in `[log_std_min, log_std_max]` (clamp it, or
# squash it smoothly): the expert is deterministic, and without a floor the likelihood rewards
# $\sigma \to 0$. The components must differ at initialisation, as `nn.Linear`'s random
# initialisation makes them: identical components receive identical gradients and stay identical.

# %% nbgrader={"grade_id": "mdn_head", "solution": true}
class MDNHead(nn.Module):
    """Features (B, in_dim) -> a mixture of ``n_components`` diagonal Gaussians over (act_dim,) actions.

    ``forward(h)`` returns ``(logits (B, K), mean (B, K, act_dim), log_std (B, K, act_dim))``, with
    logits and mean affine in h (one linear layer) and log_std in [log_std_min, log_std_max].
    """

    def __init__(self, in_dim: int, act_dim: int, n_components: int, log_std_min: float = math.log(0.1),
                 log_std_max: float = 2.0):
        super().__init__()
        ### BEGIN SOLUTION
        self.K, self.D = int(n_components), int(act_dim)
        self.log_std_min, self.log_std_max = float(log_std_min), float(log_std_max)
        self.linear = nn.Linear(in_dim, self.K * (1 + 2 * self.D))
        ### END SOLUTION

    def forward(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        ### BEGIN SOLUTION
        out = self.linear(h)
        K, D = self.K, self.D
        logits = out[:, :K]
        mean = out[:, K : K + K * D].reshape(-1, K, D)
        log_std = out[:, K + K * D :].reshape(-1, K, D).clamp(self.log_std_min, self.log_std_max)
        return logits, mean, log_std
        ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_mdn_head_shapes_and_bounds", "points": 1}
torch.manual_seed(0)
head = MDNHead(in_dim=8, act_dim=2, n_components=3)
h = torch.randn(5, 8, generator=torch.Generator().manual_seed(7))
with torch.no_grad():
    out, big = head(h), head(1000 * h)[2]
assert isinstance(out, tuple) and len(out) == 3, "MDNHead.forward must return (logits, mean, log_std)"
checks.assert_shape(out[0], (5, 3), name="logits")
checks.assert_shape(out[1], (5, 3, 2), name="mean")
checks.assert_shape(out[2], (5, 3, 2), name="log_std")
assert float(big.min()) >= math.log(0.1) - 1e-6 and float(big.max()) <= 2.0 + 1e-6, (
    f"log_std must stay in [log 0.1, 2] for any input, got [{float(big.min()):.3g}, {float(big.max()):.3g}]")
assert not torch.allclose(out[1][:, 0], out[1][:, 1]), "the components' means must differ at initialisation"
with torch.no_grad():
    narrow = MDNHead(8, 2, 3, log_std_min=-1.0, log_std_max=0.5)(1000 * h)[2]
assert float(narrow.min()) >= -1.0 - 1e-6 and float(narrow.max()) <= 0.5 + 1e-6, \
    "log_std must respect the log_std_min and log_std_max it is given (here -1 and 0.5)"
# logits and means are affine in h: f(h1 / 2 + h2 / 2) = f(h1) / 2 + f(h2) / 2
h1, h2 = h[:2], h[2:4]
with torch.no_grad():
    for i, name in ((0, "logits"), (1, "mean")):
        checks.assert_close(head((h1 + h2) / 2)[i], (head(h1)[i] + head(h2)[i]) / 2, rtol=1e-5, atol=1e-5,
                            name=f"{name} must be affine in h (one linear layer, no activation)")
### BEGIN HIDDEN TESTS
for (B, d_in, D, Kh) in [(1, 3, 1, 1), (7, 16, 3, 5)]:
    head = MDNHead(d_in, D, Kh, log_std_min=-3.0, log_std_max=1.0)
    with torch.no_grad():
        out = head(100 * torch.randn(B, d_in, generator=torch.Generator().manual_seed(B)))
    checks.assert_shape(out[0], (B, Kh), name=f"logits with K={Kh}")
    checks.assert_shape(out[1], (B, Kh, D), name=f"mean with K={Kh}, act_dim={D}")
    checks.assert_shape(out[2], (B, Kh, D), name=f"log_std with K={Kh}, act_dim={D}")
    assert float(out[2].min()) >= -3.0 - 1e-6 and float(out[2].max()) <= 1.0 + 1e-6, \
        "log_std must respect log_std_min=-3 and log_std_max=1"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_mdn_head_learns_a_mixture", "points": 2}
# Fit the head alone, with a float64 likelihood of the tests' own (not your mdn_nll), to actions
# drawn from 0.7 N((1, -1), 0.05^2) + 0.3 N((-1, 1), 0.3^2), whatever the features. It must find
# both components: their weights, means and (different) spreads.
def fit_head(head, w_true, mu_true, sd_true, seed, steps=300):
    gen = torch.Generator().manual_seed(seed)
    n = 4000
    k = (torch.rand(n, generator=gen) > w_true[0]).long()
    acts = torch.tensor(mu_true)[k] + torch.tensor(sd_true)[k, None] * torch.randn(n, 2, generator=gen)
    feats = torch.randn(n, 4, generator=gen)

    def loss(head, feats, acts):
        logits, mean, log_std = (x.double() for x in head(feats))
        density = torch.exp(-0.5 * ((acts.double().unsqueeze(1) - mean) / log_std.exp()) ** 2
                            ) / (log_std.exp() * math.sqrt(2 * math.pi))  # (256, K, 2), moderate values
        return -torch.log((torch.softmax(logits, -1) * density.prod(-1)).sum(-1)).mean()

    fit(head, (feats, acts), loss, steps=steps, batch_size=256, lr=0.03, seed=seed, progress=False)  # Adam
    with torch.no_grad():
        logits, mean, log_std = head(feats[:500])
    w, mean, sd = torch.softmax(logits, -1).mean(0).numpy(), mean.mean(0).numpy(), log_std.exp().mean(0).numpy()
    # each component counts for the true mode nearest its mean (several may share one)
    nearest = np.linalg.norm(mean[:, None] - np.asarray(mu_true)[None], axis=-1).argmin(-1)
    w_mode = np.array([w[nearest == i].sum() for i in range(2)])
    mu_mode = np.array([(w[nearest == i, None] * mean[nearest == i]).sum(0) / max(w_mode[i], 1e-9) for i in range(2)])
    sd_mode = np.array([(w[nearest == i, None] * sd[nearest == i]).sum(0) / max(w_mode[i], 1e-9) for i in range(2)])
    return w_mode, mu_mode, sd_mode


torch.manual_seed(1)
w, mu, sd = fit_head(MDNHead(4, 2, 2, log_std_min=math.log(0.01)), [0.7, 0.3], [[1.0, -1.0], [-1.0, 1.0]],
                     [0.05, 0.3], seed=8)
checks.assert_close(w, [0.7, 0.3], rtol=0, atol=0.05,
                    name="learned weights of the two modes (are the logits unconstrained?)")
checks.assert_close(mu, [[1.0, -1.0], [-1.0, 1.0]], rtol=0, atol=0.1, name="learned means")
checks.assert_close(sd, [[0.05, 0.05], [0.3, 0.3]], rtol=0.25, atol=0,
                    name="learned spreads (one per component and dimension)")
### BEGIN HIDDEN TESTS
torch.manual_seed(2)
w, mu, sd = fit_head(MDNHead(4, 2, 3, log_std_min=math.log(0.01)), [0.6, 0.4], [[-0.5, 1.0], [1.0, -0.5]],
                     [0.2, 0.05], seed=9)
checks.assert_close(w, [0.6, 0.4], rtol=0, atol=0.08, name="learned weights of the two modes (K = 3)")
checks.assert_close(mu, [[-0.5, 1.0], [1.0, -0.5]], rtol=0, atol=0.15, name="learned means (K = 3)")
checks.assert_close(sd, [[0.2, 0.2], [0.05, 0.05]], rtol=0.3, atol=0, name="learned spreads (K = 3)")
### END HIDDEN TESTS

# %% [markdown]
# ## 4. Behavior cloning of the two-way expert
#
# 100 demonstrations of the lecture's expert (`lead=0.5, kd=1`) are below. Implement
# `train_mdn_policy`: an MDN policy trained on them by maximum likelihood (your `mdn_nll`, through
# `il_course.train.fit`). Design it within the budget: it must train in **under 5 s of CPU** (the
# test allows 10 s), and the tests check
#
# - what it learned: the held-out NLL of the expert's labels on 50 held-out demonstrations must be
#   **below -2.0 nats per label** (with the head's default floor $\sigma \ge 0.1$), and at the
#   starts of held-out episodes its mixture must put more than 10% of its probability within 0.2
#   of **each** of the expert's two actions and less than 5% near their average
#   (checked for the demonstrations below, and for other demonstrations and seeds);
# - what it does: sampled with your `mdn_sample` at temperature 0.5, at least **90% success with
#   at most 5% collisions over 100 held-out episodes** (and over 100 more you do not see).
#
# A network the lecture found to work: a 2x64 tanh trunk (`il_course.train.mlp(6, 64, hidden=(64,),
# in_shift=..., in_scale=..., seed=seed)` followed by `nn.Tanh()`), your `MDNHead(64, 2, 5)`, 600
# Adam steps of batch 128 at `lr=3e-3`. Pass `progress=False` and `seed=seed` to `fit`; `nn.Linear`
# draws its initial weights from torch's global generator, so seed it (`torch.manual_seed(seed)`)
# before you build the head.

# %% nbgrader={"grade_id": "demos", "locked": true}
demos = rollout(ENV, EXPERT, 100, seed=0, expert=EXPERT)
print(f"{len(demos)} demonstrations, {sum(len(t) for t in demos)} labels, "
      f"{100 * np.mean([passing_side(t) == 1 for t in demos]):.0f}% going left")
held_out = rollout(ENV, EXPERT, 50, seed=50_000, expert=EXPERT)
held_out_obs, held_out_act = (torch.as_tensor(x) for x in flatten(held_out))


def modes_at(state):
    """The expert's two actions at one state, (2, 2): going left, going right."""
    both = TwoWayObstacleExpert(lead=0.5, kd=1.0)
    both.side = np.array([1.0, -1.0])
    return both(np.stack([state, state]))


def mass_near(model, starts, radius=0.2, n=400, seed=0):
    """Monte Carlo (float64 torch.distributions): at each start, the probability that an action drawn
    from the model lies within `radius` of the expert's left action, of the mean of the two (the
    average, straight at the obstacle), and of the right action: (starts, 3)."""
    with torch.no_grad():
        mix = mixture_float64(*model(torch.as_tensor(starts, dtype=torch.float32)))
        with torch.random.fork_rng():
            torch.manual_seed(seed)
            a = mix.sample((n,)).numpy()  # (n, starts, 2)
    ways = np.stack([modes_at(s) for s in starts])  # (starts, 2, 2)
    targets = (ways[:, 0], ways.mean(1), ways[:, 1])
    return np.stack([(np.linalg.norm(a - t, axis=-1) < radius).mean(0) for t in targets], -1)


# %% nbgrader={"grade_id": "train_mdn_policy", "solution": true}
def train_mdn_policy(demos: list, *, seed: int) -> nn.Module:
    """Behavior cloning with an MDN policy on CartNavObstacle-v0 demonstrations.

    Args:
        demos: list of ``il_course.data.Trajectory`` with expert labels.
        seed: seeds the initial weights and the minibatch order.

    Returns:
        A torch module whose ``forward(obs (B, 6))`` returns ``(logits (B, K), mean (B, K, 2),
        log_std (B, K, 2))`` for some K >= 2, trained in under 5 s of CPU.
    """
    ### BEGIN SOLUTION
    obs, act = flatten(demos)
    shift, scale = input_scaling(obs)
    with torch.random.fork_rng():  # nn.Linear draws its initial weights from torch's global generator
        torch.manual_seed(seed)
        head = MDNHead(64, 2, 5)
    model = nn.Sequential(mlp(6, 64, hidden=(64,), in_shift=shift, in_scale=scale, seed=seed), nn.Tanh(), head)
    fit(model, (obs, act), lambda m, o, a: mdn_nll(*m(o), a).mean(), steps=600, batch_size=128, lr=3e-3,
        seed=seed, progress=False)
    return model
    ### END SOLUTION


# %% nbgrader={"grade": true, "grade_id": "test_train_mdn_policy_learned_both_ways", "points": 3}
start_cpu = time.process_time()
policy = train_mdn_policy(demos, seed=0)
cpu = time.process_time() - start_cpu
assert cpu < 10, f"train_mdn_policy took {cpu:.1f} s of CPU; the budget is 5 s"
assert isinstance(policy, nn.Module), f"train_mdn_policy must return a torch module, got {type(policy).__name__}"
with torch.no_grad():
    out = policy(held_out_obs[:7])
assert isinstance(out, tuple) and len(out) == 3, "the policy's forward must return (logits, mean, log_std)"
checks.assert_shape(out[1], (7, None, 2), name="mean")
assert out[0].shape[1] >= 2, f"an MDN policy needs K >= 2 components, got K = {out[0].shape[1]}"
with torch.no_grad():
    nll = -mixture_float64(*policy(held_out_obs)).log_prob(held_out_act.double()).mean().item()
print(f"held-out NLL: {nll:.2f} nats per label")
assert nll < -2.0, (f"the held-out NLL of the expert's labels is {nll:.2f} nats per label; it must be below -2.0. "
                    "Is it trained long enough, by maximum likelihood (mdn_nll)?")
starts = np.stack([t.state[0] for t in held_out])
mass = mass_near(policy, starts).mean(0)
print(f"at the held-out starts, probability within 0.2 of the expert's left action, of the mean of the two, "
      f"and of the right action: {mass.round(2)}")
assert min(mass[0], mass[2]) > 0.1 and mass[1] < 0.05, (
    f"at the starts the policy puts {mass.round(2)} of its probability near the left way / their average / the "
    "right way: a mixture covers both ways (> 0.1 each) and not their average (< 0.05), which points at the obstacle")
### BEGIN HIDDEN TESTS
hidden_demos = rollout(ENV, EXPERT, 100, seed=7_000, expert=EXPERT)
hidden_policy = train_mdn_policy(hidden_demos, seed=5)
with torch.no_grad():
    nll = -mixture_float64(*hidden_policy(held_out_obs)).log_prob(held_out_act.double()).mean().item()
assert nll < -2.0, f"on other demonstrations and seeds the held-out NLL is {nll:.2f}, needs < -2.0"
mass = mass_near(hidden_policy, starts, seed=1).mean(0)
assert min(mass[0], mass[2]) > 0.1 and mass[1] < 0.05, \
    f"on other demonstrations: probability near the left way / their average / the right way {mass.round(2)}"
### END HIDDEN TESTS

# %% nbgrader={"grade": true, "grade_id": "test_train_mdn_policy_gets_round", "points": 3}
trajs = rollout(ENV, sampling_policy(policy, 0.5), 100, seed=200_000)
result = summarize(trajs)
print("MDN policy sampled at tau = 0.5:", result, "|", switch_summary(trajs))
assert result.success_rate >= 0.9 and result.collision_rate <= 0.05, (
    f"success {100 * result.success_rate:.0f}% with {100 * result.collision_rate:.0f}% collisions; needs >= 90% "
    "and <= 5%. Does the mixture cover both ways (the previous test), and does mdn_sample apply the temperature?")
### BEGIN HIDDEN TESTS
trajs = rollout(ENV, sampling_policy(policy, 0.5), 100, seed=300_000)
result = summarize(trajs)
assert result.success_rate >= 0.9 and result.collision_rate <= 0.05, (
    f"on other held-out episodes: success {100 * result.success_rate:.0f}%, "
    f"collisions {100 * result.collision_rate:.0f}%")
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
    # !"{sys.executable}" -m il_course grade 07_multimodality.ipynb
