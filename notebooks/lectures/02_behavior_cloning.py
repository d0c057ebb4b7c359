# %% [markdown]
# # Unit 02: Behavior cloning
#
# Unit 01 showed that the likelihood of a trajectory factorises,
# $p_\pi(\xi) = p(s_0) \prod_t \pi(a_t \mid s_t)\, p(s_{t+1} \mid s_t, a_t)$, and that only the
# policy terms depend on the policy's parameters. Maximising the likelihood of expert
# demonstrations therefore needs no model of the dynamics: it is supervised learning of
# actions from observations,
#
# $$\hat\theta = \arg\min_\theta \; -\frac{1}{N} \sum_{(o, a^*) \in \mathcal{D}} \log \pi_\theta(a^* \mid o).$$
#
# This is **behavior cloning** (BC). In this lecture we
#
# 1. collect demonstrations from a scripted expert on the pymunk cart (`il_course/CartNav-v0`);
# 2. compare the Gaussian negative log-likelihood (NLL) with the mean squared error (MSE);
# 3. see why the held-out loss and the rollout success rate disagree;
# 4. watch BC work on CartNav, and fail on a cart-pole whose learner sees noisy observations
#    while the expert acts on the true state, which is the problem DAgger (unit 04) solves.
#
# Every claim below is checked by an `assert` in the cell that measures it; every number quoted
# is printed by the notebook itself. The whole notebook runs in well under a minute on a laptop CPU.

# %%
import math

import matplotlib.pyplot as plt
import numpy as np
import torch

import il_course  # registers the environments
from il_course.experts import expert_for, with_noise
from il_course.plotting import animate, plot_cartnav, plot_cartpole
from il_course.rollout import evaluate, flatten, rollout, summarize
from il_course.train import fit, gaussian_mlp, input_scaling

torch.set_num_threads(1)  # small networks: one thread is faster, and every number reproducible

NAV, POLE = "il_course/CartNav-v0", "il_course/CartPole-v0"
N_EVAL, EVAL_SEED = 200, 10_000  # held-out episodes: env seeds 10_000 ... 10_199, never used for demos
HELD_OUT_SEED = 5_000  # held-out *demonstrations* for the held-out loss
STEPS = 1000  # Adam steps per training run (batch 256, lr 1e-3): about one second each

# %% [markdown]
# ## 1. The cart and its expert
#
# `il_course/CartNav-v0` is a top-down round cart on a floor with friction, in a walled 4 m x 4 m
# arena. The observation is $o = (x, y, v_x, v_y, g_x, g_y)$: position, velocity and the goal,
# drawn anew every episode. The action is a 2D force in $[-1, 1]^2$. An episode succeeds when the
# cart *stops* on the goal (within 0.1 m, slower than 0.1 m/s) within 10 s (200 steps).
#
# The expert is a PD controller on the true state, $a^* = \mathrm{clip}(k_p (g - p) - k_d v)$.
# `rollout` runs episodes in one batched simulation and returns `Trajectory` objects; with
# `expert=...` it also stores the expert's label at every visited state. Here the expert
# drives, so the executed actions and the labels coincide.

# %%
EXPERT_NAV = expert_for(NAV)
expert_eval = evaluate(NAV, EXPERT_NAV, N_EVAL, seed=EVAL_SEED)
print("expert:", expert_eval)
assert expert_eval.success_rate >= 0.99

demos = rollout(NAV, EXPERT_NAV, 10, seed=0, expert=EXPERT_NAV)
obs, act = flatten(demos)  # supervised pairs (o_t, a*_t)
print(demos[0])
print(f"10 demonstrations -> obs {obs.shape} {obs.dtype}, act {act.shape} {act.dtype}")
ax = plot_cartnav(demos)
ax.set_title("10 expert demonstrations (o start, x goal)");
plt.show()

