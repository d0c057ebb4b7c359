# %% [markdown]
# # Unit 02: Behavior cloning
#
# **Learning goals.** After this lecture you can
#
# 1. state behavior cloning (BC) as maximum likelihood, equivalently an expected KL divergence under
#    the *expert's* state distribution, and say what it leaves out: the learner's own distribution;
# 2. fit a Gaussian policy by its negative log-likelihood (NLL), relate it to the mean squared error
#    (MSE), and read what its learned standard deviation means;
# 3. explain, with measurements over training seeds, why a held-out loss and the rollout success
#    rate rank policies differently;
# 4. recognise the failure of BC under a **privileged teacher** (the expert sees the state, the
#    learner a noisy observation of it): its cause (errors-in-variables, a shift of $p(a^* \mid o)$),
#    its signature, and what fixes it;
# 5. judge when BC is the right tool.
#
# **The picture first.** A round cart on a floor must drive to a goal and stop there. An expert
# drives it; we record what the cart observed and what the expert did, and fit a policy to those
# pairs. That is all BC is: supervised learning of actions from observations.

# %%
import math

import matplotlib.pyplot as plt
import numpy as np
import torch

import il_course  # noqa: F401  (registers the environments)
from il_course.experts import expert_for, with_noise
from il_course.plotting import animate, plot_cartnav, plot_cartpole, plot_trajectory_model
from il_course.rollout import flatten, rollout, rollout_side_by_side, summarize
from il_course.train import GaussianMLPEnsemble, fit_ensemble, gaussian_mlp, input_scaling

torch.set_num_threads(1)  # small networks: one thread is faster, and every number reproducible

NAV, POLE = "il_course/CartNav-v0", "il_course/CartPole-v0"
EVAL_SEED = 10_000  # held-out episodes: env seeds 10_000 ...; demonstrations never use them
HELD_OUT_SEED = 5_000  # held-out *demonstrations*, for the held-out loss
SEEDS = range(5)  # every comparison: 5 training seeds, each with its own draw of demonstrations
STEPS, BATCH, LR = 500, 128, 2e-3  # Adam on a 2x64 tanh MLP: enough for every fit below (measured)


def demo_seed(k: int) -> int:
    """First env seed of the k-th draw of demonstrations (draws never share an episode)."""
    return 100_000 * (k + 1)


def train_ensemble(datasets, loss, seeds) -> GaussianMLPEnsemble:
    """One Gaussian 2x64 MLP per (obs, act) data set, trained side by side (member k: seed k; loss: one
    name for all or one per member), as an ensemble: `rollout_side_by_side` rolls all members out at once."""
    members = [gaussian_mlp(obs.shape[1], act.shape[1], in_shift=input_scaling(obs)[0],
                            in_scale=input_scaling(obs)[1], seed=s) for (obs, act), s in zip(datasets, seeds)]
    ensemble = GaussianMLPEnsemble(members)
    fit_ensemble(ensemble, datasets, loss, steps=STEPS, batch_size=BATCH, lr=LR, seeds=list(seeds), progress=False)
    return ensemble


def train_many(datasets, loss, seeds):
    """`train_ensemble`'s members, each its own `GaussianMLP`."""
    return train_ensemble(datasets, loss, seeds).members()


EXPERT_NAV = expert_for(NAV)
picture = rollout(NAV, EXPERT_NAV, 12, seed=0)
fig = plt.figure(figsize=(12, 3.6), constrained_layout=True)
ax_task, ax_model = fig.subplots(1, 2, width_ratios=[1, 2.2])
plot_cartnav(picture, ax=ax_task)
ax_task.set_title("the task: drive to the goal (x) and stop")
plot_trajectory_model(3, policy="observation", expert_labels=True, ax=ax_model,
                      title="BC's data: the learner's observation $o_t$ and the expert's label $a^*_t$")
plt.show()

# %% [markdown]
# The right-hand picture is the whole lecture in one graph. The expert's label $a^*_t = \pi^*(s_t)$
# is a function of the *state*; the learner will act on what it *observes*, $o_t$. In the cart of
# sections 1-5 the two coincide ($o_t = s_t$); in section 7 they do not, and that difference alone
# breaks BC.
#
# ## 1. The cart and its expert
#
# `il_course/CartNav-v0` is a top-down round cart on a floor with friction, in a walled 4 m x 4 m
# arena. The observation is $o = (x, y, v_x, v_y, g_x, g_y)$: position (m), velocity (m/s) and the
# goal (m), drawn anew every episode. The action is a 2D force in $[-1, 1]^2$. An episode succeeds
# when the cart *stops* on the goal (within 0.1 m, slower than 0.1 m/s) within 10 s (200 steps).
#
# The expert is a PD controller on the true state: $u = k_p (g - p) - k_d v$, **scaled down as a
# vector** (its direction kept) until it fits in the box $[-1, 1]^2$, so it never needs clipping.
# `rollout` runs episodes in one batched simulation and returns `Trajectory` objects; with
# `expert=...` it also stores the expert's label at every visited state.

# %%
expert_nav = summarize(rollout(NAV, EXPERT_NAV, 200, seed=EVAL_SEED))
print("expert:", expert_nav)
assert expert_nav.success_rate >= 0.99

demos = rollout(NAV, EXPERT_NAV, 10, seed=demo_seed(0), expert=EXPERT_NAV)
obs, act = flatten(demos)  # supervised pairs (o_t, a*_t)
print(demos[0])
print(f"10 demonstrations -> obs {obs.shape} {obs.dtype}, act {act.shape} {act.dtype}")
print(f"largest |a*| over the data: {np.abs(act).max():.3f} (rescaled, never beyond 1)")
assert np.abs(act).max() <= 1.0


