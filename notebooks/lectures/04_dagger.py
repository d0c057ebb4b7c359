# %% [markdown]
# # Unit 04: DAgger
#
# Behavior cloning learns from the expert's states and is deployed on its own. Units 02 and 03 found
# two ways this goes wrong: on the ring road of unit 03 the learner drifts where the demonstrations
# never went (**covariate shift**), and on the noisy cart-pole of unit 02 the expert acts on the
# true state while the learner sees it through noise, so the expert's narrow demonstrations teach a
# diluted gain (a **privileged teacher**: errors-in-variables, a conditional shift of
# $p(a^* \mid o)$). DAgger (Ross, Gordon and Bagnell 2011) answers both the same way: let the
# learner drive, and ask the expert what it *should* have done at the states the learner reached.
#
# **Learning goals.** After this unit you can
#
# 1. state DAgger with its mixture policy $\pi_i = \beta_i \pi^* + (1 - \beta_i)\hat\pi_i$, its
#    aggregated data set, its $\beta$ schedules and its choice of the best iterate on validation,
#    and count the expert labels it uses;
# 2. state what Ross, Gordon and Bagnell prove (a good policy *among the iterates*, with an error
#    measured on the learner's own distributions, and a task cost linear in $T$ only under
#    recoverability) and where the lecture decks say more than that;
# 3. compute DAgger exactly on a tabular MDP, and see why aggregation matters: naive alternation
#    (train on the last round's data only) need not converge;
# 4. measure on the pymunk carts, at equal numbers of expert labels and over 5 training seeds, that
#    DAgger fixes both of BC's failures, and explain why it fixes the privileged teacher's;
# 5. recognise a $\beta$ schedule that decays too slowly, by its effect on the data.
#
# Every claim is checked by an `assert` in the cell that measures it; every number quoted is
# printed by the notebook. The settings of the two cart tasks live in `il_course.tasks`, so that
# unit 05 (DART) compares with this lecture's BC and DAgger on the same terms.

# %%
import copy

import matplotlib.pyplot as plt
import numpy as np
import torch

import il_course  # noqa: F401  (registers the environments)
from il_course import mdp as M
from il_course.ensemble import EnsembleMLP, ensemble_mlp, stack_members
from il_course.envs.cartring import RING_RADIUS
from il_course.experts import expert_for
from il_course.plotting import draw_tightrope, plot_cartring
from il_course.rollout import flatten, rollout, success_at_horizons
from il_course.tasks import HELD_OUT_SEED, POLE, RING, LinearPolicy, numpy_member, side_by_side
from il_course.train import fit, input_scaling

torch.set_num_threads(1)  # small networks: one thread is faster, and every number reproducible
OKABE_ITO = {"blue": "#0072B2", "vermillion": "#D55E00", "green": "#009E73", "orange": "#E69F00",
             "sky": "#56B4E9", "purple": "#CC79A7", "grey": "#999999"}

# %% [markdown]
# ## The picture
#
# Unit 03's ring road, zoomed in on a stretch of it. Each arrow is the expert's **correction** at
# a state: its action there minus the action it takes on the centre line at the same angle and
# velocity. **Left:** what BC learns from, the expert's own states, all within a centimetre of the
# centre line: the corrections are too small to see. **Right:** what DAgger adds, states a few
# centimetres off the line of the kind a drifting learner reaches (placed by hand here), labelled
# by the expert: every correction points back to the centre line. BC never sees such an arrow;
# DAgger asks for them where its own learner actually goes.

# %%
EXPERT_RING = expert_for(RING.env_id)


def correction(states):
    """The expert's action at `states` (N, 4) minus its action at the centre-line state of the same
    angle and velocity, (N, 2)."""
    on_line = states.copy()
    on_line[:, :2] *= RING_RADIUS / np.linalg.norm(states[:, :2], axis=1, keepdims=True)
    return EXPERT_RING(states) - EXPERT_RING(on_line)


picture_demos = rollout(RING.env_id, EXPERT_RING, 3, seed=RING.demo_seed(0), expert=EXPERT_RING,
                        max_steps=RING.demo_steps)
expert_states = np.concatenate([t.state[:-1] for t in picture_demos])
rng = np.random.default_rng(0)
angle = rng.uniform(0.2, 1.3, size=30)  # the stretch of road we zoom into (rad)
offset = rng.choice([-1, 1], size=30) * rng.uniform(0.04, 0.12, size=30)  # m from the centre line
tangent = np.stack([-np.sin(angle), np.cos(angle)], axis=1)
off_states = np.c_[(RING_RADIUS + offset)[:, None] * np.c_[np.cos(angle), np.sin(angle)], 1.0 * tangent]  # 1 m/s
expert_angle = np.arctan2(expert_states[:, 1], expert_states[:, 0])
shown = expert_states[(expert_angle > 0.2) & (expert_angle < 1.3)][::3]
fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), constrained_layout=True)
panels = ((axes[0], shown, OKABE_ITO["blue"], "BC's data: the expert's own states"),
          (axes[1], off_states, OKABE_ITO["vermillion"], "DAgger adds: labels where the learner goes"))
for ax, states, color, title in panels:
    plot_cartring([], ax=ax, zoom=True)
    c = correction(states)
    ax.quiver(states[:, 0], states[:, 1], c[:, 0], c[:, 1], color=color, angles="xy", scale_units="xy", scale=2,
              width=0.006)
    ax.plot(states[:, 0], states[:, 1], ".", color="k", ms=3)
    ax.set(xlim=(0.2, 1.45), ylim=(0.2, 1.45),
           title=title + "\n(arrow: the expert's correction, 0.5 m per unit of force)")
plt.show()
radial = lambda s, a: np.einsum("ij,ij->i", a, s[:, :2] / np.linalg.norm(s[:, :2], axis=1, keepdims=True))
push = radial(off_states, correction(off_states))
on_own = np.abs(correction(expert_states)).max()
print(f"the expert's radial correction: {push[offset > 0].mean():+.2f} outside the line, "
      f"{push[offset < 0].mean():+.2f} "
      f"inside (per unit of force; negative = inwards), at least {np.abs(push).min():.3f}; on the expert's own states "
      f"at most {on_own:.3f}")
assert np.all(np.sign(push) == -np.sign(offset))  # every correction points back to the centre line
assert on_own < 0.5 * np.abs(push).min()  # the demonstrations show none so large


