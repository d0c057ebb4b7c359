# %% [markdown]
# # Unit 05: DART, noise injected into the expert's demonstrations
#
# Unit 04's DAgger fixed behavior cloning by asking the expert for labels at the **learner's**
# states. That needs an expert that can be queried at any state, while an imperfect learner drives.
# DART (Laskey, Lee, Fox, Dragan and Goldberg 2017, "Disturbances Augmenting Robot Training")
# keeps the expert in control: while it demonstrates, its executed action is disturbed,
# $\tilde a = a^* + \epsilon$, $\epsilon \sim \mathcal N(0, \Sigma)$, and the **clean** action
# $a^*$ it meant to take is recorded as the label. The demonstrations then wander off the expert's
# narrow path, and every wandering state comes with the expert's answer. It is still off-policy:
# the learner never drives during training.
#
# **Learning goals.** After this unit you can
#
# 1. state DART as the decks give it: the noisy executor, the clean labels, the effective dynamics
#    $\tilde p(s' \mid s, a) = \int q(\tilde a \mid a)\, p(s' \mid s, \tilde a)\, d\tilde a$, and the
#    noise update $\hat\Sigma = \frac1N \sum (a^* - \pi_\theta(o))(a^* - \pi_\theta(o))^\top$
#    (optionally scaled to a prior trace $\alpha$);
# 2. explain, with unit 02's errors-in-variables formula, why noise fixes the privileged
#    teacher's dilution on the noisy cart-pole, and check the formula against the fitted gains;
# 3. measure at equal numbers of expert labels, over 5 training seeds and 200 held-out episodes,
#    BC, DART and DAgger on both of unit 04's tasks (the privileged-teacher cart-pole and the
#    covariate-shift ring road), and the trade-off of the noise scale (too little does nothing, too
#    much ruins the demonstrations themselves);
# 4. see what the noise teaches on the ring (where the data are, and the sign of the learned
#    correction) and why it needs the learner fitted to convergence;
# 5. run Laskey's loop, with and without trace scaling, see where its raw estimate fails and why,
#    and say when DART is preferable to DAgger and when it is not.
#
# Every claim is checked by an `assert` in the cell that measures it, and every number quoted is
# printed by the notebook. The tasks and their settings are unit 04's (`il_course.tasks.POLE` and
# `RING`; on the ring every method is fitted longer, `RING_CONVERGED`, for a reason section 6
# measures), so the comparison with unit 04's BC and DAgger is on the same terms.

# %%
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib_inline.backend_inline import set_matplotlib_formats

import il_course  # noqa: F401  (registers the environments)
from il_course.dart import restoring_gain
from il_course.ensemble import ensemble_mlp, stack_members
from il_course.envs.cartring import ROAD_HALF_WIDTH, radial_offset
from il_course.experts import expert_for, with_noise
from il_course.rollout import episode_ends, rollout, rollout_seeds, success_at_horizons
from il_course.tasks import (
    HELD_OUT_SEED,
    POLE,
    RING,
    RING_CONVERGED,
    LinearPolicy,
    numpy_member,
    select_members,
    side_by_side,
    stacked_members,
)
from il_course.train import fit, input_scaling

torch.set_num_threads(1)  # small networks: one thread is faster, and every number reproducible
# figures as laid out (constrained_layout) rather than cropped to a tight box: drawing each one once, not twice
set_matplotlib_formats("png", bbox_inches=None)
OKABE_ITO = {"blue": "#0072B2", "vermillion": "#D55E00", "green": "#009E73", "orange": "#E69F00",
             "sky": "#56B4E9", "purple": "#CC79A7", "grey": "#999999"}
EXPERT = expert_for(POLE.env_id)  # the LQR expert, on the true state
NOISE_STD = np.array(POLE.env_kwargs["obs_noise"])  # what the learner's observation adds to the state
K = POLE.n_train_seeds
ENV = dict(POLE.env_kwargs)


def demonstrations(sigma, n_labels, seed, rng, task=POLE, expert=EXPERT):
    """Exactly n_labels expert labels from task.demo_steps-step demonstrations executed with noise of std sigma,
    episodes from env seed `seed` on (a failed episode ends early and the next one is started). Returns
    (obs, label, state, act, n_episodes, n_failed)."""
    executor = with_noise(expert, sigma, rng)  # executes clip(a* + eps); the labels come from the expert itself
    parts, got, start, n_ep, n_fail = [], 0, seed, 0, 0
    while got < n_labels:
        n = -(-(n_labels - got) // task.demo_steps)
        for traj in rollout(task.env_id, executor, n, seed=start, expert=expert, max_steps=task.demo_steps,
                            env_kwargs=dict(task.env_kwargs), num_envs=n):
            take = min(len(traj), n_labels - got)
            if take > 0:
                parts.append((traj.obs[:take], traj.label[:take], traj.state[:take], traj.act[:take]))
                got, n_ep, n_fail = got + take, n_ep + 1, n_fail + traj.terminated
        start += n
    obs, label, state, act = (np.concatenate(p) for p in zip(*parts))
    return obs, label, state, act, n_ep, n_fail


def least_squares(obs, label):
    """LinearPolicy of label ~ obs @ gain + intercept, by least squares (unit 04's POLE learner)."""
    coef = np.linalg.lstsq(np.c_[obs, np.ones(len(obs))], label, rcond=None)[0]
    return LinearPolicy(coef[:-1], coef[-1])


def successes(task, *groups):
    """Success at task.horizon of every policy of every group (policies, n, seed), policy j of a group on the
    n episodes of env seeds seed + j n, ... (the layout of `side_by_side`); all groups in one batched rollout
    (`episode_ends`: success at the horizon is not failing before it). Returns one (len(policies),) array per group."""
    blocks = [(stacked_members(p, n) if all(hasattr(q, "arrays") for q in p) else side_by_side(p, n), len(p) * n)
              for p, n, _ in groups]
    cuts = np.cumsum([0] + [rows for _, rows in blocks])

    def joint(obs):
        return np.concatenate([fn(obs[a:b]) for (fn, _), a, b in zip(blocks, cuts[:-1], cuts[1:])])

    seeds = [seed + j for p, n, seed in groups for j in range(len(p) * n)]
    _, failed = episode_ends(task.env_id, joint, seeds, max_steps=task.horizon, env_kwargs=dict(task.env_kwargs))
    return [1 - failed[a : a + len(p) * n].reshape(len(p), n).mean(1) for (p, n, _), a in zip(groups, cuts[:-1])]


def success_per_seed(policies, n, seed):
    """Success at POLE.horizon of each of the K policies on n episodes each (policy k on env seeds seed + k n,
    ...), (K,); all K n episodes run side by side in one batched rollout."""
    return successes(POLE, (policies, n, seed))[0]


def noise_rng(k, stream):
    """The noise generator of training seed k's demonstrations (stream: which experiment)."""
    return np.random.default_rng([k, stream])


print(POLE.describe())

# %% [markdown]
# ## The picture
#
# The pole's angle $\theta$ against its angular velocity $\dot\theta$ along demonstrations of
# 50 steps. **Left:** the expert's own demonstrations hold the pole so still that the spread of
# the true angle is smaller than the observation noise on it (dashed box: one standard deviation
# of the noise): the learner, who sees $o = s + \xi$, mostly sees noise. **Right:** the same
# expert, the same starts, its executed force disturbed by $\epsilon \sim \mathcal N(0, 0.7^2)$:
# the states spread at least twice as far on both axes, and each one is labelled with the
# expert's clean action.

# %%
PICTURE_SIGMA = 0.7
clean_pic = demonstrations(0.0, 400, POLE.demo_seed(0), noise_rng(0, 0))
noisy_pic = demonstrations(PICTURE_SIGMA, 400, POLE.demo_seed(0), noise_rng(0, 0))
fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True, sharex=True, sharey=True)
for ax, data, color, title in ((axes[0], clean_pic, OKABE_ITO["blue"], "clean demonstrations (BC's data)"),
                               (axes[1], noisy_pic, OKABE_ITO["vermillion"],
                                f"executed with noise, sigma = {PICTURE_SIGMA} (DART's data)")):
    state = data[2]
    ax.plot(state[:, 2], state[:, 3], ".", ms=2.5, color=color, alpha=0.6)
    ax.add_patch(plt.Rectangle((-NOISE_STD[2], -NOISE_STD[3]), 2 * NOISE_STD[2], 2 * NOISE_STD[3], fill=False,
                               ls="--", color="k", label="+-1 std of the observation noise"))
    ax.set(xlabel="pole angle theta (rad), true state", ylabel="angular velocity (rad/s), true state",
           title=title + "\n8 demonstrations of 50 steps")
    ax.legend(loc="upper right", fontsize="small")
