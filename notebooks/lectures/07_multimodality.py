# %% [markdown]
# # Unit 07: Multimodal demonstrations
#
# A driver meets a tree on the road and swerves left; another driver swerves right. Both are
# good demonstrations. A policy trained to predict *the* action for a state is pulled towards
# both at once, and the compromise, straight ahead, hits the tree. This is the picture the decks
# draw for **multimodal** demonstrations: at one state, the expert's action distribution has
# several separated modes.
#
# **Learning goals.** In this lecture we
#
# 1. record a two-way expert on the pymunk cart with an obstacle, and see why mean-squared-error
#    BC and a single Gaussian policy average its two ways into the obstacle;
# 2. fit a **mixture density network** (MDN, Bishop 1994), with its negative log-likelihood in
#    log space, and sample it with a **temperature** that we define precisely;
# 3. measure **mode switching** (a policy sampled anew at every step can change its mind in front
#    of the obstacle), handle it, and see why fixing one mixture component per episode fails;
# 4. implement **action chunking** as in ACT at small scale, measured against the MDN;
# 5. place the decks' other remedies and say where their claims go too far.
#
# Every comparison is measured over 5 training seeds (each with its own demonstrations, initial
# weights and minibatches) on 200 held-out episodes, shown with its spread, and asserted in the
# cell that measures it. Every number in the text is printed by the notebook.

# %%
import math

import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib_inline.backend_inline import set_matplotlib_formats

import il_course  # registers the environments
from il_course.ensemble import ensemble_mlp, member, member_blocks, rollout_members, stack_members
from il_course.experts import TwoWayObstacleExpert
from il_course.obstacle import FRONT_X, passing_side, side_switches, switch_summary
from il_course.plotting import animate, plot_action_density, plot_cartnav
from il_course.rollout import flatten, rollout, summarize
from il_course.stochastic import EpisodeStreams, StochasticPolicy
from il_course.train import fit, input_scaling

torch.set_num_threads(1)  # small networks: one thread is faster, and every number reproducible
# figures as laid out (constrained_layout) rather than cropped to a tight box: drawing each one once, not twice
set_matplotlib_formats("png", bbox_inches=None)

ENV = "il_course/CartNavObstacle-v0"
EXPERT = TwoWayObstacleExpert(lead=0.5, kd=1.0)  # why these two settings: section 1
SEEDS = [0, 1, 2, 3, 4]  # training seed s: demonstrations from env seeds 1000 s ..., weights and minibatches from s
N_DEMOS = 100
N_EVAL, EVAL_SEED = 200, 100_000  # held-out episodes: env seeds 100_000 ... 100_199, for every method
HELD_OUT_SEED = 50_000  # held-out demonstrations, for held-out likelihoods
STEPS, BATCH = 700, 128  # Adam steps and minibatch size of every training run
COLORS = {"left": "tab:purple", "right": "tab:brown", "mean": "k"}


def expert_modes(state):
    """The expert's two actions at one state, (2, 2): row 0 going left (+y), row 1 going right."""
    both = TwoWayObstacleExpert(lead=0.5, kd=1.0)
    both.side = np.array([1.0, -1.0])  # the per-episode choice, set by hand for the two copies
    return both(np.stack([state, state]))


# %% [markdown]
# ## 1. Two ways round the obstacle
#
# `il_course/CartNavObstacle-v0` is the top-down cart of unit 02 with a round no-go zone of
# radius 0.4 m at the centre of the arena. The cart starts at rest left of it
# ($x \in [-1.6, -1.2]$ m, $y \in [-0.3, 0.3]$ m), the goal lies right of it, and touching the
# obstacle ends the episode. The straight line from start to goal always crosses the obstacle.
#
# The expert, `TwoWayObstacleExpert`, draws a side at the start of each episode, left ($+y$) or
# right ($-y$) with probability 1/2, and steers by PD control through two waypoints beside the
# obstacle on that side, then to the goal. The same state therefore gets two different actions
# in different episodes. We use it with `lead=0.5, kd=1`: with its defaults it brakes towards
# each waypoint and accelerates again after it (stop-and-go), so most of its actions are close
# to zero; the smoother setting keeps this lecture about the two *ways*, not about fitting
# stop-and-go. Both settings never touch the obstacle:

# %%
for name, expert in (("defaults", TwoWayObstacleExpert()), ("lead=0.5, kd=1", EXPERT)):
    trajs = rollout(ENV, expert, N_EVAL, seed=EVAL_SEED)  # the held-out episodes, driven by the expert
    coast = np.mean(np.concatenate([np.abs(t.act).max(axis=1) < 0.2 for t in trajs]))
    result = summarize(trajs)
    print(f"expert ({name}): {result}; steps with |a| < 0.2 in both axes: {100 * coast:.0f}%")
    assert result.success_rate == 1.0 and result.collision_rate == 0.0

demos = {s: rollout(ENV, EXPERT, N_DEMOS, seed=1000 * s, expert=EXPERT) for s in SEEDS}
left_share = np.array([np.mean([passing_side(t) == 1 for t in demos[s]]) for s in SEEDS])
print(f"{N_DEMOS} demonstrations per training seed; share going left: {left_share.round(2)}")
assert np.all(np.abs(left_share - 0.5) < 0.15)

# %% [markdown]
# ### The picture
#
# At a start state the expert's left action and right action are both good; their mean is
# what a regression onto both predicts. It points at the obstacle: we check on all 200 held-out
# starts that the straight ray along the mean push passes within $R + r = 0.5$ m of the
# obstacle's centre.

# %%
held_out_starts = np.stack([t.state[0] for t in trajs])  # the expert's held-out episodes, (200, 6)
start = held_out_starts[np.argmin(np.abs(held_out_starts[:50, 1]))]  # a start near the centre line


def ray_miss_distance(p0, direction, centre=(0.0, 0.0)):
    """Distance from the obstacle's centre to the ray p0 + t direction, t >= 0."""
    d = direction / np.linalg.norm(direction)
    c = np.asarray(centre) - p0
    return float(np.linalg.norm(c - max(0.0, c @ d) * d))


miss = np.array([ray_miss_distance(s[:2], expert_modes(s).mean(0)) for s in held_out_starts])
print(f"mean push at the {N_EVAL} held-out starts: the ray passes the centre at {miss.max():.3f} m at most")
assert miss.max() < 0.5

ax = plot_cartnav(demos[0][:40])
arrows = [("left action", COLORS["left"]), ("right action", COLORS["right"]), ("their mean", COLORS["mean"])]
for a, (label, c) in zip([*expert_modes(start), expert_modes(start).mean(0)], arrows):
    ax.arrow(start[0], start[1], 0.7 * a[0], 0.7 * a[1], width=0.025, color=c, label=label, zorder=4)