# %% [markdown]
# ## 1. The algorithm
#
# As the decks give it (EC500; the same in CS 277 and CS 294-112, without $\beta$):
#
# > Initialise $\mathcal{D} \leftarrow \emptyset$ and $\hat\pi_1$ to any policy. For $i = 1, \dots, N$:
# > let $\pi_i = \beta_i \pi^* + (1 - \beta_i)\hat\pi_i$; sample $T$-step trajectories with $\pi_i$;
# > get $\mathcal{D}_i = \{(s, \pi^*(s))\}$ at the states visited by $\pi_i$, with the expert's actions;
# > aggregate $\mathcal{D} \leftarrow \mathcal{D} \cup \mathcal{D}_i$; train $\hat\pi_{i+1}$ on $\mathcal{D}$.
# > Return the best $\hat\pi_i$ on validation.
#
# Four details decide whether it works, and each gets a measurement below.
#
# - **The mixture is per step.** $\pi_i$ executes the expert's action with probability $\beta_i$
#   *at every step*, independently (the reading the proof in section 2 uses; a coin per episode
#   is a different algorithm, with a different bound); `il_course.rollout.rollout(...,
#   expert=..., beta=...)` does exactly that, and records the expert's label at **every** visited
#   state whoever acted. With $\beta_1 = 1$, round 1 is expert demonstrations: DAgger starts as BC.
# - **$\beta$ schedules.** Constant $\beta_i = \beta$; "$\beta_1 = 1$, then 0" (the parameter-free
#   choice Ross et al. discuss); exponential $\beta_i = p^{i-1}$; linear decay
#   $\beta_i = \max(0, 1 - (i-1)/N)$. The theory needs the *average* $\frac1N\sum_i \beta_i \to 0$.
# - **Expert labels are the cost.** Every visited state costs one query, a learner that leaves the
#   road early yields fewer of them, and rollouts are cheap next to an expert's time. So every
#   comparison here is at an **equal number of expert labels**: each DAgger round collects exactly
#   its quota of labels (episodes in seed order, the last one cut), and BC gets the same total as
#   demonstrations.
# - **Best on validation.** The guarantee is about *some* iterate, not the last (section 2), so
#   DAgger keeps every $\hat\pi_i$ and picks one by its success on validation episodes (env seeds
#   of their own; validation needs no expert labels).
#
# ## 2. What DAgger guarantees
#
# Ross, Gordon and Bagnell (2011) see DAgger as online learning. Round $i$ presents the loss
# $\ell_i(\pi) = \mathbb{E}_{s \sim d_{\pi_i}}[\ell(s, \pi)]$: the surrogate loss $\ell \in [0, \ell_{\max}]$
# (say the 0-1 imitation loss, or anything bounding it) of a policy $\pi$ against the expert's
# labels, on the states of round $i$'s executed policy. Training on the aggregate is
# *follow-the-leader* on these losses. Let
#
# - $\varepsilon_N = \min_{\pi \in \Pi} \frac1N \sum_{i=1}^N \ell_i(\pi)$: the loss of the best policy
#   **in the class**, in hindsight, on the learners' own distributions;
# - $\gamma_N = \frac1N \sum_i \ell_i(\hat\pi_i) - \varepsilon_N$: the average **regret** of the
#   online learner ("no regret": $\gamma_N \to 0$; follow-the-leader has it for strongly convex losses);
# - $n_\beta$ the largest $i \le N$ with $\beta_i > 1/T$.
#
# **Theorem** (their Section 3, with the $\beta$ term written out). Some
# $\hat\pi \in \{\hat\pi_1, \dots, \hat\pi_N\}$ has
#
# $$\mathbb{E}_{s \sim d_{\hat\pi}}[\ell(s, \hat\pi)] \;\le\; \varepsilon_N + \gamma_N
#   + \frac{2\ell_{\max}}{N}\Big[n_\beta + T \sum_{i > n_\beta} \beta_i\Big].$$
#
# *Why.* An episode of $\pi_i$ runs exactly like one of $\hat\pi_i$ until the first step at which
# the expert acts, which has probability at most $1 - (1 - \beta_i)^T \le T\beta_i$; so
# $\|d_{\pi_i} - d_{\hat\pi_i}\|_1 \le 2\min(1, T\beta_i)$ and
# $\ell_i$ differs from $\hat\pi_i$'s loss on its *own* distribution by at most $2\ell_{\max}\min(1, T\beta_i)$.
# The best iterate is at least as good as the average of the iterates, and the average of
# $\ell_i(\hat\pi_i)$ is $\varepsilon_N + \gamma_N$ by definition. (The exercise derives the
# distance bound exactly.) With $\beta_i = 0$ after round 1 the last term is $2\ell_{\max}/N$. The
# candidates are the policies that drove, $\hat\pi_1, \dots, \hat\pi_N$; in practice one also keeps
# $\hat\pi_{N+1}$, trained on all the data, and picks among the trained ones, as we do below.
#
# From the loss to the task. If taking any action once and then following the expert costs at most
# $u$ more than following the expert throughout (in every state the learner reaches), then
# $J(\hat\pi) \le J(\pi^*) + u\,T\,\tilde\varepsilon$ for the $\hat\pi$ above with
# $\tilde\varepsilon$ its right-hand side (Ross et al., Theorem 2.2 and Section 3): **linear in $T$
# when $u = O(1)$**, i.e. when mistakes are recoverable.
#
# **What the decks say beyond this, and why it is too much.**
#
# - *"Behavior cloning: $O(T^2\epsilon)$ regret, DAGGER: no regret (in suitable conditions).
#   Regret = loss of current policy - loss of perfect policy"* (EC500). The regret that vanishes
#   is against the best policy **in the class** on the learner's distributions, $\varepsilon_N$, not
#   against a perfect policy; and it vanishes only for a no-regret online learner. A network
#   trained by SGD on the aggregate is not covered by the proof. When no policy in the class fits
#   the expert on the states the learners visit, $\varepsilon_N$ stays large and "no regret"
#   promises nothing about success.
# - *"DAgger reduces the error bound from $O(\epsilon T^2)$ to $O(\epsilon T)$"* (the overview deck)
#   and *"with DAgger, $p_{\text{train}}(s) \to p_\theta(s)$ ... $E[\sum_t c] \le \epsilon T$"*
#   (CS 294-112). Two different $\varepsilon$: BC's is measured on the expert's distribution,
#   DAgger's ($\varepsilon_N$) on the learners'. The number of mistakes is linear in $T$ by
#   definition once the error is measured on the learner's own states; the task cost is
#   $uT\tilde\varepsilon$ and is linear only when $u$ is small. Section 3.3 shows a task where DAgger
#   makes $\varepsilon T$ mistakes and still pays $\varepsilon T^2$. And the aggregate is the mixture
#   $\frac1N\sum_i d_{\pi_i}$, not $d_{\hat\pi_N}$: the proof never needs it to converge to anything.
# - *"Data aggregation ... ensure convergence"* (Principles of Robot Autonomy II). The theorem is
#   about the best iterate (or a uniformly random one), not about the iterates converging: nothing
#   in it stops the last iterate from being worse than an earlier one, which is why DAgger returns
#   the best on validation. What aggregation does ensure, and naive alternation does not, is
#   sections 4 and 8.
#
# ## 3. Tabular, exactly: the tightrope
#
# Unit 03's tightrope (`M.tightrope`): on the rope the expert's action keeps the walker there, any
# other action makes it fall; fallen, it stays fallen (or, with a net, is put back with
# probability $r$). A learner here is a classifier with error $\varepsilon$ *on the states it was
# trained on*, and arbitrary elsewhere: we take the worst case, wrong with probability 1 on a
# state with no training data. (This is the abstraction the reduction analyses use: supervised
# learning controls the error on the training distribution and nothing else.) Costs are computed
# exactly as in unit 03: $p_{t+1} = p_t K_\pi$ with $K_\pi[s, s'] = \sum_a \pi(a \mid s) P(s' \mid s, a)$.

# %%
def kernel(mdp, pi):
    """K[s, s'] = sum_a pi(a | s) P(s' | s, a) for a stationary policy pi (S, A)."""
    return np.einsum("sa,sap->sp", pi, mdp.P)


def marginals(mdp, pi, T):
    """p_t(s | pi) for t = 0 .. T, shape (T+1, S)."""
    K = kernel(mdp, pi)
    p = np.empty((T + 1, mdp.n_states))
    p[0] = mdp.p0
    for t in range(T):
        p[t + 1] = p[t] @ K
    return p


def step_costs(mdp, pi, cost, T):
    """E[c(s_t, a_t)] for t = 0 .. T-1 under the stationary pi, shape (T,); cost (S, A)."""
    return marginals(mdp, pi, T - 1) @ (pi * cost).sum(axis=1)


def shaky_learner(eps, trained_on):
    """The tightrope learner (S, A) = (2, 2): errs w.p. eps on states it was trained on, always elsewhere."""
    error = np.where(trained_on, eps, 1.0)
    return np.stack([1.0 - error, error], axis=1)


def tabular_dagger(mdp, eps, betas, T):
    """DAgger with infinitely many episodes per round: round i adds the expected visits of pi_i."""
    visits = np.zeros(mdp.n_states)
    learner = shaky_learner(eps, visits > 0)  # pi_hat_1: trained on nothing
    learners = [learner]
    for beta in betas:
        mixture = beta * EXPERT + (1 - beta) * learner  # the per-step coin, as one stationary policy
        visits = visits + marginals(mdp, mixture, T - 1).sum(axis=0)
        learner = shaky_learner(eps, visits > 0)
        learners.append(learner)
    return learners


