# %% [markdown]
# # Unit 03: Compounding errors
#
# Behavior cloning (unit 02) fits the expert's actions on the expert's states. Deployed, the
# learner acts on *its own* states: one mistake takes it somewhere the expert rarely went, its
# errors there can be larger, and each further mistake takes it further away. This lecture
# measures what that costs, exactly on small MDPs and by experiment on the pymunk cart.
#
# **Learning goals.** After this unit you can
#
# 1. define the imitation cost, the per-step error $\varepsilon$ that BC controls, and the state
#    distributions $p_t(s \mid \pi)$ and $d_\pi$;
# 2. prove $J(\pi_\theta) - J(\pi^*) \le T^2 \varepsilon$ (Ross and Bagnell 2010), say when it is
#    tight (as $\min(T, \varepsilon T^2)$: the *tightrope*) and why $\varepsilon T$ needs
#    recoverability;
# 3. compute state marginals and expected costs of a policy exactly, and check them by Monte Carlo;
# 4. recognise **covariate shift** on a continuous task (a small held-out error, a drift into
#    states the demonstrations never visited, failures that grow with the horizon) and tell it
#    apart from unit 02's privileged teacher.
#
# Every claim is checked by an `assert` in the cell that measures it; every number quoted is
# printed by the notebook. The whole notebook runs in well under a minute on a laptop CPU.

# %%
import matplotlib.pyplot as plt
import numpy as np
import torch

import il_course  # registers the environments
from il_course import mdp as M
from il_course.envs.cartring import ROAD_HALF_WIDTH, radial_offset
from il_course.experts import expert_for
from il_course.plotting import draw_tightrope, plot_cartring
from il_course.rollout import evaluate, flatten, rollout, success_at_horizons
from il_course.train import as_policy, fit, input_scaling, mlp

torch.set_num_threads(1)  # small networks: one thread is faster, and every number reproducible

# %% [markdown]
# ## The picture
#
# A walker on a tightrope slips with a small probability $\varepsilon$ at every step. It learned
# to walk from an expert who never slipped, so nobody ever showed it what to do once it has
# fallen: there it is wrong at every step. One slip, and every remaining step is a mistake. If
# instead a safety net puts the fallen walker back on the rope (right), a slip costs a few steps
# and the walker is back where its training data came from.

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 2.6), constrained_layout=True)
draw_tightrope(axes[0], title="tightrope: a slip is forever (worst case)")
draw_tightrope(axes[1], recovery="r", title="with a net: back on the rope with probability r")
plt.show()