# %% [markdown]
# ## 2. What BC optimises, and what it does not
#
# Unit 01 showed that the likelihood of a trajectory factorises and that only the policy terms
# depend on the policy. With $d_\pi(s) = \frac{1}{T} \sum_t p_t(s \mid \pi)$, the distribution of
# states that a policy visits (unit 01), maximum likelihood on the expert's demonstrations is
#
# $$\min_\theta \; \mathbb{E}_{s \sim d_{\pi^*}}\, \mathbb{E}_{a^* \sim \pi^*(\cdot \mid s)}
#   \big[-\log \pi_\theta(a^* \mid o)\big]
#   = \min_\theta \; \mathbb{E}_{s \sim d_{\pi^*}}
#     \mathrm{KL}\big(\pi^*(\cdot \mid s) \,\|\, \pi_\theta(\cdot \mid o)\big)
#   + \text{const},$$
#
# an expected KL divergence **under the expert's state distribution** (the constant is the expert's
# entropy; a deterministic expert makes it the NLL of its actions). It is supervised learning: the
# inputs come from a fixed distribution, "provided exogenously" as one of the source decks puts it.
# What we care about is how the policy behaves on the states *it* visits:
#
# $$\mathbb{E}_{s \sim d_{\pi_\theta}} \big[\ell\big(\pi^*(s), \pi_\theta(o)\big)\big],$$
#
# where the distribution itself depends on $\theta$. BC minimises the first and hopes for the second.
# Section 4 measures both on the same policies; unit 03 bounds the gap between them; unit 04 (DAgger)
# minimises the second directly.
#
# ## 3. Gaussian NLL versus MSE
#
# A Gaussian policy outputs a mean $\mu_\theta(o)$ and a log standard deviation
# $\log\sigma_\theta(o)$ per action dimension ($d = 2$ here). Its NLL of an expert action is
#
# $$-\log \pi_\theta(a^* \mid o) = \sum_{j=1}^{d} \left[\frac{(a^*_j - \mu_j)^2}{2\sigma_j^2}
#   + \log \sigma_j + \tfrac12 \log 2\pi\right].$$
#
# With a **fixed** $\sigma$ the last two terms are constants and the first is the squared error
# scaled by $1/(2\sigma^2)$: the NLL *is* the MSE (summed over action dimensions), up to a scale
# and a constant; same minimiser, gradients scaled by $1/(2\sigma^2)$. We check both on a batch.
# `gaussian_mlp` builds such a network (`forward` returns `(mean, log_std)`, `log_std` clamped to
# $[-5, 2]$). (The exercise asks you to write the NLL yourself, accurate for any `log_std`.)

# %%
def fixed_std_nll(model, obs, act, std):
    mean, _ = model(obs)
    return -torch.distributions.Normal(mean, torch.full_like(mean, std)).log_prob(act).sum(-1).mean()


def mse_loss(model, obs, act):
    """The squared error of the mean action, summed over action dims, averaged over the batch."""
    mean, _ = model(obs)
    return ((mean - act) ** 2).sum(-1).mean()


model = gaussian_mlp(6, 2, seed=0)
o_t, a_t = torch.as_tensor(obs[:256]), torch.as_tensor(act[:256])
d, std = 2, 0.3
nll_value, mse_value = fixed_std_nll(model, o_t, a_t, std), mse_loss(model, o_t, a_t)
constant = d * (math.log(std) + 0.5 * math.log(2 * math.pi))
print(f"NLL with fixed std {std}: {nll_value.item():.6f};  MSE / (2 std^2) + const: "
      f"{(mse_value / (2 * std**2) + constant).item():.6f}")
assert math.isclose(nll_value.item(), (mse_value / (2 * std**2) + constant).item(), rel_tol=1e-5)

grad_nll = torch.autograd.grad(nll_value, list(model.parameters()))
grad_mse = torch.autograd.grad(mse_value, list(model.parameters()))
worst = max(((g1 - g2 / (2 * std**2)).abs().max() / g1.abs().max()).item()
            for g1, g2 in zip(grad_nll, grad_mse) if g1.abs().max() > 0)
print(f"gradients: NLL = MSE / (2 std^2), largest relative difference {worst:.1e}")
assert worst < 1e-4

# %% [markdown]
# ### What the learned variance adds
#
# With $\sigma_\theta(o)$ learned, the NLL fits a whole action *distribution*: its spread says how
# much the demonstrator's action varies at $o$. To see it, record a demonstrator that really is
# noisy: the expert with Gaussian noise of std 0.3 on the x-force and 0.1 on the y-force
# (`with_noise`; the env clips the result to the box), and fit the NLL to the *executed* actions.
# Five training seeds, each with its own 20 noisy demonstrations:

# %%
DEMO_NOISE = np.array([0.3, 0.1])
noisy_sets = []
for k in SEEDS:
    demonstrator = with_noise(EXPERT_NAV, DEMO_NOISE, np.random.default_rng(k))
    noisy_sets.append(flatten(rollout(NAV, demonstrator, 20, seed=demo_seed(k) + 50, expert=EXPERT_NAV),
                              target="act"))  # what the noisy demonstrator did
noise_models = train_many(noisy_sets, "nll", SEEDS)
with torch.no_grad():
    median_std = np.array([np.median(m(torch.as_tensor(o))[1].exp().numpy(), axis=0)
                           for m, (o, _) in zip(noise_models, noisy_sets)])  # (5, 2)
print(f"demonstrator noise std {DEMO_NOISE}; learned std (median over each seed's data):\n{median_std.round(3)}")
assert np.all(np.abs(median_std / DEMO_NOISE - 1) < 0.25)

# %% [markdown]
# On every seed the learned $\sigma$ matches the demonstrator's noise in each dimension within 25%.
# It is not an unbiased estimate of the noise: it also absorbs the mean's own fitting error (so it
# tends to sit above the noise), and the env clips the noisiest pushes (which pulls it below). With
# a deterministic expert there is no noise to find: $\sigma_\theta$ then measures only how well
# the network fits its data, and it shrinks far below these values (section 4 checks it).
#
# ## 4. Held-out loss and rollout success disagree
#
# The usual diagnostic of supervised learning is the loss on held-out data. For a policy, held-out
# data are *other expert demonstrations*: the held-out loss averages errors over the expert's
# states, each weighted by how often the **expert** visits it. The success rate asks something
# else: does the policy, acting on *its own* states, stop on the goal?
#
# We train BC with each loss on 2 to 50 demonstrations, 5 seeds each (each seed its own
# demonstrations and initial weights), and measure per policy: the held-out squared error of the
# mean action on 50 held-out demonstrations (the number you would monitor), the same error after
# clipping to $[-1, 1]$ (what the env executes), and the success rate over N_EVAL = 60 held-out
# episodes.
# The held-out episodes are labelled by the expert as they run, so the same pass also gives the
# error on **the learner's own states**, the quantity of section 2 that BC does not optimise.