# %% [markdown]
# ## 2. Gaussian NLL versus MSE
#
# A Gaussian policy outputs a mean $\mu_\theta(o)$ and a log standard deviation
# $\log\sigma_\theta(o)$ per action dimension ($d = 2$ here). Its NLL of an expert action is
#
# $$-\log \pi_\theta(a^* \mid o) = \sum_{j=1}^{d} \left[\frac{(a^*_j - \mu_j)^2}{2\sigma_j^2}
#   + \log \sigma_j + \tfrac12 \log 2\pi\right].$$
#
# With a **fixed** $\sigma$ the last two terms are constants and the first is the squared error
# scaled by $1/(2\sigma^2)$: the NLL *is* the MSE (summed over action dimensions), up to a scale
# and a constant. Same minimiser, gradients scaled by $1/(2\sigma^2)$. We check both on a batch.
#
# `gaussian_mlp` builds such a network (`forward` returns `(mean, log_std)`, with `log_std`
# clamped to $[-5, 2]$); `torch.distributions.Normal` gives the log-density. (The exercise asks you
# to write the NLL yourself, in a form that stays accurate for any `log_std`.)

# %%
def nll_loss(model, obs, act):
    """BC loss of a Gaussian policy: the batch mean of -log N(act; mean, diag(std^2))."""
    mean, log_std = model(obs)  # (B, d), (B, d)
    return -torch.distributions.Normal(mean, log_std.exp()).log_prob(act).sum(-1).mean()


def mse_loss(model, obs, act):
    """The squared error of the mean action, summed over action dims, averaged over the batch."""
    mean, _ = model(obs)
    return ((mean - act) ** 2).sum(-1).mean()


def fixed_std_nll(model, obs, act, std):
    mean, _ = model(obs)
    return -torch.distributions.Normal(mean, torch.full_like(mean, std)).log_prob(act).sum(-1).mean()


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
worst = max(((g1 - g2 / (2 * std**2)).abs().max() / g1.abs().max()).item() for g1, g2 in zip(grad_nll, grad_mse) if g1.abs().max() > 0)
print(f"gradients: NLL = MSE / (2 std^2), largest relative difference {worst:.1e}")
assert worst < 1e-4

# %% [markdown]
# ### What the learned variance adds
#
# With $\sigma_\theta(o)$ learned, the NLL fits a whole action *distribution*: its spread says how
# much the demonstrator's action varies at $o$. To see it, we record a demonstrator that really is
# noisy: the expert with Gaussian noise of std 0.3 on the x-force and 0.1 on the y-force
# (`with_noise`), and fit the NLL to the *executed* (noisy) actions. The learned standard
# deviations should recover the noise. An MSE fit has no such output: it only learns the mean.

# %%
DEMO_NOISE = np.array([0.3, 0.1])
noisy_demonstrator = with_noise(EXPERT_NAV, DEMO_NOISE, np.random.default_rng(0))
noisy_nav_demos = rollout(NAV, noisy_demonstrator, 20, seed=2_000, expert=EXPERT_NAV)
obs_n, act_n = flatten(noisy_nav_demos, target="act")  # what the noisy demonstrator did

shift, scale = input_scaling(obs_n)
model_noisy = gaussian_mlp(6, 2, in_shift=shift, in_scale=scale, seed=0)
fit(model_noisy, (obs_n, act_n), nll_loss, steps=STEPS, seed=0, progress=False)
with torch.no_grad():
    learned_std = model_noisy(torch.as_tensor(obs_n))[1].exp().numpy()  # (N, 2)
median_std = np.median(learned_std, axis=0)
print(f"demonstrator noise std {DEMO_NOISE}, learned std (median over the data) {median_std.round(3)}")
assert np.all(np.abs(median_std / DEMO_NOISE - 1) < 0.15)