# %% [markdown]
# Counting mistakes over $T$ steps: on the rope with the net, about $\varepsilon$ per step, so
# the total grows like $\varepsilon T$. Without the net, a slip at step $t$ makes all $T - t$
# remaining steps mistakes, and the expected total grows like $\varepsilon T^2$ while
# $\varepsilon T$ is small. The rest of the lecture makes this precise, computes it exactly, and
# then finds the same effect in a continuous task where nobody planted a tightrope.
#
# ## 1. Definitions
#
# A finite-horizon MDP with initial distribution $p_0$ and dynamics $P(s' \mid s, a)$; a policy
# acts $T$ times, $a_t \sim \pi_t(\cdot \mid s_t)$ for $t = 0, \dots, T-1$ (unit 01's notation).
#
# - **State distributions.** $p_t(s \mid \pi)$ is the probability that $s_t = s$ under $\pi$:
#   $p_0 = p_0$, and $p_{t+1}(s') = \sum_{s, a} p_t(s \mid \pi)\, \pi_t(a \mid s)\, P(s' \mid s, a)$.
#   Their average $d_\pi = \frac1T \sum_{t=0}^{T-1} p_t(\cdot \mid \pi)$ is the distribution of
#   a state drawn from a random step of an episode: the states in a data set of $\pi$'s episodes.
# - **Costs.** A cost $c_t(s, a) \in [0, 1]$; the expected total cost of $\pi$ is
#   $J(\pi) = \sum_{t=0}^{T-1} \mathbb{E}_{s \sim p_t(\cdot \mid \pi),\, a \sim \pi_t(\cdot \mid s)}\, c_t(s, a)$.
#   For imitation with a deterministic expert $\pi^*$ the natural cost is the **imitation cost**
#   $c_t(s, a) = \mathbb{1}[a \ne \pi^*_t(s)]$ (`M.imitation_cost`): $J(\pi)$ is then the expected
#   number of mistakes, and $J(\pi^*) = 0$. Any other task cost in $[0, 1]$ works in the bound below.
# - **The error BC controls.** The learner $\pi_\theta$'s probability of a mistake at step $t$,
#   measured on the **expert's** states,
#   $\varepsilon_t = \mathbb{E}_{s \sim p_t(\cdot \mid \pi^*)}\, \pi_{\theta,t}(a \ne \pi^*_t(s) \mid s)$,
#   and its average
#   $\varepsilon = \frac1T \sum_t \varepsilon_t = \mathbb{E}_{s \sim d_{\pi^*}}\, \pi_\theta(a \ne \pi^*(s) \mid s)$.
#   This is what BC's training loss and a held-out loss on other expert demonstrations estimate.
#
# If the learner's states were drawn from the expert's distribution (as supervised learning
# assumes), the expected number of mistakes would be exactly $\sum_t \varepsilon_t = \varepsilon T$.
# They are drawn from $p_t(\cdot \mid \pi_\theta)$ instead.
#
# ## 2. How the errors compound: the bound
#
# **The decks' argument** (CS 294-112, "Some analysis"). Assume
# $\pi_\theta(a \ne \pi^*(s) \mid s) \le \varepsilon$ for all training states. Then
# $p_\theta(s_t) = (1-\varepsilon)^t p_{\text{train}}(s_t) + (1 - (1-\varepsilon)^t)\, p_{\text{mistake}}(s_t)$,
# so $\sum_s |p_\theta(s_t) - p_{\text{train}}(s_t)| \le 2(1 - (1-\varepsilon)^t) \le 2 \varepsilon t$,
# and
# $\sum_t \mathbb{E}_{p_\theta(s_t)}[c_t] \le \sum_t \mathbb{E}_{p_{\text{train}}(s_t)}[c_t] + c_{\max} \sum_{s} |p_\theta(s_t) - p_{\text{train}}(s_t)|
# \le \sum_t (\varepsilon + 2 \varepsilon t) = O(\varepsilon T^2)$.
#
# **The theorem** (Ross and Bagnell 2010, *Efficient reductions for imitation learning*,
# Theorem 2.1). For costs in $[0, 1]$, a deterministic expert, and $\varepsilon$ the learner's
# average 0-1 error on $d_{\pi^*}$ as defined above:
#
# $$J(\pi_\theta) \;\le\; J(\pi^*) + T^2 \varepsilon .$$
#
# *Proof, with the constants.* Let $N_t$ be the event "no mistake at steps $0, \dots, t-1$".
#
# 1. *Before the first mistake the learner walks the expert's paths.* A path $s_0, \dots, s_t$
#    along which the learner took the expert's action at every step has probability
#    $p_0(s_0) \prod_i \pi_\theta(\pi^*(s_i) \mid s_i) P(s_{i+1} \mid s_i, \pi^*(s_i))$, at most
#    its probability under the expert. So $\Pr_\theta(s_t = s,\, N_t) \le p_t(s \mid \pi^*)$ for
#    every $s$, and the first mistake happens at step $i$ with probability
#    $\sum_s \Pr_\theta(s_i = s, N_i)\, \pi_\theta(a \ne \pi^*(s) \mid s) \le \varepsilon_i$. Hence
#    $\Pr_\theta(\text{not } N_t) \le \sum_{i < t} \varepsilon_i$.
# 2. *State distributions.* Split $p_t(\cdot \mid \pi_\theta)$ into its mistake-free part (at
#    most $p_t(\cdot \mid \pi^*)$, mass $\Pr(N_t)$) and the rest: the two distributions differ by
#    at most twice the rest's mass,
#    $\| p_t(\cdot \mid \pi_\theta) - p_t(\cdot \mid \pi^*) \|_1 \le 2 \Pr_\theta(\text{not } N_t) \le 2 \sum_{i<t} \varepsilon_i$,
#    which is $2\varepsilon t$ when every $\varepsilon_i \le \varepsilon$.
# 3. *Costs.* At step $t$ the learner's cost exceeds the expert's only when a mistake happened at
#    or before $t$ (on $N_{t+1}$ its state-action pair has at most the expert's distribution), so
#    $\mathbb{E}_\theta[c_t] \le \mathbb{E}_{\pi^*}[c_t] + \Pr_\theta(\text{not } N_{t+1})$, and summing,
#
# $$J(\pi_\theta) - J(\pi^*) \;\le\; \sum_{t=0}^{T-1} \sum_{i=0}^{t} \varepsilon_i \;=\; \sum_{i=0}^{T-1} (T - i)\, \varepsilon_i \;\le\; T \sum_i \varepsilon_i = T^2 \varepsilon .$$
#
# With the same error $\varepsilon$ at every step the middle term is
# $\varepsilon T (T+1) / 2$; and since a cost in $[0, 1]$ is paid at most $T$ times,
# $J(\pi_\theta) - J(\pi^*) \le \min(T,\ \varepsilon T(T+1)/2)$.
#
# **Tight, as $\min(T, \varepsilon T^2)$.** The tightrope with the worst-case learner (wrong at
# every step once fallen) meets this: below we compute its cost exactly and find it within a
# factor 2 of $\min(T, \varepsilon T(T+1)/2)$ for every $\varepsilon$ and $T$ we try, and equal
# to $\varepsilon T(T+1)/2$ to first order as $\varepsilon T \to 0$. So no bound of a lower order in
# $T$ (such as $\varepsilon T$) holds for all MDPs. **$\varepsilon T$ needs recoverability**: with
# the net, mistakes stop compounding and the cost grows linearly in $T$. Ross, Gordon and Bagnell
# (2011, Theorem 2.2) make this a condition: if taking any action and following the expert
# afterwards costs at most $u$ more than following the expert throughout (in every state and step
# the learner reaches), a learner with error $\varepsilon$ *on its own state distribution* has
# $J(\pi_\theta) \le J(\pi^*) + u T \varepsilon$. Getting that error down on the learner's own
# distribution is what DAgger does (unit 04).
#
# **Where the decks say more than they prove.**
#
# - *"Assume $\pi_\theta(a \ne \pi^*(s) \mid s) \le \varepsilon$ for all $s \in \mathcal{D}_{\text{train}}$"* (CS 294-112).
#   Supervised learning controls the *average* error on the expert's distribution, not the
#   worst training state, and the theorem needs only the average. With only the average the
#   distance at step $t$ is bounded by $2 \sum_{i<t} \varepsilon_i$, which is not $2 \varepsilon t$
#   when the errors concentrate at some steps.
# - *"$p_\theta(s_t) = (1-\varepsilon)^t p_{\text{train}}(s_t) + (1 - (1-\varepsilon)^t) p_{\text{mistake}}(s_t)$"*
#   is not an identity. The probability of no mistake is at least
#   $1 - \sum_{i<t} \varepsilon_i$ (it is $(1-\varepsilon)^t$ only when the learner errs with
#   probability exactly $\varepsilon$ in every state), and the mistake-free part is at most
#   $p_{\text{train}}$, not proportional to it: the learner keeps more of the mass where it is
#   more accurate. Step 1 above is the correct version.
# - *"$\le \sum_t (\varepsilon + 2\varepsilon t)$"* uses the $L_1$ distance where the total
#   variation distance, half of it, suffices: for $c \in [0, 1]$,
#   $|\mathbb{E}_p c - \mathbb{E}_q c| \le \tfrac12 \|p - q\|_1$. The sum is then
#   $\varepsilon T(T+1)/2$, half of the decks' $\varepsilon T^2$, and the tightrope attains it.
# - *"with DAgger, $p_{\text{train}}(s) \to p_\theta(s)$ ... $\mathbb{E}[\sum_t c] \le \varepsilon T$"*
#   (CS 294-112) and *"DAgger: no regret"* (EC500): $\varepsilon T$ mistakes follow by definition
#   once $\varepsilon$ is measured on the learner's own distribution; for the task's cost, DAgger's
#   guarantee is $u T \varepsilon_N + O(1)$ and needs recoverability ($u$ small). Unit 04.
# - *"Worst case is catastrophic! Cannot recover from new states"* (Principles of Robot
#   Autonomy II) and *"E[total errors] $\lesssim \varepsilon(T + (T-1) + \dots + 1) \propto \varepsilon T^2$"* (EC500):
#   both describe the **worst case**, which the tightrope realises; the sum is
#   $\varepsilon T(T+1)/2$ and is capped at $T$. Where the dynamics bring the learner back (the
#   net), plain BC's cost is linear in $T$. The $O(T^2 \varepsilon)$ is an upper bound, not what
#   BC always suffers.
# - *"Bounded one-step error $\sum_{s'} |p_\theta(s' \mid s) - p^*(s' \mid s)| \le \epsilon$ ... can lead
#   to growing error over time $\le \epsilon t$"* (CS 277) is right, and needs the one-step error only
#   on average over the expert's states: $\|p_{t+1}^\theta - p_{t+1}^*\|_1 \le \|p_t^\theta - p_t^*\|_1 + \mathbb{E}_{s \sim p_t^*} \|p_\theta(\cdot \mid s) - p^*(\cdot \mid s)\|_1$
#   (a stochastic matrix never increases an $L_1$ distance). A policy error $\varepsilon$ gives a
#   one-step error of at most $2\varepsilon$: the same $2 \varepsilon t$ as step 2.
#
# ## 3. Exact state distributions and costs
#
# For a **stationary** policy $\pi$ (an `(S, A)` array), the states form a Markov chain with
# transition matrix $K_\pi[s, s'] = \sum_a \pi(a \mid s) P(s' \mid s, a)$, and
# $p_t = p_0 K_\pi^t$: a row vector times a matrix, $t$ times. The expected cost at step $t$ is
# $\sum_s p_t(s) \sum_a \pi(a \mid s) c(s, a)$. That is all this lecture needs. (The exercise
# does it for time-indexed policies, and derives the tightrope's cost in closed form.)

