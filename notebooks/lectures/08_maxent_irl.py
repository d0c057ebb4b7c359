# %% [markdown]
# # 08 · Maximum-entropy inverse RL
#
# Behavior cloning copies *what* the expert did, state by state. Inverse reinforcement learning
# (IRL) asks *why*: which reward makes the demonstrations good behaviour? A reward is worth
# having when the world changes: move a wall and the copied actions walk into it, while planning
# with the recovered reward finds the way around.
#
# **Learning goals.** After this lecture you can
#
# 1. state the maximum-entropy model of an expert, $p(\xi) \propto \exp R(\xi)$, say exactly when it
#    holds (deterministic dynamics), and what replaces it when the dynamics are stochastic;
# 2. compute the soft-optimal policy by **soft value iteration in log space**, and the expected
#    **state visitation** by a forward pass, with their conventions (rewards at $t = 0..T-1$, so
#    the visitation leaves out $s_T$ and sums to $T$);
# 3. derive the gradient of the demonstrations' log-likelihood (expert feature counts minus the
#    soft-optimal policy's) and fit a reward with it until the feature counts match;
# 4. say what the recovered reward is identified up to (a shift, and what the features cannot
#    tell apart), and show it transfers to new walls where the BC policy does not;
# 5. recognise three traps by their symptoms: a hard max, `exp(reward)` overflowing, and a
#    discount used in one pass but not the other.
#
# Every claim below is checked by an experiment whose outcome the notebook asserts; comparisons
# are measured over 5 seeds of demonstrations and shown with their spread. (Section 8, on GAIL,
# reports the literature.)

# %%
import math
import warnings

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from il_course import mdp as M
from il_course.plotting import plot_grid, plot_trajectories
from il_course.sparse import sparse_gridworld, sparse_transitions

SEEDS = range(5)  # five independent sets of demonstrations for every comparison
N_DEMOS, N_HELD_OUT = 100, 200

# %% [markdown]
# ## 1. The picture: learn what the expert wants in one world, act on it in another
#
# Two gridworlds with the same ground and different walls. Every free cell has a terrain type:
# plain ground, road (`=`), mud (`~`) or the goal (`G`, absorbing). The state features are the
# terrain, one-hot: $\phi(s) \in \{e_\text{plain}, e_\text{road}, e_\text{mud}, e_\text{goal}\}$.
# The expert's true reward is linear in them, $r^*(s) = \theta^{*\top} \phi(s)$: it likes the goal,
# mildly prefers roads and avoids mud. Its demonstrations are collected in world **A**, where
# the wall has a gap in the middle; in world **B** the gap has moved to the bottom row, so the
# road that led through the wall now ends at it.

# %%
TERRAIN = {".": 0, "S": 0, "=": 1, "~": 2, "G": 3}
FEATURES = ("plain", "road", "mud", "goal")
MAP_A = ["S=====#......",
         ".~~..=#.~~...",
         ".~~..=====...",
         ".....~#..=...",
         "..~~.~#..=.~~",
         "..~~..#..=.~~",
         "......#..===G"]
MAP_B = ["S=====#......",
         ".~~..=#.~~...",
         ".~~..=#===...",
         ".....~#..=...",
         "..~~.~#..=.~~",
         "..~~..#..=.~~",
         "...........=G"]
T = 30  # horizon: actions per trajectory
THETA_TRUE = np.array([0.0, 0.3, -2.0, 3.0])  # plain, road, mud, goal


def terrain_world(rows, horizon):
    """A deterministic gridworld from a map ('#' wall, 'S' start, 'G' goal, '=' road, '~' mud,
    '.' plain) with one-hot terrain features phi (S, 4)."""
    cells = {ch: [(i, j) for i, row in enumerate(rows) for j, c in enumerate(row) if c == ch] for ch in "#SG"}
    per_cell = np.zeros((len(rows), len(rows[0]), len(FEATURES)))
    for i, row in enumerate(rows):
        for j, ch in enumerate(row):
            if ch != "#":
                per_cell[i, j, TERRAIN[ch]] = 1.0
    return M.gridworld(len(rows), len(rows[0]), horizon=horizon, walls=cells["#"], goals=cells["G"],
                       start=cells["S"], features=per_cell)


TERRAIN_COLORS = ("#EEEEEE", "#E69F00", "#CC79A7", "#009E73")  # plain, road, mud, goal (Okabe-Ito)


def draw_terrain(world, ax, title):
    """The terrain of every free cell in its colour, walls dark, with a legend of the true rewards."""
    plot_grid(world, world.phi.argmax(axis=1), ax=ax, cmap=ListedColormap(TERRAIN_COLORS), vmin=-0.5, vmax=3.5,
              colorbar=False, title=title)
    ax.legend(handles=[Patch(color=c, label=f"{name} ($r^*$ = {w:+g})")
                       for c, name, w in zip(TERRAIN_COLORS, FEATURES, THETA_TRUE)],
              loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=4, fontsize=8, frameon=False)


world_a, world_b = terrain_world(MAP_A, T), terrain_world(MAP_B, T)
trans_a, trans_b = sparse_transitions(world_a), sparse_transitions(world_b)  # successor lists of P
goal_a, goal_b = world_a.grid.state(6, 12), world_b.grid.state(6, 12)
print(world_a, trans_a, sep="\n")
print(f"a dense P would hold {world_a.P.size} numbers, {np.count_nonzero(world_a.P)} of them nonzero")

# the best path in A (ordinary value iteration), and what copying its policy cell by cell does in B
best_a = M.expert_policy(world_a, world_a.phi @ THETA_TRUE)
copied_b = np.full((T, world_b.n_states, 4), 0.25)
for s_b, (row, col) in enumerate(world_b.grid.cell_of_state):
    if world_a.grid.state_of_cell[row, col] >= 0:
        copied_b[:, s_b] = best_a[:, world_a.grid.state_of_cell[row, col]]
path_a, _ = M.sample_trajectories(world_a, best_a, 1, np.random.default_rng(0))
path_b, _ = M.sample_trajectories(world_b, copied_b, 1, np.random.default_rng(0))
end_b = tuple(world_b.grid.cell_of_state[path_b[0, -1]].tolist())
print(f"the best path of A ends in the goal: {path_a[0, -1] == goal_a}; its policy, copied cell by cell in B, "
      f"ends at cell {end_b}, in the goal: {path_b[0, -1] == goal_b}")
assert path_a[0, -1] == goal_a and path_b[0, -1] != goal_b

fig, axes = plt.subplots(1, 2, figsize=(13, 3.8))
for ax, world, path, name in ((axes[0], world_a, path_a, "world A: the best path"),
                              (axes[1], world_b, path_b, "world B (walls moved): A's policy copied")):
    draw_terrain(world, ax, name)
    plot_trajectories(world, path, ax=ax, color="black")
plt.show()


# %% [markdown]
# Copying the policy fails as soon as the walls move; a reward ("roads are pleasant, mud is not, the
# goal is what matters") would still say where to go. Inverse RL recovers that reward from
# demonstrations.
#
# The transitions are kept as **successor lists** (`il_course.sparse`): for every state and
# action, the states it can lead to and their probabilities, here exactly one (the dense
# `P[s, a, s']` is almost all zeros, printed above); section 7 measures what that saves.
# `trans.expect(V)` computes $\sum_{s'} P(s' \mid s, a) V(s')$ for every $(s, a)$ and
# `trans.push(w)` moves mass one step forward, $\sum_{s,a} w(s, a) P(s' \mid s, a)$.