# %% [markdown]
# The learned $\sigma$ matches the demonstrator's noise in each dimension. With a deterministic
# expert there is no noise to find: $\sigma_\theta$ then measures only how well the network fits
# its data, and it shrinks towards its lower clamp $e^{-5} \approx 0.0067$ (we check this on the
# policies of the next section).
#
# ## 3. Held-out loss and rollout success disagree
#
# The usual supervised-learning diagnostic is the loss on held-out data. For a policy the
# held-out data are *other expert demonstrations*, so the held-out loss measures errors on the
# expert's state distribution, averaged uniformly over all states. The rollout success rate
# measures something else: whether the policy, acting on *its own* states, reaches and stops on
# the goal. We train BC with both losses on 1 to 50 demonstrations and measure both quantities:
# the held-out squared error of the mean action on 50 held-out demonstrations, and the success
# rate over 200 held-out episodes with its 95% Wilson interval.

# %%
def train_bc(demos, loss, seed=0, steps=STEPS):
    """BC: a 2x64 Gaussian MLP, inputs standardised with the data's mean and std, Adam."""
    obs, act = flatten(demos)  # the expert's labels
    shift, scale = input_scaling(obs)
    model = gaussian_mlp(obs.shape[1], act.shape[1], in_shift=shift, in_scale=scale, seed=seed)
    fit(model, (obs, act), loss, steps=steps, seed=seed, progress=False)
    return model


held_out = rollout(NAV, EXPERT_NAV, 50, seed=HELD_OUT_SEED, expert=EXPERT_NAV)
ho_obs, ho_act = flatten(held_out)
near_goal = np.linalg.norm(ho_obs[:, 0:2] - ho_obs[:, 4:6], axis=1) < 0.3  # the last stretch
in_transit = np.abs(ho_act).max(axis=1) > 0.99  # the expert pushes at full force


def held_out_errors(model):
    """Squared error of the mean action on every held-out state, (N,)."""
    with torch.no_grad():
        mean, _ = model(torch.as_tensor(ho_obs))
    return ((mean.numpy() - ho_act) ** 2).sum(axis=1)


N_DEMOS = [1, 2, 5, 10, 20, 50]
sweep = {}  # (loss name, n_demos) -> dict of measurements
for name, loss in (("MSE", mse_loss), ("NLL", nll_loss)):
    for n in N_DEMOS:
        policy = train_bc(rollout(NAV, EXPERT_NAV, n, seed=0, expert=EXPERT_NAV), loss)
        err = held_out_errors(policy)
        sweep[name, n] = {"policy": policy, "err": err.mean(), "err_goal": err[near_goal].mean(),
                          "err_transit": err[in_transit].mean(),
                          "eval": evaluate(NAV, policy, N_EVAL, seed=EVAL_SEED)}

print(f"{'loss':4} {'demos':>5} {'held-out MSE':>12} {'near goal':>10} {'in transit':>10}   success (95% CI)")
for (name, n), r in sweep.items():
    lo, hi = r["eval"].success_ci
    print(f"{name:4} {n:5d} {r['err']:12.4f} {r['err_goal']:10.5f} {r['err_transit']:10.4f}   "
          f"{100 * r['eval'].success_rate:5.1f}% ({100 * lo:.1f}-{100 * hi:.1f})")

# %%
fig, (ax_loss, ax_succ) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
for name, color in (("MSE", "tab:blue"), ("NLL", "tab:orange")):
    errs = [sweep[name, n]["err"] for n in N_DEMOS]
    evals = [sweep[name, n]["eval"] for n in N_DEMOS]
    rate = np.array([e.success_rate for e in evals])
    ci = np.array([e.success_ci for e in evals]).T  # (2, len(N_DEMOS))
    ax_loss.plot(N_DEMOS, errs, "o-", color=color, label=f"trained with {name}")
    ax_succ.errorbar(N_DEMOS, 100 * rate, yerr=100 * np.abs(ci - rate), fmt="o-", color=color,
                     capsize=3, label=f"trained with {name}")
ax_loss.set(xscale="log", yscale="log", xlabel="number of demonstrations",
            ylabel="held-out squared error of the mean action", title="held-out loss")
ax_succ.set(xscale="log", xlabel="number of demonstrations", ylabel="success rate (%)",
            title=f"rollout success, {N_EVAL} held-out episodes (95% CI)")
for ax in (ax_loss, ax_succ):
    ax.set_xticks(N_DEMOS, [str(n) for n in N_DEMOS])
    ax.legend()