# %%
held_out = rollout(NAV, EXPERT_NAV, 50, seed=HELD_OUT_SEED, expert=EXPERT_NAV)
ho_obs, ho_act = flatten(held_out)
near_goal = np.linalg.norm(ho_obs[:, 0:2] - ho_obs[:, 4:6], axis=1) < 0.3  # the last stretch
full_force = np.abs(ho_act).max(axis=1) > 0.99  # in transit: the expert pushes at full force
print(f"{len(ho_obs)} held-out states: {near_goal.mean():.0%} within 0.3 m of the goal, "
      f"{full_force.mean():.0%} at full force")


def mean_action(model, obs):
    with torch.no_grad():
        return model(torch.as_tensor(obs))[0].numpy()


N_EVAL = 60  # held-out episodes per policy: enough to tell 10% from 95%, and cheap


def measure(model, episodes):
    """The errors of `model` on the held-out demos, and on and over its `episodes` (N_EVAL, from EVAL_SEED)."""
    mean = mean_action(model, ho_obs)
    raw = ((mean - ho_act) ** 2).sum(1)
    executed = ((np.clip(mean, -1, 1) - ho_act) ** 2).sum(1)
    own_obs, own_labels = flatten(episodes)
    own = ((np.clip(mean_action(model, own_obs), -1, 1) - own_labels) ** 2).sum(1)
    return {"raw": raw.mean(), "executed": executed.mean(), "goal": executed[near_goal].mean(),
            "transit": executed[full_force].mean(), "own": own.mean(), "success": summarize(episodes).success_rate,
            "model": model}


N_DEMOS = [2, 5, 10, 20, 50]
datasets = [flatten(rollout(NAV, EXPERT_NAV, n, seed=demo_seed(k), expert=EXPERT_NAV)) for n in N_DEMOS for k in SEEDS]
keys = [(n, k) for n in N_DEMOS for k in SEEDS]
sweep_keys = [(loss, n, k) for loss in ("mse", "nll") for n, k in keys]
# all 50 policies trained side by side (each with its own loss), then rolled out side by side
print(f"training {len(sweep_keys)} policies side by side, then {N_EVAL} held-out episodes each...", flush=True)
sweep_ensemble = train_ensemble(datasets * 2, [loss for loss, _, _ in sweep_keys], [k for *_, k in sweep_keys])
sweep_runs = rollout_side_by_side(NAV, sweep_ensemble, N_EVAL, seed=EVAL_SEED, expert=EXPERT_NAV)
sweep = {key: measure(model, episodes)
         for key, model, episodes in zip(sweep_keys, sweep_ensemble.members(), sweep_runs)}


def per_seed(loss, n, key):
    return np.array([sweep[loss, n, k][key] for k in SEEDS])  # (5,)


print(f"{'loss':4} {'demos':>5}  {'held-out err':>12} {'executed':>9} {'own states':>10}   success per seed")
for loss in ("mse", "nll"):
    for n in N_DEMOS:
        print(f"{loss:4} {n:5d}  {per_seed(loss, n, 'raw').mean():12.4f} {per_seed(loss, n, 'executed').mean():9.4f} "
              f"{per_seed(loss, n, 'own').mean():10.4f}   {np.round(100 * per_seed(loss, n, 'success')).astype(int)}")

# %%
fig, axes = plt.subplots(1, 3, figsize=(14, 3.8), constrained_layout=True)
COLORS = {"mse": "tab:blue", "nll": "tab:orange"}
for loss, color in COLORS.items():
    for key, ax in (("raw", axes[0]), ("success", axes[1])):
        values = np.array([per_seed(loss, n, key) for n in N_DEMOS])  # (n values, 5 seeds)
        scale = 100 if key == "success" else 1
        ax.plot(N_DEMOS, scale * values, color=color, alpha=0.35, lw=1)  # one line per seed
        ax.plot(N_DEMOS, scale * values.mean(1), "o-", color=color, lw=2, label=f"trained with {loss.upper()}")
    held, own = (np.array([per_seed(loss, n, key).mean() for n in N_DEMOS]) for key in ("executed", "own"))
    axes[2].plot(N_DEMOS, held, "o-", color=color, label=f"{loss.upper()}: expert's states (held out)")
    axes[2].plot(N_DEMOS, own, "s--", color=color, label=f"{loss.upper()}: the learner's own states")
axes[0].set(yscale="log", ylabel="held-out squared error of the mean action", title="held-out loss (5 seeds)")
axes[1].set(ylabel="success rate (%)", title=f"rollout success, {N_EVAL} held-out episodes (5 seeds)")
axes[2].set(yscale="log", ylabel="squared error of the executed action",
            title="error where the expert goes vs where the learner goes")
for ax in axes:
    ax.set(xscale="log", xlabel="number of demonstrations")
    ax.set_xticks(N_DEMOS, [str(n) for n in N_DEMOS])
    ax.minorticks_off()
    ax.legend(fontsize=8)
plt.show()