# %%
def kernel(mdp, pi):
    """K[s, s'] = sum_a pi(a | s) P(s' | s, a) for a stationary policy pi (S, A)."""
    return np.einsum("sa,sap->sp", pi, mdp.P)


def marginals(mdp, pi, T):
    """p_t(s | pi) for t = 0 .. T, shape (T+1, S): p_0 = mdp.p0, p_{t+1} = p_t K."""
    K = kernel(mdp, pi)
    p = np.empty((T + 1, mdp.n_states))
    p[0] = mdp.p0
    for t in range(T):
        p[t + 1] = p[t] @ K
    return p


def step_costs(mdp, pi, cost, T):
    """E[c(s_t, a_t)] for t = 0 .. T-1 under the stationary pi, shape (T,); cost (S, A)."""
    return marginals(mdp, pi, T - 1) @ (pi * cost).sum(axis=1)


# %% [markdown]
# The tightrope is `M.tightrope` (state 0 on the rope, state 1 fallen; action 0 is the
# expert's, action 1 a slip). The expert takes action 0 in both states, so the imitation cost is
# 1 for action 1. The learner slips with probability $\varepsilon$ on the rope, and once fallen
# takes the wrong action with probability `off_error`: 1 in the worst case, or 1/2 if it acts
# uniformly where it has no data (tabular BC's rule for unvisited states, unit 01). The expert
# never falls, so $p_t(\cdot \mid \pi^*)$ sits on the rope and the learner's error on the expert's
# distribution is exactly $\varepsilon$ at every step.

# %%
def slipping_learner(eps, off_error=1.0):
    """The learner on the tightrope, (S, A) = (2, 2): slips w.p. eps on the rope, errs w.p. off_error fallen."""
    return np.array([[1.0 - eps, eps], [1.0 - off_error, off_error]])


EXPERT = M.expert_policy(M.tightrope(1))[0]  # (2, 2): action 0 in both states
COST = M.imitation_cost(EXPERT)  # 1 for action 1
print("expert:\n", EXPERT, "\nimitation cost:\n", COST)

T_MAX = 10_000
HORIZONS = np.unique(np.logspace(0, 4, 41).astype(int))  # T = 1 ... 10 000, log-spaced
EPS = [1e-2, 1e-3, 1e-4]
RECOVERY = 0.5
rope, net = M.tightrope(T_MAX), M.tightrope(T_MAX, recovery=RECOVERY)
assert (marginals(rope, EXPERT, 50)[:, M.ROPE] == 1.0).all()  # the expert never falls

cost_of = {}  # (mdp name, eps) -> J(T) for each T in HORIZONS
LEARNERS = (("tightrope", rope, 1.0), ("net", net, 1.0), ("tightrope, uniform off the rope", rope, 0.5))
for name, mdp, off_error in LEARNERS:
    for eps in EPS:
        cost_of[name, eps] = np.cumsum(step_costs(mdp, slipping_learner(eps, off_error), COST, T_MAX))[HORIZONS - 1]