# %% [markdown]
# ## 2. The maximum-entropy expert
#
# **Inverse RL, as the decks define it.** Given demonstrations of an expert and the dynamics,
# find a reward $r$ for which the expert's behaviour is optimal, then plan with it (deck 001:
# "learn $r$ such that $\pi^* = \arg\max_\theta \mathbb{E}\, r$"; deck 003: "infer the reward,
# then solve for the optimal policy using standard RL"). Taken literally the problem is
# ill-posed: $r \equiv 0$ makes every behaviour optimal (Ng and Russell, 2000). Maximum-entropy IRL
# (Ziebart et al., 2008) turns it into maximum likelihood with a *probabilistic* model of the
# expert: trajectories with a higher return are exponentially more likely, none is excluded.
#
# **Deterministic dynamics.** With return $R(\xi) = \sum_{t=0}^{T-1} r(s_t, a_t)$ (rewards at
# $t = 0, \dots, T-1$; the final state $s_T$ earns nothing),
#
# $$p(\xi \mid s_0) = \frac{\exp R(\xi)}{Z(s_0)}, \qquad Z(s_0) = \sum_{\xi \text{ from } s_0} \exp R(\xi),$$
#
# the sum running over every action sequence (trajectories from other start states keep their
# $p_0(s_0)$: the model is $p(\xi) = p_0(s_0)\, e^{R(\xi)} / Z(s_0)$). Among all distributions over
# trajectories with the same expected feature counts, this one has the largest entropy, which is
# where the name comes from; deck 003's "the expert acts in a maximum-entropy manner subject to
# behaving close to the demonstrations" means exactly this: maximum entropy subject to matching
# the demonstrations' feature expectations. Two corrections to deck 003's formulas: it writes
# $R(\tau) = \sum_{t=0}^{T} r(s_t, a_t)$, which is $T + 1$ rewards, one for an action $a_T$ that a
# trajectory of $T$ actions does not have (either convention works if both passes use it; we earn
# rewards at $t = 0..T-1$); and its $Z = \int \exp R(\tau)\, d\tau$ leaves out the dynamics, which
# is right only when they are deterministic (see the end of this section).
#
# The distribution is produced by a time-indexed policy computed backwards, **soft value
# iteration**: $V_T = 0$ and
#
# $$Q_t(s, a) = r(s, a) + \sum_{s'} P(s' \mid s, a)\, V_{t+1}(s'), \quad
#   V_t(s) = \log \sum_a e^{Q_t(s, a)}, \quad \pi_t(a \mid s) = e^{Q_t(s, a) - V_t(s)}.$$
#
# With deterministic dynamics the product $\prod_t \pi_t(a_t \mid s_t)$ telescopes to
# $\exp(R(\xi) - V_0(s_0))$, so $V_0(s_0) = \log Z(s_0)$. The log-sum-exp is computed in log space
# with the max subtracted, $\log \sum_a e^{Q_a} = m + \log \sum_a e^{Q_a - m}$, $m = \max_a Q_a$,
# so that nothing overflows (section 6b shows what happens otherwise).

# %%
def soft_value_iteration(trans, reward, horizon):
    """Soft value iteration on successor lists. reward: (S,), earned at t = 0 .. T-1.
    Returns Q (T, S, A), V (T+1, S) with V[T] = 0, and the policy (T, S, A)."""
    S, A = trans.n_states, trans.n_actions
    V = np.zeros((horizon + 1, S))
    Q = np.empty((horizon, S, A))
    for t in range(horizon - 1, -1, -1):
        Q[t] = reward[:, None] + trans.expect(V[t + 1])  # r(s) + sum_s' P(s'|s,a) V_{t+1}(s')
        m = Q[t].max(axis=1)
        V[t] = m + np.log(np.exp(Q[t] - m[:, None]).sum(axis=1))
    return Q, V, np.exp(Q - V[:-1, :, None])


def state_visitation(trans, policy, p0):
    """D[t, s] = p(s_t = s) for t = 0 .. T-1 (s_T left out: it earns no reward). (T, S)."""
    D = np.empty((len(policy), trans.n_states))
    D[0] = p0
    for t in range(len(policy) - 1):
        D[t + 1] = trans.push(D[t][:, None] * policy[t])  # sum_{s,a} D_t(s) pi_t(a|s) P(s'|s,a)
    return D


def success_probability(trans, policy, p0, goal):
    """p(s_T = goal): the visitation pushed through the last step (goals are absorbing)."""
    D = state_visitation(trans, policy, p0)
    return float(trans.push(D[-1][:, None] * policy[-1])[goal])


# %% [markdown]
# **Claim: this policy gives every trajectory the probability $e^{R(\xi)} / Z(s_0)$.** Checked
# on a world small enough to enumerate every trajectory: a 2 x 3 grid with one wall, horizon 4,
# a random reward, every start state and every one of the $4^4$ action sequences.

# %%
tiny = M.gridworld(2, 3, horizon=4, walls=[(0, 1)], goals=[(1, 2)])
tiny_trans = sparse_transitions(tiny)
tiny_r = np.random.default_rng(0).normal(size=tiny.n_states) * 2
_, tiny_V, tiny_pi = soft_value_iteration(tiny_trans, tiny_r, 4)
step = tiny.P.argmax(axis=-1)  # deterministic: where each action leads
_, sequences = M.enumerate_trajectories(1, 4, 4)  # all 256 action sequences
ens_states = np.zeros((tiny.n_states * len(sequences), 5), dtype=int)
ens_actions = np.tile(sequences, (tiny.n_states, 1))
ens_states[:, 0] = np.repeat(np.arange(tiny.n_states), len(sequences))
for t in range(4):
    ens_states[:, t + 1] = step[ens_states[:, t], ens_actions[:, t]]
R_all = tiny_r[ens_states[:, :-1]].sum(axis=1)
log_Z = np.array([np.logaddexp.reduce(R_all[ens_states[:, 0] == s]) for s in range(tiny.n_states)])
p_policy = np.prod(tiny_pi[np.arange(4), ens_states[:, :-1], ens_actions], axis=1)
p_model = np.exp(R_all - log_Z[ens_states[:, 0]])
print(f"{len(R_all)} trajectories; max |prod_t pi_t - exp(R)/Z| = {np.abs(p_policy - p_model).max():.1e}; "
      f"max |V_0 - log Z| = {np.abs(tiny_V[0] - log_Z).max():.1e}")
assert np.allclose(p_policy, p_model, rtol=1e-12, atol=1e-15) and np.allclose(tiny_V[0], log_Z, rtol=1e-12)

fig, ax = plt.subplots(figsize=(5, 3.4))
from_s0 = ens_states[:, 0] == tiny.grid.state(0, 0)
ax.plot(R_all[from_s0], np.log(p_policy[from_s0]), ".", color="tab:blue", alpha=0.5)
ax.set_xlabel("return $R(\\xi)$ (reward units)")
ax.set_ylabel("$\\log p(\\xi \\mid s_0)$ under the soft policy (nats)")
ax.set_title(f"{from_s0.sum()} trajectories from one start: a line of slope 1")
plt.show()

# %% [markdown]
# **Conventions, checked.** The visitation $D_t(s) = p(s_t = s)$ is kept for $t = 0, \dots, T-1$,
# the times at which rewards are earned, so the expected return is $\sum_{t,s} D_t(s) r(s)$ and
# the expected feature counts are $\sum_{t,s} D_t(s) \phi(s)$. Each row of $D$ is a
# distribution, so $D$ sums to $T$ (it would sum to $T + 1$ with $s_T$, whose reward nobody
# earns). The expert of world A, with its demonstrations:

# %%
_, V_true_a, expert_a = soft_value_iteration(trans_a, world_a.phi @ THETA_TRUE, T)
D_expert = state_visitation(trans_a, expert_a, world_a.p0)
expected_return = (D_expert * (world_a.phi @ THETA_TRUE)).sum()
print(f"D has shape {D_expert.shape}, rows sum to 1 (max error {np.abs(D_expert.sum(1) - 1).max():.1e}), "
      f"total {D_expert.sum():.6f} = T")
counts = D_expert.sum(0) @ world_a.phi
print(f"expected return sum_t,s D_t(s) r(s) = {expected_return:.4f}; expected feature counts: "
      + ", ".join(f"{name} {c:.3f}" for name, c in zip(FEATURES, counts)) + f" (sum {counts.sum():.6f} = T)")
print(f"the expert reaches the goal with probability {success_probability(trans_a, expert_a, world_a.p0, goal_a):.4f}")
assert D_expert.shape == (T, world_a.n_states) and abs(D_expert.sum() - T) < 1e-9
expert_states, expert_actions = M.sample_trajectories(world_a, expert_a, 1000, np.random.default_rng(100))
mc_return = (world_a.phi @ THETA_TRUE)[expert_states[:, :-1]].sum(axis=1)
print(f"Monte Carlo check with 1000 sampled trajectories: return {mc_return.mean():.3f} "
      f"+- {mc_return.std() / math.sqrt(1000):.3f} (standard error)")
assert abs(mc_return.mean() - expected_return) < 5 * mc_return.std() / math.sqrt(1000)

fig, axes = plt.subplots(1, 2, figsize=(13, 3.8))
draw_terrain(world_a, axes[0], "world A: 12 soft-optimal demonstrations")
plot_trajectories(world_a, expert_states[:12], ax=axes[0], color="black", alpha=0.5)
plot_grid(world_a, V_true_a[0], ax=axes[1], label="soft value $V_0(s)$ (reward units)",
          title="world A: the expert's soft value at t = 0")
plt.show()

# %% [markdown]
# The expert is soft-optimal, not optimal: its paths vary, it sometimes wanders over plain ground
# next to the road, and once at the goal it picks among the four (equally good) actions uniformly.
#
# **Rewards of $\pm 1000$.** The log-sum-exp with the max subtracted keeps every number finite:
# with a constant reward $c$ every action is as good as any other, so exactly
# $V_t = (T - t)(c + \log A)$, and rewards drawn anywhere in $[-1000, 1000]$ give finite values
# and proper policies, without a single warning.

# %%
with warnings.catch_warnings():
    warnings.simplefilter("error")  # any overflow, log(0) or 0/0 warning would stop the notebook here
    for c in (1000.0, -1000.0):
        _, V_c, pi_c = soft_value_iteration(trans_a, np.full(world_a.n_states, c), T)
        assert np.allclose(V_c[:, 0], (T - np.arange(T + 1)) * (c + math.log(4)), rtol=1e-12)
        assert np.allclose(pi_c, 0.25)
    r_extreme = np.random.default_rng(1).uniform(-1000, 1000, world_a.n_states)
    Q_x, V_x, pi_x = soft_value_iteration(trans_a, r_extreme, T)
    D_x = state_visitation(trans_a, pi_x, world_a.p0)
print(f"rewards in [-1000, 1000]: V_0 ranges over {V_x[0].min():.0f} .. {V_x[0].max():.0f}, all finite: "
      f"{bool(np.isfinite(V_x).all() and np.isfinite(pi_x).all())}; policy rows sum to 1 within "
      f"{np.abs(pi_x.sum(-1) - 1).max():.0e}; D sums to {D_x.sum():.6f}")
assert np.isfinite(V_x).all() and np.allclose(pi_x.sum(-1), 1.0) and abs(D_x.sum() - T) < 1e-9

# %% [markdown]
# ### Stochastic dynamics: which model?
#
# Deck 003 writes the model as $p(\tau) = \exp(R(\tau)) / Z$ with $Z = \int \exp(R(\tau))\, d\tau$.
# That is right for deterministic dynamics (and per start state). With stochastic dynamics the
# dynamics' probabilities have to appear, and there are two candidates:
#
# - the 2008 paper's **joint** model, $p(\xi) \propto p_0(s_0) \prod_t P(s_{t+1} \mid s_t, a_t)\,
#   e^{R(\xi)}$: it reweights whole trajectories, *including the outcomes of the dynamics*, by
#   their return;
# - the **causal** model (Ziebart, Bagnell and Dey, 2010), which soft value iteration computes: the
#   expert chooses actions by $\pi_t = e^{Q_t - V_t}$ with the expectation over $s'$ outside the
#   log, and the world then draws $s_{t+1}$ from $P$. It maximises
#   $\mathbb{E}[R(\xi)] + $ the (causal) entropy of the actions, and $p(\xi) = p_0(s_0) \prod_t
#   \pi_t(a_t \mid s_t) P(s_{t+1} \mid s_t, a_t)$ is no longer proportional to $e^{R(\xi)}$.
#
# The joint model lets the expert choose its luck. A one-decision example makes the difference
# exact: from the start, action `safe` leads to a state worth 1 per step; action `gamble` leads
# with probability 0.01 to a state worth 10 per step and otherwise to one worth 0. Horizon 2
# (one step at the start, one where we land). Gambling is worse on average.

# %%
P_gamble = np.zeros((4, 2, 4))  # states: start, safe, win, lose; actions: safe, gamble
P_gamble[0, 0, 1] = 1.0
P_gamble[0, 1, 2], P_gamble[0, 1, 3] = 0.01, 0.99
P_gamble[1:, :, :] = np.eye(4)[1:, None, :]  # safe, win, lose are absorbing
gamble = M.TabularMDP(P=P_gamble, p0=np.eye(4)[0], horizon=2)
r_gamble = np.array([0.0, 1.0, 10.0, 0.0])
_, V_g, pi_g = soft_value_iteration(sparse_transitions(gamble), r_gamble, 2)
causal_gamble = pi_g[0, 0, 1]
# the joint model by enumeration: weight p0 * prod P * exp(R) of every one of the 4^3 * 2^2 sequences
g_states, g_actions = M.enumerate_trajectories(4, 2, 2)
weight = (gamble.p0[g_states[:, 0]] * np.prod(P_gamble[g_states[:, :-1], g_actions, g_states[:, 1:]], axis=1)
          * np.exp(r_gamble[g_states[:, :-1]].sum(axis=1)))
joint = weight / weight.sum()
joint_gamble = joint[g_actions[:, 0] == 1].sum()
joint_win = joint[(g_actions[:, 0] == 1) & (g_states[:, 1] == 2)].sum() / joint_gamble
print(f"expected return of the first step's outcome: safe 1.0, gamble {0.01 * 10:.2f}")
print(f"p(gamble at t = 0): causal (soft value iteration) {causal_gamble:.3f}, joint 2008 model {joint_gamble:.3f}")
print(f"p(win | gamble): true dynamics 0.010, under the joint model {joint_win:.3f}")
assert causal_gamble < 0.5 < joint_gamble and joint_win > 0.9