# %% [markdown]
# Thin lines are single seeds, thick lines their mean. Four observations, asserted below on **every
# one of the 5 seeds** unless said otherwise:
#
# - **Success is a threshold, the loss is not.** Success goes from almost never (at most 15% with
#   2 demonstrations) to almost always (at least 95% from 20 on). From 20 to 50 demonstrations the
#   MSE policy's held-out error still falls, by at least 1.5 times, which the success rate cannot
#   show.
# - **A lower held-out loss is not a better policy.** From 20 demonstrations on, the MSE policy has
#   the lower held-out error on every seed, at least 1.5 times lower than the NLL policy trained on
#   the same demonstrations from the same initial weights, and it is no better: both succeed in at
#   least 95% of the episodes. (With fewer demonstrations the two losses differ by less than the
#   spread between seeds, in error and in success alike; we claim no ranking there.)
# - **Why: the held-out loss counts errors that do not matter and weighs states by the expert's
#   visits.** Most of the NLL policy's held-out error lies *outside* $[-1, 1]$, which the env clips
#   away (more than half of it at 50 demonstrations, on every seed). And the NLL weighs each error by
#   $1/\sigma_\theta^2(o)$: the expert is easiest to predict on the last stretch to the goal (small,
#   smooth actions), so the NLL tends to concentrate its accuracy there, where stopping on the goal
#   is decided (its error within 0.3 m of the goal is below the MSE policy's on average and on most
#   seeds, not on all), and tolerates larger errors in transit, where the expert pushes at full force
#   and a slightly wrong push changes little (there, after clipping, its error is at least 1.3 times
#   the MSE policy's at 50 demonstrations, on every seed).
# - **BC's objective is not the one that matters.** With up to 10 demonstrations, the error on the
#   learner's own states is larger than on the expert's held-out states: the learner drifts to
#   states the demonstrations cover less well. That gap is the subject of unit 03.
#
# What this does not show: that the NLL is better than the MSE, or the other way round, for
# control in general; or anything beyond this task, network and training budget.

# %%
def on_every_seed(condition) -> bool:
    return bool(np.all(condition))


# success is a threshold ...
assert on_every_seed([per_seed(loss, 2, "success") <= 0.15 for loss in ("mse", "nll")])
assert on_every_seed([per_seed(loss, n, "success") >= 0.95 for loss in ("mse", "nll") for n in (20, 50)])
# ... the held-out loss keeps falling after success has saturated
fall = per_seed("mse", 20, "raw") / per_seed("mse", 50, "raw")
print(f"MSE policies: held-out error falls {fall.min():.1f}x to {fall.max():.1f}x from 20 to 50 demos")
assert on_every_seed(fall > 1.5)

# a lower held-out loss is not a better policy
for n in (20, 50):
    ratio = per_seed("nll", n, "raw") / per_seed("mse", n, "raw")
    print(f"{n} demos: held-out error NLL / MSE = {ratio.min():.1f}x to {ratio.max():.1f}x")
    assert on_every_seed(ratio > 1.5)

# why: clipping, and where the errors are
clipped_away = 1 - per_seed("nll", 50, "executed") / per_seed("nll", 50, "raw")
print(f"50 demos: clipping to the action box removes {clipped_away.min():.0%} to {clipped_away.max():.0%} "
      f"of the NLL policy's held-out error")
assert on_every_seed(clipped_away > 0.5)
for n in (10, 20):
    goal = per_seed("nll", n, "goal") / per_seed("mse", n, "goal")
    print(f"{n} demos, near the goal: executed error NLL / MSE = {goal.round(2)}")
    assert goal.mean() < 1 and (goal < 1).sum() >= 3  # on average, and on most seeds (not on all)
transit = per_seed("nll", 50, "transit") / per_seed("mse", 50, "transit")
print(f"50 demos, in transit: executed error NLL / MSE = {transit.round(2)}")
assert on_every_seed(transit > 1.3)

# BC's objective is not the imitation objective
for n in (2, 5, 10):
    for loss in ("mse", "nll"):
        assert on_every_seed(per_seed(loss, n, "own") > per_seed(loss, n, "executed"))
shift = per_seed("nll", 5, "own") / per_seed("nll", 5, "executed")
print(f"5 demos, NLL: error on the learner's own states / on the expert's = {shift.round(1)}")

# and the learned sigma of a deterministic expert's BC policy: far below the noisy demonstrator's 0.1-0.3
sigma = np.array([np.median(sweep["nll", 20, k]["model"](torch.as_tensor(ho_obs))[1].exp().detach().numpy())
                  for k in SEEDS])
print(f"NLL policies (20 demos): median learned std on held-out expert states {sigma.round(4)}")
assert on_every_seed(sigma < 0.1)

# %% [markdown]
# The held-out loss is still useful: it tells a broken training run from a working one. But it is
# the wrong yardstick for a policy: it is measured on the expert's states, weighs them by the
# expert's visits, counts errors the actuator never executes, and ignores that the policy's own
# mistakes take it to states the expert never visited. Evaluate policies by rolling them out, over
# seeds.
#
# ## 5. BC that works: CartNav from 20 demonstrations
#
# On CartNav the demonstrations cover the states the learner visits well enough: with 20
# demonstrations BC with the NLL stops on the goal in at least 95% of the held-out episodes on
# every seed.

# %%
works = [sweep["nll", 20, k] for k in SEEDS]
print(f"20 demonstrations = {[len(datasets[keys.index((20, k))][0]) for k in SEEDS]} labelled steps per seed")
print("BC (NLL, 20 demonstrations), success per seed:", [f"{100 * w['success']:.0f}%" for w in works])
assert all(w["success"] >= 0.95 for w in works)
ax = plot_cartnav(rollout(NAV, works[0]["model"], 20, seed=EVAL_SEED))
ax.set_title("BC (seed 0) on 20 held-out episodes")
plt.show()

# %%
# One held-out episode, as the cart drives it (press play).
animate(NAV, works[0]["model"], seed=EVAL_SEED, stride=4)