ax.legend(loc="lower left", fontsize="small")
ax.set_title("40 two-way demonstrations; at a start, the expert's\ntwo actions and their mean")
plt.show()

# %% [markdown]
# ## 2. Regression averages the two ways
#
# For the squared error, the best prediction at an observation $o$ is the conditional mean:
#
# $$\arg\min_{f} \mathbb{E}\big[\|a - f(o)\|^2\big] = \mathbb{E}[a \mid o]
#   = \tfrac12 a_{\text{left}}(o) + \tfrac12 a_{\text{right}}(o)
#   \quad \text{where both ways are equally likely.}$$
#
# A single Gaussian policy $\mathcal{N}(\mu_\theta(o), \operatorname{diag}\sigma_\theta(o)^2)$
# trained by maximum likelihood has the same optimum for its mean, and a spread wide enough to
# cover both ways. No amount of data or capacity changes this minimiser: more data only pins the
# mean down better (an argument about the loss; we do not train larger models here). We train
# both on 100 demonstrations (2x64 tanh networks, inputs standardised per training seed) and let
# them act with their mean.
#
# `il_course.ensemble` trains the five seeds as one batched network: member $s$ starts from the
# weights `il_course.train.mlp(..., seed=s)` would have and sees only its own demonstrations.
# The members' data sets must have one size: each keeps the first labels of its demonstrations,
# as many as the smallest set has (printed).

# %%
obs_all, act_all = stack_members([flatten(demos[s]) for s in SEEDS])  # (N, 5, 6), (N, 5, 2)
print(f"labels per seed: {[sum(len(t) for t in demos[s]) for s in SEEDS]}, each member keeps {len(obs_all)}")
scaling = [input_scaling(flatten(demos[s])[0]) for s in SEEDS]
IN_SHIFT, IN_SCALE = np.stack([sh for sh, _ in scaling]), np.stack([sc for _, sc in scaling])
LOG_2PI = math.log(2 * math.pi)


def ensemble(out_dim):
    return ensemble_mlp(6, out_dim, SEEDS, in_shift=IN_SHIFT, in_scale=IN_SCALE)


def mse_loss(model, obs, act):
    return ((model(obs) - act) ** 2).sum(-1).mean()


def gaussian_params(out):
    mean, log_std = out.chunk(2, dim=-1)
    return mean, log_std.clamp(-5.0, 2.0)


def gaussian_nll(mean, log_std, act):
    z = (act - mean) * torch.exp(-log_std)
    return (0.5 * z**2 + log_std + 0.5 * LOG_2PI).sum(-1)


def gaussian_loss(model, obs, act):
    return gaussian_nll(*gaussian_params(model(obs)), act).mean()


mse_net, gauss_net = ensemble(2), ensemble(4)
print(f"training the MSE and Gaussian policies, {len(SEEDS)} seeds each ({STEPS} Adam steps) ...", flush=True)
fit(mse_net, (obs_all, act_all), mse_loss, steps=STEPS, batch_size=BATCH, seed=0, progress=False)
fit(gauss_net, (obs_all, act_all), gaussian_loss, steps=STEPS, batch_size=BATCH, seed=0, progress=False)


class MeanAction(torch.nn.Module):
    """The members of an ensemble on their row blocks (member_blocks), acting with their first two
    outputs (the mean action)."""

    def __init__(self, net):
        super().__init__()
        self.net = member_blocks(net)

    def forward(self, obs):
        return self.net(obs)[..., :2]


results = {}  # method -> {seed: 200 held-out trajectories}


def evaluate_seeds(name, policy):
    """The 200 held-out episodes for every training seed, side by side in one rollout: ``policy`` acts
    for all members at once (member_blocks), and each seed's block makes exactly the draws and
    episodes of its own ``rollout(ENV, policy_s, N_EVAL, seed=EVAL_SEED)``."""
    print(f"{name}: {len(SEEDS)} training seeds x {N_EVAL} held-out episodes ...", flush=True)
    runs = rollout_members(ENV, policy, len(SEEDS), N_EVAL, seed=EVAL_SEED)
    results[name] = dict(zip(SEEDS, runs))


_rates = {}


def rates(name):
    """(success, collisions, switching) per seed, each (5,)."""
    if name not in _rates:
        ev = [summarize(results[name][s]) for s in SEEDS]
        sw = [switch_summary(results[name][s]) for s in SEEDS]
        _rates[name] = (np.array([e.success_rate for e in ev]), np.array([e.collision_rate for e in ev]),
                        np.array([x.switching_rate for x in sw]), np.array([x.left_rate for x in sw]))
    return _rates[name]


def show(*names):
    print(f"{'policy':24} {'success % (per seed)':>30} {'collisions % (per seed)':>30} {'mean +- std':>13}")
    for name in names:
        succ, coll = rates(name)[:2]
        print(f"{name:24} {str(np.round(100 * succ).astype(int)):>30} {str(np.round(100 * coll).astype(int)):>30} "
              f"{100 * coll.mean():5.1f} +- {100 * coll.std():4.1f}")


evaluate_seeds("MSE", MeanAction(mse_net))
evaluate_seeds("Gaussian (mean)", MeanAction(gauss_net))
show("MSE", "Gaussian (mean)")
mse_coll, gauss_coll = rates("MSE")[1], rates("Gaussian (mean)")[1]
print(f"collisions over the {len(SEEDS)} seeds, mean: MSE {100 * mse_coll.mean():.1f}%, "
      f"Gaussian {100 * gauss_coll.mean():.1f}%; lowest seed: MSE {100 * mse_coll.min():.0f}%, "
      f"Gaussian {100 * gauss_coll.min():.0f}%")
assert gauss_coll.mean() >= 0.5 and gauss_coll.min() >= 0.5
assert mse_coll.mean() >= 0.5 and mse_coll.min() >= 0.3

# %% [markdown]
# Both fail on every seed: on average over the seeds, each drives into the obstacle in more than
# half of the held-out episodes (printed above). The single Gaussian does so in most of them on
# every seed; MSE less often, by an amount that varies widely between seeds (we come back to why).
# First, the prediction at the fork is indeed the conditional mean: at the held-out starts,
# each trained regression sits close to the mean of the expert's two actions and far from
# either of them.

# %%
modes = np.stack([expert_modes(s) for s in held_out_starts])  # (200, 2 ways, 2)
with torch.no_grad():
    pred = mse_net(torch.as_tensor(held_out_starts, dtype=torch.float32)).numpy()  # (200, 5 seeds, 2)