EXPERT = M.expert_policy(M.tightrope(1))[0]  # (2, 2): action 0 in both states
COST = M.imitation_cost(EXPERT)  # 1 for action 1
T_MAX = 10_000
HORIZONS = np.unique(np.logspace(0, 4, 41).astype(int))
EPS = [1e-2, 1e-3, 1e-4]
rope, net = M.tightrope(T_MAX), M.tightrope(T_MAX, recovery=0.5)
BC_LEARNER = lambda eps: shaky_learner(eps, np.array([True, False]))  # trained on the expert's states: the rope
for eps in EPS:
    learners = tabular_dagger(M.tightrope(100), eps, betas=(1.0, 0.0, 0.0, 0.0), T=100)
    print(f"eps = {eps:g}: error on the fallen state of pi_hat_1 .. pi_hat_5:",
          [f"{p[M.FALLEN, 1]:g}" for p in learners])
    assert np.array_equal(learners[1], BC_LEARNER(eps))  # pi_hat_2, after round 1 (beta = 1): BC
    assert np.array_equal(learners[2], shaky_learner(eps, np.array([True, True])))  # pi_hat_3: the fall labelled

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 2.6), constrained_layout=True)
draw_tightrope(axes[0], title="BC's learner: never trained on the fallen state")
draw_tightrope(axes[1], off_error=r"$\varepsilon$", title="DAgger's learner from round 3 on: trained on it")
plt.show()


# %% [markdown]
# Round 1 ($\beta_1 = 1$) is the expert's: the walker never falls, so $\hat\pi_2$ is exactly BC.
# Round 2 runs $\hat\pi_2$, which falls with positive probability, so the fallen state enters the
# data and $\hat\pi_3$ errs with probability $\varepsilon$ there too. Its expected number of
# mistakes is then exactly $\varepsilon T$ (a learner with the same error everywhere, unit 03),
# against BC's $\approx \varepsilon T^2/2$. The slopes on log-log axes, fitted as in unit 03:

# %%
def slope(T, J, mask):
    return np.polyfit(np.log(T[mask]), np.log(J[mask]), 1)[0]


J_bc, J_dagger, slopes = {}, {}, {}
for eps in EPS:
    dagger_learner = tabular_dagger(M.tightrope(100), eps, (1.0, 0.0, 0.0, 0.0), 100)[-1]
    J_bc[eps] = np.cumsum(step_costs(rope, BC_LEARNER(eps), COST, T_MAX))[HORIZONS - 1]
    J_dagger[eps] = np.cumsum(step_costs(rope, dagger_learner, COST, T_MAX))[HORIZONS - 1]
    quadratic = (HORIZONS >= 10) & (eps * HORIZONS <= 0.1)
    if quadratic.sum() >= 5:
        slopes["BC", eps] = slope(HORIZONS, J_bc[eps], quadratic)
    slopes["DAgger", eps] = slope(HORIZONS, J_dagger[eps], HORIZONS >= 10)
    assert np.allclose(J_dagger[eps], eps * HORIZONS, rtol=1e-9)
for (name, eps), value in slopes.items():
    print(f"slope of the expected number of mistakes, {name:6s} eps = {eps:g}: {value:.3f}")
    assert abs(value - (2.0 if name == "BC" else 1.0)) < 0.06
assert sum(k[0] == "BC" for k in slopes) >= 2


# %% [markdown]
# ### 3.2 With finitely many episodes, DAgger fixes only what it sees
#
# Real rounds have $m$ episodes, not infinitely many, and the fallen state enters the data only if
# one of them falls. Under $\pi_i$ an episode slips with probability $(1 - \beta_i)\varepsilon$
# per step, and the fallen state is labelled if it slips at one of its first $T - 1$ steps (it is
# then fallen at a step where it still acts). So with $\beta = (1, 0, 0, 0)$ the fallen state is
# still unlabelled after the 4 rounds with probability $q = (1 - \varepsilon)^{3 m (T-1)}$, and the
# final learner's expected number of mistakes (over the draw of the data) is
#
# $$\mathbb{E}[J] = q\, J_{\text{BC}} + (1 - q)\, \varepsilon T .$$
#
# While $3 m \varepsilon T \ll 1$ DAgger almost never sees a fall and is BC; once
# $3 m \varepsilon T \gg 1$ it almost always does. Rare failures need many episodes to be found,
# which is the finite-sample term of Ross et al.'s bound. A Monte Carlo run of the actual loop
# (sample the episodes, retrain, score the final learner exactly) checks the formula within 3
# standard errors.

# %%
def dagger_expected_cost(eps, m, T_values, J_of_bc, betas=(1.0, 0.0, 0.0, 0.0)):
    # an episode labels the fallen state iff it slips at one of its first T - 1 steps (after a slip at the
    # last step the episode ends before the fallen state is labelled)
    unlabelled = np.prod([(1 - (1 - b) * eps) ** (m * (T_values - 1)) for b in betas[1:]], axis=0)
    return unlabelled * J_of_bc + (1 - unlabelled) * eps * T_values


def monte_carlo_dagger(eps, m, T, n_runs, rng, betas=(1.0, 0.0, 0.0, 0.0)):
    """Run the loop n_runs times with m sampled episodes per round; the exact J of each final learner."""
    mdp = M.tightrope(T)
    trained_on = np.zeros((n_runs, 2), bool)
    for beta in betas:
        for labelled in (False, True):  # the runs whose learner has / has not seen the fallen state
            runs = np.flatnonzero(trained_on[:, M.FALLEN] == labelled)
            if len(runs) == 0:
                continue
            learner = shaky_learner(eps, [True, labelled]) if trained_on.any() else shaky_learner(eps, [False, False])
            states, _ = M.sample_trajectories(mdp, beta * EXPERT + (1 - beta) * learner, m * len(runs), rng)
            seen = states[:, :-1].reshape(len(runs), m, T)
            for s in (M.ROPE, M.FALLEN):
                trained_on[runs, s] |= (seen == s).any(axis=(1, 2))
    J = {False: step_costs(mdp, BC_LEARNER(eps), COST, T).sum(), True: eps * T}
    return np.array([J[bool(f)] for f in trained_on[:, M.FALLEN]])


eps, LONG = 1e-4, np.unique(np.logspace(0, 5, 51).astype(int))  # horizons up to 100 000 steps
J_rope = np.cumsum(step_costs(M.tightrope(LONG[-1]), BC_LEARNER(eps), COST, LONG[-1]))[LONG - 1]
expected = {m: dagger_expected_cost(eps, m, LONG, J_rope) for m in (1, 10, 100)}
for m, J in expected.items():
    n_seen = 3 * m * eps * LONG
    like_bc, like_dagger = n_seen <= 0.05, n_seen >= 20
    print(f"m = {m:3d} episodes per round: E[J] / J_BC >= {np.min(J[like_bc] / J_rope[like_bc]):.3f} where "
          f"3 m eps T <= 0.05; E[J] / (eps T) <= {np.max(J[like_dagger] / (eps * LONG[like_dagger])):.3f} "
          f"where 3 m eps T >= 20")
    assert like_bc.sum() >= 1 and like_dagger.sum() >= 1
    assert np.all(J[like_bc] >= 0.94 * J_rope[like_bc]) and np.all(J[like_dagger] <= 1.01 * eps * LONG[like_dagger])
rng = np.random.default_rng(1)
mc_eps = 0.01  # a larger error, so that short episodes fall often enough for a cheap check
for m, T in ((1, 30), (3, 10)):
    sample = monte_carlo_dagger(mc_eps, m, T, 4000, rng)
    exact = dagger_expected_cost(mc_eps, m, np.array(T), step_costs(M.tightrope(T), BC_LEARNER(mc_eps), COST, T).sum())
    se = sample.std(ddof=1) / np.sqrt(len(sample))
    print(f"eps = {mc_eps}, m = {m}, T = {T}: exact E[J] = {float(exact):.4f}, Monte Carlo over 4000 runs of the loop "
          f"{sample.mean():.4f} +- {se:.4f}")
    assert abs(sample.mean() - exact) <= 3 * se