# %% [markdown]
# ## 6. Observations are not states
#
# Everything so far used $o_t = s_t$: the learner saw what the expert saw. In general a policy acts
# on an **observation** $o_t$ drawn from a sensor $p(o_t \mid s_t)$: a camera image, a noisy reading.
# The state is what makes the future independent of the past (the Markov property); an observation
# need not be. Two consequences:
#
# - A *reactive* policy $\pi(a_t \mid o_t)$ may be worse than the best policy, which can use the
#   whole **history** $o_0, \dots, o_t$ (a policy with memory: a recurrent network, or a filter
#   that estimates $s_t$ from past observations).
# - The demonstrator may see more than the learner will ("are the learner and teacher observations
#   the same, $o_t \stackrel{?}{=} o^*_t$?" asks one of the decks). Then the label is a function of
#   the state, $a^*_t = \pi^*(s_t)$, but **not necessarily a function of the observation**: the
#   assumption "there is an $f$ with $a = f(o)$" that supervised learning of a policy rests on fails.
#   A *privileged teacher* of this kind is common on purpose: a simulator's controller reads the true
#   state, a human demonstrator sees the whole scene, and "Learning by Cheating" (Chen et al. 2019)
#   trains a privileged driving agent on the simulator's map first, then uses it to teach a
#   camera-only agent.

# %%
fig, axes = plt.subplots(1, 2, figsize=(14, 2.8), constrained_layout=True)
plot_trajectory_model(3, policy="observation", ax=axes[0])
plot_trajectory_model(3, policy="history", ax=axes[1])
plt.show()

# %% [markdown]
# ## 7. BC that fails: a privileged teacher
#
# The cart-pole `il_course/CartPole-v0`: a 1 kg cart on a track, a 1 m pole on a pivot, force up
# to 10 N; an episode succeeds if the pole stays within 12 degrees and the cart within 2.4 m for 10 s
# (500 steps). The expert is an LQR, $a^* = \mathrm{clip}(-K s)$, on the true state
# $s = (x, \dot x, \theta, \dot\theta)$. The learner observes $o_t = s_t + \varepsilon_t$, with
# $\varepsilon_t \sim \mathcal{N}(0, \Sigma_\varepsilon)$,
# $\Sigma_\varepsilon = \operatorname{diag}(0.02, 0.05, 0.02, 0.05)^2$. BC learns from pairs
# $(o_t, a^*_t)$ recorded along the expert's episodes: 1000 labels, as 20 demonstrations of 1 s
# (50 steps) from random initial states. (Short demonstrations on purpose: in trials while this
# lecture was designed, BC on *clean* observations from two long demonstrations balanced on only
# some seeds, a coverage problem of the kind unit 03 is about that would muddle this experiment;
# this notebook does not re-run those trials.)
#
# Same network, same labels, same states; one set of demonstrations recorded with clean
# observations, one with noisy ones; 5 seeds each; and 5 times as many noisy labels.

# %%
NOISE = {"obs_noise": (0.02, 0.05, 0.02, 0.05)}
SIGMA_EPS = np.diag(np.array(NOISE["obs_noise"]) ** 2)
EXPERT_POLE = expert_for(POLE)
K = EXPERT_POLE.K[0]  # the expert's gain: a* = clip(-K s)
N_POLE_EVAL = 30  # held-out episodes per cart-pole policy: the outcomes are 0% or 100%

expert_pole = summarize(rollout(POLE, EXPERT_POLE, N_POLE_EVAL, seed=EVAL_SEED, env_kwargs=NOISE))
print("LQR expert (true state), noisy env:", expert_pole)
assert expert_pole.success_rate == 1.0


def pole_demos(k, n_episodes=20, noisy=True):
    return rollout(POLE, EXPERT_POLE, n_episodes, seed=demo_seed(k), expert=EXPERT_POLE, max_steps=50,
                   env_kwargs=NOISE if noisy else {})


clean_demos = [pole_demos(k, noisy=False) for k in SEEDS]
noisy_demos = [pole_demos(k) for k in SEEDS]
more_demos = [pole_demos(k, n_episodes=100) for k in SEEDS]
print(f"labels: {sum(map(len, noisy_demos[0]))} per draw; 5x: {sum(map(len, more_demos[0]))}")
assert sum(map(len, noisy_demos[0])) == 1000 and sum(map(len, more_demos[0])) == 5000

groups = {"clean": clean_demos, "noisy": noisy_demos, "noisy, 5x labels": more_demos}
print(f"training {len(groups) * len(SEEDS)} cart-pole policies, then {N_POLE_EVAL} episodes each...", flush=True)
pole_ensemble = train_ensemble([flatten(d) for g in groups.values() for d in g], "nll", [k for _ in groups for k in SEEDS])
pole_models = pole_ensemble.members()
bc_pole = {name: pole_models[5 * i: 5 * i + 5] for i, name in enumerate(groups)}
# each group side by side (a group that drops the pole early does not wait for one that balances 500 steps)
pole_runs = {name: rollout_side_by_side(POLE, GaussianMLPEnsemble(models), N_POLE_EVAL, seed=EVAL_SEED, env_kwargs=NOISE)
             for name, models in bc_pole.items()}
pole_eval = {name: [summarize(r) for r in runs] for name, runs in pole_runs.items()}
clean_in_clean_env = [summarize(r) for r in rollout_side_by_side(POLE, GaussianMLPEnsemble(bc_pole["clean"]), N_POLE_EVAL,
                                                         seed=EVAL_SEED)]
print("BC trained on clean observations, clean env: success per seed",
      [f"{100 * e.success_rate:.0f}%" for e in clean_in_clean_env])
for name, evals in pole_eval.items():
    print(f"BC trained on {name} observations, noisy env: success per seed "
          f"{[f'{100 * e.success_rate:.0f}%' for e in evals]}, mean episode length "
          f"{[round(e.lengths.mean()) for e in evals]} steps")
assert all(e.success_rate >= 0.9 for e in clean_in_clean_env + pole_eval["clean"])
assert all(e.success_rate <= 0.1 and e.lengths.mean() < 150 for e in pole_eval["noisy"] + pole_eval["noisy, 5x labels"])

fig, axes = plt.subplots(2, 2, figsize=(11, 4), sharex=True, constrained_layout=True)
plot_cartpole(noisy_demos[0], axes=axes[:, 0])
plot_cartpole(pole_runs["noisy"][0][:20], axes=axes[:, 1])
axes[0, 0].set_title("the expert's 20 demonstrations (true states)")
axes[0, 1].set_title("BC from noisy observations (seed 0), 20 held-out episodes")
plt.show()