to_mean = np.linalg.norm(pred - modes.mean(1)[:, None], axis=-1)
to_nearest_mode = np.linalg.norm(pred[:, :, None] - modes[:, None], axis=-1).min(-1)
print(f"MSE prediction at the held-out starts: median distance {np.median(to_mean):.3f} to the mean of the two "
      f"expert actions, {np.median(to_nearest_mode):.3f} to the nearer of them "
      f"(the two are {np.median(np.linalg.norm(modes[:, 0] - modes[:, 1], axis=-1)):.2f} apart)")
assert np.median(to_mean) < 0.25 * np.median(to_nearest_mode)

# %% [markdown]
# Why does MSE still get round in many episodes, and the Gaussian less often? The average is
# exact only where the two ways are exactly equally frequent. Among a seed's 100 demonstrations
# one way is a little more frequent (the shares going left printed in section 1), and near any
# state the local shares differ again, so the predicted push leans a little towards one side.
# The closed loop amplifies the lean: once the cart drifts sideways, the network reads the
# drift as the beginning of that way. Whether the drift clears the obstacle depends on the room
# left, so starts close to the obstacle collide more often. And when MSE does get round, it is by
# a lean, not a decision: a seed's policy passes mostly on one side (printed: the share of its
# passes on its more frequent side).

# %%
x0 = np.array([t.state[0, 0] for t in results["MSE"][SEEDS[0]]])  # the same held-out starts for every method
close, far = x0 > -1.3, x0 < -1.45
print(f"{'':16} {'collisions, start x0 > -1.3 m':>31} {'x0 < -1.45 m':>22} {'passes on its usual side':>26}")
for name in ("MSE", "Gaussian (mean)"):
    coll = np.array([[t.collision for t in results[name][s]] for s in SEEDS])  # (5, 200)
    sides = np.array([[passing_side(t) for t in results[name][s]] for s in SEEDS])
    purity = np.array([max((row == 1).sum(), (row == -1).sum()) / max((row != 0).sum(), 1) for row in sides])
    print(f"{name:16} {str(np.round(100 * coll[:, close].mean(1)).astype(int)):>31} "
          f"{str(np.round(100 * coll[:, far].mean(1)).astype(int)):>22} {str(np.round(100 * purity).astype(int)):>26}")
    if name == "MSE":
        assert np.all(coll[:, close].mean(1) > coll[:, far].mean(1)) and purity.mean() >= 0.8

with torch.no_grad():
    sigma_y_start = gaussian_params(gauss_net(torch.as_tensor(held_out_starts, dtype=torch.float32)))[1][..., 1].exp()
    sigma_y_demo = gaussian_params(gauss_net(torch.as_tensor(flatten(demos[0])[0])))[1][..., 1].exp()
print(f"Gaussian policy, lateral spread sigma_y: median {sigma_y_start.median():.3f} at the held-out starts, "
      f"{sigma_y_demo.median():.3f} along the demonstrations")
assert sigma_y_start.median() > 3 * sigma_y_demo.median()

# %% [markdown]
# So the decks' picture is right about the *action* at the fork and too strong about the
# *outcome*: a unimodal policy averages whenever the demonstrations fork, and whether that
# average ends in the tree depends on small asymmetries and on the room left to drift. The
# Gaussian's mean fails more often: its learned lateral
# spread is several times wider at the starts than along the demonstrations (printed above),
# and the NLL weighs each error by $1/\sigma^2$, so those states count little and its mean
# stays a smooth average there.
#
# ## 3. A mixture density network
#
# Instead of one action, let the network output a whole distribution with several modes
# (Bishop 1994): for $K$ components, logits $\ell_k(o)$, means $\mu_k(o) \in \mathbb{R}^d$ and log
# standard deviations $\log\sigma_k(o) \in \mathbb{R}^d$,
#
# $$\pi_\theta(a \mid o) = \sum_{k=1}^{K} w_k(o)\, \mathcal{N}\big(a;\, \mu_k(o), \operatorname{diag}\sigma_k(o)^2\big),
#   \qquad w_k = \frac{e^{\ell_k}}{\sum_j e^{\ell_j}}.$$
#
# Its negative log-likelihood must be computed in log space: each component's density can
# underflow to 0 (a far-away action, a small $\sigma$), so we add log-weights and log-densities and
# combine with log-sum-exp,
#
# $$-\log \pi_\theta(a \mid o) = -\operatorname{logsumexp}_k \Big[\log w_k + \log \mathcal{N}(a; \mu_k, \sigma_k)\Big],
#   \quad \log w_k = \ell_k - \operatorname{logsumexp}_j \ell_j.$$
#
# The head is one linear layer with $K (1 + 2d)$ outputs. Each $\log\sigma_k$ is clamped to
# $[\log 0.1, 2]$: the expert is deterministic, and without a floor the likelihood rewards
# $\sigma \to 0$ on states it fits well, which makes training ill-conditioned. We use $K = 5$.
# The NLL comes from `torch.distributions.MixtureSameFamily`, which works in log space in this
# way; the cell shows what happens otherwise, at an action 1 m from both means of a narrow
# mixture. (The exercise asks you to write the NLL yourself, for inputs where
# `torch.distributions` breaks down too, and a head and a sampler.)

# %%
K = 5
LOG_STD_MIN, LOG_STD_MAX = math.log(0.1), 2.0
D = torch.distributions


def mdn_params(out, K, d):
    """Network output (..., K (1 + 2 d)) -> logits (..., K), mean (..., K, d), log_std (..., K, d)."""
    logits = out[..., :K]
    mean = out[..., K : K + K * d].unflatten(-1, (K, d))
    log_std = out[..., K + K * d :].unflatten(-1, (K, d)).clamp(LOG_STD_MIN, LOG_STD_MAX)
    return logits, mean, log_std


def mixture(logits, mean, log_std):
    """The mixture as a torch distribution over (..., d) actions, batch shape (...,)."""
    return D.MixtureSameFamily(D.Categorical(logits=logits, validate_args=False),
                               D.Independent(D.Normal(mean, log_std.exp(), validate_args=False), 1),
                               validate_args=False)


def mdn_loss(model, obs, act):
    return -mixture(*mdn_params(model(obs), K, act.shape[-1])).log_prob(act).mean()


logits, mean = torch.zeros(1, 2), torch.tensor([[[0.0, 0.0], [0.5, 0.0]]])
log_std = torch.full((1, 2, 2), math.log(0.02))
far = torch.tensor([[1.0, 0.0]])
log_n = D.Normal(mean, log_std.exp()).log_prob(far.unsqueeze(1)).sum(-1)  # (1, K): each component's log-density
naive = -torch.log((torch.softmax(logits, -1) * torch.exp(log_n)).sum(-1))
in_logs = -torch.logsumexp(torch.log_softmax(logits, -1) + log_n, dim=-1)
library = -mixture(logits, mean, log_std).log_prob(far).item()
print(f"log-densities of the components {log_n.numpy().round(1)}; NLL summed as densities: {naive.item()}, "
      f"in log space: {in_logs.item():.2f}, torch.distributions: {library:.2f}")