# %%
fig, ax = plt.subplots(figsize=(7, 4.3), constrained_layout=True)
for e, color in zip(EPS, (OKABE_ITO["blue"], OKABE_ITO["vermillion"], OKABE_ITO["green"])):
    ax.plot(HORIZONS, J_bc[e], "-", color=color, label=f"BC, $\\varepsilon$ = {e:g}")
    ax.plot(HORIZONS, J_dagger[e], "--", color=color, label=f"DAgger (exact rounds), $\\varepsilon$ = {e:g}")
for m, ls in ((1, ":"), (100, "-.")):
    ax.plot(LONG, expected[m], ls, color="k", lw=1.2,
            label=f"DAgger, {m} episode(s) per round, $\\varepsilon$ = {eps:g}")
ax.set(xscale="log", yscale="log", ylim=(1e-5, 2e4), xlabel="horizon T (steps)",
       ylabel="expected number of mistakes J", title="the tightrope: BC against DAgger (4 rounds, beta = 1, 0, 0, 0)")
ax.legend(fontsize="small", ncol=2, loc="upper left")
plt.show()

# %% [markdown]
# ### 3.3 Mistakes against consequences: recoverability
#
# Count instead the steps spent **fallen**, a task cost $c(s) = \mathbb{1}[s = \text{fallen}]$.
# On the tightrope a fall is absorbing whatever the walker does, so DAgger's better action in the
# fallen state changes nothing: both learners slip on the rope with the same $\varepsilon$, and
# their task costs are *identical*, growing like $\varepsilon T^2/2$. Here $u = T$: one slip costs
# all remaining steps even if the expert takes over. With the net ($r = 0.5$, so $u \approx 1/r$)
# both are linear in $T$. DAgger reduces the mistakes; it cannot undo what the dynamics make of them.

# %%
FALLEN_COST = np.array([[0.0, 0.0], [1.0, 1.0]])  # c(s, a) = 1 while fallen
for e in (1e-3, 1e-4):
    dagger_learner = shaky_learner(e, np.array([True, True]))
    for name, mdp in (("tightrope", rope), ("net", net)):
        J_b = np.cumsum(step_costs(mdp, BC_LEARNER(e), FALLEN_COST, T_MAX))[HORIZONS - 1]
        J_d = np.cumsum(step_costs(mdp, dagger_learner, FALLEN_COST, T_MAX))[HORIZONS - 1]
        mask = (HORIZONS >= 10) & (e * HORIZONS <= 0.1) if name == "tightrope" else HORIZONS >= 100
        s = slope(HORIZONS[1:], J_d[1:], mask[1:])
        print(f"steps fallen, {name:9s} eps = {e:g}: BC and DAgger equal: {np.allclose(J_b, J_d, rtol=1e-12)}; "
              f"slope {s:.3f}")
        assert np.allclose(J_b, J_d, rtol=1e-12) and abs(s - (2.0 if name == "tightrope" else 1.0)) < 0.1

# %% [markdown]
# ## 4. Why aggregate: naive alternation need not converge
#
# The decks' "naive attempt" (Principles of Robot Autonomy II): fix the state distribution, fit
# the policy (BC on it); fix the policy, re-estimate the distribution by rolling it out; repeat.
# That is DAgger **without aggregation**: train $\hat\pi_{i+1}$ on round $i$'s data only. An
# exact example where it never settles:
#
# - a fork: from the start $M$ the action *left* leads to $L$, *right* to $R$; $L$ and $R$ are
#   absorbing (whatever the action);
# - the expert takes *left* at $M$ and then says *right* in $L$ and *left* in $R$ (think of the
#   labels as "steer back to the middle");
# - the learner is **state-blind** (its sensor cannot tell the branches apart): its policy is
#   one probability $q$ of *left*, everywhere. Fitting it by maximum likelihood on data with
#   labels gives $q$ = the fraction of *left* labels.
#
# A learner with $q$ goes to $R$ with probability $1 - q$ and collects *left* labels there for the
# remaining $T - 1$ steps, so naive alternation maps $q \mapsto f(q) = (1 + (T-1)(1-q))/T$: a
# slope of $-(T-1)/T$. The iterates swing from one side to the other and close in on the fixed
# point $q^\star = T/(2T-1)$ only by a factor $(T-1)/T$ per round: at $T = 200$, still 95% of the
# way off after 10 rounds. With a deterministic classifier (majority label) it is worse: the
# learner alternates between "always left" and "always right" forever. Aggregation pools the
# rounds' data; here it lands on $q^\star$ after one learner round and stays, with the fewest
# mistakes any state-blind policy can make.

# %%
FORK_T = 200
fork_P = np.zeros((3, 2, 3))  # states M = 0, L = 1, R = 2; actions left = 0, right = 1
fork_P[0, 0, 1] = fork_P[0, 1, 2] = 1.0
fork_P[1, :, 1] = fork_P[2, :, 2] = 1.0
fork = M.TabularMDP(P=fork_P, p0=np.array([1.0, 0.0, 0.0]), horizon=FORK_T)
fork_expert = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]])  # left at M, right in L, left in R
fork_cost = M.imitation_cost(fork_expert)


def blind(q):
    """The state-blind policy: left with probability q in every state, (3, 2)."""
    return np.tile([q, 1.0 - q], (3, 1))


def label_counts(pi):
    """Expected number of 'left' labels and of all labels in one episode of pi (the expert labels every state)."""
    visits = marginals(fork, pi, FORK_T - 1).sum(axis=0)  # (3,), sums to T
    return visits @ fork_expert[:, 0], visits.sum()


def fork_cost_of(q):
    return step_costs(fork, blind(q), fork_cost, FORK_T).sum()


ROUNDS = 12
alternation, aggregation, majority = [], [], []
q_alt = q_agg = label_counts(fork_expert)[0] / FORK_T  # round 1: the expert's data (BC)
left_total, all_total = label_counts(fork_expert)
q_maj = float(left_total / all_total > 0.5)
for i in range(ROUNDS):
    alternation.append(q_alt)
    aggregation.append(q_agg)
    majority.append(q_maj)
    left, n = label_counts(blind(q_alt))
    q_alt = left / n  # the last round's data only
    left, n = label_counts(blind(q_agg))
    left_total, all_total = left_total + left, all_total + n
    q_agg = left_total / all_total  # the aggregate
    left, n = label_counts(blind(q_maj))
    q_maj = float(left / n > 0.5)
alternation, aggregation = np.array(alternation), np.array(aggregation)
q_star = FORK_T / (2 * FORK_T - 1)
gap = np.abs(alternation - q_star)
print("q of naive alternation:", alternation.round(3))
print("q of DAgger (aggregate):", aggregation.round(3))
print("majority-vote alternation:", majority)
best_blind = min(fork_cost_of(q) for q in np.linspace(0, 1, 1001))
print(f"fixed point q* = {q_star:.4f}; alternation's distance from it after 10 rounds: {gap[10] / gap[0]:.3f} of the "
      f"first; mistakes per episode: alternation's last iterate {fork_cost_of(alternation[-1]):.1f}, DAgger's "
      f"{fork_cost_of(aggregation[-1]):.1f}, the best state-blind policy {best_blind:.1f} (of T = {FORK_T})")