# %% [markdown]
# The joint model predicts an expert who gambles almost always and believes the coin lands on
# "win" almost surely: no expert can choose the outcome of a coin, so this is not a model of
# anyone's behaviour. The causal policy gambles less than half the time. From here on, "soft
# value iteration" and "soft-optimal" mean the causal form, exactly the recursion above, which
# coincides with $p \propto e^R$ whenever the dynamics are deterministic. (Ziebart et al. 2008
# call their joint form an approximation that assumes the randomness of the transitions has a
# limited effect on behaviour; the gamble is a case where it does not.)
#
# ## 3. Learning the reward: the gradient
#
# The reward is linear in the features, $r_\theta(s) = \theta^\top \phi(s)$, so
# $R_\theta(\xi) = \theta^\top F(\xi)$ with the **feature counts** $F(\xi) = \sum_{t=0}^{T-1}
# \phi(s_t)$. With deterministic dynamics the log-likelihood of a demonstration is
# $\log p_\theta(\xi) = \log p_0(s_0) + \theta^\top F(\xi) - V^\theta_0(s_0)$, and differentiating
# the soft Bellman recursion gives $\nabla_\theta V^\theta_0(s_0) = \mathbb{E}_{p_\theta}[F \mid s_0]$.
# The gradient of the mean log-likelihood of $n$ demonstrations is therefore
#
# $$g(\theta) = \underbrace{\frac1n \sum_{i} F(\xi_i)}_{\text{expert feature counts}}
#   \;-\; \underbrace{\sum_{t=0}^{T-1} \sum_s D^\theta_t(s)\, \phi(s)}_{\text{soft-optimal policy's counts}},$$
#
# with $D^\theta$ the visitation of the **soft-optimal policy of the current reward** $r_\theta$,
# started from the demonstrations' start states. Deck 003 says "feature expectation of the expert
# minus feature expectation of the *current policy*". That is only right if the current policy is
# the soft-optimal policy of the current reward, computed exactly by a full soft value iteration
# and forward pass as here; the counts of any other policy (a partly trained one, an optimal
# one) give a different vector, which is not the gradient of the likelihood (section 6a measures
# one). With stochastic dynamics the same $g$ is the gradient of the causal model's objective
# $\frac1n \sum_i [\theta^\top F(\xi_i) - V^\theta_0(s^i_0)]$, whose expectation over the
# dynamics' randomness is the expected log-likelihood of the demonstrations (the exercise
# derives it and checks it by Monte Carlo).
#
# The likelihood is concave in $\theta$ (its Hessian is $-\mathrm{Cov}_\theta[F]$), and the
# gradient vanishes exactly when the soft-optimal policy's feature counts equal the expert's:
# the maximum-likelihood reward **matches feature expectations**.
#
# **Claim: $g$ is the gradient of the log-likelihood.** Checked against central finite differences
# of the exact log-likelihood $\frac1n \sum_i \sum_t \log \pi^\theta_t(a^i_t \mid s^i_t)$ of 100
# demonstrations in world A (the dynamics' terms are $\log 1 = 0$), at $\theta = 0$ and at a random $\theta$.

# %%
def expert_feature_counts(phi, demo_states):
    """(1/n) sum_i sum_{t<T} phi(s^i_t): the features of s_0 .. s_{T-1}, averaged over demonstrations."""
    return phi[demo_states[:, :-1]].sum(axis=1).mean(axis=0)


def start_distribution(demo_states, n_states):
    return np.bincount(demo_states[:, 0], minlength=n_states) / len(demo_states)


def maxent_gradient(trans, phi, theta, demo_states, horizon):
    """Expert feature counts minus those of the soft-optimal policy of r = phi @ theta. (K,)"""
    _, _, policy = soft_value_iteration(trans, phi @ theta, horizon)
    D = state_visitation(trans, policy, start_distribution(demo_states, trans.n_states))
    return expert_feature_counts(phi, demo_states) - D.sum(axis=0) @ phi


def mean_log_likelihood(trans, phi, theta, states, actions, horizon):
    """(1/n) sum_i sum_t log pi_t(a_t | s_t) under the soft-optimal policy of r = phi @ theta."""
    _, _, policy = soft_value_iteration(trans, phi @ theta, horizon)
    with np.errstate(divide="ignore"):  # an action of probability 0 gives -inf, honestly
        return float(np.log(policy[np.arange(horizon), states[:, :-1], actions]).sum(axis=1).mean())


demo_s, demo_a = M.sample_trajectories(world_a, expert_a, N_DEMOS, np.random.default_rng(0))
for theta in (np.zeros(4), np.random.default_rng(2).normal(size=4)):
    g = maxent_gradient(trans_a, world_a.phi, theta, demo_s, T)
    h = 1e-5
    fd = np.array([(mean_log_likelihood(trans_a, world_a.phi, theta + h * e, demo_s, demo_a, T)
                    - mean_log_likelihood(trans_a, world_a.phi, theta - h * e, demo_s, demo_a, T)) / (2 * h)
                   for e in np.eye(4)])
    rel = np.abs(g - fd).max() / np.abs(fd).max()
    print(f"theta = {np.round(theta, 2)}: gradient {np.round(g, 4)}, finite differences {np.round(fd, 4)}, "
          f"relative error {rel:.1e}")
    assert rel < 1e-6


# %% [markdown]
# **Gradient steps to convergence.** Plain gradient ascent works but is slow here (measured
# below on one seed): mud is rarely visited, so its count varies little and the likelihood is
# flat in that direction (section 4 prints the eigenvalues). Since the
# Hessian is $-\mathrm{Cov}_\theta[F]$, we precondition every step by the inverse of the
# demonstrations' own feature-count covariance (its pseudo-inverse, as it is singular, see
# section 4), a fixed approximation of the Hessian at the optimum; the fixed point is the same.
# Stop when every entry of the gradient (a feature-count gap, in visits per trajectory) is below
# $10^{-4}$.

# %%
def fit_reward(trans, phi, demo_states, horizon, *, tol=1e-4, max_steps=300, planner=None, visitation=None):
    """Preconditioned gradient ascent on the MaxEnt log-likelihood, from theta = 0.

    planner / visitation replace soft_value_iteration / state_visitation (section 6 uses this to
    plug in the traps). Returns theta (K,), the last gradient (K,) and the history of max |gradient|.
    """
    planner = planner or soft_value_iteration
    visitation = visitation or state_visitation
    F = phi[demo_states[:, :-1]].sum(axis=1)  # (n, K) feature counts of each demonstration
    precondition = np.linalg.pinv(np.cov(F.T))
    target, p0_hat = F.mean(axis=0), start_distribution(demo_states, trans.n_states)
    theta, history = np.zeros(phi.shape[1]), []
    for _ in range(max_steps):
        _, _, policy = planner(trans, phi @ theta, horizon)
        g = target - visitation(trans, policy, p0_hat).sum(axis=0) @ phi
        history.append(np.abs(g).max())
        if history[-1] < tol:
            break
        theta = theta + precondition @ g
    return theta, g, history


def bc_policy(states, actions, n_states, n_actions, alpha=0.0):
    """Tabular BC by counting (unit 01), with alpha pseudo-counts; uniform where nothing was seen."""
    counts = np.full((n_states, n_actions), float(alpha))
    np.add.at(counts, (states[:, :-1], actions), 1.0)
    total = counts.sum(axis=1, keepdims=True)
    return np.where(total > 0, counts / np.maximum(total, 1e-300), 1.0 / n_actions)


def nll(policy, states, actions):
    """Mean negative log-likelihood (nats per trajectory) of held-out demonstrations; policy (T, S, A)."""
    with np.errstate(divide="ignore"):
        return float(-np.log(policy[np.arange(len(policy)), states[:, :-1], actions]).sum(axis=1).mean())