# %% [markdown]
# ## 4. The tightrope against the net: $\varepsilon T^2$ against $\varepsilon T$
#
# The expected number of mistakes against the horizon, on log-log axes, for three values of
# $\varepsilon$. A slope of 2 is $\varepsilon T^2$ growth, a slope of 1 linear growth. The dotted
# lines are the bound $\varepsilon T(T+1)/2$ and the cap $T$. We fit the slopes where the
# theory says what to expect: for the tightrope while $\varepsilon T \le 0.1$ (and $T \ge 10$),
# for the net over $T \ge 10$. (For the learner that acts uniformly once fallen, half of its
# fallen steps are mistakes, so the linear part $\varepsilon T$ stays visible longer: we fit it
# from $T = 100$.)

# %%
def slope(T, J, mask):
    return np.polyfit(np.log(T[mask]), np.log(J[mask]), 1)[0]


fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
colors = dict(zip(EPS, ["#0072B2", "#D55E00", "#009E73"]))  # Okabe-Ito: blue, vermillion, green
slopes = {}
for eps in EPS:
    quadratic = (HORIZONS >= 10) & (eps * HORIZONS <= 0.1)
    for name, ls in (("tightrope", "-"), ("net", "--")):
        J = cost_of[name, eps]
        mask = quadratic if name.startswith("tightrope") else HORIZONS >= 10
        if mask.sum() >= 5:
            slopes[name, eps] = slope(HORIZONS, J, mask)
        ax.plot(HORIZONS, J, ls, color=colors[eps], label=f"{name}, $\\varepsilon$ = {eps:g}")
    late_quadratic = quadratic & (HORIZONS >= 100)  # its linear part, eps T, fades only for T >> 4
    if late_quadratic.sum() >= 5:
        key = ("tightrope, uniform off the rope", eps)
        slopes[key] = slope(HORIZONS, cost_of[key], late_quadratic)
    ax.plot(HORIZONS, eps * HORIZONS * (HORIZONS + 1) / 2, ":", color=colors[eps], lw=1)
ax.plot(HORIZONS, HORIZONS, ":", color="k", lw=1, label="cap: $J \\leq T$")
ax.plot([], [], ":", color="0.4", lw=1, label="bound $\\varepsilon T(T+1)/2$ (colour of its $\\varepsilon$)")
ax.set(xscale="log", yscale="log", ylim=(1e-5, 2e4), xlabel="horizon T (steps)",
       ylabel="expected number of mistakes J", title=f"exact expected cost: tightrope and net (r = {RECOVERY})")
ax.legend(fontsize="small", ncol=2, loc="upper left")
plt.show()

for key, value in slopes.items():
    print(f"fitted slope, {key[0]:32s} eps = {key[1]:g}: {value:.3f}")
for (name, eps), value in slopes.items():
    assert abs(value - (1.0 if name == "net" else 2.0)) < 0.1, (name, eps, value)
assert len([k for k in slopes if k[0] == "tightrope"]) >= 2 and len([k for k in slopes if k[0] == "net"]) == 3

# %% [markdown]
# On the tightrope the cost grows with slope 2 while $\varepsilon T \ll 1$, for the worst-case
# learner and for one that acts uniformly once fallen; then it bends onto the cap $J \le T$ (for
# $\varepsilon = 0.01$ that happens within the plotted range): every step is a mistake once the
# walker has almost surely fallen. With the net the slope is 1 at every $\varepsilon$: a slip
# costs a few extra mistakes and then the walker is back on the rope, where its error is
# $\varepsilon$ again. Same learner, same $\varepsilon$, same error on the expert's states; what
# differs is what the dynamics do after a mistake.
#
# ## 5. The bound at every step, and the tightrope on it
#
# Now random MDPs: 100 of them, 8 states, 3 actions, 60% of the transition probabilities zero
# (so a mistake can lead where the expert never goes), a random deterministic expert, and a
# learner that errs with a *state-dependent* probability $\varepsilon(s) \in [0, 0.02]$, its
# mistakes spread over the wrong actions at random. We check step 2 of the proof at every $t$,
# $\|p_t(\cdot \mid \pi_\theta) - p_t(\cdot \mid \pi^*)\|_1 \le 2 \sum_{i<t} \varepsilon_i$
# with $\varepsilon_i$ the learner's error on the expert's distribution at step $i$; the decks'
# form $2\varepsilon t$ for a learner with the same error $\varepsilon$ in every state; and the
# cost bound $J \le \sum_t \sum_{i \le t} \varepsilon_i$.

# %%
T_RANDOM, S, A = 60, 8, 3
rng = np.random.default_rng(0)
worst = {"tv": 0.0, "tv_uniform": 0.0, "cost": 0.0}  # the largest (value / bound) seen
exact_linear = []
for _ in range(100):
    mdp = M.random_mdp(S, A, horizon=T_RANDOM, rng=rng, zero_fraction=0.6)
    expert = np.eye(A)[rng.integers(A, size=S)]  # deterministic stationary expert, (S, A)
    cost = M.imitation_cost(expert)
    wrong = rng.dirichlet(np.ones(A), size=S) * cost  # where its mistakes go, (S, A)
    wrong /= wrong.sum(axis=1, keepdims=True)
    p_expert = marginals(mdp, expert, T_RANDOM)
    for kind in ("state-dependent", "uniform"):
        eps_s = rng.uniform(0.0, 0.02, size=S) if kind == "state-dependent" else np.full(S, 0.01)
        learner = (1 - eps_s)[:, None] * expert + eps_s[:, None] * wrong
        l1 = np.abs(marginals(mdp, learner, T_RANDOM) - p_expert).sum(axis=1)  # (T+1,)
        eps_t = p_expert[:T_RANDOM] @ eps_s  # the learner's error on the expert's states, (T,)
        tv_bound = 2 * np.r_[0.0, np.cumsum(eps_t)]  # 2 sum_{i<t} eps_i, (T+1,)
        assert np.all(l1 <= tv_bound + 1e-12)
        worst["tv"] = max(worst["tv"], np.max(l1[1:] / tv_bound[1:]))
        J = step_costs(mdp, learner, cost, T_RANDOM).sum()
        cost_bound = np.cumsum(eps_t).sum()  # sum_t sum_{i<=t} eps_i
        assert J <= cost_bound + 1e-12
        worst["cost"] = max(worst["cost"], J / cost_bound)
        if kind == "uniform":
            t = np.arange(T_RANDOM + 1)
            assert np.all(l1 <= 2 * 0.01 * t + 1e-12)  # the decks' 2 eps t
            worst["tv_uniform"] = max(worst["tv_uniform"], np.max(l1[1:] / (2 * 0.01 * t[1:])))
            exact_linear.append(J / (0.01 * T_RANDOM))