plt.show()
spread = {name: d[2][:, 2:].std(axis=0) for name, d in (("clean", clean_pic), ("noisy", noisy_pic))}
print(f"std of the true (theta, theta_dot) in the data: clean {spread['clean'].round(4)}, noisy "
      f"{spread['noisy'].round(4)}; observation noise std {NOISE_STD[2:]}")
assert spread["clean"][0] < NOISE_STD[2] and np.all(spread["noisy"] >= 2 * spread["clean"])

# %% [markdown]
# ## 1. The algorithm
#
# As the decks give it (CS 277; Laskey et al. 2017):
#
# > **Noise** is a perturbation of the action, $q(\tilde a \mid a)$, e.g. $\tilde a = a + \epsilon$,
# > $\epsilon \sim \mathcal N(0, \Sigma)$; it gives new effective dynamics
# > $\tilde p(s' \mid s, a) = \sum_{\tilde a} q(\tilde a \mid a)\, p(s' \mid s, \tilde a)$.
# > Repeat: collect demonstrations $\xi \sim \tilde p^*$ (the expert, executed through the noise);
# > train $\pi_\theta$ on them (with the expert's **clean** labels); update the noise so that the
# > learner's state distribution $p_\theta$ is better supported by $\tilde p^*$.
#
# Laskey et al.'s update is the learner's error covariance on the expert's data,
# $\hat\Sigma = \frac1N\sum_n (a^*_n - \pi_\theta(o_n))(a^*_n - \pi_\theta(o_n))^\top$, the second
# moment of the residual about **zero** (the noise that would make the expert act like the learner
# on average), optionally rescaled to a prior trace, $\hat\Sigma \leftarrow \alpha\,\hat\Sigma /
# \operatorname{tr}\hat\Sigma$, when one knows roughly how large the learner's errors will be. With
# $\Sigma = 0$ it is behavior cloning.
#
# Three details the decks leave implicit, each measured below:
#
# - **The labels are the clean actions.** Recording the executed $\tilde a$ would teach the noise.
# - **The noise is executed, so it costs.** A demonstration may fail (the pole falls) and end
#   early: it yields fewer labels, and on a real system it is a crash. We count labels, not
#   demonstrations, so every method gets exactly `POLE.label_budget` = 1000.
# - **The executed action is clipped** to the action space $[-1, 1]$: for large $\Sigma$ the
#   executed noise is not Gaussian any more (and its covariance is smaller than $\Sigma$).
#
# The task is the privileged-teacher cart-pole of units 02 and 04: the expert acts on the true
# state $s$, the learner sees $o = s + \xi$ and is linear, fitted by least squares. Unit 02
# derived the least-squares gain on such data (errors-in-variables):
#
# $$\hat g \to (\Sigma_s + \Sigma_\xi)^{-1}\,\Sigma_s\, g,$$
#
# with $g$ the expert's gain, $\Sigma_\xi$ the observation noise and $\Sigma_s$ the covariance of the
# true states **in the data**. BC fails because along the expert's own demonstrations $\Sigma_s$ is
# smaller than $\Sigma_\xi$, so the gain shrinks towards 0. DART makes $\Sigma_s$ large. Note what
# the decks' slogan ("force the teacher into slight-error states, to see how they are fixed")
# gets only half right here: the learner does not fail for lack of recoveries to copy (that is the
# ring road's covariate shift, unit 03), but because the states it learns from are too narrow to
# be seen through the noise. Noise injection helps for this second reason too.
#
# ## 2. The formula, checked on the fitted gains
#
# For each noise scale, fit least squares to 1000 labels of one training seed, and compare the
# fitted gain with the formula evaluated with the data's own $\Sigma_s$ (true states, as recorded
# by the rollout). The formula holds for labels linear in the state; the expert's clipping at
# $\pm 1$ (rare at these scales) is the only departure.

# %%
expert_gain = -EXPERT.K[0]  # a* = clip(expert_gain . s, -1, 1)
formula_rows = []
for sigma in (0.0, 0.3, 0.7):
    obs, label, state, *_ = demonstrations(sigma, POLE.label_budget, POLE.demo_seed(0), noise_rng(0, 1))
    fitted = least_squares(obs, label).gain[:, 0]
    sigma_s = np.cov(state.T)
    predicted = np.linalg.solve(sigma_s + np.diag(NOISE_STD**2), sigma_s @ expert_gain)
    clipped = np.mean(np.abs(state @ expert_gain) > 1)
    formula_rows.append((sigma, fitted, predicted, clipped))
    print(f"sigma = {sigma}: fitted gain {fitted.round(2)}, formula {predicted.round(2)} "
          f"(expert {expert_gain.round(2)}; labels clipped at {100 * clipped:.1f}% of the states)")
for sigma, fitted, predicted, clipped in formula_rows:
    assert np.linalg.norm(fitted - predicted) <= 0.1 * np.linalg.norm(predicted) + 0.05, sigma
shrink = [np.linalg.norm(f) / np.linalg.norm(expert_gain) for _, f, _, _ in formula_rows]
print("|fitted gain| / |expert gain| at sigma = 0, 0.3, 0.7:", np.round(shrink, 2))
assert shrink[0] < 0.1 and shrink[-1] > 0.5 and shrink[0] < shrink[1] < shrink[2]

# %% [markdown]
# The formula predicts the fitted gains (within 10% of their norm, asserted), and the gain grows
# back towards the expert's as the noise widens the states: from a tenth of the expert's norm
# without noise to more than half of it at $\sigma = 0.7$ (a linear policy need not copy the
# expert's gain to balance; it needs the angle terms large enough). That is the whole mechanism
# on this task; now the question is what it buys in success, and at what price.
#
# ## 3. The trade-off: a sweep of noise scales
#
# For each $\sigma$: every training seed collects 1000 labels from noisy 50-step demonstrations (its
# own starts and noise), least squares is fitted, and the learner is scored on validation episodes
# (`POLE.val_seed`, 20 per seed). We also measure the price: the fraction of demonstrations that
# fail (the pole falls within their 50 steps), and how often the noisy expert itself would balance
# the pole for the full 500 steps (50 episodes). The test episodes are not used to choose $\sigma$.

# %%
SIGMAS = (0.0, 0.1, 0.2, 0.35, 0.5, 0.7, 1.0, 1.5, 2.5)
N_SWEEP_VAL = 20
class ExpertBlocks:
    """Several experts side by side, n_each rows each (as side_by_side does for learners)."""

    uses_state = True

    def __init__(self, experts, n_each):
        self.experts, self.n = experts, n_each

    def __call__(self, state):
        return np.concatenate([e(state[i * self.n : (i + 1) * self.n]) for i, e in enumerate(self.experts)])


sweep = {}
for sigma in SIGMAS:
    runs = [demonstrations(sigma, POLE.label_budget, POLE.demo_seed(k), noise_rng(k, 2)) for k in range(K)]
    sweep[sigma] = dict(learners=[least_squares(r[0], r[1]) for r in runs],
                        demo_fail=np.array([r[5] / r[4] for r in runs]))
noisy_experts = ExpertBlocks([with_noise(EXPERT, sigma, noise_rng(99, 2)) for sigma in SIGMAS], 50)
noisy_trajs = rollout_seeds(POLE.env_id, noisy_experts, [HELD_OUT_SEED + i for _ in SIGMAS for i in range(50)],
                            max_steps=POLE.horizon, env_kwargs=ENV)  # each scale's 50 episodes, side by side