assert math.isinf(naive.item()) and math.isfinite(in_logs.item())
assert abs(in_logs.item() - library) < 1e-3

mdn_net = ensemble(K * (1 + 2 * 2))
fit(mdn_net, (obs_all, act_all), mdn_loss, steps=STEPS, batch_size=BATCH, lr=3e-3, seed=0, progress=False)

held_out = rollout(ENV, EXPERT, 50, seed=HELD_OUT_SEED, expert=EXPERT)
ho_obs, ho_act = (torch.as_tensor(x) for x in flatten(held_out))
is_fork = torch.as_tensor(np.concatenate([np.arange(len(t)) == 0 for t in held_out]))  # each first step
print(f"{len(ho_obs)} held-out labels, {int(is_fork.sum())} of them ({100 * is_fork.float().mean():.1f}%) at a start")


def held_out_nll(per_label):
    """(labels, seeds) NLL -> mean over all held-out labels and over the 50 first steps, each (5,)."""
    return per_label.mean(0).numpy(), per_label[is_fork].mean(0).numpy()


with torch.no_grad():
    nll_gauss, fork_gauss = held_out_nll(gaussian_nll(*gaussian_params(gauss_net(ho_obs)), ho_act.unsqueeze(1)))
    nll_mdn, fork_mdn = held_out_nll(-mixture(*mdn_params(mdn_net(ho_obs), K, 2)).log_prob(ho_act.unsqueeze(1)))
print("held-out NLL per seed, nats per label (50 held-out demonstrations):")
print(f"  all labels:         Gaussian {nll_gauss.round(2)}, MDN {nll_mdn.round(2)}")
print(f"  at the fork (t = 0): Gaussian {fork_gauss.round(2)}, MDN {fork_mdn.round(2)}")
assert np.all(fork_mdn < fork_gauss - 0.5)


# %% [markdown]
# At the fork, the mixture explains the expert's label far better than one Gaussian, on every
# seed. Over *all* held-out labels the Gaussian scores better: almost all labels are away from
# the fork, where the expert is deterministic, and there the Gaussian's spread may shrink to
# $e^{-5}$ while the MDN's stops at its floor of 0.1. The floor costs likelihood and buys
# robustness: in trials outside this notebook, lower floors gave a better held-out NLL and more
# collisions (not repeated here). It is unit 02's lesson again: the held-out loss is not the
# yardstick of a policy. What the three models believe at the start of the picture above:

# %%
def log_density_at(net, state, kind, s=0):
    with torch.no_grad():
        out = net(torch.as_tensor(state[None], dtype=torch.float32))[0, s]  # member s
    if kind == "gaussian":
        m, ls = gaussian_params(out)
        return lambda a: -gaussian_nll(m, ls, torch.as_tensor(a))
    return lambda a: mixture(*mdn_params(out, K, 2)).log_prob(torch.as_tensor(a))


with torch.no_grad():
    mse_here = mse_net(torch.as_tensor(start[None], dtype=torch.float32))[0, 0].numpy()
both_ways = {"expert, left": expert_modes(start)[0], "expert, right": expert_modes(start)[1]}
fig, axes = plt.subplots(1, 3, figsize=(13, 3.9), constrained_layout=True)
plot_action_density(None, points={**both_ways, "MSE prediction": mse_here}, ax=axes[0], limit=1.4,
                    title="MSE: one action")
plot_action_density(log_density_at(gauss_net, start, "gaussian"), points=both_ways, ax=axes[1], limit=1.4,
                    title="single Gaussian: one wide mode")
plot_action_density(log_density_at(mdn_net, start, "mdn"), points=both_ways, ax=axes[2], limit=1.4,
                    title=f"MDN (K = {K}): both ways")
fig.suptitle(f"action distributions at the start ({start[0]:.2f}, {start[1]:.2f}) m, training seed 0 "
             "(actions are clipped to the square [-1, 1]^2)")
plt.show()

# %% [markdown]
# ## 4. Sampling, temperature, and mode switching
#
# To act, the MDN policy samples: a component $k$ with probability $w_k(o)$, then
# $a \sim \mathcal{N}(\mu_k, \operatorname{diag}\sigma_k^2)$. A **temperature** $\tau > 0$ sharpens or
# flattens this. We use the convention of Ha and Eck (2017):
#
# - the **weights** become $w_k(\tau) = \operatorname{softmax}(\ell / \tau)_k \propto w_k^{1/\tau}$:
#   ratios are raised to the power $1/\tau$, so $\tau < 1$ favours the likely components and
#   $\tau \to 0$ picks the most likely one; equal weights stay equal;
# - every **spread** becomes $\sigma_k(\tau) = \sqrt{\tau}\,\sigma_k$ (the variance is multiplied by
#   $\tau$); the means do not move. $\tau \to 0$ gives the mean of the most likely component, a
#   deterministic policy we call *greedy*.
#
# For a single Gaussian this is exactly $p^{1/\tau}$ renormalised:
# $\mathcal{N}(a; \mu, \sigma^2)^{1/\tau} \propto \mathcal{N}(a; \mu, \tau\sigma^2)$. For a mixture of
# well-separated components it is $p^{1/\tau}$ only when the spreads are equal: the exact
# $p^{1/\tau}$ gives component $k$ the mass $\propto w_k^{1/\tau} \sigma_k^{d(1 - 1/\tau)}$, so it also
# favours narrow components. The cell below checks these statements on a grid, and the sampler's
# component frequencies by a chi-square test.

# %%
grid = np.linspace(-3, 3, 60_001)
step = grid[1] - grid[0]


def normal_pdf(x, mu, sigma):
    return np.exp(-0.5 * ((x - mu) / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))


for tau in (0.5, 2.0):
    tempered = normal_pdf(grid, 0.3, 0.2) ** (1 / tau)
    tempered /= tempered.sum() * step
    err = np.abs(tempered - normal_pdf(grid, 0.3, math.sqrt(tau) * 0.2)).max()
    print(f"tau = {tau}: one Gaussian, |p^(1/tau) / Z - N(mu, tau sigma^2)| <= {err:.1e}")
    assert err < 1e-6