assert np.allclose(gap[1:] / gap[:-1], (FORK_T - 1) / FORK_T, rtol=1e-9)  # the contraction factor, exactly
assert np.all(np.diff(np.sign(alternation - q_star)) != 0)  # it swings across q* every round
assert majority == [0.0, 1.0] * (ROUNDS // 2)  # the deterministic learner: a 2-cycle
assert gap[10] / gap[0] > 0.9 and abs(aggregation[-1] - q_star) < 0.1 * gap[-1]  # aggregation: ten times closer
assert fork_cost_of(aggregation[-1]) < 0.8 * fork_cost_of(alternation[-1])
assert fork_cost_of(aggregation[-1]) <= best_blind + 0.1

# %%
fig, ax = plt.subplots(figsize=(6.5, 3.4), constrained_layout=True)
rounds = np.arange(1, ROUNDS + 1)
ax.plot(rounds, alternation, "o-", color=OKABE_ITO["vermillion"], label="naive alternation (last round's data)")
ax.plot(rounds, aggregation, "s-", color=OKABE_ITO["blue"], label="DAgger (all rounds' data)")
ax.plot(rounds, majority, "x:", color=OKABE_ITO["grey"], label="alternation, majority-vote learner")
ax.axhline(q_star, color="k", ls="--", lw=0.8, label="fixed point $q^\\star$")
ax.set(xlabel="round i (training data of rounds 1..i, or of round i alone)", ylabel="learner's q = P(left)",
       title=f"the fork, T = {FORK_T}: a state-blind learner")
ax.legend(fontsize="small")
plt.show()

# %% [markdown]
# ## 5. On the carts: the two tasks and how methods are compared
#
# `il_course.tasks` holds both tasks' settings: the label budget every method gets, how
# demonstrations and learner episodes are cut, the learner and its training, and the test and
# validation episodes. For each of 5 **training seeds** (other demonstrations, other learner
# episodes, other initial weights) we train every method, and we evaluate each trained policy on
# the same held-out test episodes. The ring uses a tanh MLP as in unit 03; the noisy cart-pole uses a
# **linear** policy fitted by least squares, the class of unit 02's diagnosis: the expert is linear
# in the state, the expert's own gain applied to the *noisy* observation balances the pole
# (checked below), so a good policy exists in the class and a failure is the data's fault.

# %%
print(RING.describe(), "\n")
print(POLE.describe())
EXPERT_POLE = expert_for(POLE.env_id)
K = RING.n_train_seeds


def demos_of(task, expert, k, n_labels):
    """Training seed k's first n_labels / demo_steps expert demonstrations (the expert drives and labels)."""
    return rollout(task.env_id, expert, n_labels // task.demo_steps, seed=task.demo_seed(k), expert=expert,
                   max_steps=task.demo_steps, env_kwargs=dict(task.env_kwargs))


def collect(task, expert, joint_policy, quota, round_index, beta, n_each):
    """Exactly `quota` expert labels per training seed from learner episodes (at most task.learner_steps
    steps each), all seeds side by side; episodes are taken in seed order and the last one is cut."""
    data = [[] for _ in range(K)]
    got = np.zeros(K, int)
    batch = 0
    while got.min() < quota:
        trajs = rollout(task.env_id, joint_policy, K * n_each, seed=task.learner_seed(round_index) + batch * K * n_each,
                        expert=expert, beta=beta, max_steps=task.learner_steps, num_envs=K * n_each,
                        env_kwargs=dict(task.env_kwargs))
        for k in range(K):
            for traj in trajs[k * n_each : (k + 1) * n_each]:
                take = min(len(traj), quota - got[k])
                if take > 0:
                    data[k].append((traj.obs[:take], traj.label[:take], traj.state[:take], traj.act[:take]))
                    got[k] += take
        batch += 1
    return [tuple(np.concatenate(parts) for parts in zip(*d)) for d in data]  # per seed: obs, label, state, act


def drivers(learners):
    """The K training seeds' policies: a list as is; an EnsembleMLP as its members, each a torch-free copy
    (`numpy_member`: the same function without torch's per-call overhead, which dominates long rollouts)."""
    return [numpy_member(learners, k) for k in range(K)] if isinstance(learners, EnsembleMLP) else learners


def success_rates(task, policy, n, seed, **kw):
    """Success at each horizon of task.horizons over n episodes from env seed `seed`."""
    trajs = rollout(task.env_id, policy, n, seed=seed, max_steps=task.horizon, env_kwargs=dict(task.env_kwargs), **kw)
    return success_at_horizons(trajs, task.horizons)


def validate(task, learners):
    """Success at the evaluation horizon of each seed's learner on task.n_val validation episodes, (K,);
    seed k's learners of every round meet the same episodes (env seeds task.val_seed + k n_val ...)."""
    n = task.n_val
    trajs = rollout(task.env_id, side_by_side(drivers(learners), n), K * n, seed=task.val_seed, max_steps=task.horizon,
                    num_envs=K * n, env_kwargs=dict(task.env_kwargs))
    return np.array([success_at_horizons(trajs[k * n : (k + 1) * n], [task.horizon])[0] for k in range(K)])


def best_on_validation(val):
    """Per seed, the round with the highest validation success in val (rounds, K); ties go to the later
    round (trained on more data)."""
    return len(val) - 1 - np.argmax(val[::-1], axis=0)


# %% [markdown]
# The DAgger loop, for all 5 training seeds at once (their learners drive side by side in one
# batched rollout). `fit(datasets, previous)` trains the learners on each seed's data set and
# `pick(learners, k)` is seed $k$'s policy; round $i$ uses $\beta_i$ and collects its quota of
# labels. `aggregate=False` is naive alternation.

# %%
def run_dagger(task, expert, fit, betas, round_labels, first=None, aggregate=True):
    """Returns the learners after each round (iterates[i] = pi_hat_{i+2}, trained on rounds 1..i+1) and
    the data of each round (data[i][k] = seed k's (obs, label, state, act) of round i+1)."""
    learners, data, iterates = first, [], []
    print(f"DAgger, {len(betas)} rounds:", end="", flush=True)  # (a progress line: each round takes a while)
    for i, (beta, quota) in enumerate(zip(betas, round_labels)):
        if beta == 1.0:  # pi_i is the expert: expert demonstrations, from the same seeds BC's come from
            new = []
            for k in range(K):
                trajs = demos_of(task, expert, k, quota)
                new.append(tuple(np.concatenate([getattr(t, f)[: len(t)] for t in trajs])
                                 for f in ("obs", "label", "state", "act")))
        else:
            n_each = 2 * -(-quota // task.learner_steps)  # enough episodes unless most end early
            new = collect(task, expert, side_by_side(drivers(learners), n_each), quota, i, beta, n_each)
        data.append(new)
        rounds = data if aggregate else data[-1:]
        train_sets = [tuple(np.concatenate([r[k][j] for r in rounds]) for j in range(2)) for k in range(K)]
        learners = fit(train_sets, learners if aggregate else None)
        iterates.append(learners)
        print(f" {i + 1}", end="", flush=True)
    print(" done")
    return iterates, data


def n_labels(data, k=0):
    """Expert labels seed k used in the first len(data) rounds."""
    return sum(len(d[k][1]) for d in data)


# %% [markdown]
# ## 6. Covariate shift: the ring road
#
# BC gets 20 demonstrations of 400 steps (8000 labels); DAgger gets 4 demonstrations (round 1,
# $\beta_1 = 1$) and then four rounds of 1600 labels from its own learner's episodes ($\beta = 0$):
# 8000 labels too. The learner is a 2 x 32 tanh MLP (unit 03 used 2 x 64; the smaller one keeps
# this notebook fast and fails the same way) with the mean squared error, 1000 Adam steps; the 5
# training seeds are trained side by side as one batched network (`il_course.ensemble`: member
# $k$ starts from exactly the weights of `mlp(..., seed=k)` and trains as it would alone, up to
# rounding). After each DAgger round the networks continue from their weights for 300 more Adam
# steps on the aggregate (the input scaling stays that of the demonstrations, which already cover
# the whole ring). Validation: 10 episodes per seed at the longest horizon.

# %%
def fit_ring(datasets, previous=None):
    obs, act = stack_members(datasets)  # (N, K, 4), (N, K, 2): every seed has exactly N labels
    if previous is None:
        scaling = [input_scaling(d[0]) for d in datasets]
        model = ensemble_mlp(4, 2, seeds=range(K), hidden=RING.hidden, in_shift=np.stack([s for s, _ in scaling]),
                             in_scale=np.stack([s for _, s in scaling]))
        steps = RING.train_steps
    else:
        model, steps = copy.deepcopy(previous), RING.retrain_steps
    fit(model, (obs, act), steps=steps, batch_size=RING.batch_size, lr=RING.lr, progress=False)
    return model


bc_ring = fit_ring([flatten(demos_of(RING, EXPERT_RING, k, RING.label_budget)) for k in range(K)])
ring_iterates, ring_data = run_dagger(RING, EXPERT_RING, fit_ring, RING.dagger_betas, RING.dagger_round_labels)
ring_labels = [n_labels(ring_data[: i + 1]) for i in range(len(ring_data))]
print("DAgger's labels after each round:", ring_labels, "(the same for every seed:",
      all(n_labels(ring_data, k) == RING.label_budget for k in range(K)), ")")
assert ring_labels[-1] == RING.label_budget and all(n_labels(ring_data, k) == RING.label_budget for k in range(K))
ring_val = np.array([validate(RING, model) for model in ring_iterates])  # (rounds, K)
best_round = best_on_validation(ring_val)
print("validation success at h = 1600 per round (rows) and seed (columns):\n", (100 * ring_val).round(0))
print("chosen round per seed:", best_round + 1)

# %% [markdown]
# Test: `RING.n_eval` = 100 held-out episodes per seed and method (the same episodes for every
# policy), success at every horizon, as in unit 03.

# %%
ring_bc_success = np.array([success_rates(RING, numpy_member(bc_ring, k), RING.n_eval, RING.eval_seed)
                            for k in range(K)])
ring_dagger_success = np.array([success_rates(RING, numpy_member(ring_iterates[best_round[k]], k),
                                              RING.n_eval, RING.eval_seed) for k in range(K)])
ring_expert_success = success_rates(RING, EXPERT_RING, 20, RING.eval_seed)  # unit 03: the expert never fails
print(f"{'':14s} success at h = " + " ".join(f"{h:>6d}" for h in RING.horizons))
for name, rows in (("BC", ring_bc_success), ("DAgger", ring_dagger_success)):
    for k in range(K):
        print(f"{name:7s} seed {k}     " + " ".join(f"{100 * s:6.1f}" for s in rows[k]))
    print(f"{name:7s} mean       " + " ".join(f"{100 * s:6.1f}" for s in rows.mean(0)))
print("expert (20 ep.)    " + " ".join(f"{100 * s:6.1f}" for s in ring_expert_success))
assert ring_bc_success[:, -1].mean() < 0.5  # BC falls below 50% at the longest horizon ...
assert np.all(ring_dagger_success[:, -1] >= 0.9)  # ... where DAgger stays >= 90%, on every seed


# %% [markdown]
# What the networks learned, on two kinds of states labelled by the expert: held-out expert
# demonstrations (the error BC minimises) and the states each policy visits itself (the error
# that matters when it drives, DAgger's $\varepsilon_N$).

# %%
def squared_error(policy, obs, label):
    return float(np.mean((policy(obs) - label) ** 2))


held_obs, held_act = flatten(rollout(RING.env_id, EXPERT_RING, 20, seed=HELD_OUT_SEED, expert=EXPERT_RING,
                                    max_steps=RING.demo_steps))
chosen = [numpy_member(ring_iterates[best_round[k]], k) for k in range(K)]
ring_errors = {}
for name, policies in (("BC", [numpy_member(bc_ring, k) for k in range(K)]), ("DAgger", chosen)):
    n = 10  # episodes of 400 steps per seed (BC's cars are off the expert's band by then), labelled as they drive
    own = rollout(RING.env_id, side_by_side(policies, n), K * n, seed=RING.eval_seed, expert=EXPERT_RING,
                  max_steps=400, num_envs=K * n)
    on_expert = [squared_error(policies[k], held_obs, held_act) for k in range(K)]
    on_own = [squared_error(policies[k], *flatten(own[k * n : (k + 1) * n])) for k in range(K)]
    ring_errors[name] = np.array(on_expert), np.array(on_own)
    print(f"{name:6s} squared error on expert states {np.round(on_expert, 5)}, on its own states {np.round(on_own, 5)}")
own_ratio = ring_errors["DAgger"][1] / ring_errors["BC"][1]
expert_ratio = ring_errors["DAgger"][0] / ring_errors["BC"][0]
print(f"DAgger / BC, per seed: on their own states {own_ratio.round(2)}, "
      f"on the expert's states {expert_ratio.round(2)}")
assert own_ratio.mean() < 0.5 and (own_ratio < 1).sum() >= 4  # DAgger errs less where it drives ...
assert expert_ratio.mean() > 1  # ... and more on the expert's states: it spent most of its labels elsewhere


# %% [markdown]
# At 8000 labels BC's cars leave the road more and more often as the horizon grows (unit 03's
# covariate shift), and DAgger's stay on it: it spent four fifths of its labels on the states its
# own learners reached, where BC's data say nothing. Its error on the expert's own states is
# *larger* than BC's (on average over the seeds); on its own states it is smaller. That is
# DAgger's trade: it optimises the loss on the distribution it will be deployed on.

# %% [markdown]
# ## 7. A privileged teacher: the noisy cart-pole
#
# Unit 02's cart-pole: the LQR expert acts on the true state $s$; the learner observes
# $o = s + \xi$, $\xi \sim \mathcal{N}(0, \operatorname{diag}(0.02, 0.05, 0.02, 0.05)^2)$. Least
# squares of the expert's labels on the observations converges to the diluted gain
# $\beta_{LS} = (\Sigma_s + \Sigma_\xi)^{-1}\Sigma_s \beta$ (unit 02), where $\Sigma_s$ is the
# covariance of the states **the data came from**. The expert holds the pole so still that along
# its demonstrations $\Sigma_s$ is about the size of the noise, or smaller. BC: 20 demonstrations
# of 50 steps (1000 labels). DAgger: 8 demonstrations of 50 steps (400 labels), then 3 rounds of
# 200 labels from 50-step episodes of its own learner ($\beta = 0$). Each round refits least
# squares on the aggregate.

# %%
def least_squares(obs, label):
    """LinearPolicy of label ~ obs @ gain + intercept, by least squares."""
    coef = np.linalg.lstsq(np.c_[obs, np.ones(len(obs))], label, rcond=None)[0]
    return LinearPolicy(coef[:-1], coef[-1])


def fit_pole(datasets, previous=None):
    return [least_squares(obs, label) for obs, label in datasets]


NOISE_STD = np.array(POLE.env_kwargs["obs_noise"])
ZERO = [LinearPolicy(np.zeros((4, 1)))] * K  # pi_hat_1 for schedules with beta_1 < 1: "any policy"
expert_gain = -EXPERT_POLE.K[0]  # a* = clip(expert_gain . s)
noisy_expert = success_rates(POLE, LinearPolicy(expert_gain), 50, POLE.eval_seed)[-1]  # a check: 50 episodes
print(f"the expert's gain {expert_gain.round(2)} applied to the noisy observation: {100 * noisy_expert:.1f}% success")
assert noisy_expert >= 0.95

pole_bc_data = [demos_of(POLE, EXPERT_POLE, k, POLE.label_budget) for k in range(K)]
bc_pole = fit_pole([flatten(d) for d in pole_bc_data])
pole_bc_success = np.array([success_rates(POLE, bc_pole[k], POLE.n_eval, POLE.eval_seed)[-1] for k in range(K)])
BETAS = {"beta_1 = 1, then 0": (1.0, 0.0, 0.0, 0.0), "exponential, p = 0.5": (1.0, 0.5, 0.25, 0.125),
         "linear decay": (1.0, 0.75, 0.5, 0.25), "constant 0.5": (0.5, 0.5, 0.5, 0.5)}
EXTRA_ROUNDS = 4  # the main schedule runs 4 more rounds, to compare with naive alternation
pole_runs = {}
for name, betas in BETAS.items():
    extra = EXTRA_ROUNDS if name == "beta_1 = 1, then 0" else 0
    pole_runs[name] = run_dagger(POLE, EXPERT_POLE, fit_pole, betas + (0.0,) * extra,
                                 POLE.dagger_round_labels + (200,) * extra, first=ZERO)
pole_iterates, pole_data = pole_runs["beta_1 = 1, then 0"]
n_rounds = len(POLE.dagger_round_labels)
pole_val = np.array([validate(POLE, learners) for learners in pole_iterates])  # (8 rounds, K)
pole_best = best_on_validation(pole_val[:n_rounds])  # within the 1000-label budget
pole_dagger_success = np.array([success_rates(POLE, pole_iterates[pole_best[k]][k], POLE.n_eval, POLE.eval_seed)[-1]
                                for k in range(K)])
print(f"labels: BC {sum(len(t) for t in pole_bc_data[0])}, DAgger {n_labels(pole_data[:n_rounds])} per seed")
print(f"BC     success over {POLE.n_eval} held-out episodes, per seed: {(100 * pole_bc_success).round(1)}")
print(f"DAgger success over {POLE.n_eval} held-out episodes, per seed: {(100 * pole_dagger_success).round(1)} "
      f"(rounds chosen on validation: {pole_best + 1})")
assert n_labels(pole_data[:n_rounds]) == POLE.label_budget == sum(len(t) for t in pole_bc_data[0])
assert np.all(pole_bc_success <= 0.2) and np.all(pole_dagger_success >= 0.95)

# %% [markdown]
# ### Why DAgger fixes it
#
# Not because it has more labels, nor better ones (the same expert labels every state), but
# because of **where** they are. Round 2 runs the policy fitted to round 1's demonstrations (BC on
# 400 labels), which drops the pole: its states swing far, the true angle varies several times
# more than the noise, and the regression on those observations is no longer diluted. Measured
# per round from the true states of the data (which only we can see): the spread of the true
# angle; the scalar dilution factor
# $\operatorname{Var}(s_\theta) / (\operatorname{Var}(s_\theta) + \sigma_\theta^2)$ of the
# aggregate; and the learner's fitted angle gain against the expert's.

# %%
angle_std = np.array([[d[k][2][:, 2].std() for k in range(K)] for d in pole_data[:n_rounds]])  # (rounds, K)
dilution = []
for i in range(n_rounds):
    theta = np.concatenate([d[k][2][:, 2] for d in pole_data[: i + 1] for k in range(K)])
    dilution.append(theta.var() / (theta.var() + NOISE_STD[2] ** 2))
angle_gain = np.array([[learners[k].gain[2, 0] for k in range(K)] for learners in pole_iterates[:n_rounds]])
bc_angle_gain = np.array([bc_pole[k].gain[2, 0] for k in range(K)])
print(f"observation noise on the angle: {NOISE_STD[2]} rad; the expert's angle gain {expert_gain[2]:.2f}")
for i in range(n_rounds):
    print(f"round {i + 1}: std of the true angle in the round's data {angle_std[i].mean():.4f} rad (seed mean); "
          f"dilution factor of the aggregate {dilution[i]:.2f}; fitted angle gain {angle_gain[i].mean():.2f}")
print(f"BC (20 demonstrations): angle gain {bc_angle_gain.round(2)}")
assert np.all(angle_std[0] < NOISE_STD[2]) and np.all(angle_std[1] > 2 * NOISE_STD[2])
assert dilution[0] < 0.3 and dilution[-1] > 0.6
assert np.all(np.abs(angle_gain[-1]) > 2 * np.abs(bc_angle_gain))

# %% [markdown]
# On the demonstrations the true angle moves *less* than the sensor's noise, so most of what the
# learner sees of the angle is noise and least squares shrinks the gain. The first learner-driven
# round swings the pole several times the noise; the aggregate's dilution factor rises from a
# fraction to most of the way to 1, and the fitted angle gain grows several-fold. It is still
# smaller than the expert's (the later rounds are driven by good learners, whose states are narrow
# again), but large enough: the pole balances.
#
# This is the practice of training a sensor-based **student** from a **privileged teacher**:
# *Learning by Cheating* (Chen et al. 2019, in the EC500 deck) trains a privileged agent on the
# simulator's ground truth (a map of the scene), then a camera agent imitates it, and the
# privileged agent labels the camera agent's **own, on-policy** states: DAgger with a privileged
# expert. In their ablation (the deck's table, CoRL2017 navigation in a test town and weather)
# on-policy data and the privileged agent's dense ("white-box") labels each raise the success
# rate substantially (16-20% without either, 64% and 96% with one of them, 100% with both); our
# cart-pole isolates the on-policy part. What it does not share: their teacher is itself learned,
# and their student sees images, not a noisy state.
#
# ## 8. $\beta$ schedules, and naive alternation, on the cart-pole
#
# The same 1000 labels and rounds, four schedules. A round's data come from the *executed*
# mixture $\pi_i$: with $\beta_i = 0.5$ half the actions are the expert's, the pole stays nearly as
# still as in the demonstrations, and the labels are as diluted as BC's. Ross et al.'s bound
# carries this as its last term, $\frac{2\ell_{\max}}{N}[n_\beta + T\sum_{i > n_\beta}\beta_i]$:
# with $T = 50$ steps per episode and $N = 4$ rounds it is $2\ell_{\max}$, vacuous, for the three
# slow schedules (every $\beta_i > 1/T$), and $\ell_{\max}/2$ for "$\beta_1 = 1$, then 0".

# %%
schedule_val, schedule_spread = {}, {}
for name, (iterates, data) in pole_runs.items():
    schedule_val[name] = pole_val[:n_rounds] if name == "beta_1 = 1, then 0" else \
        np.array([validate(POLE, learners) for learners in iterates[:n_rounds]])  # (rounds, K)
    schedule_spread[name] = np.array([np.mean([d[k][2][:, 2].std() for k in range(K)]) for d in data[1:n_rounds]])
    learner_acted = np.mean([np.mean(np.abs(d[k][3] - np.clip(d[k][1], -1, 1)) > 1e-6) for d in data[1:n_rounds]
                             for k in range(K)])
    print(f"{name:22s} betas {BETAS[name]}: best validation success per seed "
          f"{(100 * schedule_val[name].max(0)).round(0)}; true-angle std in rounds 2-4 "
          f"{schedule_spread[name].round(4)}; steps where the learner acted {100 * learner_acted:.0f}%")
slow = ("exponential, p = 0.5", "linear decay", "constant 0.5")
assert np.all(schedule_val["beta_1 = 1, then 0"][-1] >= 0.9)
for name in slow:  # at most one seed in five ever balances (on validation), and the mean stays low
    best_val = schedule_val[name].max(axis=0)
    assert (best_val >= 0.5).sum() <= 1 and best_val.mean() <= 0.25, (name, best_val)
    assert np.all(schedule_spread[name] < 0.5 * schedule_spread["beta_1 = 1, then 0"][0])

# %% [markdown]
# "$\beta_1 = 1$, then 0" balances on every seed; the linear decay and the constant $\beta = 0.5$
# fail at this budget (at most one seed in five balances, on validation), and their rounds'
# angles stay within the noise: too slowly decaying a $\beta$ spends the labels on states the
# expert, not the learner, brings about. The exponential schedule ($\beta$ = 1, 0.5, 0.25, 0.125)
# fails the same way at this budget (asserted with the two others). (A slow schedule is not wrong
# in itself: with many rounds its average $\beta$ goes to 0 too. It is wrong for a budget of four
# rounds.)
#
# Naive alternation: the same rounds, but each learner trained on its own round's 200 labels only.

# %%
alt_iterates, alt_data = run_dagger(POLE, EXPERT_POLE, fit_pole, (1.0,) + (0.0,) * (n_rounds + EXTRA_ROUNDS - 1),
                                    POLE.dagger_round_labels + (200,) * EXTRA_ROUNDS, first=ZERO, aggregate=False)
for i in range(2):  # rounds 1 and 2 are DAgger's: the same demonstrations, then the same BC learner's episodes
    assert all(np.array_equal(alt_data[i][k][1], pole_data[i][k][1]) for k in range(K))
alt_val = np.r_[pole_val[:1], [validate(POLE, learners) for learners in alt_iterates[1:]]]  # the first is BC
print("validation success per round (columns) and seed (rows):")
print("  DAgger:\n", (100 * pole_val.T).round(0))
print("  naive alternation:\n", (100 * alt_val.T).round(0))
later = slice(3, None)  # from round 4 on
relapses = sum(any(alt_val[j, k] <= 0.1 for j in range(i + 1, len(alt_val))) for k in range(K)
               for i in [int(np.argmax(alt_val[:, k] >= 0.9))] if alt_val[:, k].max() >= 0.9)
print(f"rounds 4-8, mean validation success: DAgger {100 * pole_val[later].mean():.0f}%, alternation "
      f"{100 * alt_val[later].mean():.0f}%; seeds where alternation succeeds and then fails again: {relapses} of {K}")
assert pole_val[later].min() >= 0.9 and alt_val[later].mean() <= 0.5 and relapses >= 1

# %% [markdown]
# With aggregation every iterate from round 4 on balances, on every seed. Without it, the
# iterates mostly fail, and a learner that does balance produces narrow, diluted data: the next
# learner, trained on those alone, drops the pole again. That is the cycle of section 4 on a real
# task, and the reason DAgger keeps every round's data.
#
# ## 9. Success against iterations and labels
#
# Validation success (10 episodes per seed and round) of DAgger's iterates, mean over the 5 seeds
# with their range, against the round and against the number of expert labels; BC's test success
# at the full label budget, and the expert's.

# %%
fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), constrained_layout=True)
panels = ((axes[0], RING, ring_val, ring_labels, ring_bc_success[:, -1], ring_expert_success[-1],
           "ring road, h = 1600"),
          (axes[1], POLE, pole_val[:n_rounds], [n_labels(pole_data[: i + 1]) for i in range(n_rounds)],
           pole_bc_success, noisy_expert, "noisy cart-pole, 500 steps"))