# %%
# The first held-out episode of the BC policy that learned from noisy observations (seed 0).
animate(POLE, bc_pole["noisy"][0], seed=EVAL_SEED, env_kwargs=NOISE, stride=3)


# %% [markdown]
# From clean observations BC balances the pole on every seed, and that policy *still balances when
# it is deployed with the noisy sensor*: a good policy of the noisy observation exists. From noisy
# observations, with the same states and labels, BC drops the pole within a few seconds on every
# seed, and five times more labels of the same kind change nothing.
#
# ### Why: errors in the variables
#
# BC regresses the label on the observation. Its best possible fit is the conditional mean
# $\mathbb{E}[a^* \mid o]$ **under the distribution the data came from**. With a linear expert
# ($a^* = \beta^\top s$, $\beta = -K$, ignoring the rarely active clip), states with covariance
# $\Sigma_s$ along the demonstrations and independent noise, least squares on $o = s + \varepsilon$
# converges to
#
# $$\beta_{LS} = (\Sigma_s + \Sigma_\varepsilon)^{-1} \Sigma_s \, \beta,$$
#
# the multivariate form of *regression dilution* (errors-in-variables). In one dimension it reads
# $\beta \operatorname{Var}(s) / (\operatorname{Var}(s) + \operatorname{Var}(\varepsilon))$: a
# shrunken gain of the right sign. In four dimensions the shrinkage mixes the coordinates, and gains
# can change sign. The expert brings the pole to rest within about a second, so along its
# demonstrations the state varies by about as much as the noise or less (printed below), and the
# shrinkage is severe.
#
# Check it on 10 draws of 1000 noisy labels: fit least squares, compare with the multivariate
# prediction (computed from the true states' covariance, which only we, not the learner, can see)
# and with the scalar one.

# %%
def least_squares(x, y):
    """(gain (d,), intercept) of y ~ gain . x + intercept."""
    coef = np.linalg.lstsq(np.c_[x, np.ones(len(x))], y, rcond=None)[0]
    return coef[:-1], coef[-1]


class LinearPolicy:
    """act = gain . obs + intercept, batched: obs (N, 4) -> act (N, 1)."""

    def __init__(self, gain, intercept):
        self.gain, self.intercept = np.asarray(gain, np.float64), float(intercept)

    def __call__(self, obs):
        return (np.asarray(obs) @ self.gain + self.intercept)[:, None].astype(np.float32)


draw_demos = noisy_demos + [pole_demos(k + len(SEEDS)) for k in SEEDS]  # the first 5 are the ones BC used
beta = -K
fits = []
for demos_k in draw_demos:
    obs_k, act_k = flatten(demos_k)
    states_k = np.concatenate([t.state[:-1] for t in demos_k])
    sigma_s = np.cov(states_k.T, bias=True)
    gain_ls, _ = least_squares(obs_k, act_k[:, 0])
    fits.append({"obs": obs_k, "act": act_k[:, 0], "states": states_k, "sigma_s": sigma_s, "ls": gain_ls,
                 "multivariate": np.linalg.solve(sigma_s + SIGMA_EPS, sigma_s @ beta),
                 "scalar": beta * np.diag(sigma_s) / (np.diag(sigma_s) + np.diag(SIGMA_EPS))})
np.set_printoptions(precision=2, suppress=True)
print(f"the expert's gain beta = -K = {beta}")
print(f"state std along the demos (draw 0) {np.sqrt(np.diag(fits[0]['sigma_s']))}, noise std {NOISE['obs_noise']}")
for k in (0, 1):
    print(f"draw {k}: least squares {fits[k]['ls']}, multivariate prediction {fits[k]['multivariate']}, "
          f"scalar prediction {fits[k]['scalar']}")
error = np.array([np.abs(f["ls"] - f["multivariate"]) / np.abs(beta) for f in fits])  # (10, 4)
wrong_sign = np.array([(np.sign(f["ls"]) != np.sign(beta)).sum() for f in fits])
print(f"over 10 draws: |least squares - multivariate prediction| / |beta| at most {error.max(0)} per gain; "
      f"gains of the wrong sign per draw {wrong_sign}")
assert error.max() < 0.1  # the multivariate formula predicts every fitted gain
assert all((np.sign(f["scalar"]) == np.sign(beta)).all() for f in fits)  # the scalar formula: never a flip
assert (wrong_sign >= 1).all() and np.median(wrong_sign) >= 2
assert all(abs(f["ls"][2]) < 0.2 * abs(beta[2]) for f in fits)  # the angle gain shrinks more than 5x

# %% [markdown]
# The multivariate formula predicts each fitted gain to within a tenth of the expert's gain, on every
# draw, sign flips included (usually 2 or 3 of the 4 gains have the wrong sign, at least one on
# every draw, and the angle gain shrinks more than 5x); the scalar formula cannot (it never flips a
# sign). Least squares is not the network BC trained, but it is the same regression, and the
# network's failure has the same cause: the target it fits is the shrunken $\mathbb{E}[a^* \mid o]$
# (the slope of BC's own policy on the observed angle, printed with the next figure, is the
# demonstrations' slope, not the expert's).
#
# ### Not covariate shift: a shift of $p(a^* \mid o)$
#
# Covariate shift means that the *inputs* change between training and deployment while the
# input-to-label relation $p(a^* \mid o)$ stays the same; the learner then fails where its data
# were thin. Here the relation itself differs. For Gaussian states the posterior mean
# $\mathbb{E}[s \mid o]$ shrinks the observation towards the mean of the **state distribution the
# data came from**, so
#
# $$\mathbb{E}_{d_{\pi^*}}[a^* \mid o] = -K\, \mathbb{E}_{d_{\pi^*}}[s \mid o] \;\neq\;
#   -K\, \mathbb{E}_{d_{\pi_\theta}}[s \mid o] = \mathbb{E}_{d_{\pi_\theta}}[a^* \mid o]:$$
#
# along the expert's narrow distribution a large observed angle is mostly noise, along the learner's
# wide one it is mostly real. The figure shows the expert's labels against the observed angle, on the
# demonstrations and on the states the BC learner itself visits (labelled by the expert as it ran).