plt.show()

# %% [markdown]
# Three disagreements, each checked below:
#
# - **Success is a threshold, the loss is not.** Success goes from almost never (at most 10% with
#   1 or 2 demonstrations) to almost always (at least 95% from 20 on). After that the held-out
#   error of the MSE policy still falls by more than half from 20 to 50 demonstrations, which the
#   success rate cannot show.
# - **A lower held-out loss does not mean a better policy.** At 50 demonstrations the NLL
#   policy's held-out error is more than three times the MSE policy's, and both succeed in at
#   least 95% of the episodes.
#   At 5 demonstrations the NLL policy succeeds far more often.
# - **Why: the held-out loss weighs every state alike, success does not.** The NLL weighs each
#   error by $1/\sigma_\theta^2(o)$. The expert is easiest to predict on the last stretch to the
#   goal (within 0.3 m: small, smooth actions; both policies err least there), so the NLL
#   concentrates its accuracy there, exactly where stopping on the goal is decided, and tolerates
#   larger errors in transit, where the expert pushes at full force and a slightly wrong push
#   changes little.

# %%
mse_at, nll_at = (lambda k, n: sweep["MSE", n][k]), (lambda k, n: sweep["NLL", n][k])
rate = {(name, n): sweep[name, n]["eval"].success_rate for name, n in sweep}

# success is a threshold ...
assert all(rate[name, n] <= 0.1 for name in ("MSE", "NLL") for n in (1, 2))
assert all(rate[name, n] >= 0.95 for name in ("MSE", "NLL") for n in (20, 50))
# ... the held-out loss keeps falling after success has saturated
print(f"MSE policy: held-out error {mse_at('err', 20):.4f} at 20 demos, {mse_at('err', 50):.4f} at 50; "
      f"success {100 * rate['MSE', 20]:.1f}% and {100 * rate['MSE', 50]:.1f}%")
assert mse_at("err", 50) < 0.5 * mse_at("err", 20)

# a lower held-out loss is not a better policy
print(f"50 demos: held-out error NLL {nll_at('err', 50):.4f} vs MSE {mse_at('err', 50):.4f}; "
      f"success {100 * rate['NLL', 50]:.1f}% vs {100 * rate['MSE', 50]:.1f}%")
assert nll_at("err", 50) > 3 * mse_at("err", 50) and rate["NLL", 50] >= rate["MSE", 50] - 0.02
nll5, mse5 = sweep["NLL", 5]["eval"], sweep["MSE", 5]["eval"]
print(f"5 demos: success NLL {nll5}\n          success MSE {mse5}")
assert nll5.success_ci[0] > mse5.success_ci[1]  # the 95% intervals do not even overlap

# where the errors are
assert all(sweep[name, n]["err_goal"] < 0.5 * sweep[name, n]["err"] for name in ("MSE", "NLL") for n in (5, 10, 20, 50))
print(f"20 demos, near the goal: NLL {nll_at('err_goal', 20):.2e} vs MSE {mse_at('err_goal', 20):.2e}; "
      f"in transit: NLL {nll_at('err_transit', 20):.3f} vs MSE {mse_at('err_transit', 20):.3f}")
assert all(nll_at("err_goal", n) < mse_at("err_goal", n) for n in (5, 10, 20))
assert all(nll_at("err_transit", n) > mse_at("err_transit", n) for n in (20, 50))

# and the NLL policy's own sigma: near its lower clamp on the states it was trained on
train_obs, _ = flatten(rollout(NAV, EXPERT_NAV, 20, seed=0), target="act")
with torch.no_grad():
    sigma_20 = np.median(sweep["NLL", 20]["policy"](torch.as_tensor(train_obs))[1].exp().numpy())
print(f"NLL policy (20 demos): median learned std on its training states {sigma_20:.4f}")
assert sigma_20 < 0.02