for ax, task, val, labels, bc, expert_rate, title in panels:
    r = np.arange(1, len(val) + 1)
    ax.fill_between(r, 100 * val.min(1), 100 * val.max(1), color=OKABE_ITO["blue"], alpha=0.2, lw=0,
                    label="DAgger, range over 5 seeds")
    ax.plot(r, 100 * val.mean(1), "o-", color=OKABE_ITO["blue"], lw=2, label="DAgger, mean (validation)")
    ax.axhspan(100 * bc.min(), 100 * bc.max(), color=OKABE_ITO["vermillion"], alpha=0.2, lw=0)
    ax.axhline(100 * bc.mean(), color=OKABE_ITO["vermillion"], lw=2,
               label=f"BC at {task.label_budget} labels (test), mean and range")
    ax.axhline(100 * expert_rate, color=OKABE_ITO["green"], ls="--", label="expert (test)")
    ax.set(xlabel="DAgger round i (pi_hat trained on rounds 1..i)", ylabel="success (%)", ylim=(-5, 105),
           title=f"{task.name}: {title}")
    ax.set_xticks(r)
    top = ax.secondary_xaxis("top", functions=(lambda x, lab=labels: np.interp(x, np.arange(1, len(lab) + 1), lab),
                                               lambda y, lab=labels: np.interp(y, lab, np.arange(1, len(lab) + 1))))
    top.set_xticks(labels)
    top.set_xlabel("expert labels")
    ax.legend(fontsize="small", loc="center right")