# %%
learner_obs, learner_labels = flatten(rollout(POLE, bc_pole["noisy"][0], N_POLE_EVAL, seed=EVAL_SEED,
                                              expert=EXPERT_POLE, env_kwargs=NOISE))
unclipped = np.abs(learner_labels[:, 0]) < 1
slope_demos = least_squares(fits[0]["obs"][:, 2:3], fits[0]["act"])[0][0]
slope_learner = least_squares(learner_obs[unclipped, 2:3], learner_labels[unclipped, 0])[0][0]
slope_bc = least_squares(fits[0]["obs"][:, 2:3], mean_action(bc_pole["noisy"][0], fits[0]["obs"])[:, 0])[0][0]

fig, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)
ax.scatter(np.degrees(learner_obs[:, 2]), learner_labels[:, 0], s=4, alpha=0.3, color="tab:orange",
           label="the learner's own states (BC, seed 0)")
ax.scatter(np.degrees(fits[0]["obs"][:, 2]), fits[0]["act"], s=4, alpha=0.5, color="tab:blue",
           label="the expert's demonstrations")
grid = np.linspace(-12, 12, 50)
ax.plot(grid, slope_learner * np.radians(grid), color="tab:orange", lw=2,
        label=f"best line on the learner's states: slope {slope_learner:.1f} per rad")
ax.plot(grid, slope_demos * np.radians(grid), color="tab:blue", lw=2,
        label=f"best line on the demonstrations: slope {slope_demos:.1f} per rad")
ax.plot(grid, slope_bc * np.radians(grid), color="k", ls=":", lw=2, label=f"BC's policy: slope {slope_bc:.1f} per rad")
ax.plot(grid, np.clip(beta[2] * np.radians(grid), -1, 1), color="0.5", ls="--",
        label=f"the expert's angle gain: {beta[2]:.1f} per rad")
ax.set(xlabel="observed pole angle $o_\\theta$ (deg)", ylabel="expert's label $a^*$ (force / 10 N)",
       ylim=(-1.1, 1.1), title="the same observation, a different label: $p(a^* \\mid o)$ shifts")
ax.legend(fontsize=8, loc="upper left")
plt.show()
print(f"slope of the label on the observed angle: demos {slope_demos:.2f}, learner's states {slope_learner:.2f}, "
      f"BC's policy {slope_bc:.2f}; the expert's angle gain {beta[2]:.2f}")
assert abs(slope_demos) < 0.2 * abs(slope_learner) and abs(slope_bc) < 0.2 * abs(slope_learner)
assert abs(slope_learner - beta[2]) < 0.3 * abs(beta[2])

# %% [markdown]
# Its **signature** differs from that of compounding errors (unit 03), and each part is measured:
#
# - *small error on the expert's own states*: on held-out expert demonstrations the BC networks
#   err about as little as the best linear fit of the noisy observation (within 1.5 times its
#   error; the labels are small there, so every error is small), yet
# - *large error on the learner's own states*, many times larger;
# - *no gain from more data of the same kind* (a bias, not a variance: shown above with 5x labels);
# - *failure at once*: within a couple of seconds, not after a long drift.

# %%
held_obs, held_labels = flatten(pole_demos(50))  # another draw, never trained on
on_expert = np.array([((mean_action(m, held_obs) - held_labels) ** 2).mean() for m in bc_pole["noisy"]])
best_linear = []  # the best linear function of the noisy observation, fitted on each seed's own demos
for f in fits[:5]:
    gain, intercept = least_squares(f["obs"], f["act"])
    best_linear.append(((held_obs @ gain + intercept - held_labels[:, 0]) ** 2).mean())
on_learner = []
for m, runs in zip(bc_pole["noisy"], rollout_side_by_side(POLE, GaussianMLPEnsemble(bc_pole["noisy"]), 20, seed=EVAL_SEED,
                                                  expert=EXPERT_POLE, env_kwargs=NOISE)):
    o_l, a_l = flatten(runs)
    on_learner.append(((np.clip(mean_action(m, o_l), -1, 1) - a_l) ** 2).mean())
on_expert, best_linear, on_learner = np.array(on_expert), np.array(best_linear), np.array(on_learner)
print(f"noisy BC, squared error per seed on held-out expert states: {np.array2string(on_expert, precision=5)} "
      f"(least squares: {np.array2string(best_linear, precision=5)}; variance of the labels {held_labels.var():.5f})")
print(f"                 on the learner's own states: {on_learner.round(3)}")
assert on_every_seed(on_expert < 1.5 * best_linear)
assert on_every_seed(on_learner > 10 * on_expert)
print(f"mean episode length (noisy BC, 5x labels): {[round(e.lengths.mean()) for e in pole_eval['noisy, 5x labels']]} "
      f"of 500 steps")


# %% [markdown]
# ### Controls: the information is in the data, but thin
#
# Is the failure a property of the *labels* or of the *regression on noisy inputs*? Three controls on
# the same 10 draws of 1000 labels, each deployed on the noisy sensor:
#
# 1. least squares of the labels on the **true states** (privileged, only we can run it): it
#    recovers $\beta$ and balances;
# 2. undoing the dilution with the true state covariance,
#    $\hat\beta = \Sigma_s^{-1} (\Sigma_s + \Sigma_\varepsilon) \beta_{LS}$ (privileged too);
# 3. the same correction with only what the learner has: the observations' covariance
#    $\Sigma_o = \Sigma_s + \Sigma_\varepsilon$ and the known noise,
#    $\hat\beta = (\Sigma_o - \Sigma_\varepsilon)^{-1} \Sigma_o \beta_{LS}$.