# %% [markdown]
# The held-out loss is still useful (it tells a broken training run from a working one), but it
# is the wrong yardstick for a policy: it is measured on the expert's states, weighs them
# uniformly, and ignores that the policy's own mistakes take it to states the expert never
# visited (unit 03 measures how those errors compound). Evaluate policies by rolling them out.
#
# ## 4. BC that works: CartNav from 20 demonstrations
#
# On CartNav the expert's demonstrations cover the states the learner visits well enough: with
# 20 demonstrations BC with the NLL stops on the goal in nearly all of the 200 held-out episodes.

# %%
works = sweep["NLL", 20]
print(f"20 demonstrations = {len(train_obs)} labelled steps")
print("BC (NLL, 20 demonstrations):", works["eval"])
assert works["eval"].success_rate >= 0.90
ax = plot_cartnav(rollout(NAV, works["policy"], 20, seed=EVAL_SEED))
ax.set_title("BC on 20 held-out episodes");
plt.show()

# %%
# One held-out episode, as the cart drives it (press play).
animate(NAV, works["policy"], seed=EVAL_SEED)

# %% [markdown]
# ## 5. BC that fails: a privileged teacher
#
# In many real settings the expert knows more than the learner will: a human demonstrator sees
# the scene, a scripted controller reads the simulator's true state, while the learned policy
# only gets a noisy sensor. Here the learner observes $o_t = s_t + \varepsilon_t$, with
# $\varepsilon_t \sim \mathcal{N}(0, \operatorname{diag}(0.02, 0.05, 0.02, 0.05)^2)$ on the
# cart-pole's position, velocity, angle and angular velocity, while the expert (an LQR) acts on
# the true state $s_t$: **$o_t \neq s_t$**. BC learns $\pi_\theta(a^* \mid o)$ from pairs
# $(o_t, a^*(s_t))$ recorded along the expert's episodes, 1,000 labels (two episodes of 500 steps).

# %%
NOISE = {"obs_noise": (0.02, 0.05, 0.02, 0.05)}
EXPERT_POLE = expert_for(POLE)

expert_pole = evaluate(POLE, EXPERT_POLE, N_EVAL, seed=EVAL_SEED, env_kwargs=NOISE)
print("LQR expert (true state), noisy env:", expert_pole)
assert expert_pole.success_rate >= 0.99

clean_demos = rollout(POLE, EXPERT_POLE, 2, seed=0, expert=EXPERT_POLE)
noisy_demos = rollout(POLE, EXPERT_POLE, 2, seed=0, expert=EXPERT_POLE, env_kwargs=NOISE)
n_labels = sum(len(t) for t in noisy_demos)
print(f"labels: {n_labels}")
assert n_labels == 1000

bc_clean = train_bc(clean_demos, nll_loss)
bc_noisy = train_bc(noisy_demos, nll_loss)
clean_eval = evaluate(POLE, bc_clean, N_EVAL, seed=EVAL_SEED)
noisy_trajs = rollout(POLE, bc_noisy, N_EVAL, seed=EVAL_SEED, env_kwargs=NOISE)
noisy_eval = summarize(noisy_trajs)
print("BC, clean observations:", clean_eval)
print("BC, noisy observations:", noisy_eval)
assert clean_eval.success_rate >= 0.9
assert noisy_eval.success_rate <= 0.2 and noisy_eval.lengths.mean() < 50

fig, axes = plt.subplots(2, 2, figsize=(11, 4), sharex=True, constrained_layout=True)
plot_cartpole(noisy_demos, axes=axes[:, 0])
plot_cartpole(noisy_trajs[:20], axes=axes[:, 1])
axes[0, 0].set_title("expert demonstrations (true states)")
axes[0, 1].set_title("BC from noisy observations, 20 held-out episodes")
plt.show()

# %%
# The first held-out episode of the BC policy that learned from noisy observations.
animate(POLE, bc_noisy, seed=EVAL_SEED, env_kwargs=NOISE, stride=1)

# %% [markdown]
# Same network, same number of labels, same states: from clean observations BC balances the pole,
# from noisy ones it drops it within a second (50 steps). Is the noisy observation simply too poor to
# balance with? No: the policy learned from clean observations, *deployed with the same noise*,
# still balances.