runs = []
for seed in SEEDS:
    rng = np.random.default_rng(seed)
    s, a = M.sample_trajectories(world_a, expert_a, N_DEMOS, rng)
    held_s, held_a = M.sample_trajectories(world_a, expert_a, N_HELD_OUT, rng)
    theta, g, history = fit_reward(trans_a, world_a.phi, s, T)
    _, _, irl_a = soft_value_iteration(trans_a, world_a.phi @ theta, T)
    # BC with its pseudo-count chosen on the held-out demonstrations themselves (an optimistic BC)
    bc_nll = min(nll(np.broadcast_to(bc_policy(s, a, world_a.n_states, 4, alpha), irl_a.shape), held_s, held_a)
                 for alpha in (0.01, 0.03, 0.1, 0.3, 1.0))
    r_hat, r_star = world_a.phi @ theta, world_a.phi @ THETA_TRUE
    runs.append(dict(seed=seed, states=s, actions=a, theta=theta, gap=np.abs(g).max(), steps=len(history),
                     history=history, corr=np.corrcoef(r_hat, r_star)[0, 1],
                     nll_irl=nll(irl_a, held_s, held_a), nll_true=nll(expert_a, held_s, held_a), nll_bc=bc_nll))
    print(f"seed {seed}: {len(history):3d} steps, max |feature gap| {np.abs(g).max():.1e}, "
          f"theta - theta_plain = {np.round(theta - theta[0], 3)}, corr(r_hat, r*) = {runs[-1]['corr']:.4f}")


# plain gradient ascent on seed 0, for comparison: a fixed step of 0.05 (larger steps oscillate)
theta_plain, target = np.zeros(4), expert_feature_counts(world_a.phi, runs[0]["states"])
for plain_steps in range(1, 5001):
    g = maxent_gradient(trans_a, world_a.phi, theta_plain, runs[0]["states"], T)
    if np.abs(g).max() < 1e-4:
        break
    theta_plain = theta_plain + 0.05 * g
print(f"plain gradient ascent on seed 0: {plain_steps} steps to the same tolerance (preconditioned: "
      f"{runs[0]['steps']}); largest difference of the two thetas {np.abs(theta_plain - runs[0]['theta']).max():.1e}")
assert plain_steps > 3 * runs[0]["steps"] and np.abs(theta_plain - runs[0]["theta"]).max() < 1e-2


def spread(key, fmt=".4f"):
    """mean +- standard deviation (min, max) of runs[i][key] over the seeds."""
    x = np.array([run[key] for run in runs], dtype=float)
    return f"{x.mean():{fmt}} +- {x.std():{fmt}} (min {x.min():{fmt}}, max {x.max():{fmt}})"


print(f"\nover {len(runs)} seeds, {N_DEMOS} demonstrations each:")
print("  max |feature gap|:", spread("gap", ".1e"))
print("  correlation of the learned with the true reward over the states:", spread("corr"))
print(f"  held-out NLL, nats per trajectory ({N_HELD_OUT} demonstrations): true reward {spread('nll_true')}")
print(f"                                     learned reward {spread('nll_irl')}")
print(f"                                     BC, best pseudo-count {spread('nll_bc')}")
assert all(run["gap"] < 1e-3 for run in runs)  # feature expectations matched within 1e-3
assert all(run["corr"] > 0.99 for run in runs)
assert all(run["nll_irl"] < run["nll_bc"] for run in runs)

# %% [markdown]
# Feature expectations are matched to better than $10^{-3}$ on every seed, and the learned reward
# correlates with the true one across the states to the value printed above. On held-out
# demonstrations the learned reward's soft-optimal policy is almost as good a model as the true
# reward's, and better than BC's even with BC's smoothing tuned on the test data: IRL has 4
# parameters (3 that matter, section 4), BC one distribution per visited state. The assumption of
# deck 001 ("learning $r$ is statistically easier than directly learning $\pi^*$") holds here
# because the reward really is linear in 4 features and the model family contains the expert;
# it is an assumption, not a theorem.

# %%
fig, axes = plt.subplots(1, 2, figsize=(12, 3.6))
for i, run in enumerate(runs):
    axes[0].semilogy(np.arange(1, run["steps"] + 1), run["history"], color=plt.cm.tab10(i), label=f"seed {run['seed']}")
axes[0].axhline(1e-3, color="k", linestyle="--", linewidth=1, label="$10^{-3}$")
axes[0].set_xlabel("gradient step")
axes[0].set_ylabel("max |feature gap| (visits per trajectory)")
axes[0].set_title("feature matching: the gradient goes to 0")
axes[0].legend(fontsize=7, ncol=2)
thetas = np.array([run["theta"] - run["theta"][0] for run in runs])
x = np.arange(len(FEATURES))
axes[1].bar(x - 0.2, THETA_TRUE - THETA_TRUE[0], width=0.4, color="0.6", label="true $\\theta^*$")
axes[1].bar(x + 0.2, thetas.mean(axis=0), width=0.4, yerr=thetas.std(axis=0), color="tab:blue", capsize=4,
            label="learned, mean +- std over 5 seeds")
axes[1].set_xticks(x, FEATURES)
axes[1].set_xlabel("terrain feature")
axes[1].set_ylabel("reward per step, relative to plain")
axes[1].set_title("recovered reward weights (shifted so that plain = 0)")
axes[1].legend(fontsize=8)
plt.show()

# %% [markdown]
# ## 4. What the reward is identified up to
#
# **A shift.** Adding a constant $c$ to the reward adds $cT$ to the return of *every* trajectory
# (rewards are earned at exactly $T$ steps), so $p_\theta(\xi)$ does not change. Here the terrain
# features of every state sum to 1, so $\theta + c \mathbf{1}$ is such a shift: the data cannot
# tell these rewards apart, and the bar chart above reports weights relative to "plain". The same
# fact shows in the data: every demonstration has feature counts summing to $T$, so their
# covariance (the Hessian's estimate) has an eigenvalue exactly 0 along $\mathbf{1}$. (With a
# discount, or trajectories of different lengths, a shift would not be free.)
#
# **What the features cannot tell apart.** The learned reward is a function of $\phi$: two road
# cells get the same reward whatever the expert thinks of them individually, and any part of the
# true reward outside the span of the features is invisible. Our true reward lies in that span by
# construction; that is why the correlation above is close to 1, and a real expert would not be
# so obliging (measured below: an expert who also avoids one particular road cell). A feature
# that no trajectory can reach within $T$ steps gets no gradient at all (both of its counts are 0
# in the formula of section 3) and keeps its initial weight. The **scale**, on the other hand, is identified: the model
# fixes the expert's "temperature" to 1, so doubling $\theta$ makes the predicted expert more
# deterministic and the likelihood worse. (If the real expert were noisier or more precise than
# the model assumes, the recovered reward would be scaled accordingly.)

# %%
run = runs[0]
theta_hat = run["theta"]
_, _, pi_hat = soft_value_iteration(trans_a, world_a.phi @ theta_hat, T)
_, _, pi_shift = soft_value_iteration(trans_a, world_a.phi @ (theta_hat + 5.0), T)
eigenvalues, eigenvectors = np.linalg.eigh(np.cov(world_a.phi[run["states"][:, :-1]].sum(axis=1).T))
ll = {k: mean_log_likelihood(trans_a, world_a.phi, k * theta_hat, run["states"], run["actions"], T)
      for k in (1.0, 2.0, 0.5)}
print(f"theta + 5: max |change in the policy| = {np.abs(pi_shift - pi_hat).max():.1e}")
print(f"eigenvalues of the demonstrations' feature-count covariance: {np.round(eigenvalues, 6)}; "
      f"eigenvector of the smallest, up to sign: {np.round(np.abs(eigenvectors[:, 0]), 3)}")