def right_mass_of_tempered(w, sigmas, tau):
    """Mass right of 0 of p^(1/tau) / Z for the mixture w_1 N(-1, s_1) + w_2 N(1, s_2)."""
    p = w[0] * normal_pdf(grid, -1.0, sigmas[0]) + w[1] * normal_pdf(grid, 1.0, sigmas[1])
    q = p ** (1 / tau)
    return q[grid > 0].sum() / q.sum()


w = np.array([0.7, 0.3])
convention = w**2 / (w**2).sum()  # tau = 0.5
for sigmas in ((0.1, 0.1), (0.05, 0.2)):
    exact = right_mass_of_tempered(w, sigmas, 0.5)
    print(f"weights {w}, spreads {sigmas}, tau = 0.5: exact p^(1/tau) puts {exact:.3f} on the right "
          f"component, the convention {convention[1]:.3f}")
assert abs(right_mass_of_tempered(w, (0.1, 0.1), 0.5) - convention[1]) < 1e-3
assert abs(right_mass_of_tempered(w, (0.05, 0.2), 0.5) - convention[1]) > 0.05


# %% [markdown]
# The sampler draws everything from the `EpisodeStreams` of an `il_course.stochastic`
# policy: `rollout` hands each episode a generator derived from its own seed, so episode $i$
# makes the same draws however the episodes are batched, and every run of this notebook is the
# same. A component is chosen by inverting the cumulative weights with one uniform draw.

# %%
def tempered_weights(logits, tau):
    z = logits / tau
    w = np.exp(z - z.max(-1, keepdims=True))
    return w / w.sum(-1, keepdims=True)


def sample_mixture(logits, mean, log_std, tau, streams):
    """One action per row: k ~ softmax(logits / tau), a ~ N(mean_k, tau std_k^2); tau = 0: greedy.

    logits (n, K), mean and log_std (n, K, d) numpy; streams: one generator per row.
    """
    rows = np.arange(len(logits))
    if tau == 0:
        return mean[rows, logits.argmax(-1)]
    u = streams.uniform()  # (n,)
    k = np.minimum((u[:, None] >= np.cumsum(tempered_weights(logits, tau), -1)).sum(-1), logits.shape[-1] - 1)
    return mean[rows, k] + math.sqrt(tau) * np.exp(log_std[rows, k]) * streams.normal(mean.shape[-1])


streams = EpisodeStreams()  # 1,000 rows (episodes), 20 draws from each
streams.reset(np.random.default_rng(0), n=1_000)
lg_test = np.tile(np.log([0.5, 0.3, 0.2]), (1_000, 1))
mu_test = np.tile(np.array([[-2.0], [0.0], [2.0]]), (1_000, 1, 1))  # (n, 3, 1), well separated
ls_test = np.full((1_000, 3, 1), math.log(0.1))
for tau in (1.0, 0.5):
    a = np.concatenate([sample_mixture(lg_test, mu_test, ls_test, tau, streams)[:, 0] for _ in range(20)])
    counts = np.array([(a < -1).sum(), ((a > -1) & (a < 1)).sum(), (a > 1).sum()])
    expected = len(a) * tempered_weights(lg_test[0], tau)
    chi2 = ((counts - expected) ** 2 / expected).sum()
    p_value = torch.special.gammaincc(torch.tensor(1.0), torch.tensor(chi2 / 2)).item()  # chi-square, 2 dof
    spread = a[a > 1].std()
    print(f"tau = {tau}: component frequencies {np.round(counts / len(a), 3)} vs {np.round(expected / len(a), 3)} "
          f"(chi-square {chi2:.2f}, p = {p_value:.2f}); spread of the right component {spread:.4f} "
          f"vs sqrt(tau) 0.1 = {math.sqrt(tau) * 0.1:.4f}")
    assert p_value > 0.001 and abs(spread / (math.sqrt(tau) * 0.1) - 1) < 0.05


# %% [markdown]
# Now the MDN drives, sampled anew at every step at $\tau = 1$ (the model as trained), at
# $\tau = 0.5$, and greedily ($\tau \to 0$). Besides success and collisions we count **mode
# switches** (`il_course.obstacle.side_switches`): in front of the obstacle, the number of times
# the lateral push changes sign among the steps where it is strong ($|a_y| \ge 0.5$). The expert
# never switches (checked below).

# %%
def mdn_outputs(net, obs, k, d):
    with torch.no_grad():
        return tuple(x.numpy().astype(np.float64) for x in mdn_params(net(torch.from_numpy(obs)), k, d))


class MixturePolicy(StochasticPolicy):
    """Samples an MDN member at temperature tau at every step (tau = 0: the greedy mean)."""

    def __init__(self, net, tau):
        super().__init__(lambda obs, streams: sample_mixture(*mdn_outputs(net, obs, K, 2), tau, streams))


for tau in (1.0, 0.5, 0.0):
    evaluate_seeds(f"MDN, tau = {tau:g}", MixturePolicy(member_blocks(mdn_net), tau))
show("MDN, tau = 1", "MDN, tau = 0.5", "MDN, tau = 0")

print(f"\n{'policy':24} {'episodes with a switch (%)':>28} {'collisions: with a switch':>27} {'without':>8} "
      f"{'left share':>22}")
switching = {}
for name in ("MDN, tau = 1", "MDN, tau = 0.5", "MDN, tau = 0"):
    pooled = switch_summary([t for s in SEEDS for t in results[name][s]])
    switching[name] = pooled
    with_switch = "none switch" if np.isnan(pooled.collision_if_switch) else f"{100 * pooled.collision_if_switch:.1f}%"
    print(f"{name:24} {str(np.round(100 * rates(name)[2]).astype(int)):>28} {with_switch:>27} "
          f"{100 * pooled.collision_if_no_switch:7.1f}% "
          f"{str(np.round(rates(name)[3], 2)):>22}")
expert_switches = sum(side_switches(t) for s in SEEDS for t in demos[s])
print(f"expert: {expert_switches} switches in {len(SEEDS) * N_DEMOS} demonstrations")
assert expert_switches == 0

for name in ("MDN, tau = 0.5", "MDN, tau = 0"):
    succ, coll = rates(name)[:2]
    assert succ.min() >= 0.9 and coll.max() <= 0.05, name
sw1, sw05, sw0 = (rates(f"MDN, tau = {t}")[2] for t in ("1", "0.5", "0"))
assert np.all(sw1 > sw05) and sw0.max() <= 0.01
imbalance = [np.abs(rates(f"MDN, tau = {t}")[3] - 0.5).mean() for t in ("1", "0.5", "0")]
print(f"demonstrations' left share {left_share.round(2)}; mean |left share - 1/2| of the policy: "
      f"tau = 1: {imbalance[0]:.2f}, tau = 0.5: {imbalance[1]:.2f}, greedy: {imbalance[2]:.2f}")