print(f"largest fraction of the bound reached: L1 distance {worst['tv']:.3f} of 2 sum eps_i, "
      f"{worst['tv_uniform']:.3f} of 2 eps t; cost {worst['cost']:.3f} of sum_t sum_(i<=t) eps_i")
print(f"learner with the same error 0.01 in every state: J / (eps T) between "
      f"{min(exact_linear):.12f} and {max(exact_linear):.12f}")
assert np.allclose(exact_linear, 1.0, rtol=1e-9)

# %% [markdown]
# The bound holds at every step of every MDP. Note the last line: a learner that errs with the
# same probability $\varepsilon$ in **every** state makes exactly $\varepsilon T$ mistakes in
# expectation, whatever the dynamics, because the probability of a mistake at step $t$ is
# $\varepsilon$ wherever it is. Compounding is not caused by the dynamics alone: it needs a
# learner that errs *more* where the expert never went, which is what a learner trained only on
# the expert's states is free to do.
#
# On the tightrope the bound is attained. Its fallen state is never visited by the expert, so
# the mistake-free part and the rest are disjoint and the decks' intermediate expression is
# exact: $\|p_t^\theta - p_t^*\|_1 = 2(1 - (1-\varepsilon)^t)$, which approaches $2\varepsilon t$ as
# $\varepsilon t \to 0$. And the cost is within a small factor of
# $\min(T, \varepsilon T(T+1)/2)$ everywhere.

# %%
eps, T = 1e-3, 10
l1 = np.abs(marginals(rope, slipping_learner(eps), T) - marginals(rope, EXPERT, T)).sum(axis=1)
t = np.arange(T + 1)
assert np.allclose(l1, 2 * (1 - (1 - eps) ** t), rtol=1e-12, atol=0)
print(f"tightrope, eps = {eps:g}: L1 distance at t = {T} is {l1[-1]:.6f}, the bound 2 eps t = {2 * eps * T:.6f} "
      f"(ratio {l1[-1] / (2 * eps * T):.4f})")
assert l1[-1] / (2 * eps * T) > 0.99

ratios = []
for eps in np.logspace(-5, -0.05, 40):
    J = np.cumsum(step_costs(rope, slipping_learner(eps), COST, T_MAX))[HORIZONS - 1]
    ratios.append(J / np.minimum(HORIZONS, eps * HORIZONS * (HORIZONS + 1) / 2))
ratios = np.array(ratios)  # (40 eps, len(HORIZONS))
print(f"tightrope cost / min(T, eps T(T+1)/2) over 40 eps in [1e-5, 0.9] and T in [1, 1e4]: "
      f"between {ratios.min():.3f} and {ratios.max():.3f}")
small = np.array([[e * T_ <= 0.01 for T_ in HORIZONS] for e in np.logspace(-5, -0.05, 40)])
print(f"... and where eps T <= 0.01: at least {ratios[small].min():.4f}")
assert ratios.max() <= 1.0 + 1e-12 and ratios.min() >= 0.5 and ratios[small].min() > 0.99


# %% [markdown]
# ## 6. Monte Carlo agrees
#
# Exact numbers are only as good as the code that computes them. An independent check: sample
# 20 000 episodes with `M.sample_trajectories` and compare the average number of mistakes with
# the exact $J$, and the fraction of walkers fallen at a few steps with the exact
# $p_t(\text{fallen})$, each within 3 standard errors. (At 3 standard errors a correct
# computation fails about 0.3% of such checks by chance; the seeds are fixed.)

# %%
def monte_carlo_cost(mdp, pi, cost, n, rng):
    """Mean and standard error of the total cost of n sampled episodes, and their states (n, T+1)."""
    s, a = M.sample_trajectories(mdp, pi, n, rng)
    total = cost[s[:, :-1], a].sum(axis=1)
    return total.mean(), total.std(ddof=1) / np.sqrt(n), s


N_MC, T_MC = 20_000, 100
rng = np.random.default_rng(1)
random_mdp = M.random_mdp(S, A, horizon=T_MC, rng=rng, zero_fraction=0.6)
random_expert = np.eye(A)[rng.integers(A, size=S)]
random_cost = M.imitation_cost(random_expert)
random_eps = rng.uniform(0.0, 0.1, size=S)  # a state-dependent error
random_learner = (1 - random_eps)[:, None] * random_expert + random_eps[:, None] * random_cost / (A - 1)
cases = [("tightrope", M.tightrope(T_MC), slipping_learner(0.01), COST),
         ("net", M.tightrope(T_MC, recovery=RECOVERY), slipping_learner(0.01), COST),
         ("random MDP", random_mdp, random_learner, random_cost)]
for name, mdp, pi, cost in cases:
    exact = step_costs(mdp, pi, cost, T_MC).sum()
    mean, se, states = monte_carlo_cost(mdp, pi, cost, N_MC, rng)
    print(f"{name:10s}: exact J = {exact:8.4f}, Monte Carlo {mean:8.4f} +- {se:.4f} "
          f"({abs(mean - exact) / se:.2f} standard errors)")
    assert abs(mean - exact) <= 3 * se
    if name != "random MDP":
        p = marginals(mdp, pi, T_MC)[:, M.FALLEN]
        for t in (10, 50, 100):
            freq = np.mean(states[:, t] == M.FALLEN)
            assert abs(freq - p[t]) <= 3 * np.sqrt(p[t] * (1 - p[t]) / N_MC), (name, t, freq, p[t])
        print(f"{'':10s}  fallen at t = 10, 50, 100: exact {np.round(p[[10, 50, 100]], 4)}, "
              f"sampled {np.round([np.mean(states[:, t] == M.FALLEN) for t in (10, 50, 100)], 4)}")