print(f"mean log-likelihood of the demonstrations at theta_hat {ll[1.0]:.3f}, at 2 theta_hat {ll[2.0]:.3f}, "
      f"at theta_hat / 2 {ll[0.5]:.3f}")
assert np.abs(pi_shift - pi_hat).max() < 1e-12
assert abs(eigenvalues[0]) < 1e-9 and np.allclose(np.abs(eigenvectors[:, 0]), 0.5)
assert ll[1.0] > ll[2.0] and ll[1.0] > ll[0.5]

# %% [markdown]
# **A reward the features cannot express.** Give the expert a private dislike: one road cell on
# its usual route, (2, 8), costs it 3 more per step than any other road cell ("a pothole"). The
# terrain features cannot single out that cell. The fit still matches the feature expectations,
# as it must, but the learned reward can only spread the dislike over all road cells, so it
# correlates less with the true reward and explains held-out demonstrations less well than
# the true reward does.

# %%
pothole = world_a.grid.state(2, 8)
r_pothole = world_a.phi @ THETA_TRUE
r_pothole[pothole] -= 3.0
_, _, expert_pothole = soft_value_iteration(trans_a, r_pothole, T)
for run in runs:
    rng = np.random.default_rng(500 + run["seed"])
    s, a = M.sample_trajectories(world_a, expert_pothole, N_DEMOS, rng)
    held_s, held_a = M.sample_trajectories(world_a, expert_pothole, N_HELD_OUT, rng)
    theta, g, _ = fit_reward(trans_a, world_a.phi, s, T)
    _, _, pi_fit = soft_value_iteration(trans_a, world_a.phi @ theta, T)
    run["pothole_gap"] = np.abs(g).max()
    run["pothole_corr"] = np.corrcoef(world_a.phi @ theta, r_pothole)[0, 1]
    run["pothole_nll_excess"] = nll(pi_fit, held_s, held_a) - nll(expert_pothole, held_s, held_a)
    run["pothole_road"] = theta[1] - theta[0]
print("expert with a pothole: max |feature gap|", spread("pothole_gap", ".1e"))
print("  correlation of the learned reward with the true one:", spread("pothole_corr"),
      f"(without the pothole: {spread('corr')})")
print("  road weight relative to plain:", spread("pothole_road"), f"(true: {THETA_TRUE[1] - THETA_TRUE[0]:.1f} "
      f"on every road cell but one)")
print("  held-out NLL minus the true reward's (nats per trajectory):", spread("pothole_nll_excess"))
for run in runs:
    run["nll_excess"] = run["nll_irl"] - run["nll_true"]
print("  ... and without the pothole:", spread("nll_excess"))
assert all(run["pothole_gap"] < 1e-3 for run in runs)
assert max(run["pothole_corr"] for run in runs) < min(run["corr"] for run in runs)
assert min(run["pothole_nll_excess"] for run in runs) > max(run["nll_excess"] for run in runs)


# %% [markdown]
# ## 5. Transfer: the walls move
#
# Now the point of a reward. In world B the gap in the wall has moved to the bottom row. We plan
# in B with each learned reward (soft value iteration in B's dynamics, the same features) and
# compare with the BC policy learned from the same demonstrations in A, used cell by cell in B
# (on cells that were walls in A, BC has no data and acts uniformly). Success is the exact
# probability of ending in the goal, $p(s_T = \text{goal})$, from the forward pass.

# %%
def bc_in_b(pi_a):
    """A cell-by-cell copy of a policy of world A for world B; uniform on cells that were walls in A."""
    pi_b = np.full((world_b.n_states, 4), 0.25)
    for s_b, (row, col) in enumerate(world_b.grid.cell_of_state):
        s_a = world_a.grid.state_of_cell[row, col]
        if s_a >= 0:
            pi_b[s_b] = pi_a[s_a]
    return np.broadcast_to(pi_b, (T, world_b.n_states, 4))


_, _, expert_b = soft_value_iteration(trans_b, world_b.phi @ THETA_TRUE, T)
success_expert_b = success_probability(trans_b, expert_b, world_b.p0, goal_b)
for run in runs:
    bc = bc_policy(run["states"], run["actions"], world_a.n_states, 4)
    _, _, irl_b = soft_value_iteration(trans_b, world_b.phi @ run["theta"], T)
    run["bc_a"] = success_probability(trans_a, np.broadcast_to(bc, (T, world_a.n_states, 4)), world_a.p0, goal_a)
    run["bc_b"] = success_probability(trans_b, bc_in_b(bc), world_b.p0, goal_b)
    run["irl_b"] = success_probability(trans_b, irl_b, world_b.p0, goal_b)
    run["irl_b_hard"] = success_probability(trans_b, M.expert_policy(world_b, world_b.phi @ run["theta"]),
                                            world_b.p0, goal_b)
print(f"the true reward's expert in B: {success_expert_b:.4f}")
print("BC in A (where it was trained):        ", spread("bc_a"))
print("BC in B (walls moved):                 ", spread("bc_b"))
print("learned reward in B, soft-optimal:     ", spread("irl_b"))
print("learned reward in B, optimal (hard VI):", spread("irl_b_hard"))
assert all(run["irl_b"] > 0.95 and run["irl_b_hard"] > 0.999 for run in runs)
assert all(run["bc_b"] < 0.05 for run in runs) and all(run["bc_a"] > 0.95 for run in runs)

fig, axes = plt.subplots(1, 2, figsize=(13, 3.4))
_, _, irl_b0 = soft_value_iteration(trans_b, world_b.phi @ runs[0]["theta"], T)
irl_paths, _ = M.sample_trajectories(world_b, irl_b0, 12, np.random.default_rng(200))
bc_paths, _ = M.sample_trajectories(world_b, bc_in_b(bc_policy(runs[0]["states"], runs[0]["actions"],
                                                               world_a.n_states, 4)), 12, np.random.default_rng(201))
plot_grid(world_b, world_b.phi @ runs[0]["theta"], ax=axes[0], label="learned reward (seed 0)",
          title="world B: planning with the learned reward")
plot_trajectories(world_b, irl_paths, ax=axes[0], color="tab:orange")
plot_grid(world_b, world_b.phi @ runs[0]["theta"], ax=axes[1], label="learned reward (seed 0)",
          title="world B: the BC policy from world A")
plot_trajectories(world_b, bc_paths, ax=axes[1], color="tab:red")
plt.show()


# %% [markdown]
# BC succeeds in A and fails in B: it follows the road to where the gap was and keeps choosing
# the action that led through it, now a move into the wall, which stays put.
# Planning with the learned reward goes down to the new gap. What this does **not** show: that
# rewards always transfer. It works here because the features (terrain) do not depend on the
# walls and the true reward lies in their span; a reward learned in one-hot *state* features
# would say nothing about cells the expert never visited, and a reward that depends on the old
# layout ("be near the old gap") would transfer the mistake. Deck 003's "a learned reward function
# can adapt to new environment dynamics" holds under these conditions, not in general. Also,
# MaxEnt IRL needs the dynamics (here $P$) to run soft value iteration; the deck's table calls
# this "online interaction (RL)", but in the tabular case it is a model, not interaction.
#
# ## 6. Three traps, measured
#
# ### 6a. A hard max instead of the soft max
#
# Replace $\log\sum\exp$ by $\max$ (ordinary value iteration) and "expected feature counts" by
# those of the resulting optimal policy. The optimal policy is deterministic: it gives many of
# the expert's actions probability 0, the likelihood is $-\infty$, and its counts jump between
# integer paths instead of moving smoothly with $\theta$, so they cannot match the expert's
# averages. (Max-margin planning, Ratliff et al. 2006, from deck 001's itinerary, does use the
# hard max, legitimately: its objective is a margin between the expert's path and the best
# loss-augmented path, a subgradient method for a hinge loss, not this likelihood.)