for g, sigma in enumerate(SIGMAS):
    sweep[sigma]["expert_500"] = success_at_horizons(noisy_trajs[50 * g : 50 * (g + 1)], [POLE.horizon])[0]
for sigma, val in zip(SIGMAS, successes(POLE, *[(sweep[s]["learners"], N_SWEEP_VAL, POLE.val_seed) for s in SIGMAS])):
    sweep[sigma]["val"] = val  # every scale's validation episodes in one batched rollout
print(f"{'sigma':>6s} {'demos failed':>13s} {'noisy expert, 500 steps':>24s}   learner validation success per seed")
for sigma, s in sweep.items():
    print(f"{sigma:6.2f} {100 * s['demo_fail'].mean():12.1f}% {100 * s['expert_500']:23.0f}%   "
          f"{(100 * s['val']).round(0)}  mean {100 * s['val'].mean():.0f}%")
val_mean = np.array([sweep[s]["val"].mean() for s in SIGMAS])
DART_SIGMA = SIGMAS[int(np.argmax(val_mean))]  # the best validation mean (ties: the smaller sigma)
print(f"chosen on validation: sigma = {DART_SIGMA}")
assert sweep[0.0]["val"].max() <= 0.1 and sweep[0.1]["val"].max() <= 0.1  # too little noise changes nothing
assert val_mean.max() >= 0.9 and 0.35 <= DART_SIGMA <= 1.5
assert np.all(np.diff(val_mean[: SIGMAS.index(DART_SIGMA) + 1]) >= 0)
assert sweep[2.5]["demo_fail"].mean() >= 0.5 and sweep[2.5]["expert_500"] <= 0.1  # too much: the demos fail
assert sweep[DART_SIGMA]["demo_fail"].mean() <= 0.1
assert sweep[1.5]["demo_fail"].mean() < sweep[2.5]["demo_fail"].mean()  # the demonstrations fail more and more

# %%
fig, ax = plt.subplots(figsize=(7, 3.6), constrained_layout=True)
lo, hi = (np.array([np.percentile(sweep[s]["val"], q) for s in SIGMAS]) for q in (0, 100))
ax.fill_between(SIGMAS, 100 * lo, 100 * hi, color=OKABE_ITO["blue"], alpha=0.2, label="learner: min-max over 5 seeds")
ax.plot(SIGMAS, 100 * val_mean, "o-", color=OKABE_ITO["blue"], label="learner: mean validation success")
ax.plot(SIGMAS, [100 * (1 - sweep[s]["demo_fail"].mean()) for s in SIGMAS], "s--", color=OKABE_ITO["vermillion"],
        label="demonstrations that do not fail (50 steps)")
ax.plot(SIGMAS, [100 * sweep[s]["expert_500"] for s in SIGMAS], "x:", color=OKABE_ITO["grey"],
        label="noisy expert balances 500 steps")
ax.set(xscale="symlog", xlabel="noise std sigma on the executed force (action units; symlog axis)",
       ylabel="%", ylim=(-5, 105), title="DART's trade-off on the noisy cart-pole, 1000 labels per seed")
ax.legend(fontsize="small", loc="center left")
plt.show()


# %% [markdown]
# Too little noise ($\sigma \le 0.1$) changes nothing: the states stay inside the observation
# noise (asserted: no seed above 10%). The learner's mean validation success rises with $\sigma$
# up to the printed choice (asserted). Past $\sigma = 1$ the demonstrations themselves start to fail: at
# $\sigma = 2.5$ most 50-step demonstrations drop the pole and the noisy expert cannot balance it
# for 500 steps (both asserted). What the table does **not** show is the learner collapsing at
# large noise: its labels are still the expert's clean actions, and within this range it still
# balances on most seeds. On this task too much noise costs the **demonstrations** (each failed
# one is, on a real system, a crash) more than the learner. Note also where the chosen $\sigma$
# sits: at the edge where the noisy expert starts to fail over 500 steps (printed above), which
# is why a demonstrator has to stop demonstrating well before its own limits.
#
# ## 4. BC, DART and DAgger at equal numbers of expert labels
#
# DART with the $\sigma$ chosen on validation, BC ($\sigma = 0$), and unit 04's DAgger (400
# labels of clean demonstrations, then three rounds of 200 labels from 50-step episodes of its own
# learner, $\beta = 0$, least squares on the aggregate). DAgger at 1000 labels is the iterate
# chosen per seed on validation (20 episodes, as $\sigma$ was; ties go to the later iterate), as
# lecture 04 does: all four rounds were collected, so it has used 1000 labels whichever it picks.
# The curves use prefixes of the same data: BC and DART after 200, ..., 1000 labels (the first
# demonstrations), DAgger after each round. Test episodes: 200 per seed at 1000 labels
# (`POLE.eval_seed`), 20 per seed at the smaller budgets.