# %% [markdown]
# ## 7. On the cart: a clean covariate shift
#
# The tightrope was built to fail. Does the same happen to a neural BC policy on a continuous
# task? We need a task where the learner sees exactly what the expert acts on (so that the only
# difference between training and deployment is *which* states come up: **covariate shift**)
# and where the expert's demonstrations never show a recovery. Lecture 02's noisy cart-pole
# fails for another reason (a privileged teacher: the learner's observation differs from the
# state the expert acts on) and is not used here.
#
# **The task: a ring road** (`il_course/CartRing-v0`, the ALVINN setting of following a lane at
# speed). CartNav's top-down cart starts at rest on a circle of radius 1.2 m and must stay on a
# 0.3 m wide road around it: the episode ends, and fails, as soon as it is more than 0.15 m from
# the centre line. The horizon is the episode length, a parameter of the task. The observation
# is the full state, position and velocity. The expert (`RingExpert`) drives counter-clockwise
# at 1 m/s with a velocity servo plus the centripetal force of its *current* speed, which keeps it
# within about a centimetre of the centre line from the very first step: its demonstrations
# show how to drive round the ring, never how to come back from an offset.
#
# We evaluate on 200 held-out episodes (start angles from seeds 10 000 ...). Because only
# leaving the road ends an episode early, one rollout to the longest horizon gives the outcome at
# every shorter horizon (`success_at_horizons`; checked below against a separate evaluation).
# Below: the road, and five of the expert's demonstrations (20 s, about 2.7 laps each).

# %%
RING = "il_course/CartRing-v0"
EXPERT_RING = expert_for(RING)
H = [100, 200, 400, 800, 1600]  # horizons: 5 s ... 80 s, about 0.7 to 10.6 laps
N_EVAL, EVAL_SEED = 200, 10_000
N_DEMOS, DEMO_STEPS = 20, 400  # 20 demonstrations of 20 s: 8000 labels
SEEDS = range(5)  # training seeds: demonstrations (env seeds 1000 * seed ...) and network init


def offsets(trajs, T):
    """Radial offset from the centre line (m) of each episode at t = 0 .. T, shape (T+1, n).

    An episode that left the road keeps its last offset: leaving is absorbing, like falling."""
    out = np.empty((T + 1, len(trajs)))
    for j, traj in enumerate(trajs):
        o = radial_offset(traj.state)
        out[: len(o), j], out[len(o) :, j] = o, o[-1]
    return out


expert_trajs = rollout(RING, EXPERT_RING, N_EVAL, seed=EVAL_SEED, max_steps=H[-1], expert=EXPERT_RING)
expert_success = success_at_horizons(expert_trajs, H)
expert_offsets = offsets(expert_trajs, H[-1])
band = np.abs(expert_offsets).max()  # the expert's widest excursion from the centre line
print("expert success at h =", H, ":", expert_success)
print(f"the expert's cars stay within {100 * band:.2f} cm of the centre line (200 episodes x {H[-1]} steps)")
assert np.all(expert_success >= 0.99) and band < 0.02
ax = plot_cartring(rollout(RING, EXPERT_RING, 5, seed=0, max_steps=400), zoom=True)
ax.set_title("CartRing-v0: the road (grey) and 5 expert demonstrations")
plt.show()

# %% [markdown]
# **BC.** For each of 5 training seeds: 20 demonstrations of 400 steps (8000 labelled steps),
# a 2 x 64 tanh MLP on the standardised state, the mean squared error, 1000 Adam steps. Its
# held-out error is measured on 20 other expert demonstrations (the expert's states), its
# success at every horizon on the 200 held-out episodes. While the learner drives, `rollout`
# also records the expert's label at every state the learner visits, so we can measure the
# learner's error on *its own* states too.

# %%
held_out = rollout(RING, EXPERT_RING, 20, seed=5_000, expert=EXPERT_RING, max_steps=DEMO_STEPS)
ho_obs, ho_act = flatten(held_out)
act_scale = np.mean(ho_act**2)  # mean square of the expert's action components


def train_bc(seed):
    demos = rollout(RING, EXPERT_RING, N_DEMOS, seed=1000 * seed, expert=EXPERT_RING, max_steps=DEMO_STEPS)
    obs, act = flatten(demos)
    shift, scale = input_scaling(obs)
    model = mlp(4, 2, in_shift=shift, in_scale=scale, seed=seed)
    fit(model, (obs, act), steps=1000, seed=seed, progress=False)
    return as_policy(model), len(obs)


def mean_over_runs(x):
    """Mean over axis 0 ignoring NaN (steps where a run has no car left), NaN where all are NaN."""
    n = (~np.isnan(x)).sum(axis=0)
    return np.where(n > 0, np.nansum(x, axis=0) / np.maximum(n, 1), np.nan)


def per_step_error(policy, trajs, T):
    """Mean squared error of the policy's action against the expert's label at each t < T, over the
    episodes still running at t (NaN where none is)."""
    err = np.full((T, len(trajs)), np.nan)
    for j, traj in enumerate(trajs):
        err[: len(traj), j] = ((policy(traj.obs[:-1]) - traj.label) ** 2).mean(axis=1)
    return mean_over_runs(err.T)