assert imbalance[0] < imbalance[1] < imbalance[2]
assert switching["MDN, tau = 1"].collision_if_switch > 3 * switching["MDN, tau = 1"].collision_if_no_switch

# %% [markdown]
# What the table shows:
#
# - **The mixture gets round.** Sampled at $\tau = 0.5$ or greedily, the MDN reaches the goal in at
#   least 90% of the held-out episodes with at most 5% collisions on every seed.
# - **Per-step sampling switches modes.** At $\tau = 1$, in a sizeable share of the episodes the
#   lateral push flips between the two ways in front of the obstacle: the weights at the fork
#   are close to 1/2 each, and each step draws anew. Episodes with a switch collide several times
#   as often as those without. Lowering $\tau$ makes the likelier way win sooner, so the switches
#   become rare; greedy sampling has none.
# - **What lowering $\tau$ costs.** The share of episodes going left moves away from one half as
#   $\tau$ falls: $w^{1/\tau}$ exaggerates whichever way the weights at the start already favour,
#   and greedy sampling turns that into a deterministic choice of side per start (for some seeds
#   nearly always the same side). $\tau$ trades the diversity of the demonstrations for consistency.
#   (Even at $\tau = 1$ the shares differ from the demonstrations': 100 demonstrations pin the
#   weights at the start down only roughly.)
#
# One switching episode, and the expert from the same start:

# %%
pooled_tau1 = [t for s in SEEDS for t in results["MDN, tau = 1"][s]]
switcher = next(t for t in pooled_tau1 if side_switches(t) >= 2 and t.collision)
same_start = rollout(ENV, EXPERT, 1, seed=switcher.seed)[0]
fig, (ax_path, ax_push) = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
plot_cartnav([], obstacle=True, ax=ax_path)
for traj, label, c in ((same_start, "expert", "tab:green"), (switcher, "MDN, tau = 1 (collides)", "tab:red")):
    ax_path.plot(traj.state[:, 0], traj.state[:, 1], color=c, label=label)
    front = traj.state[:-1, 0] < FRONT_X
    ax_push.plot(traj.state[:-1][front, 0], traj.act[front, 1], ".-", color=c, label=label)
ax_path.legend(loc="lower left", fontsize="small")
ax_path.set(xlim=(-1.7, 1.7), ylim=(-1.0, 1.0), title=f"held-out episode {switcher.seed} (env seed)")
ax_push.axhspan(-0.5, 0.5, color="0.9", label="|a_y| < 0.5: not counted")
ax_push.set(xlabel="cart x (m)", ylabel="lateral push a_y (x 1.5 N)",
            title=f"lateral push in front of the obstacle: {side_switches(switcher)} switches")
ax_push.legend(fontsize="small")
plt.show()


# %% [markdown]
# ## 5. Why not fix one component per episode?
#
# A tempting way to stay consistent: draw a component $k$ at the start of the episode (from the
# weights at the first state) and then always sample from component $k$. It fails:

# %%
class FixedComponentPolicy(StochasticPolicy):
    """Draws component k per episode at its first step, then always samples component k."""

    def __init__(self, net):
        super().__init__(self._act)
        self.net, self.k = net, None

    def reset(self, rng, n=1, index=None):
        super().reset(rng, n=n, index=index)
        if index is None:
            self.k = None  # drawn at the first step

    def _act(self, obs, streams):
        logits, mean, log_std = mdn_outputs(self.net, obs, K, 2)
        rows = np.arange(len(obs))
        if self.k is None:
            u = streams.uniform()
            self.k = np.minimum((u[:, None] >= np.cumsum(tempered_weights(logits, 1.0), -1)).sum(-1), K - 1)
        return mean[rows, self.k] + np.exp(log_std[rows, self.k]) * streams.normal(2)


evaluate_seeds("MDN, fixed component", FixedComponentPolicy(member_blocks(mdn_net)))
show("MDN, fixed component")
fixed_success = rates("MDN, fixed component")[0]
assert fixed_success.mean() <= 0.25 and fixed_success.mean() < rates("MDN, tau = 1")[0].min() - 0.5

# %% [markdown]
# A component index has no meaning of its own. The likelihood only asks that, *at each state*,
# some components cover the expert's actions; which index does so is free to change from state to
# state, and a component with a small weight at a state has a mean that nothing in the loss pins
# down there. Along the held-out demonstrations, the component that best explains the expert's
# action (the largest posterior responsibility $r_k \propto w_k \mathcal{N}(a^*; \mu_k, \sigma_k)$)
# changes index within most episodes, although the expert never changes its way, and the same
# index serves the left way at some states and the right way at others:

# %%
with torch.no_grad():
    out0 = member(mdn_net, 0)(ho_obs)
    lg0, mu0, ls0 = mdn_params(out0, K, 2)
    log_n0 = D.Independent(D.Normal(mu0, ls0.exp()), 1).log_prob(ho_act.unsqueeze(-2))  # (N, K)
    resp = torch.softmax(torch.log_softmax(lg0, -1) + log_n0, -1).numpy()  # (N, K)
    weights0 = torch.softmax(lg0, -1).numpy()
bounds = np.cumsum([0] + [len(t) for t in held_out])
best = resp.argmax(-1)
changes = np.array([np.count_nonzero(np.diff(best[a:b])) for a, b in zip(bounds[:-1], bounds[1:])])
print(f"seed 0, {len(held_out)} held-out demonstrations: the best component changes index in "
      f"{100 * np.mean(changes > 0):.0f}% of them (median {np.median(changes):.0f} changes per episode)")
sides_ho = np.array([passing_side(t) for t in held_out])
used = {side: {int(k) for i in np.flatnonzero(sides_ho == side) for k in best[bounds[i] : bounds[i + 1]]}
        for side in (1, -1)}
print(f"components that are the best one somewhere on a left-going demonstration: {sorted(used[1])}, "
      f"on a right-going one: {sorted(used[-1])}; on both ways: {sorted(used[1] & used[-1])}")
assert np.mean(changes > 0) >= 0.5 and used[1] & used[-1]

fig, axes = plt.subplots(1, 2, figsize=(11, 3.2), sharey=True, constrained_layout=True)
for ax, side in zip(axes, (1, -1)):
    i = next(i for i, t in enumerate(held_out) if passing_side(t) == side)
    w_i = weights0[bounds[i] : bounds[i + 1]]
    x_i = held_out[i].state[:-1, 0]
    ax.stackplot(x_i, w_i.T, labels=[f"component {k}" for k in range(K)],
                 colors=plt.cm.tab10.colors[:K], alpha=0.85)
    ax.axvspan(-0.4, 0.4, color="k", alpha=0.08, label="obstacle's x range")
    way = "left" if side > 0 else "right"
    ax.set(xlabel="cart x (m)", title=f"weights w_k along a held-out demonstration going {way}")