# %%
def balance_rates(linear_fits, n=8) -> list[float]:
    """Success rate over n held-out episodes (noisy sensor) of each (gain, intercept), all rolled out side by side."""
    policies = [LinearPolicy(gain, intercept) for gain, intercept in linear_fits]
    return [summarize(r).success_rate for r in rollout_side_by_side(POLE, policies, n, seed=EVAL_SEED, env_kwargs=NOISE)]


controls = {"least squares on noisy obs": [], "least squares on true states": [], "undo with true Sigma_s": [],
            "undo with Sigma_o - Sigma_eps": []}
not_definite = 0
for f in fits:
    mean_o, mean_a = f["obs"].mean(0), f["act"].mean()
    sigma_o = np.cov(f["obs"].T, bias=True)
    not_definite += np.linalg.eigvalsh(sigma_o - SIGMA_EPS).min() <= 0
    gains = {"least squares on noisy obs": f["ls"],
             "least squares on true states": least_squares(f["states"], f["act"])[0],
             "undo with true Sigma_s": np.linalg.solve(f["sigma_s"], (f["sigma_s"] + SIGMA_EPS) @ f["ls"]),
             "undo with Sigma_o - Sigma_eps": np.linalg.solve(sigma_o - SIGMA_EPS, sigma_o @ f["ls"])}
    for name, gain in gains.items():
        controls[name].append((gain, mean_a - mean_o @ gain))
rates = balance_rates([fit for linear_fits in controls.values() for fit in linear_fits])  # 4 x 10 draws at once
controls = {name: rates[10 * i: 10 * i + 10] for i, name in enumerate(controls)}
for name, rates in controls.items():
    print(f"{name:30s} balances (>= 90% of 8 episodes) on {sum(r >= 0.9 for r in rates):2d} of 10 draws")
print(f"Sigma_o - Sigma_eps is not even positive definite on {not_definite} of 10 draws")
ok = {name: sum(r >= 0.9 for r in rates) for name, rates in controls.items()}
assert ok["least squares on noisy obs"] == 0 and ok["least squares on true states"] == 10
assert ok["undo with true Sigma_s"] >= 7 and 2 <= ok["undo with Sigma_o - Sigma_eps"] <= 9
assert not_definite >= 1

# %% [markdown]
# The labels are fine: regressed on the true states they give the expert's gain on every draw.
# Undoing the dilution with the true state covariance recovers a balancing gain on most draws, which
# confirms the diagnosis. The learner's own version of that correction works on some draws and not
# on others: the demonstrations *do* determine the gain (the corrected estimator is consistent), but
# 1000 labels of a pole held almost still determine $\Sigma_s = \Sigma_o - \Sigma_\varepsilon$ so
# poorly that the estimate is sometimes not even a covariance. So the claim that these data "say
# almost nothing" about the angle (an earlier version of this lecture made it) is too strong, and
# so is the claim that the correction, with only the learner's information, makes BC work on them:
# on these 10 draws it does so on some. The exercise asks you to make the correction reliable with
# half the labels, by choosing which demonstrations to record.
#
# This repair needs a linear expert and a known noise covariance. In general (a nonlinear expert, a
# camera) neither holds, and the remedy is to collect labels where the learner goes: on the
# learner's own states the angle varies far more than the noise and $p(a^* \mid o)$ is the one the
# learner needs. Asking the privileged expert to label the learner's states is **DAgger** (unit 04),
# and it is what Learning by Cheating does: its privileged agent labels the states the camera agent
# visits, on-policy; in its ablation (the source deck reproduces the table) on-policy trajectories
# and the privileged agent's dense supervision each raise the success rate substantially, and
# together reach 100% on their benchmark. Unit 04 runs DAgger on this cart-pole and on the
# compounding errors of unit 03.
#
# ## 8. When is BC the right tool?
#
# BC is simple, needs no model of the world and no access to the expert beyond the recordings, and
# can use any supervised learner. It works well when one-step mistakes are not catastrophic and the
# policy can recover from them, when the behaviour is reactive, and when the demonstrations cover
# the states the learner will reach (CartNav). It fails when small deviations lead to states the
# demonstrations never show (unit 03), when the expert acts on information the learner lacks
# (section 7), and when the demonstrated behaviour has several modes that an average destroys
# (unit 07).
#
# The first driving networks knew this. ALVINN (Pomerleau, 1989) learned to steer from a camera by
# BC; its later versions were trained on road images shifted and rotated synthetically, labelled
# with the steering that would bring the vehicle back. NVIDIA's end-to-end driving network
# (Bojarski et al., 2016) recorded with a left and a right camera besides the centre one, labelling
# their images with a steering correction towards the lane centre. Both *augment the
# demonstrations with recoveries*, so the training distribution covers states slightly off the
# expert's path. That addresses covariate shift (unit 03, and DART in unit 05); it would not help
# the noisy cart-pole, whose problem is the label's relation to the observation, not where the data
# were collected.
#
# ## Summary
#
# - BC is maximum likelihood of the expert's actions, an expected KL under the **expert's** state
#   distribution: supervised learning, no dynamics needed. What matters is the loss under the
#   **learner's** distribution, and BC does not optimise it.
# - The Gaussian NLL with a fixed $\sigma$ is the MSE up to scale and constant; a learned
#   $\sigma_\theta(o)$ recovers the demonstrator's action noise and weighs errors by $1/\sigma^2$.
# - The held-out loss is measured on the expert's states, weighted by the expert's visits, and
#   counts errors the actuator clips away; success depends on the learner's own states and on a few
#   critical ones. Over 5 seeds they rank policies differently: evaluate by rollouts, over seeds.
# - BC works when the demonstrations cover what the learner needs (CartNav). It fails under a
#   privileged teacher (the noisy cart-pole) by errors-in-variables: the regression target
#   $\mathbb{E}[a^* \mid o]$ is shrunk towards the expert's narrow state distribution, so
#   $p(a^* \mid o)$ differs between the expert's states and the learner's. Its signature: small
#   error on the expert's states, no gain from more data, failure at once. It is not covariate
#   shift, which unit 03 shows; DAgger (unit 04) fixes both.