plt.show()

# %%
fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), constrained_layout=True)
colors = dict(zip(BETAS, (OKABE_ITO["blue"], OKABE_ITO["orange"], OKABE_ITO["vermillion"], OKABE_ITO["purple"])))
for name, val in schedule_val.items():
    r = np.arange(1, len(val) + 1)
    axes[0].plot(r, 100 * val.mean(1), "o-", color=colors[name], label=f"{name} {BETAS[name]}")
    axes[0].fill_between(r, 100 * val.min(1), 100 * val.max(1), color=colors[name], alpha=0.12, lw=0)
axes[0].set(xlabel="round i", ylabel="validation success (%)", ylim=(-5, 105),
            title="beta schedules at 1000 labels (mean, range over 5 seeds)")
axes[0].set_xticks(range(1, n_rounds + 1))
axes[0].legend(fontsize="small")
r = np.arange(1, len(pole_val) + 1)
for val, color, label in ((pole_val, OKABE_ITO["blue"], "DAgger (aggregate)"),
                          (alt_val, OKABE_ITO["vermillion"], "naive alternation (last round only)")):
    axes[1].plot(r, 100 * val.mean(1), "o-", color=color, lw=2, label=f"{label}, mean")
    for k in range(K):
        axes[1].plot(r, 100 * val[:, k], color=color, lw=0.8, alpha=0.4)