# %%
def hard_value_iteration(trans, reward, horizon):
    """The trap: max instead of log-sum-exp; the policy is the argmax (one-hot)."""
    V = np.zeros((horizon + 1, trans.n_states))
    Q = np.empty((horizon, trans.n_states, trans.n_actions))
    for t in range(horizon - 1, -1, -1):
        Q[t] = reward[:, None] + trans.expect(V[t + 1])
        V[t] = Q[t].max(axis=1)
    return Q, V, np.eye(trans.n_actions)[Q.argmax(axis=2)]


for run in runs:
    theta, g, history = fit_reward(trans_a, world_a.phi, run["states"], T, max_steps=len(run["history"]) + 50,
                                   planner=hard_value_iteration)
    _, _, pi = hard_value_iteration(trans_a, world_a.phi @ theta, T)
    run["hard_gap"], run["hard_history"] = np.abs(g).max(), history
    run["hard_zero"] = float((pi[np.arange(T), run["states"][:, :-1], run["actions"]] == 0).mean())
print(f"after up to {max(len(r['hard_history']) for r in runs)} steps (50 more than the soft fit of the same seed, "
      f"which needed {spread('steps', '.1f')}):")
print("  max |feature gap| with the hard max:", spread("hard_gap"))
print("  fraction of the expert's actions to which the hard policy gives probability 0:", spread("hard_zero"),
      "-> log-likelihood -inf on every seed")
assert all(run["hard_gap"] > 0.5 for run in runs) and all(run["hard_zero"] > 0.2 for run in runs)


# %% [markdown]
# ### 6b. `exp(reward)` overflows
#
# The 2008 paper writes the backward pass in probability space, with partition functions
# $Z_t(s) = e^{V_t(s)}$: $Z_T = 1$, $Z_t(s) = \sum_a e^{r(s)} \sum_{s'} P(s' \mid s, a) Z_{t+1}(s')$,
# $\pi_t(a \mid s) = e^{r(s)} \sum_{s'} P Z_{t+1} / Z_t(s)$. That is the same recursion, and it
# breaks as soon as a *return* passes about 709 (the largest `x` with `exp(x)` finite in float64),
# even when every single reward is moderate: 30 steps at 25 per step are enough. Below, both
# versions on world A, with the true reward scaled up and down.

# %%
def soft_value_iteration_in_probability_space(trans, reward, horizon):
    """The trap: Z_t = exp(V_t) computed directly. Returns V = log Z (T+1, S) and the policy."""
    Z = np.ones((horizon + 1, trans.n_states))
    policy = np.empty((horizon, trans.n_states, trans.n_actions))
    for t in range(horizon - 1, -1, -1):
        Z_action = np.exp(reward)[:, None] * trans.expect(Z[t + 1])
        Z[t] = Z_action.sum(axis=1)
        policy[t] = Z_action / Z[t][:, None]
    return np.log(Z), policy


print(f"largest x with exp(x) finite in float64: {np.log(np.finfo(float).max):.2f}")
r_star = world_a.phi @ THETA_TRUE
cases = {"r*": r_star, "10 r*": 10 * r_star, "100 r*": 100 * r_star,
         "-1000 everywhere": np.full(world_a.n_states, -1000.0),
         "uniform in [-1000, 1000]": np.random.default_rng(3).uniform(-1000, 1000, world_a.n_states)}
print(f"{'reward':<26} {'max |V_0|':>9} {'probability space: non-finite V, pi':>37} {'warnings':>9} {'log space':>10}")
for label, r in cases.items():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        V_p, pi_p = soft_value_iteration_in_probability_space(trans_a, r, T)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the log-space version must stay silent
        _, V_l, pi_l = soft_value_iteration(trans_a, r, T)
    finite = bool(np.isfinite(V_l).all() and np.isfinite(pi_l).all())
    broken = f"{(~np.isfinite(V_p)).mean():.0%}, {(~np.isfinite(pi_p)).mean():.0%}"
    print(f"{label:<26} {np.abs(V_l[0]).max():9.0f} {broken:>37} {len(caught):9d} "
          f"{'finite' if finite else 'BROKEN':>10}")
    assert finite
    if label == "r*":  # the same recursion while it fits in floating point
        assert np.allclose(V_p, V_l, rtol=1e-12) and np.allclose(pi_p, pi_l, rtol=1e-10, atol=1e-14) and not caught
    else:
        assert not np.isfinite(pi_p).all() and caught

# %% [markdown]
# At the true scale the two agree. At 10 times the reward the returns near the goal overflow
# (`inf / inf` is NaN), and strongly negative rewards underflow to `0 / 0`; the log-space version
# stays finite and silent in every case. The learned $\theta$ of a long-horizon task
# can easily reach such scales during the first gradient steps.
#
# ### 6c. A discount in one pass and not the other
#
# Our model has no discount: the horizon is finite. A discount $\gamma$ can be part of a model,
# but then it must be in both passes, the values $Q_t = r + \gamma P V_{t+1}$ *and* the counts
# $\sum_t \gamma^t D_t \phi$ (and the expert's counts $\sum_t \gamma^t \phi(s_t)$). Two ways to
# get it wrong, with $\gamma = 0.9$:
#
# - **discounted backward pass only**: the planner values the far goal at a fraction, so to
#   reproduce the expert's (undiscounted) visits it needs an inflated goal reward; the fit
#   converges, to the wrong reward, and the model predicts held-out demonstrations worse;
# - **discounted visitation only**: the model's counts sum to $\sum_t \gamma^t$ while the
#   expert's sum to $T$, so with features summing to 1 the entries of the "gradient" sum to
#   $T - \sum_{t<T} \gamma^t$ for *every* $\theta$: it can never vanish.

# %%
GAMMA = 0.9


def discounted_backward(trans, reward, horizon):
    S, A = trans.n_states, trans.n_actions
    V, Q = np.zeros((horizon + 1, S)), np.empty((horizon, S, A))
    for t in range(horizon - 1, -1, -1):
        Q[t] = reward[:, None] + GAMMA * trans.expect(V[t + 1])
        m = Q[t].max(axis=1)
        V[t] = m + np.log(np.exp(Q[t] - m[:, None]).sum(axis=1))
    return Q, V, np.exp(Q - V[:-1, :, None])


def discounted_visitation(trans, policy, p0):
    return state_visitation(trans, policy, p0) * GAMMA ** np.arange(len(policy))[:, None]


for run in runs:
    theta_b, g_b, hist_b = fit_reward(trans_a, world_a.phi, run["states"], T, planner=discounted_backward)
    held_s, held_a = M.sample_trajectories(world_a, expert_a, N_HELD_OUT, np.random.default_rng(1000 + run["seed"]))
    _, _, pi_b = discounted_backward(trans_a, world_a.phi @ theta_b, T)
    _, _, pi_ok = soft_value_iteration(trans_a, world_a.phi @ run["theta"], T)
    run["disc_goal"] = theta_b[3] - theta_b[0]
    run["disc_gap"] = np.abs(g_b).max()
    run["disc_nll_excess"] = nll(pi_b, held_s, held_a) - nll(pi_ok, held_s, held_a)
    theta_f, g_f, hist_f = fit_reward(trans_a, world_a.phi, run["states"], T, visitation=discounted_visitation,
                                      max_steps=100)
    run["fwd_gap"], run["fwd_sum"], run["fwd_history"] = np.abs(g_f).max(), g_f.sum(), hist_f