runs = []
for seed in SEEDS:
    policy, n_labels = train_bc(seed)
    trajs = rollout(RING, policy, N_EVAL, seed=EVAL_SEED, max_steps=H[-1], expert=EXPERT_RING)
    print(f"BC seed {seed}: trained on {n_labels} labels, {N_EVAL} held-out cars driven", flush=True)
    off = offsets(trajs, H[-1])
    runs.append({
        "policy": policy, "trajs": trajs, "labels": n_labels,
        "held_out": float(np.mean((policy(ho_obs) - ho_act) ** 2)),
        "success": success_at_horizons(trajs, H),
        # W1 distance between the learner's and the expert's offsets at each t (200 cars each)
        "w1": np.mean(np.abs(np.sort(off, axis=1) - np.sort(expert_offsets, axis=1)), axis=1),
        "outside": np.mean(np.abs(off) > band, axis=1),  # fraction of cars where the expert never is
        "err_own": per_step_error(policy, trajs, H[-1]),  # error on the learner's own states
        "err_expert": per_step_error(policy, expert_trajs, H[-1]),  # error on the expert's states
    })

print(f"{'seed':>4} {'labels':>6} {'held-out MSE':>12}   success at h = " + " ".join(f"{h:>5}" for h in H))
for seed, r in zip(SEEDS, runs):
    rates = " ".join(f"{100 * s:5.1f}" for s in r["success"])
    print(f"{seed:4d} {r['labels']:6d} {r['held_out']:12.5f}   {'':15}" + rates)
success = np.array([r["success"] for r in runs])  # (seeds, horizons)
rates = " ".join(f"{100 * s:5.1f}" for s in success.mean(0))
print(f"mean {'':>6} {np.mean([r['held_out'] for r in runs]):12.5f}   {'':15}" + rates)
print(f"expert action: mean square {act_scale:.3f} per component")
# one rollout to h = 1600 gives the success at h = 400 that a separate evaluation to 400 steps gives
separate = evaluate(RING, runs[0]["policy"], N_EVAL, seed=EVAL_SEED, max_steps=800).success_rate
print(f"seed 0, h = 800: read off the long rollout {runs[0]['success'][3]:.3f}, separate evaluation {separate:.3f}")
assert separate == runs[0]["success"][3]

# %%
fig, (ax_s, ax_p) = plt.subplots(1, 2, figsize=(12, 4.3), constrained_layout=True)
for seed, r in zip(SEEDS, runs):
    ax_s.plot(H, 100 * r["success"], "o-", color="#0072B2", alpha=0.35, lw=1, ms=3,
              label="BC, each training seed" if seed == 0 else None)
ax_s.fill_between(H, 100 * success.min(0), 100 * success.max(0), color="#0072B2", alpha=0.12, lw=0,
                  label="BC, range over 5 seeds")
ax_s.plot(H, 100 * success.mean(0), "o-", color="#0072B2", lw=2.5, label="BC, mean of 5 seeds")
ax_s.plot(H, 100 * expert_success, "s--", color="#009E73", label="expert")
ax_s.set(xscale="log", xlabel="horizon h (steps of 0.05 s)", ylabel="success: on the road for h steps (%)",
         title=f"success against the horizon, {N_EVAL} held-out episodes")
ax_s.set_xticks(H, [str(h) for h in H])
ax_s.legend(fontsize="small")
for j in range(10):  # the first 10 held-out episodes of seed 0, and the expert's
    ax_p.plot(radial_offset(runs[0]["trajs"][j].state), color="#D55E00", lw=1, alpha=0.7,
              label="BC (seed 0), 10 episodes" if j == 0 else None)
    ax_p.plot(radial_offset(expert_trajs[j].state), color="#009E73", lw=1,
              label="expert, 10 episodes" if j == 0 else None)
for edge in (-ROAD_HALF_WIDTH, ROAD_HALF_WIDTH):
    ax_p.axhline(edge, color="k", ls="--", lw=0.8)
ax_p.axhspan(-band, band, color="#009E73", alpha=0.15, lw=0, label="the expert's band")
ax_p.set(xlabel="step t", ylabel="radial offset from the centre line (m)", ylim=(-0.19, 0.19),
         title="offset over time; dashed: road edges (leaving ends the episode)")
ax_p.legend(fontsize="small", loc="lower left")
plt.show()

# %% [markdown]
# The claims, checked over all 5 training seeds:
#
# - **The per-step error on the expert's states is small**: the held-out mean squared error is
#   below 0.001 per action component for every seed, well under 1% of the expert action's mean
#   square.
# - **Success falls with the horizon**: at least 95% of the episodes (mean over the seeds) stay
#   on the road for 100 steps, at most 20% for 1600, and the mean falls at every step from 200 to
#   400, 800 and 1600. The expert stays on the road at every horizon.

# %%
held = np.array([r["held_out"] for r in runs])
assert np.all(held < 1e-3) and np.all(held / act_scale < 0.01)
mean_success = success.mean(axis=0)
assert mean_success[0] >= 0.95 and mean_success[-1] <= 0.2
assert np.all(np.diff(mean_success[1:]) < 0) and mean_success[1] > mean_success[-1]
assert np.all(success[:, -1] <= 0.5), "every seed fails at the longest horizon"
print(f"held-out MSE {held.min():.5f} to {held.max():.5f} "
      f"({100 * held.max() / act_scale:.2f}% of the action's mean square); "
      f"success at h = {H[0]}: {100 * mean_success[0]:.1f}%, at h = {H[-1]}: {100 * mean_success[-1]:.1f}% "
      f"(seeds {100 * success[:, -1].min():.1f} to {100 * success[:, -1].max():.1f}%)")

# %% [markdown]
# ### Where the learner's cars go
#
# The expert's state distribution at step $t$: cars spread round the ring, all within the
# expert's band of about a centimetre from the centre line. The learner's: where? Three measures
# over time, each averaged over the 5 seeds (with the range as a band):
#
# 1. the **fraction of the learner's cars outside the expert's band** (counting those that left
#    the road). The expert's cars never go there (over its 200 episodes), so this fraction is a
#    lower bound on the total variation distance between $p_t(\cdot \mid \pi_\theta)$ and $p_t(\cdot \mid \pi^*)$: the
#    continuous counterpart of "fallen off the rope";
# 2. the **Wasserstein-1 distance** between the learner's and the expert's radial offsets at
#    step $t$ (metres): how far, on average, the learner's cars are from where the expert's are,
#    across the road;
# 3. the learner's **error on its own states** (the expert's label at the states the learner
#    visits) against its error on the **expert's states** at the same step.