axes[1].set(xlabel="round i", ylabel="validation success (%)", ylim=(-5, 105),
            title="aggregation against alternation (thin: each seed)")
axes[1].set_xticks(r)
axes[1].legend(fontsize="small")
plt.show()

# %% [markdown]
# ## What this does not show
#
# - **Not that DAgger always wins at equal labels.** Both tasks were chosen because BC fails on
#   them; where the demonstrations already cover the learner's states (unit 02's CartNav) there
#   is little to fix. And we counted labels, not the cost of letting an imperfect learner drive:
#   on a real robot the failing rounds are crashes (the decks' "execute an unsafe/partially
#   trained policy").
# - **Not the theorem's conditions.** Neither least squares on a changing data set nor a network
#   trained for 300 more steps per round is shown to be no-regret; the guarantee is a bound on
#   the best iterate, and we picked it on validation episodes, not by the bound.
# - **Not robustness to every setting.** On the cart-pole the learner episodes are short (50
#   steps, as the demonstrations): their states include the swing from each random start. We did
#   not study other episode lengths here, nor other label budgets, networks or noise levels; the
#   exercise asks you to design a budget yourself.
# - **Not that a slow $\beta$ schedule is wrong.** It is wrong for four rounds; the theory asks only
#   that the average $\beta$ go to 0.
#
# ## Summary
#
# - DAgger runs the mixture $\pi_i = \beta_i\pi^* + (1 - \beta_i)\hat\pi_i$ (per step), labels every
#   visited state with the expert's action, aggregates, retrains, and returns the best iterate on
#   validation. Compare methods at equal **expert labels**.
# - Ross, Gordon and Bagnell: some iterate has loss at most $\varepsilon_N + \gamma_N + O(\frac{T}{N}\sum\beta_i)$ on
#   its own distribution, $\varepsilon_N$ being the best **in the class** on the learners'
#   distributions; the task cost is $\le uT\tilde\varepsilon$, linear in $T$ under recoverability only.
# - On the tightrope, exactly: DAgger's mistakes grow like $\varepsilon T$ where BC's grow like
#   $\varepsilon T^2$ (slopes 1 and 2), provided its rounds see the rare failures; the steps spent
#   fallen are the same for both, because a fall is not recoverable.
# - Naive alternation can cycle (exactly on the fork, and measured on the cart-pole); aggregation
#   converges.
# - At equal labels over 5 seeds, DAgger fixes BC's covariate shift on the ring (>= 90% at 1600
#   steps on every seed where BC's mean is below 50%) and the privileged teacher's dilution on the
#   noisy cart-pole (>= 95% where BC is <= 20%), because its labels sit on the learner's own,
#   wider states. A $\beta$ that decays too slowly brings the dilution back.