for run in runs:
    run["goal_weight"] = run["theta"][3] - run["theta"][0]
print(f"goal weight relative to plain: true {THETA_TRUE[3] - THETA_TRUE[0]:.1f}; "
      f"consistent fit {spread('goal_weight')}")
print("discounted backward pass only: max |gap| at the end", spread("disc_gap", ".1e"))
print("                               goal weight", spread("disc_goal"))
print("                               held-out NLL minus the consistent fit's (nats/trajectory)",
      spread("disc_nll_excess"))
print(f"discounted visitation only:    max |gap| after 100 steps {spread('fwd_gap')}")
print(f"                               sum of the gradient's entries {spread('fwd_sum')}; "
      f"T - sum_t gamma^t = {T - (1 - GAMMA ** T) / (1 - GAMMA):.4f}")
assert all(run["disc_goal"] > 2 * (THETA_TRUE[3] - THETA_TRUE[0]) and run["disc_nll_excess"] > 0.1 for run in runs)
assert all(abs(run["fwd_sum"] - (T - (1 - GAMMA ** T) / (1 - GAMMA))) < 1e-9 and run["fwd_gap"] > 1 for run in runs)

fig, ax = plt.subplots(figsize=(6.5, 3.6))
for key, color, label in (("history", "tab:blue", "soft max, consistent"), ("hard_history", "tab:red", "hard max (6a)"),
                          ("fwd_history", "tab:purple", "discounted visitation only (6c)")):
    for i, run in enumerate(runs):
        ax.semilogy(np.arange(1, len(run[key]) + 1), run[key], color=color, alpha=0.7, label=label if i == 0 else None)
ax.axhline(1e-3, color="k", linestyle="--", linewidth=1)
ax.set_xlabel("gradient step")
ax.set_ylabel("max |feature gap| (visits per trajectory)")
ax.set_title("only the consistent soft model matches the features (5 seeds each)")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## 7. Sparse and fast
#
# Each gradient step is one soft value iteration and one forward pass, each $T$ products with
# $P$. Dense, a product costs $S^2 A$ multiply-adds; with successor lists it costs $S A B$ for at
# most $B$ successors per $(s, a)$ (3 in a slippery gridworld). The sparse code above is the same
# recursion as a dense one; checked on a slippery 16 x 16 world against a dense implementation
# written directly with `P @ V` and `einsum`, to 1e-9. `make bench` (`benchmarks/bench_irl.py`)
# times the two on a 32 x 32 world with horizon 64 and reports the speed-up against its target
# of 10x; timings are not printed here because they differ from run to run.

# %%
walls16 = [(r, 5) for r in range(12)] + [(r, 10) for r in range(4, 16)]
dense16 = M.gridworld(16, 16, horizon=32, walls=walls16, goals=[(15, 15)], start=(0, 0), slip=0.1, features="coords")
trans16 = sparse_gridworld(16, 16, walls=walls16, goals=[(15, 15)], slip=0.1)  # built without (S, A, S)
assert np.array_equal(trans16.to_dense(), dense16.P)
r16 = dense16.phi @ np.array([1.0, 2.0])
V_d = np.zeros((33, dense16.n_states))
Q_d = np.empty((32, dense16.n_states, 4))
for t in range(31, -1, -1):
    Q_d[t] = r16[:, None] + dense16.P @ V_d[t + 1]
    V_d[t] = np.logaddexp.reduce(Q_d[t], axis=1)
pi_d = np.exp(Q_d - V_d[:-1, :, None])
D_d = np.empty((32, dense16.n_states))
D_d[0] = dense16.p0
for t in range(31):
    D_d[t + 1] = np.einsum("s,sa,sap->p", D_d[t], pi_d[t], dense16.P)
_, V_s, pi_s = soft_value_iteration(trans16, r16, 32)
D_s = state_visitation(trans16, pi_s, dense16.p0)
S16 = dense16.n_states
print(f"16 x 16, slip 0.1: {S16} states, B = {trans16.branching}; per product {S16 * S16 * 4} (dense) vs "
      f"{S16 * 4 * trans16.branching} (sparse) multiply-adds, {S16 / trans16.branching:.0f} times fewer")
print(f"max |dense - sparse|: V {np.abs(V_d - V_s).max():.1e}, policy {np.abs(pi_d - pi_s).max():.1e}, "
      f"visitation {np.abs(D_d - D_s).max():.1e}")
assert np.abs(V_d - V_s).max() < 1e-9 and np.abs(pi_d - pi_s).max() < 1e-9 and np.abs(D_d - D_s).max() < 1e-9

# %% [markdown]
# ## 8. The relative: GAIL
#
# MaxEnt IRL matches the expert's feature expectations exactly, with a planner in the loop and a
# known model. Generative adversarial imitation learning (Ho and Ermon, 2016) keeps the idea and
# drops both requirements: instead of a reward linear in fixed features it trains a discriminator
# $D(s, a)$ to tell the policy's state-action pairs from the expert's, and instead of soft value
# iteration it improves the policy by RL on samples, with reward $-\log D(s, a)$ ($D$ is trained
# towards 1 on the policy's pairs and 0 on the expert's). Ho and Ermon
# show that IRL followed by RL amounts to matching *occupancy measures* (the discounted visitation
# of state-action pairs, deck 003's $\rho_\pi$) under a regulariser on the cost: MaxEnt IRL with
# linear features matches their linear projections (the feature counts of section 3), while
# GAIL's regulariser makes the inner maximisation, at the optimal discriminator, equal to
# $2\,\mathrm{JS}(\rho_\pi \,\|\, \rho_{\pi_E}) - \log 4$, a Jensen-Shannon divergence between the
# whole occupancy measures, minus an entropy bonus $\lambda H(\pi)$. Deck 003's statement of this
# theorem is right with that qualification (optimal discriminator, normalised occupancy
# measures); what GAIL gives up is the reward: its discriminator is not a reward you can plan with
# in a world with new walls, and the adversarial game has none of the concavity that made
# section 3 converge on every seed.
#
# ## Summary
#
# - The maximum-entropy expert: $p(\xi \mid s_0) = e^{R(\xi)} / Z(s_0)$ for deterministic dynamics,
#   produced by soft value iteration, $V_0 = \log Z$ (checked by enumeration). With stochastic
#   dynamics the causal form ($Q = r + \mathbb{E}_{s'} V$) is the model of an agent; the joint
#   form lets the agent choose its luck (measured on the gamble).
# - Conventions: rewards at $t = 0..T-1$, $V_T = 0$; the visitation holds $s_0 .. s_{T-1}$ and sums
#   to $T$. In log space everything stays finite for rewards of $\pm 1000$.
# - The gradient of the log-likelihood is expert feature counts minus those of the
#   **soft-optimal policy of the current reward** (checked by finite differences); ascent matches
#   the feature expectations to $10^{-3}$ on every seed.
# - The reward is identified up to a shift (and within the span of the features); its scale is
#   fixed by the model's temperature. Planned in a world with moved walls it succeeds where the
#   BC policy fails, because the features do not depend on the walls.
# - Traps: a hard max (no gradient, zero likelihood), `exp` of returns (overflow beyond 709), and a
#   discount in one pass only (the wrong reward, or a gradient that never vanishes).
#
# In the exercise you implement soft value iteration (time-indexed, log space, stochastic
# dynamics), the visitation and the gradient, checked against enumeration of every trajectory,
# finite differences and Monte Carlo.