axes[0].set_ylabel("mixture weight")
axes[1].legend(fontsize="x-small", loc="center right")
plt.show()

# %% [markdown]
# ## 6. Action chunking, as in ACT
#
# ACT (Zhao et al. 2023, "Action Chunking with Transformers") changes what behavior cloning
# predicts: from the observation at time $t$, the next $H$ actions $a_{t:t+H}$, executed open loop.
# Its three parts are the chunk, a conditional VAE whose latent $z$ is meant to absorb the
# variation between demonstrations (at test time ACT sets $z$ to the prior mean, 0, and decodes
# deterministically), and **temporal ensembling**: predict a chunk at every step and execute a
# weighted average of all predictions for the current step, with weights $e^{-m i}$, $i = 0$
# for the oldest prediction. A transformer over camera images is out of our budget; the chunking is not. With
# $H = 10$ steps (0.5 s) we compare
#
# - a **deterministic chunk** (MSE on the 20 numbers of a chunk): chunking with a unimodal model,
#   like ACT without its latent;
# - a **mixture over chunks** (an MDN whose components are whole chunks, $K = 3$, $d = 20$):
#   one component is sampled per chunk, so the policy commits to one way for $H$ steps;
# - the same mixture with **temporal ensembling** ($m = 0.1$, as in ACT).
#
# Chunk targets are the next $H$ expert labels of each demonstration step, padded with zeros
# after its end (the cart stands on the goal then).

# %%
H, K_CHUNK, M_ENSEMBLE = 10, 3, 0.1


def chunk_targets(trajs):
    obs, targets = [], []
    for t in trajs:
        labels = np.concatenate([t.label, np.zeros((H, 2), np.float32)])
        obs.append(t.obs[:-1])
        targets.append(np.stack([labels[i : i + H].reshape(-1) for i in range(len(t))]))
    return np.concatenate(obs), np.concatenate(targets)  # (N, 6), (N, 2 H)


chunk_obs, chunk_act = stack_members([chunk_targets(demos[s]) for s in SEEDS])


def chunk_mdn_loss(model, obs, act):
    return -mixture(*mdn_params(model(obs), K_CHUNK, 2 * H)).log_prob(act).mean()


chunk_net, chunk_mdn_net = ensemble(2 * H), ensemble(K_CHUNK * (1 + 4 * H))
print(f"training the chunk policies (deterministic and mixture), {len(SEEDS)} seeds each ...", flush=True)
fit(chunk_net, (chunk_obs, chunk_act), mse_loss, steps=STEPS, batch_size=BATCH, seed=0, progress=False)
fit(chunk_mdn_net, (chunk_obs, chunk_act), chunk_mdn_loss, steps=STEPS, batch_size=BATCH, lr=3e-3, seed=0,
    progress=False)


class ChunkPolicy(StochasticPolicy):
    """Executes H-step chunks open loop; with ensemble_m, predicts every step and averages (ACT)."""

    def __init__(self, net, mixture, tau=1.0, ensemble_m=None):
        super().__init__(self._act)
        self.net, self.mixture, self.tau, self.ensemble_m = net, mixture, tau, ensemble_m

    def reset(self, rng, n=1, index=None):
        super().reset(rng, n=n, index=index)
        if index is None:
            self.t, self.chunks = 0, []  # chunks: (step it was predicted at, (n, H, 2) actions)

    def _predict(self, obs, streams):
        if not self.mixture:
            with torch.no_grad():
                return self.net(torch.from_numpy(obs)).numpy().reshape(len(obs), H, 2)
        a = sample_mixture(*mdn_outputs(self.net, obs, K_CHUNK, 2 * H), self.tau, streams)
        return a.reshape(len(obs), H, 2)

    def _act(self, obs, streams):
        if self.ensemble_m is None:
            if self.t % H == 0:
                self.chunks = [(self.t, self._predict(obs, streams))]
        else:
            self.chunks = [(t0, c) for t0, c in self.chunks if self.t - t0 < H]
            self.chunks.append((self.t, self._predict(obs, streams)))
        w = np.exp(-self.ensemble_m * np.arange(len(self.chunks))) if self.ensemble_m else np.ones(1)
        act = sum(wi * c[:, self.t - t0] for wi, (t0, c) in zip(w, self.chunks)) / w.sum()
        self.t += 1
        return act.astype(np.float32)


evaluate_seeds("chunks, deterministic", ChunkPolicy(member_blocks(chunk_net), mixture=False))
evaluate_seeds("chunks, mixture", ChunkPolicy(member_blocks(chunk_mdn_net), mixture=True))
evaluate_seeds("chunks, mixture + TE", ChunkPolicy(member_blocks(chunk_mdn_net), mixture=True, ensemble_m=M_ENSEMBLE))
show("chunks, deterministic", "chunks, mixture", "chunks, mixture + TE")
print(f"episodes with a switch (%): per-step MDN at tau = 1 {np.round(100 * rates('MDN, tau = 1')[2]).astype(int)}, "
      f"mixture chunks {np.round(100 * rates('chunks, mixture')[2]).astype(int)}")

assert rates("chunks, deterministic")[1].min() >= 0.7 and rates("chunks, deterministic")[1].mean() >= 0.85
succ, coll, sw = rates("chunks, mixture")[:3]
assert succ.min() >= 0.95 and coll.max() <= 0.05 and np.all(sw < rates("MDN, tau = 1")[2])
assert np.all(rates("chunks, mixture + TE")[1] > coll + 0.05)

# %% [markdown]
# - **Chunking does not remove multimodality; the chunk model must be multimodal.** The
#   deterministic chunk averages whole chunks and then executes the average open loop for ten
#   steps, without the feedback that let the one-step MSE policy break the tie: it collides in
#   almost every episode. (ACT's decoder with $z = 0$ is also a deterministic function of the
#   observation; whether it averages the ways or picks one depends on what its latent learned,
#   which we do not measure.)
# - **A mixture over chunks commits.** One draw decides ten steps; by the next draw the cart
#   moves sideways and the state tells the way. It succeeds at $\tau = 1$ and switches less than
#   the per-step MDN at the same temperature.
# - **Temporal ensembling averages modes again.** Averaging the chunks drawn at consecutive steps
#   mixes a left chunk with a right one whenever the draws disagree, and collisions come back.
#   ACT's ensembling smooths a *unimodal* policy; on top of sampled modes it undoes the commitment.
#
# ## 7. All policies, side by side