# %%
T_PLOT = np.arange(H[-1] + 1)
stack = {k: np.array([r[k] for r in runs]) for k in ("outside", "w1", "err_own", "err_expert")}
fig, axes = plt.subplots(1, 3, figsize=(14, 3.8), constrained_layout=True)
for ax, key, ylabel, title in (
        (axes[0], "outside", "fraction of cars", "outside the expert's band (a TV lower bound)"),
        (axes[1], "w1", "W1 distance of radial offsets (m)", "learner vs expert across the road")):
    ax.fill_between(T_PLOT, stack[key].min(0), stack[key].max(0), color="#0072B2", alpha=0.2, lw=0)
    ax.plot(T_PLOT, stack[key].mean(0), color="#0072B2", label="BC, mean (band: range over 5 seeds)")
    ax.set(xlabel="step t", ylabel=ylabel, title=title)
axes[1].axhline(ROAD_HALF_WIDTH, color="k", ls=":", lw=1, label="half the road's width")
for ax in axes[:2]:
    ax.legend(fontsize="small", loc="lower right")
steps = np.arange(H[-1])
for key, color, label in (("err_own", "#D55E00", "on its own states"),
                          ("err_expert", "#009E73", "on the expert's states")):
    axes[2].plot(steps[5:], mean_over_runs(stack[key])[5:], color=color, label=label)
axes[2].set(yscale="log", xlabel="step t", ylabel="squared error of the action",
            title="BC's error against the expert's label\n(mean over the cars still on the road)")
axes[2].legend(fontsize="small")
plt.show()

# %%
check_t = [100, 200, 400, 800, 1600]
w1_mean = stack["w1"].mean(axis=0)[check_t]
out_mean = stack["outside"].mean(axis=0)
print("W1 distance (m) at t =", check_t, ":", np.round(w1_mean, 4))
print(f"fraction of BC's cars outside the expert's band: t = 50: {out_mean[50]:.2f}, t = 100: {out_mean[100]:.2f}, "
      f"t = 400: {out_mean[400]:.2f}, t = 1600: {out_mean[1600]:.2f}")
assert np.all(np.diff(w1_mean) > 0) and w1_mean[-1] > 3 * w1_mean[0]
assert np.all(stack["w1"][:, 1600] > 2 * stack["w1"][:, 100]), "the distance grows for every seed"
assert out_mean[100] >= 0.5 and mean_success[1] >= 0.95  # off the expert's distribution, still on the road
late = slice(600, 1000)
own, on_expert = np.nanmean(stack["err_own"][:, late]), np.nanmean(stack["err_expert"][:, late])
print(f"steps 600-1000: BC's mean squared error on its own states {own:.4f}, on the expert's states "
      f"{on_expert:.5f} ({own / on_expert:.0f}x)")
assert own > 100 * on_expert

# %% [markdown]
# Within the first hundred steps most of BC's cars are already outside the band the expert ever
# occupies, while (nearly) all of them stay on the road for another hundred steps: the learner has
# left the expert's state distribution (the first panel bounds the total variation distance from below). From there on
# it extrapolates. Its offsets spread (the W1 distance grows with $t$ for every seed), its error
# on its own states grows to more than a hundred times its error on the expert's states at the
# same steps, and the cars drift off the road, more of them the longer the horizon. Nothing about the
# expert's labels changed: the expert acts on exactly the state the learner sees, its action is
# a fixed function of it, and the learner's error on the expert's states stays small throughout.
# Only the distribution of the inputs moved, driven by the learner's own actions. That is
# covariate shift, the continuous version of the tightrope: no demonstration showed what to do
# a few centimetres off the centre line.
#
# **What this does not show.** It is not a $T^2$ law for the cart: there are no discrete
# mistakes here, and how the failure rate grows with the horizon depends on the task and the
# network. It does not show that BC cannot solve this task: a better fit, more demonstrations
# or a different network may delay the failure, and we did not test any of them (unit 04
# compares BC with DAgger at equal numbers of expert labels). And it does not show *why* the
# network errs in the direction it does off the road; only that nothing in its data constrains
# it there.
#
# ## Summary
#
# - BC controls $\varepsilon$, the error on the expert's state distribution. Deployed, the
#   learner's states come from its own distribution, which departs from the expert's by at most
#   $2\sum_{i<t}\varepsilon_i$ in $L_1$ at step $t$.
# - Hence $J(\pi_\theta) - J(\pi^*) \le \sum_t \sum_{i \le t} \varepsilon_i \le T^2\varepsilon$
#   (Ross and Bagnell 2010), and at most $T$. It is tight: on the tightrope the exact cost grows
#   with slope 2 in $T$ while $\varepsilon T \ll 1$, within a factor 2 of
#   $\min(T, \varepsilon T(T+1)/2)$ everywhere.
# - Recoverable dynamics (the net) make the same learner's cost grow like $\varepsilon T$;
#   a learner that errs equally everywhere makes exactly $\varepsilon T$ mistakes. Compounding
#   needs larger errors off the expert's distribution and dynamics that keep the learner there.
# - On the ring road, most of the cars of a BC policy with a tiny held-out error leave the expert's
#   state distribution within a hundred steps, and they fail more often the longer they drive:
#   covariate shift, with labels that
#   are a fixed function of what the learner sees. The next units study the two remedies on this
#   task: labelling the learner's own states (DAgger, unit 04) and injecting noise into the
#   demonstrations (DART, unit 05).