# %%
def dagger_pole(k):
    """Unit 04's DAgger on POLE for training seed k; returns the learner after each round (after 400, 600,
    800 and 1000 labels)."""
    obs, label, *_ = demonstrations(0.0, POLE.dagger_round_labels[0], POLE.demo_seed(k), noise_rng(k, 3))
    learners = [least_squares(obs, label)]
    for i, quota in enumerate(POLE.dagger_round_labels[1:], start=1):
        parts, got, start = [], 0, POLE.learner_seed(i) + k * 1000
        while got < quota:
            n = -(-(quota - got) // POLE.learner_steps)
            for traj in rollout(POLE.env_id, learners[-1], n, seed=start, expert=EXPERT, max_steps=POLE.learner_steps,
                                env_kwargs=ENV, num_envs=n):
                take = min(len(traj), quota - got)
                if take > 0:
                    parts.append((traj.obs[:take], traj.label[:take]))
                    got += take
            start += n
        obs = np.concatenate([obs] + [p[0] for p in parts])
        label = np.concatenate([label] + [p[1] for p in parts])
        learners.append(least_squares(obs, label))
    return learners


BUDGETS = (200, 400, 600, 800, 1000)
data = {name: [demonstrations(sigma, POLE.label_budget, POLE.demo_seed(k), noise_rng(k, 4)) for k in range(K)]
        for name, sigma in (("BC", 0.0), ("DART", DART_SIGMA))}
curves = {}
for name in ("BC", "DART"):
    curves[name] = {b: [least_squares(d[0][:b], d[1][:b]) for d in data[name]] for b in BUDGETS}
print("DAgger's rounds and validation", end="", flush=True)  # (a progress line: this cell takes a while)
dagger_runs = [dagger_pole(k) for k in range(K)]
curves["DAgger"] = {b: [run[i] for run in dagger_runs] for i, b in enumerate(np.cumsum(POLE.dagger_round_labels))}
pole_dagger_val = np.array(successes(POLE, *[([run[i] for run in dagger_runs], N_SWEEP_VAL, POLE.val_seed)
                                             for i in range(len(POLE.dagger_round_labels))]))  # (rounds, K)
print(" done")
pole_dagger_best = len(pole_dagger_val) - 1 - np.argmax(pole_dagger_val[::-1], axis=0)
curves["DAgger"][POLE.label_budget] = [dagger_runs[k][pole_dagger_best[k]] for k in range(K)]
print(f"DAgger's validation success per round (rows) and seed:\n{(100 * pole_dagger_val).round(0)}\n"
      f"chosen round per seed: {pole_dagger_best + 1}")
N_CURVE = 20
print("test episodes", end="", flush=True)
success = {name: {} for name in curves}
for batch in ([("BC", b) for b in curves["BC"]],  # batched by how long their episodes last: BC's fail early
              [(name, b) for name in ("DART", "DAgger") for b in curves[name] if b != POLE.label_budget],
              [(name, POLE.label_budget) for name in ("DART", "DAgger")]):
    points = successes(POLE, *[(curves[name][b], POLE.n_eval if b == POLE.label_budget else N_CURVE, POLE.eval_seed)
                               for name, b in batch])
    for (name, b), s in zip(batch, points):
        success[name][b] = s
success = {name: dict(sorted(per_budget.items())) for name, per_budget in success.items()}
print(" done")
final = {name: success[name][POLE.label_budget] for name in curves}
for name, s in final.items():
    print(f"{name:6s} at {POLE.label_budget} labels, success over {POLE.n_eval} test episodes per seed: "
          f"{(100 * s).round(1)}  mean {100 * s.mean():.1f}%")
print(f"DART - BC: {100 * (final['DART'].mean() - final['BC'].mean()):.1f} points; DAgger - DART: "
      f"{100 * (final['DAgger'].mean() - final['DART'].mean()):.1f} points (means over seeds)")
assert all(len(d[1]) == POLE.label_budget for name in data for d in data[name])
assert final["DART"].mean() - final["BC"].mean() >= 0.2 and final["DART"].min() > final["BC"].max()
assert final["DAgger"].mean() - final["DART"].mean() <= 0.1

# %%
fig, ax = plt.subplots(figsize=(7, 3.8), constrained_layout=True)
styles = {"BC": (OKABE_ITO["grey"], "o"), "DART": (OKABE_ITO["vermillion"], "s"), "DAgger": (OKABE_ITO["blue"], "^")}
for name, per_budget in success.items():
    b = np.array(sorted(per_budget))
    s = np.array([per_budget[x] for x in b])  # (budgets, K)
    color, marker = styles[name]
    ax.fill_between(b, 100 * s.min(1), 100 * s.max(1), color=color, alpha=0.2)
    ax.plot(b, 100 * s.mean(1), marker=marker, color=color,
            label=name + (f" (sigma = {DART_SIGMA})" if name == "DART" else ""))
ax.set(xlabel="expert labels per training seed", ylabel="test success at 500 steps (%)", ylim=(-5, 105),
       title="noisy cart-pole: mean over 5 training seeds, band = min-max")
ax.legend(fontsize="small")
plt.show()


# %% [markdown]
# At 1000 labels DART balances the pole where BC never does, and comes within 10 points of
# DAgger (asserted; the difference is printed), **without a single label at a learner's state**:
# every one of its labels was given while the expert itself was in control. Both fix the same
# thing (the narrow states of the expert's own demonstrations), from two sides: DAgger lets its
# learner wander, DART makes the expert wander.
#
# ## 5. Laskey's noise estimate, and why it fails here
#
# The loop of section 1 sets the noise to the learner's error on the data,
# $\hat\Sigma = \frac1N\sum(a^* - \pi_\theta(o))^2$ (one action dimension). Start from BC's
# demonstrations and iterate: 4 rounds of 250 labels, each round's noise the estimate after the
# previous one, least squares on the aggregate.

# %%
def dart_loop(k, rounds=(250, 250, 250, 250)):
    """Laskey's loop on POLE for seed k: returns (learner, the noise std used in each round)."""
    rng, cov = noise_rng(k, 5), 0.0
    obs, label, stds = np.zeros((0, 4), np.float32), np.zeros((0, 1), np.float32), []
    for i, quota in enumerate(rounds):
        stds.append(float(np.sqrt(cov)))
        new = demonstrations(stds[-1], quota, POLE.demo_seed(k) + 200 * i, rng)
        obs, label = np.concatenate([obs, new[0]]), np.concatenate([label, new[1]])
        learner = least_squares(obs, label)
        residual = label - learner(obs)
        cov = float(np.mean(residual**2))  # the second moment about zero
    return learner, stds


loop = [dart_loop(k) for k in range(K)]
loop_success = success_per_seed([learner for learner, _ in loop], N_CURVE, POLE.eval_seed)
loop_std = np.array([s for _, s in loop])
print("noise std per round (rows: seeds), Laskey's estimate:\n", loop_std.round(3))
print(f"success of the estimated-noise loop over {N_CURVE} test episodes per seed: {(100 * loop_success).round(0)}")
assert np.all(loop_std[:, 1:] < 0.1) and loop_success.max() <= 0.1

# %% [markdown]
# The estimate settles near $\sigma \approx 0.05$, the size of the learner's residual on the
# expert's data, and at that noise nothing changes (section 3). The reason is specific to the
# privileged teacher: the learner's error **on the expert's states** is small, because the diluted
# gain is almost right where the pole is almost still; what it gets wrong is what happens once
# the pole swings, which these data never show. Laskey et al.'s argument (choose the noise so that
# the noisy expert's state distribution covers the learner's) needs the error on the expert's
# distribution to predict how far the learner will drift; here it does not. With one action
# dimension the trace scaling $\alpha\hat\Sigma/\operatorname{tr}\hat\Sigma = \alpha$ removes the
# estimate altogether: choosing $\alpha$ is choosing $\sigma^2$, which section 3 did on validation.
# In several action dimensions the estimate still sets the **shape** of $\Sigma$ (which directions
# get noise); the exercise implements it, and section 7 runs it on the ring.

# %% [markdown]
# ## 6. The ring road: covariate shift, and what the noise teaches
#
# Unit 03's covariate shift, on unit 04's other task: the ring road (`il_course.tasks.RING`). The
# expert never leaves a 1 cm band round the centre line, so its demonstrations never show how to
# come back from an offset, and a cloned driver that drifts off the band has nothing to go on.
# Here noise should help for the reason the decks give: it pushes the expert off the band, and
# every off-band state comes with the expert's correction. The learner is lecture 04's 2 x 32 tanh
# MLP with the mean squared error on 8000 labels, but **fitted to convergence**
# (`RING_CONVERGED`: 2000 Adam steps, learning rate 5e-3, batch 128), the same for BC, DART and
# DAgger; why not lecture 04's 1000 steps at 1e-3 is the last point of this section.
#
# The demonstrations of training seed $k$ run side by side in one batched rollout, one block of
# episodes per noise scale $\sigma \in$ `RING_SIGMAS` (the std of the executed force on each axis,
# $\Sigma = \sigma^2 I$; $\sigma = 0$ is BC, whose block is exactly lecture 04's 20 demonstrations),
# each block until it has 8000 labels. One batched network then trains every learner at once
# (`il_course.ensemble`): for each seed and $\sigma$, on all 8000 labels and on the first 1600
# (except $\sigma = 0.1$ at 1600, which nothing below uses). A 1600-label data set is repeated 5
# times (each row equally often), so that every member draws its minibatches from its own data.
# BC on 1600 labels is also DAgger's first round (lecture 04's 4
# demonstrations); DAgger's later rounds continue from it, 300 steps per round, as in lecture 04.

# %%
EXPERT_RING = expert_for(RING.env_id)
RF = RING_CONVERGED  # the fitting settings (and the episodes) of every ring learner here
RING_SIGMAS = (0.0, 0.1, 0.3, 0.6)
RING_SMALL = RF.dagger_round_labels[0]  # 1600 labels: DAgger's first round


class BlockNoise:
    """Executes expert(state) + eps, eps ~ N(0, covs[g]) on the rows of block g (n_each rows per block, in
    order: the episodes of a side-by-side rollout), drawn from rng."""

    uses_state = True

    def __init__(self, expert, covs, n_each, rng):
        w, V = np.linalg.eigh(np.asarray(covs, dtype=np.float64))  # (G, d), (G, d, d)
        self.L = np.repeat(V * np.sqrt(np.clip(w, 0.0, None))[:, None, :], n_each, axis=0)  # L L^T = cov
        self.expert, self.rng = expert, rng

    def __call__(self, state):
        clean = np.asarray(self.expert(state), dtype=np.float64)
        return clean + np.einsum("nij,nj->ni", self.L, self.rng.standard_normal(clean.shape))


class Executors:
    """Several executors side by side, on consecutive row ranges of the given sizes."""

    uses_state = True

    def __init__(self, parts):
        self.parts = parts  # [(executor, rows), ...]

    def __call__(self, state):
        cuts = np.cumsum([0] + [rows for _, rows in self.parts])
        return np.concatenate([ex(state[a:b]) for (ex, _), a, b in zip(self.parts, cuts[:-1], cuts[1:])])


def ring_demos_many(specs, n_labels, n_each=24):
    """ring_demos for several (covs, seed, rng) at once, in one batched rollout per batch of episodes: each
    spec's episodes, noise draws and data are exactly those of its own ring_demos(covs, n_labels, seed, rng)
    (every batch lasts RF.demo_steps steps, as long as some block has noise-free or surviving episodes)."""
    out, state = [], []
    for covs, seed, rng in specs:
        G = len(covs)
        state.append(dict(covs=covs, rng=rng, start=seed, G=G, parts=[[] for _ in range(G)], got=np.zeros(G, int),
                          n_ep=np.zeros(G, int), n_fail=np.zeros(G, int)))
    while any(st["got"].min() < n_labels for st in state):
        active = [st for st in state if st["got"].min() < n_labels]
        executor = Executors([(BlockNoise(EXPERT_RING, st["covs"], n_each, st["rng"]), st["G"] * n_each)
                              for st in active])
        seeds = [st["start"] + j for st in active for j in range(st["G"] * n_each)]
        trajs = rollout_seeds(RF.env_id, executor, seeds, expert=EXPERT_RING, max_steps=RF.demo_steps)
        a = 0
        for st in active:
            for g in range(st["G"]):
                for traj in trajs[a + g * n_each : a + (g + 1) * n_each]:
                    take = min(len(traj), n_labels - st["got"][g])
                    if take > 0:
                        st["parts"][g].append((traj.obs[:take], traj.label[:take], traj.state[:take]))
                        st["got"][g] += take
                        st["n_ep"][g] += 1
                        st["n_fail"][g] += traj.terminated
            a += st["G"] * n_each
            st["start"] += st["G"] * n_each
    for st in state:
        out.append([tuple(np.concatenate(p) for p in zip(*st["parts"][g])) + (st["n_ep"][g], st["n_fail"][g])
                    for g in range(st["G"])])
    return out


def ring_demos(covs, n_labels, seed, rng, n_each=24):
    """For each block g: exactly n_labels expert labels from RF.demo_steps-step demonstrations executed with
    noise N(0, covs[g]), all blocks side by side (block g's episodes use env seeds seed + g n_each, ... in
    order; later batches continue after the last seed used). Returns per block (obs, label, state,
    n_episodes, n_failed)."""
    return ring_demos_many([(covs, seed, rng)], n_labels, n_each)[0]


def ring_ensemble(datasets, seeds):
    """A fresh EnsembleMLP of the ring's learner; member j starts from seed seeds[j] and is scaled to
    datasets[j]'s observations."""
    scaling = [input_scaling(d[0]) for d in datasets]
    return ensemble_mlp(4, 2, seeds=seeds, hidden=RF.hidden, in_shift=np.stack([s for s, _ in scaling]),
                        in_scale=np.stack([s for _, s in scaling]))


def tiled(obs, label, n=RF.label_budget):
    """The data set repeated to n rows (n a multiple of its length): each row equally often."""
    assert n % len(obs) == 0
    return np.tile(obs, (n // len(obs), 1)), np.tile(label, (n // len(label), 1))


demos_ring = {}
print(f"demonstrations of {K} seeds, side by side", end="", flush=True)  # (a progress line: this cell takes a while)
all_blocks = ring_demos_many([([s**2 * np.eye(2) for s in RING_SIGMAS], RF.demo_seed(k), noise_rng(k, 6))
                              for k in range(K)], RF.label_budget)
for k, blocks in enumerate(all_blocks):
    demos_ring.update({(sigma, k): block for sigma, block in zip(RING_SIGMAS, blocks)})
members = [(sigma, b, k) for sigma in RING_SIGMAS for b in (RING_SMALL, RF.label_budget) for k in range(K)
           if not (b == RING_SMALL and sigma == 0.1)]  # (sigma = 0.1 at 1600 labels is never used below)
MEMBER = {m: j for j, m in enumerate(members)}
sets = [tuple(a[:b] for a in demos_ring[sigma, k][:2]) for sigma, b, k in members]
print(f"; fitting {len(members)} learners at once", flush=True)
ring_model = ring_ensemble(sets, [k for *_, k in members])
fit(ring_model, stack_members([tiled(*d) for d in sets]), steps=RF.train_steps, batch_size=RF.batch_size, lr=RF.lr,
    progress=False)
ring_policy = {m: numpy_member(ring_model, j) for m, j in MEMBER.items()}
print(RF.describe())
assert all(len(demos_ring[key][1]) == RF.label_budget for key in demos_ring)
assert all(np.array_equal(demos_ring[0.0, k][2][:: RF.demo_steps], np.stack(
    [t.state[0] for t in rollout(RF.env_id, EXPERT_RING, 20, seed=RF.demo_seed(k), max_steps=1)])) for k in range(1))


# %% [markdown]
# DAgger, with lecture 04's rounds ($\beta = 1$ for 1600 labels, then four rounds of 1600 labels
# from its own learners' episodes of at most 400 steps, $\beta = 0$): 8000 labels, the same
# fitting settings.

# %%
def learner_labels(policies, quota, round_index, n_each=8):
    """Exactly `quota` expert labels per training seed from the K learners' own episodes (at most
    RF.learner_steps steps), side by side; episodes in seed order, the last one cut."""
    data, got, batch = [[] for _ in range(K)], np.zeros(K, int), 0
    while got.min() < quota:
        trajs = rollout(RF.env_id, side_by_side(policies, n_each), K * n_each, expert=EXPERT_RING,
                        seed=RF.learner_seed(round_index) + batch * K * n_each, max_steps=RF.learner_steps,
                        num_envs=K * n_each)
        for k in range(K):
            for traj in trajs[k * n_each : (k + 1) * n_each]:
                take = min(len(traj), quota - got[k])
                if take > 0:
                    data[k].append((traj.obs[:take], traj.label[:take]))
                    got[k] += take
        batch += 1
    return [tuple(np.concatenate(p) for p in zip(*d)) for d in data]


dagger_sets = [tuple(a[:RING_SMALL] for a in demos_ring[0.0, k][:2]) for k in range(K)]
dagger_model = select_members(ring_model, [MEMBER[0.0, RING_SMALL, k] for k in range(K)])  # round 1: BC, 1600
dagger_iterates = [[numpy_member(dagger_model, k) for k in range(K)]]
print("DAgger, round 1", end="", flush=True)
for i, quota in enumerate(RF.dagger_round_labels[1:], start=1):
    print(f" {i + 1}", end="", flush=True)
    new = learner_labels(dagger_iterates[-1], quota, i)
    dagger_sets = [tuple(np.concatenate([a, b]) for a, b in zip(d, n)) for d, n in zip(dagger_sets, new)]
    fit(dagger_model, stack_members(dagger_sets), steps=RF.retrain_steps, batch_size=RF.batch_size, lr=RF.lr,
        progress=False)
    dagger_iterates.append([numpy_member(dagger_model, k) for k in range(K)])
print(" done")
dagger_labels = np.cumsum(RF.dagger_round_labels)
assert all(len(d[1]) == RF.label_budget for d in dagger_sets)


# %% [markdown]
# **Choices on validation** (`RF.n_val` = 10 episodes per seed and candidate, env seeds of their own,
# success at 1600 steps; validation needs no expert labels, only the road): DART's $\sigma$, one for
# all seeds, the best mean (ties: the smaller $\sigma$), and DAgger's iterate per seed, as in
# lecture 04 (ties: the later one). Then the test: `RF.n_eval` = 200 held-out episodes per seed
# for BC, DART and DAgger at 8000 labels.

# %%
def ring_success(policies, n, seed):
    """Success at RF.horizon of each policy on n episodes each (policy j on env seeds seed + j n, ...),
    (len(policies),); the learners act in one stacked pass per step (`stacked_members`)."""
    return successes(RF, (policies, n, seed))[0]


candidates = [ring_policy[sigma, RF.label_budget, k] for sigma in RING_SIGMAS for k in range(K)]
print("validating", end="", flush=True)  # (a progress line: this cell takes a while)
val = ring_success(candidates + [p for it in dagger_iterates for p in it], RF.n_val, RF.val_seed)
sweep_val = val[: len(candidates)].reshape(len(RING_SIGMAS), K)  # (sigmas, K)
dagger_val = val[len(candidates) :].reshape(len(dagger_iterates), K)  # (rounds, K)
print(" done")
RING_SIGMA = RING_SIGMAS[1 + int(np.argmax(sweep_val[1:].mean(1)))]
dagger_best = len(dagger_val) - 1 - np.argmax(dagger_val[::-1], axis=0)
print(f"validation success at h = {RF.horizon}, per sigma {RING_SIGMAS} (rows) and seed:\n", (100 * sweep_val).round(0))
print(f"DAgger, per round (rows) and seed:\n{(100 * dagger_val).round(0)}")
print(f"chosen: sigma = {RING_SIGMA}; DAgger's round per seed {dagger_best + 1}")
final_policies = {"BC": [ring_policy[0.0, RF.label_budget, k] for k in range(K)],
                  "DART": [ring_policy[RING_SIGMA, RF.label_budget, k] for k in range(K)],
                  "DAgger": [dagger_iterates[dagger_best[k]][k] for k in range(K)]}
print("testing", end="", flush=True)
ring_final = dict(zip(final_policies, successes(RF, *[(p, RF.n_eval, RF.eval_seed) for p in final_policies.values()])))
print(" done")
for name, s in ring_final.items():
    print(f"{name:6s} at {RF.label_budget} labels, success at {RF.horizon} steps over {RF.n_eval} test episodes "
          f"per seed: {(100 * s).round(1)}  mean {100 * s.mean():.1f}% (range {100 * s.min():.1f}-{100 * s.max():.1f})")
print(f"DART - BC: {100 * (ring_final['DART'].mean() - ring_final['BC'].mean()):.1f} points; DAgger - DART: "
      f"{100 * (ring_final['DAgger'].mean() - ring_final['DART'].mean()):.1f} points")
assert ring_final["DART"].mean() - ring_final["BC"].mean() >= 0.2 and ring_final["DART"].min() > ring_final["BC"].max()
assert ring_final["DAgger"].mean() - ring_final["DART"].mean() <= 0.1

# %% [markdown]
# At 8000 labels DART stays on the road for 1600 steps where BC almost never does, and comes within
# 10 points of DAgger (asserted; the differences are printed), on every seed, without a single
# label at a learner's state. DAgger's validation picked its last round on every seed. What the
# choice of $\sigma$ cost: 3 scales x 8000 labels per seed, which the comparison does **not** count
# (any more than the learning rate, or DAgger's round sizes, which we also chose). We exclude them
# because the choice does not carry the result: both $\sigma = 0.3$ and $\sigma = 0.6$ succeed on
# every seed (asserted below), so a demonstrator with a prior guess in that range gets it without
# a sweep; section 7 runs the loop that sets the noise itself, with its labels counted.
#
# **The trade-off on the ring.** The same sweep's price: the fraction of 400-step demonstrations
# that leave the road (they end there, and the next start is used), and, for two larger scales not
# trained on, the same fraction over 20 demonstrations.

# %%
ring_demo_fail = {s: np.array([demos_ring[s, k][4] / demos_ring[s, k][3] for k in range(K)]) for s in RING_SIGMAS}
for sigma in (1.0, 1.5):
    trajs = rollout(RF.env_id, with_noise(EXPERT_RING, sigma, noise_rng(0, 8)), 20, seed=HELD_OUT_SEED,
                    max_steps=RF.demo_steps)
    ring_demo_fail[sigma] = np.array([np.mean([t.terminated for t in trajs])])
print(f"{'sigma':>6s} {'demos that leave the road':>26s}   learner validation success per seed")
for i, sigma in enumerate(ring_demo_fail):
    learner = f"{(100 * sweep_val[i]).round(0)}  mean {100 * sweep_val[i].mean():.0f}%" if i < len(RING_SIGMAS) \
        else "(not trained)"
    print(f"{sigma:6.2f} {100 * ring_demo_fail[sigma].mean():25.0f}%   {learner}")
assert sweep_val[0].max() == 0 and sweep_val[1].mean() <= 0.2  # too little noise changes (almost) nothing
assert sweep_val[RING_SIGMAS.index(0.3)].min() >= 0.9 and sweep_val[RING_SIGMAS.index(0.6)].min() >= 0.9
assert ring_demo_fail[0.3].max() == 0 < ring_demo_fail[0.6].mean() < ring_demo_fail[1.0].mean()
assert ring_demo_fail[1.0].mean() >= 0.9  # too much: almost every demonstration crashes

# %%
fig, ax = plt.subplots(figsize=(7, 3.6), constrained_layout=True)
xs = list(ring_demo_fail)
ax.fill_between(RING_SIGMAS, 100 * sweep_val.min(1), 100 * sweep_val.max(1), color=OKABE_ITO["blue"], alpha=0.2,
                label="learner: min-max over 5 seeds")
ax.plot(RING_SIGMAS, 100 * sweep_val.mean(1), "o-", color=OKABE_ITO["blue"], label="learner: mean validation success")
ax.plot(xs, [100 * (1 - ring_demo_fail[s].mean()) for s in xs], "s--", color=OKABE_ITO["vermillion"],
        label="demonstrations that stay on the road (400 steps)")
ax.set(xscale="symlog", xlabel="noise std sigma on each axis of the executed force (action units; symlog axis)",
       ylabel="%", ylim=(-5, 105), title="DART's trade-off on the ring road, 8000 labels per seed")
ax.legend(fontsize="small", loc="center left")
plt.show()

# %% [markdown]
# Too little noise ($\sigma = 0.1$) changes almost nothing (asserted: validation mean at most 20%);
# from $\sigma = 0.3$ on, every seed succeeds. The price rises with $\sigma$: at 0.6 some
# demonstrations already leave the road, at 1.0 almost all do (asserted), and each is, on a real
# road, a crash. As on the cart-pole the learner itself does not suffer first; the demonstrations do.
#
# Success against expert labels: BC and DART at 1600 and 8000 labels, DAgger after each round
# (DAgger's 1600-label point is BC's). The 8000-label points are the test above; the smaller
# budgets get 10 test episodes per seed.

# %%
N_RING_CURVE = 10
small = [ring_policy[s, RING_SMALL, k] for s in (0.0, RING_SIGMA) for k in range(K)] + \
        [p for it in dagger_iterates[1:-1] for p in it]
small_success = ring_success(small, N_RING_CURVE, RF.eval_seed).reshape(-1, K)
ring_curves = {"BC": {RING_SMALL: small_success[0], RF.label_budget: ring_final["BC"]},
               "DART": {RING_SMALL: small_success[1], RF.label_budget: ring_final["DART"]},
               "DAgger": {RING_SMALL: small_success[0], RF.label_budget: ring_final["DAgger"],
                          **{int(b): s for b, s in zip(dagger_labels[1:-1], small_success[2:])}}}
fig, ax = plt.subplots(figsize=(7, 3.8), constrained_layout=True)
for name, per_budget in ring_curves.items():
    b = np.array(sorted(per_budget))
    s = np.array([per_budget[x] for x in b])
    color, marker = styles[name]
    ax.fill_between(b, 100 * s.min(1), 100 * s.max(1), color=color, alpha=0.2)
    ax.plot(b, 100 * s.mean(1), marker=marker, color=color, label=name + (f" (sigma = {RING_SIGMA})" if name == "DART"
            else " (at 8000: the round chosen on validation)" if name == "DAgger" else ""))
ax.set(xlabel="expert labels per training seed", ylabel=f"test success at {RF.horizon} steps (%)", ylim=(-5, 105),
       title="ring road: mean over 5 training seeds, band = min-max")
ax.legend(fontsize="small")
plt.show()

# %% [markdown]
# ### What the noise teaches: where the data are, and how the learners correct
#
# The radial offset (distance from the centre line) of the states of BC's and DART's
# demonstrations, and of the states BC's own learner reaches when it drives.

# %%
bc_drive = rollout(RF.env_id, side_by_side(final_policies["BC"], 4), 4 * K, seed=RF.eval_seed, max_steps=RF.horizon,
                   num_envs=4 * K)
offsets = {"clean demonstrations (BC)": np.concatenate([demos_ring[0.0, k][2] for k in range(K)]),
           f"noisy demonstrations, sigma = {RING_SIGMA} (DART)":
               np.concatenate([demos_ring[RING_SIGMA, k][2] for k in range(K)]),
           "BC's learner, driving": np.concatenate([t.state for t in bc_drive])}
offsets = {name: radial_offset(s) for name, s in offsets.items()}
fig, ax = plt.subplots(figsize=(7, 3.6), constrained_layout=True)
bins = np.linspace(-ROAD_HALF_WIDTH - 0.05, ROAD_HALF_WIDTH + 0.05, 81)
for (name, off), color in zip(offsets.items(), (OKABE_ITO["grey"], OKABE_ITO["vermillion"], OKABE_ITO["sky"])):
    ax.hist(off, bins=bins, density=True, histtype="step", lw=2, color=color, label=name)
for x in (-ROAD_HALF_WIDTH, ROAD_HALF_WIDTH):
    ax.axvline(x, color="k", ls="--", lw=0.8)
ax.set(yscale="log", xlabel="radial offset from the centre line (m); dashed: the road's edges",
       ylabel="density (1/m, log scale)", title="ring road: the states of the data, 5 seeds")
ax.legend(fontsize="small")
plt.show()
reach = {name: np.percentile(np.abs(off), 99) for name, off in offsets.items()}
for name, v in reach.items():
    print(f"99th percentile of |offset|, {name}: {100 * v:.1f} cm")
clean_reach, noisy_reach, bc_reach = reach.values()
assert noisy_reach > 3 * clean_reach and bc_reach > 2 * noisy_reach

# %% [markdown]
# The expert's clean demonstrations stay within about a centimetre of the centre line (the 99th
# percentiles are printed), DART's reach several times further, and BC's learner, driving, goes
# further still, to the road's edge, where neither data set has anything (asserted: DART's data
# reach at least 3 times as far as BC's, BC's learner at least twice as far as DART's data).
#
# How the learners correct: `il_course.dart.restoring_gain` places the cart 5 cm outside and
# inside the centre line, moving tangentially at the expert's 1 m/s, and measures how much more the
# policy pushes inwards outside than inside, per m (the expert's, in closed form,
# $(k_v k_r - 1/R^2)\,m/F_{\max} \approx 2.5$, is printed), at 64 angles round the ring, averaged.

# %%
dart_drive = rollout(RF.env_id, side_by_side(final_policies["DART"], 4), 4 * K, seed=RF.eval_seed,
                     max_steps=RF.horizon, num_envs=4 * K)
dart_reach = np.percentile(np.abs(radial_offset(np.concatenate([t.state for t in dart_drive]))), 99)
gains = {name: np.array([restoring_gain(p).mean() for p in pols]) for name, pols in final_policies.items()}
expert_gain_ring = restoring_gain(EXPERT_RING).mean()
print(f"99th percentile of |offset|, DART's learner driving: {100 * dart_reach:.1f} cm")
for name, g in gains.items():
    print(f"restoring gain of {name:6s} per seed: {g.round(2)} (action units per m)")
print(f"restoring gain of the expert: {expert_gain_ring:.2f}")
assert gains["BC"].max() < 0  # BC pushes away from the centre line, on every seed
assert gains["DART"].min() > gains["BC"].max() + 0.2 and gains["DART"].max() < 0.2 * expert_gain_ring
assert gains["DAgger"].min() > 0.3 * expert_gain_ring

# %% [markdown]
# BC's learners push **away** from the centre line, on every seed (a negative gain, asserted):
# nothing in a 1 cm band pins down how the action should change across the road, and the fit
# extrapolates a slope that makes every small offset grow, which is why BC's failures come later
# the longer the horizon. DART's noisy demonstrations do pin it: its learners' gain is no longer
# negative (asserted: above BC's on every seed), though it stays a small fraction of the expert's
# at these probe states (asserted), which are not typical of noisy demonstrations (there the offset
# and the radial velocity move together). Their offsets stay bounded, within the road, though not
# within their data (DART's learner's own 99th percentile is printed). DAgger, labelled where its
# own learners went, recovers most of the expert's gain. So the noise teaches what the decks say,
# the expert's corrections off the line, and what the learner takes from them at this budget is
# mostly their sign.
#
# **Early stopping undoes it.** The same data, BC and DART ($\sigma$ as chosen), fitted with lecture
# 04's settings (`RING`: 1000 Adam steps, learning rate 1e-3, batch 256), with their squared error
# on their own training data next to the converged fits'. 10 test episodes per seed.

# %%
early_sets = [tuple(demos_ring[s, k][:2]) for s in (0.0, RING_SIGMA) for k in range(K)]
early_model = ring_ensemble(early_sets, list(range(K)) * 2)
fit(early_model, stack_members(early_sets), steps=RING.train_steps, batch_size=RING.batch_size, lr=RING.lr,
    progress=False)
early = [numpy_member(early_model, j) for j in range(2 * K)]
early_success = ring_success(early, 10, RF.eval_seed).reshape(2, K)
train_error = lambda p, d: float(np.mean((p(d[0]) - d[1]) ** 2))
for i, (name, sigma) in enumerate((("BC", 0.0), ("DART", RING_SIGMA))):
    err_early = [train_error(early[i * K + k], early_sets[i * K + k]) for k in range(K)]
    err_conv = [train_error(ring_policy[sigma, RF.label_budget, k], early_sets[i * K + k]) for k in range(K)]
    print(f"{name:5s} lecture 04's fit: success {(100 * early_success[i]).round(0)}, training error "
          f"{np.mean(err_early):.5f}; converged: training error {np.mean(err_conv):.5f} (seed means)")
assert early_success[1].mean() <= 0.5  # DART with early stopping: no longer a robust win
assert ring_final["DART"].mean() - early_success[0].mean() >= 0.2  # BC's better fit is still far below DART's

# %% [markdown]
# With the early stop the noisy data are underfit: DART's training error is well above its
# converged fit's (printed), and its learners leave the road. The clean 1 cm band is easy to fit;
# the wider noisy data ask more of the same network and the same number of steps. BC goes the
# other way: early stopping *helps* it a little (its success is printed for both fits), since a
# less converged fit commits less to the wrong-signed slope. So the fitting setting flips the
# order of BC and DART; what holds under both is that BC stays far below DART's converged result
# (asserted: at least 20 points, against BC's better setting). This is why
# lecture 04's settings showed no benefit from noise in an earlier prototype, and why the
# comparison above fits every method to convergence. (The prototype's sensitivity study is in
# "What this does not show" below.)

# %% [markdown]
# ## 7. The DART loop on the ring: Laskey's estimate, with and without trace scaling
#
# Section 5's loop, in two action dimensions, where the estimate has a shape as well as a size.
# Round 1 is DAgger's (4 clean demonstrations, 1600 labels, the same learners). After each round the
# noise is the learner's error second moment on **held-out** demonstration steps (the 5th clean
# demonstration of each seed, 400 labels the learners never train on),
# $\hat\Sigma = \frac1N\sum (a^* - \pi_\theta(o))(a^* - \pi_\theta(o))^\top$, either as it is
# (**raw**) or rescaled to the prior trace $\alpha = 2\sigma^2$ of the noise chosen in section 6
# (**scaled**, $\alpha\hat\Sigma/\operatorname{tr}\hat\Sigma$); four more rounds of 1600 labels from
# demonstrations executed with that noise, the learners continuing on the aggregate for 300 steps
# per round (as DAgger's); a control, **isotropic**, executes $(\alpha/2) I$ in every round. At the
# end each loop's aggregate is also refitted from scratch with section 6's settings. 8000 training
# labels, as every method above, plus the 400 held-out ones (5% more: they are counted here and
# excluded from the comparison of section 6).

# %%
LOOP_SEED = 1_000_000  # env seeds of the loop's demonstrations: round i from LOOP_SEED + 10 000 i on
ALPHA = 2 * RING_SIGMA**2
VARIANTS = ("raw", "scaled", "isotropic")  # isotropic: the control, (ALPHA / 2) I in every round
held = [tuple(a[RING_SMALL : RING_SMALL + RF.demo_steps] for a in demos_ring[0.0, k][:2]) for k in range(K)]
V = len(VARIANTS)
loop_model = select_members(ring_model, [MEMBER[0.0, RING_SMALL, k] for k in range(K)] * V)  # member v K + k
loop_sets = [tuple(a[:RING_SMALL] for a in demos_ring[0.0, k][:2]) for k in range(K)] * V
loop_covs = []  # per round: (V K, 2, 2), the noise each learner's next round executes
loop_rng = np.random.default_rng(7)
print("the loops, round 1", end="", flush=True)
for i, quota in enumerate(RF.dagger_round_labels[1:], start=1):
    print(f" {i + 1}", end="", flush=True)
    covs = []
    for j in range(V * K):
        obs, label = held[j % K]
        r = label.astype(np.float64) - numpy_member(loop_model, j)(obs)
        cov = r.T @ r / len(r)  # the second moment on held-out demonstration steps
        covs.append({"raw": cov, "scaled": ALPHA * cov / np.trace(cov), "isotropic": ALPHA / 2 * np.eye(2)}
                    [VARIANTS[j // K]])
    loop_covs.append(np.array(covs))
    new = ring_demos(covs, quota, LOOP_SEED + 10_000 * i, loop_rng, n_each=6)
    loop_sets = [tuple(np.concatenate([a, b]) for a, b in zip(d, n[:2])) for d, n in zip(loop_sets, new)]
    fit(loop_model, stack_members(loop_sets), steps=RF.retrain_steps, batch_size=RF.batch_size, lr=RF.lr,
        progress=False)
print("; refitting", flush=True)
loop_covs = np.array(loop_covs)  # (rounds, V K, 2, 2)
final_loop = ring_ensemble(loop_sets, list(range(K)) * V)  # refitted from scratch, as section 6's learners
fit(final_loop, stack_members(loop_sets), steps=RF.train_steps, batch_size=RF.batch_size, lr=RF.lr, progress=False)
loop_success = ring_success([numpy_member(loop_model, j) for j in range(V * K)] +
                            [numpy_member(final_loop, j) for j in range(V * K)], N_RING_CURVE, RF.eval_seed)
loop_success = loop_success.reshape(2, V, K)  # (continued / refitted, variant, seed)
eig = np.linalg.eigvalsh(loop_covs)  # (rounds, V K, 2), ascending
for v, name in enumerate(VARIANTS):
    rows = slice(v * K, (v + 1) * K)
    std = np.sqrt(np.trace(loop_covs[:, rows], axis1=2, axis2=3) / 2)  # (rounds, K): the rms std per axis
    print(f"{name:9s}: rms noise std per axis in rounds 2-5 (seed mean) {std.mean(1).round(3)}; largest/smallest "
          f"eigenvalue {np.median(eig[:, rows, 1] / eig[:, rows, 0]):.1f} (median); success over {N_RING_CURVE} "
          f"test episodes per seed: continued {(100 * loop_success[0, v]).round(0)}, refitted "
          f"{(100 * loop_success[1, v]).round(0)}")
assert all(len(d[1]) == RF.label_budget for d in loop_sets)
raw_std = np.sqrt(np.trace(loop_covs[:, :K], axis1=2, axis2=3) / 2)
assert raw_std.max() < 0.1 and loop_success[:, 0].mean() <= 0.2  # raw: the noise stays tiny, the loop stays BC
assert loop_success[1, 1].mean() >= loop_success[1, 0].mean() + 0.3  # scaled and refitted: it works ...
assert loop_success[0, 1].mean() < loop_success[1, 1].mean()  # ... once fitted to convergence

# %% [markdown]
# Without trace scaling the loop never leaves behavior cloning: the learner's error on the
# expert's own states is a few hundredths of the action (the noise std printed above), so the
# next rounds' demonstrations are as narrow as BC's and the loop ends where BC does (asserted).
# This is section 5's failure again, for the same reason: the error on the expert's distribution
# says nothing about how far the learner drifts on its own.
#
# With trace scaling the **size** of the noise is the prior $\alpha$ (which here came from section
# 6's validation sweep), and the estimate only sets its **shape**: anisotropic here (the
# eigenvalue ratio is printed), since the held-out residual of a learner is not the same on both
# axes. Two more things decide the outcome, both measured. The learners continued for 300 steps per
# round (as DAgger's) underfit the noisy aggregate, as the early stop of section 6 did, and mostly
# leave the road; refitted from scratch to convergence, the scaled loop stays on the road on most
# seeds (asserted: at least 30 points above the raw loop, and above its continued learners). The
# isotropic control with the same trace, refitted the same way, does worse on some seeds (printed):
# with a fifth of its labels clean (round 1), $\sigma = 0.3$ is close to the edge of what works.
# With 5 seeds and 10 test episodes each we do not claim that the estimated shape beats an isotropic
# one; what the loop cannot supply is the scale.
#
# ## When DART, when DAgger
#
# - **DART** when the expert cannot be asked at the learner's states: a human demonstrator (who
#   cannot label states from a video afterwards, or only badly), or when letting a half-trained
#   learner drive is unsafe or expensive. The expert stays in control, and the disturbances are
#   ones it can correct; the noise must be small enough that it still can.
# - **DAgger** when the expert is a program (a planner, a privileged teacher with the true
#   state, a simulator's controller) that labels any state for free, and the learner may drive:
#   its labels go exactly where the learner goes, with no noise scale to choose and no
#   demonstrations wasted, and it also fixes failures that noise around the expert's path does not
#   reach (a learner that drifts further than the noisy expert ever goes).
#
# ## What this does not show
#
# - **Not that DART matches DAgger in general.** Two tasks, one learner class on each, one budget
#   each, 5 training seeds. The noise scales were chosen on validation episodes from sweeps whose
#   labels we did not count (9 scales x 1000 labels per seed on the cart-pole, 3 x 8000 on the
#   ring); on both tasks a range of scales works (printed), so the choice is not where the result
#   comes from, but a user without a prior guess pays for it. DAgger's numbers are its iterates
#   chosen on validation (the last one, on every seed, on both tasks).
# - **Not robustness to the fitting.** On the ring DART wins only when the learner is fitted to
#   convergence; with lecture 04's early stop it fails (section 6, measured). A prototype outside
#   the notebook varied the learning rate (5e-3, 1e-2), the steps (2000, 3000) and the batch (128,
#   256): every converged setting gave DART 100% on all 5 seeds at sigma = 0.3-0.8 and BC at most 18%;
#   1000 steps at learning rate 1e-3 or 3e-3 did not.
# - **Not that the learner copies the expert's correction.** On the ring DART's learners get the
#   sign of the correction right where BC's get it wrong, but their restoring gain at our probe
#   states is a small fraction of the expert's; DAgger's is most of it.
# - **Not Laskey et al.'s guarantees.** Their bound assumes the noise makes the noisy expert's
#   distribution cover the learner's; we measured that their raw estimate of the noise does not
#   achieve that on either task, and that with trace scaling the scale is the prior's, not the data's.
# - **Not safety.** We counted failed demonstrations; we did not model what they cost.
#
# ## Summary
#
# - DART executes $a^* + \epsilon$, $\epsilon \sim \mathcal N(0, \Sigma)$, records the clean $a^*$,
#   and trains by BC; off-policy, with the expert always in control.
# - On the privileged-teacher cart-pole its effect is unit 02's errors-in-variables formula: noise
#   widens the states in the data beyond the observation noise, so the least-squares gain is no
#   longer diluted (checked against the fitted gains).
# - On the ring road (covariate shift) the noise puts off-centre states, with the expert's
#   corrections, into the data; BC's learner extrapolates a correction of the wrong sign from its
#   1 cm band, DART's gets the sign right and stays on the road. It needs the learner fitted to
#   convergence.
# - On both tasks, at equal labels over 5 seeds and 200 test episodes each: DART beats BC by far
#   and comes within 10 points of DAgger (asserted), without querying the expert at a learner's state.
# - The noise scale is a trade-off: too little does nothing, too much makes the demonstrations fail
#   (on the ring, at sigma = 1 almost all of them leave the road). Laskey's raw estimate from the
#   learner's error on the expert's states picks a useless scale on both tasks; scaled to a prior
#   trace, the loop is DART at the prior's scale, the estimate choosing only the shape.