# %%
names = ["MSE", "Gaussian (mean)", "MDN, tau = 1", "MDN, tau = 0.5", "MDN, tau = 0", "MDN, fixed component",
         "chunks, deterministic", "chunks, mixture", "chunks, mixture + TE"]
show(*names)
fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), sharey=True, constrained_layout=True)
for ax, i, label in zip(axes, range(3), ("success", "collisions", "episodes with a mode switch")):
    values = np.array([100 * rates(n)[i] for n in names])  # (methods, seeds)
    ax.barh(range(len(names)), values.mean(1), color="tab:blue" if i == 0 else "tab:red" if i == 1 else "tab:orange",
            alpha=0.5)
    for s in range(len(SEEDS)):
        ax.plot(values[:, s], range(len(names)), "k.", ms=5, label="one training seed" if s == 0 else None)
    ax.set(xlabel=f"{label} (%)", xlim=(0, 100), title=f"{label}: mean bar, {len(SEEDS)} seeds as dots")
axes[0].set_yticks(range(len(names)), names)
axes[0].set_ylabel("policy (and how it acts)")
axes[0].invert_yaxis()
axes[0].legend(loc="lower right", fontsize="small")
plt.show()

# %% [markdown]
# The same comparison as paths: the first 40 held-out episodes of training seed 0 for six of the
# policies (green: reached the goal, red: hit the obstacle, orange: neither within the horizon).

# %%
shown = ["MSE", "Gaussian (mean)", "MDN, tau = 1", "MDN, tau = 0.5", "MDN, fixed component", "chunks, mixture"]
fig, axes = plt.subplots(2, 3, figsize=(14, 6.4), sharex=True, sharey=True, constrained_layout=True)
for ax, name in zip(axes.flat, shown):
    trajs_0 = results[name][SEEDS[0]][:40]
    plot_cartnav(trajs_0, success=[t.success for t in trajs_0], collision=[t.collision for t in trajs_0], ax=ax,
                 alpha=0.6)
    n_coll = sum(t.collision for t in trajs_0)
    ax.set_title(f"{name}: {n_coll} of 40 collide")
    ax.set(xlim=(-1.8, 1.8), ylim=(-1.1, 1.1), xlabel="x (m)", ylabel="y (m)")
fig.suptitle("held-out episodes 100000-100039 of training seed 0, per policy")
plt.show()

# %%
# Held-out episode EVAL_SEED: the MDN sampled at tau = 0.5 (seed 0) goes round (press play).
animate(ENV, MixturePolicy(member(mdn_net, 0), 0.5), seed=EVAL_SEED, stride=4)

# %% [markdown]
# ## 8. The decks' remedies, in context, and where they go too far
#
# The decks list four families of multimodal policies, and one way to make them consistent:
#
# | remedy | what it is | here |
# |---|---|---|
# | mixture of Gaussians (000, 002, 004) | this lecture's MDN | works, if sampled consistently (sections 3-5) |
# | latent variables: CVAE, flows, SVGD (000, 004) | $a = g_\theta(o, z)$, $z \sim \mathcal{N}(0, I)$ | not measured |
# | autoregressive discretization (004) | one action dimension at a time, each discretized | not measured |
# | diffusion policies (003) | denoise a sampled action (chunk) step by step | not measured |
# | memory of past actions (000): $\pi(a_t \mid s_t, a_{<t})$ | condition on the history | not measured |
#
# Every sampled model shares the problem of section 4: drawing a fresh sample (a component, a
# latent $z$, an autoregressive token, a diffusion noise) at every step can switch modes. What
# makes behaviour consistent is a commitment over time: a lower temperature, a chunk per draw, a
# latent held for a while, or conditioning on the past.
#
# Where the decks overclaim:
#
# - **The tree picture (004, "Why might we fail to fit the expert? 2. Multimodal behavior").**
#   Averaging at the fork is certain (section 2 measured the regression sitting on the mean of
#   the two ways); crashing is not. MSE collided in a share of the episodes that varies widely
#   between seeds, most often when the start left little room: the closed loop amplifies a
#   small lean of the average, mostly towards one side per seed. A unimodal policy fails as a
#   rule here, not in every episode, and it does not reproduce the two ways.
# - **"Output a mixture of Gaussians" (004) as the fix.** Necessary, not sufficient: sampled per
#   step at $\tau = 1$ the MDN switches modes in front of the obstacle, and switching episodes
#   collide more. How it is sampled matters as much as what it models, and a fixed component
#   index is no way to commit (section 5).
# - **"Condition the policy on memory of past actions $\pi(a_t \mid s_t, a_{\le t})$" (000).**
#   The history should end at $a_{t-1}$ ($a_{\le t}$ contains the action being predicted).
#   Conditioning on past actions also invites a copycat policy that repeats its last action
#   (causal confusion: de Haan et al. 2019, Wen et al. 2020); not measured here.
# - **The overview's table (003): BC "Multimodal: Poor", ACT "Good (CVAE)".** BC is maximum
#   likelihood on expert labels; with a mixture likelihood it handles the two ways (sections 3-4).
#   What is poor is a unimodal loss. ACT's CVAE models the variation in training, but the
#   deployed ACT decodes $z = 0$: one deterministic chunk per observation, which cannot sample a
#   way; a deterministic chunk model averaged the two ways here and collided in almost every
#   episode, and ACT's temporal ensembling undid the commitment of sampled chunks. ACT's own
#   tasks have other sources of variation than a 50/50 fork; its success there says nothing
#   about a fork like ours.
# - **"Fails beyond simplest settings. MDN is key." (002, about World Models).** A statement about
#   a world model's latent dynamics, not about a policy; nothing here tests it.
#
# What this lecture does not show: how these results scale to images or to more than two ways,
# anything about latent-variable, autoregressive or diffusion policies, and whether DAgger's
# on-policy labels (unit 04) help a unimodal policy here; we argue, without measuring it, that
# they cannot remove the fork, since the expert's labels at the learner's states are still two
# ways.
#
# ## Summary
#
# - Multimodal demonstrations give one state several good actions. Regression (MSE) and a
#   single Gaussian predict their average; data and capacity do not change that minimiser.
# - A mixture density network fits the modes; compute its NLL in log space (log-softmax weights
#   plus log-densities, log-sum-exp).
# - Sampling decides the behaviour: per-step sampling can switch modes; a temperature
#   ($w \propto w^{1/\tau}$, $\sigma \to \sqrt\tau\,\sigma$) trades diversity for consistency; a
#   fixed component index is meaningless across states.
# - Action chunking commits for a chunk, but only a multimodal chunk model picks a way; temporal
#   ensembling of sampled chunks averages the ways again.