# %%
clean_policy_noisy_env = evaluate(POLE, bc_clean, N_EVAL, seed=EVAL_SEED, env_kwargs=NOISE)
print("BC trained on clean observations, deployed with noisy ones:", clean_policy_noisy_env)
assert clean_policy_noisy_env.success_rate >= 0.9

# %% [markdown]
# A good policy of the noisy observation exists; BC cannot find it from these data. The expert
# balances so well that its states hardly move: the spread of the true angle along the
# demonstrations is well *below* the observation noise. The demonstrations then
# say almost nothing about how the action depends on the angle. Regressing the labels on the
# noisy observations attenuates the dependence ("regression dilution"): for a scalar
# $a^* = -k s$ observed through $o = s + \varepsilon$, the least-squares slope is
# $-k \operatorname{Var}(s) / (\operatorname{Var}(s) + \operatorname{Var}(\varepsilon))$. A linear
# least-squares fit shows the collapse of the gain directly.

# %%
obs_p, act_p = flatten(noisy_demos)
states_p = np.concatenate([t.state[:-1] for t in noisy_demos])  # the true states (N, 4)
spread = states_p.std(axis=0)
print(f"spread of the true state along the demos: {spread.round(4)}; observation noise: {NOISE['obs_noise']}")
assert spread[2] < 0.5 * NOISE["obs_noise"][2]  # the angle moves less than half the noise

X = np.c_[obs_p, np.ones(len(obs_p))]
coef = np.linalg.lstsq(X, act_p[:, 0], rcond=None)[0]
gain_ls, gain_expert = -coef[:4], EXPERT_POLE.K[0]
print(f"expert gain K = {gain_expert.round(2)}; least squares on noisy observations: {gain_ls.round(2)}")
assert abs(gain_ls[2]) < 0.1 * abs(gain_expert[2])  # the angle gain collapses by over 10x

learner_states = np.concatenate([t.state[:-1] for t in noisy_trajs])
print(f"spread of the true angle: demos {spread[2]:.4f} rad, BC learner's own episodes "
      f"{learner_states[:, 2].std():.4f} rad")
assert learner_states[:, 2].std() > 5 * spread[2]

# %% [markdown]
# More demonstrations of the same kind do not help: they repeat the same narrow, noise-dominated
# states. Five times as many labels:

# %%
more_demos = rollout(POLE, EXPERT_POLE, 10, seed=0, expert=EXPERT_POLE, env_kwargs=NOISE)
more_eval = evaluate(POLE, train_bc(more_demos, nll_loss), N_EVAL, seed=EVAL_SEED, env_kwargs=NOISE)
print(f"BC, noisy observations, {sum(len(t) for t in more_demos)} labels:", more_eval)
assert sum(len(t) for t in more_demos) == 5 * n_labels and more_eval.success_rate <= 0.2

# %% [markdown]
# What would help are labels at the states where the *learner* goes: there the pole
# swings far (the last line above), the true state's spread dwarfs the noise, and the dependence
# of the expert's action on the angle is plain to see. Asking the expert to label the learner's
# own states is exactly **DAgger** (unit 04); injecting noise into the demonstrations so that
# they spread out is **DART** (unit 05).
#
# ## Summary
#
# - BC is maximum likelihood of the expert's actions: supervised learning, no dynamics needed.
# - The Gaussian NLL with a fixed $\sigma$ is the MSE up to scale and constant; a learned
#   $\sigma_\theta(o)$ models how much the demonstrator's action varies, and weighs errors by
#   $1/\sigma^2$.
# - The held-out loss is measured on the expert's states and weighs them uniformly; success
#   depends on the learner's own states and on a few critical ones. They can rank policies
#   differently: evaluate by rollouts, with intervals.
# - BC works when the demonstrations cover what the learner needs (CartNav); it fails when the
#   teacher is privileged and the demonstrations carry too little signal at the learner's
#   observations (the noisy cart-pole).
