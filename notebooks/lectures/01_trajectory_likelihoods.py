# %% [markdown]
# # 01 · MDPs and trajectory likelihoods
#
# Imitation learning starts from demonstrations: an expert acts, we record what it saw and what
# it did. This lecture sets up the language of the whole course and proves its first result.
#
# **Learning goals.** After this lecture you can
#
# 1. define a finite-horizon Markov decision process (MDP) and a policy, stationary or time-indexed;
# 2. write the probability of a trajectory, $p_\pi(\xi)$, and check that it is a distribution;
# 3. split its log into a part that depends on the policy and a part that depends only on the
#    environment, and conclude that maximising the likelihood of demonstrations needs **no model of
#    the dynamics**: that is behavior cloning (BC);
# 4. derive that tabular BC is **counting**, the minimiser of a KL divergence;
# 5. define the **state distribution** $d_\pi$ of a policy, and say why BC's objective, measured
#    on the expert's states, is not the whole story.
#
# **The picture first.** A trajectory is a chain of draws: a start state; the policy picks an
# action from the current state; the world picks the next state from the current state and action.
# Every formula below reads off this graph, one factor per arrow.

# %%
import dataclasses
import math

import matplotlib.pyplot as plt
import numpy as np

from il_course import mdp as M
from il_course.plotting import plot_grid, plot_policy, plot_trajectories, plot_trajectory_model

rng = np.random.default_rng(0)  # every random draw below comes from this generator, or a seeded one

MAP = ["S...#....",
       ".##.#.##.",
       ".#.......",
       ".#.##.##.",
       "...#....G"]
world = M.gridworld_from_map(MAP, horizon=20, slip=0.1, step_reward=-0.01)
S, A, T = world.n_states, world.n_actions, world.horizon
start, goal = world.grid.state(0, 0), world.grid.state(4, 8)
vi = M.value_iteration(world)
expert = vi.policy  # (T, S, A), one-hot: the optimal time-indexed policy
demo_states, demo_actions = M.sample_trajectories(world, expert, 100, rng)  # (100, T+1), (100, T)

fig = plt.figure(figsize=(13, 3.3), constrained_layout=True)
ax_graph, ax_grid = fig.subplots(1, 2, width_ratios=[1.6, 1])
plot_trajectory_model(3, ax=ax_graph)
plot_grid(world, ax=ax_grid, title="the running example: 15 expert demonstrations")
plot_trajectories(world, demo_states[:15], ax=ax_grid)
plt.show()

# %% [markdown]
# ## 1. States, actions, dynamics, rewards
#
# A finite-horizon tabular MDP has $S$ states, $A$ actions, an initial distribution $p_0(s)$,
# dynamics $P(s' \mid s, a)$ (the probability that the next state is $s'$ after action $a$ in state
# $s$), a reward $r(s, a)$ and a horizon $T$. A **trajectory**
#
# $$\xi = (s_0, a_0, s_1, a_1, \dots, s_{T-1}, a_{T-1}, s_T)$$
#
# has $T$ actions and $T + 1$ states; its **return** is $\sum_{t=0}^{T-1} r(s_t, a_t)$ (the final
# state $s_T$ earns nothing). `il_course.mdp` stores `P` as an array of shape `(S, A, S)`,
# `P[s, a, s_next]` $= P(s' \mid s, a)$, `p0` of shape `(S,)` and `r` of shape `(S, A)`.
#
# Our running example is the gridworld above. Walls are not states; the goal `G` is absorbing. The
# actions are up, right, down, left; with probability 0.1 the agent slips to one of the two
# perpendicular directions. Every step in the goal earns 1, every other step costs 0.01.

# %%
print(world)
s = world.grid.state(2, 2)
print("from cell (2, 2), action 'right': next-state probabilities",
      {tuple(world.grid.cell_of_state[s_next].tolist()): float(p)
       for s_next, p in enumerate(world.P[s, M.RIGHT]) if p > 0})
print(f"rewards: {world.r[goal, 0]} per step in the goal, {world.r[start, 0]} elsewhere")
assert np.allclose(world.P.sum(axis=-1), 1.0) and (world.P >= 0).all()
assert np.isclose(world.P[s, M.RIGHT].max(), 0.9)

# %% [markdown]
# Each row `P[s, a, :]` is a probability distribution over next states (the `TabularMDP`
# constructor rejects anything else). Moving right from (2, 2) goes right with probability 0.9
# and slips up or down with 0.05 each; a slip into a wall stays put.
#
# ## 2. Policies and an expert
#
# A **policy** $\pi(a \mid s)$ is an array `(S, A)` whose rows are distributions over actions.
# In a finite-horizon problem the best action may depend on the time left, so we also allow a
# **time-indexed** policy $\pi_t(a \mid s)$, shape `(T, S, A)`.
#
# Our expert is optimal: finite-horizon value iteration (backward induction,
# $Q_t(s, a) = r(s, a) + \sum_{s'} P(s' \mid s, a) V_{t+1}(s')$, $V_t = \max_a Q_t$, $V_T = 0$) gives
# a deterministic time-indexed policy. Does it use the time? Compare its action at each $(t, s)$
# with its action at $t = 0$.

# %%
expert_action = expert.argmax(-1)  # (T, S)
changed = expert_action != expert_action[0]  # (T, S): a different action than at t = 0
visited = np.zeros((T, S), bool)
visited[np.broadcast_to(np.arange(T), demo_actions.shape), demo_states[:, :-1]] = True
# V_t(s) = -0.01 (T - t): only step costs are left, the goal cannot be reached in time to earn anything
hopeless = vi.V[:T] <= -0.01 * (T - np.arange(T))[:, None] + 1e-9  # (T, S)
print(f"the expert's action differs from its t = 0 action on {changed.sum()} of {T * S} (t, s) pairs, "
      f"{(changed & hopeless).sum()} of them hopeless: from there no action reaches the goal in time to earn a reward")
print(f"the 100 demonstrations visit {visited.sum()} pairs; on {(changed & visited).sum()} of them the action differs, "
      f"all hopeless: {(changed & visited & hopeless).sum()}")
assert changed.sum() > 0 and (changed & hopeless).sum() == changed.sum()

fig, ax = plt.subplots(figsize=(7, 2.6))
ax.bar(np.arange(T), changed.sum(1), color="tab:orange", label="states whose action differs from t = 0")
ax.bar(np.arange(T), (changed & visited).sum(1), color="tab:blue", label="... of them visited by the demonstrations")
ax.set(xlabel="time step t", ylabel="number of states",
       title="the expert is time-indexed, but only where nothing is at stake")
ax.legend(fontsize=8)
plt.show()


# %% [markdown]
# Late in the horizon, from states too far from the goal to reach it in time, every action earns the
# same (the step cost only): the actions **tie**, and value iteration breaks ties by the lowest index
# ("up"). So the expert is genuinely time-indexed, but only on these hopeless pairs. Its
# demonstrations rarely visit one (a demonstration that slipped often enough to run out of time):
# on every visited pair from which the goal can still be reached, it takes the same action as at
# $t = 0$, and a stationary policy can copy it exactly there. We will use that in section 8.
#
# ## 3. The probability of a trajectory
#
# Sampling a trajectory draws $s_0 \sim p_0$, then alternately $a_t \sim \pi_t(\cdot \mid s_t)$ (the
# action depends on the current state and the time) and $s_{t+1} \sim P(\cdot \mid s_t, a_t)$ (the
# next state depends on the current state and action): each draw depends only on the arrows into it
# in the graph above, the Markov property. By the chain rule of probability,
#
# $$p_\pi(\xi) = p_0(s_0) \prod_{t=0}^{T-1} \pi_t(a_t \mid s_t)\, P(s_{t+1} \mid s_t, a_t).$$
#
# Straight from the formula, for one trajectory and a stationary policy:

# %%
def trajectory_probability(mdp, pi, states, actions):
    """p_pi(xi) of ONE trajectory, states (T+1,), actions (T,), stationary pi (S, A)."""
    p = mdp.p0[states[0]]
    for t in range(len(actions)):
        p *= pi[states[t], actions[t]] * mdp.P[states[t], actions[t], states[t + 1]]
    return p


# %% [markdown]
# **Claim: $p_\pi$ is a probability distribution over trajectories.** On a world small enough to
# list every sequence, the probabilities sum to 1, and sampling reproduces them. A chain of 3
# states with actions left and right, slip 0.2, $T = 3$: $3^4 \cdot 2^3 = 648$ sequences.

# %%
chain = M.chain(3, horizon=3, slip=0.2)
chain_pi = np.array([[0.3, 0.7], [0.5, 0.5], [0.8, 0.2]])  # chain_pi[s, a]
all_states, all_actions = M.enumerate_trajectories(3, 2, 3)
p_all = np.array([trajectory_probability(chain, chain_pi, s_, a_) for s_, a_ in zip(all_states, all_actions)])
print(f"{len(p_all)} sequences, {np.count_nonzero(p_all)} possible, total probability {p_all.sum():.12f}")
assert abs(p_all.sum() - 1.0) < 1e-12

n = 50_000
sample_states, sample_actions = M.sample_trajectories(chain, chain_pi, n, rng)
order = {(tuple(s_), tuple(a_)): i for i, (s_, a_) in enumerate(zip(all_states.tolist(), all_actions.tolist()))}
index = np.array([order[(tuple(s_), tuple(a_))] for s_, a_ in zip(sample_states.tolist(), sample_actions.tolist())])
frequency = np.bincount(index, minlength=len(p_all)) / n
standard_error = np.sqrt(p_all * (1 - p_all) / n)
print(f"largest |frequency - p| = {np.abs(frequency - p_all).max():.4f}, "
      f"largest in standard errors = {(np.abs(frequency - p_all) / np.maximum(standard_error, 1e-12)).max():.2f}")
assert np.all(np.abs(frequency - p_all) <= 5 * standard_error + 1e-12)

top = np.argsort(p_all)[::-1][:20]
fig, ax = plt.subplots(figsize=(10, 2.8))
ax.bar(np.arange(20) - 0.2, p_all[top], width=0.4, label="$p_\\pi(\\xi)$, formula")
ax.bar(np.arange(20) + 0.2, frequency[top], width=0.4, label=f"frequency in {n} samples")
ax.set_xlabel("the 20 most likely trajectories (rank)")
ax.set_ylabel("probability")
ax.set_title("the formula and the sampler agree")
ax.legend()
plt.show()

# %% [markdown]
# ## 4. Log-likelihood and negative log-likelihood
#
# A product of $2T$ numbers below 1 shrinks exponentially with $T$. In floating point it
# reaches exactly `0.0` long before the trajectory becomes impossible:

# %%
long_world = dataclasses.replace(world, horizon=600)
uniform = M.uniform_policy(long_world)
long_states, long_actions = M.sample_trajectories(long_world, uniform, 1, rng)
p_long = trajectory_probability(long_world, uniform, long_states[0], long_actions[0])
log_p_long = math.log(long_world.p0[long_states[0, 0]]) + sum(
    math.log(uniform[s_, a_]) + math.log(long_world.P[s_, a_, s_next])
    for s_, a_, s_next in zip(long_states[0, :-1], long_actions[0], long_states[0, 1:]))
print(f"600 steps: product of probabilities = {p_long}, sum of logs = {log_p_long:.1f}")
assert p_long == 0.0 and math.isfinite(log_p_long)


# %% [markdown]
# So we work with the **log-likelihood**
#
# $$\log p_\pi(\xi) = \underbrace{\log p_0(s_0) + \sum_t \log P(s_{t+1} \mid s_t, a_t)}_{\text{environment: no } \pi}
#   \;+\; \underbrace{\sum_t \log \pi_t(a_t \mid s_t)}_{\text{policy}}$$
#
# and, for a data set $\mathcal D = \{\xi_1, \dots, \xi_N\}$ of independent demonstrations, with
# the **negative log-likelihood** (NLL) $\;\mathrm{NLL}(\pi) = -\frac1N \sum_i \log p_\pi(\xi_i)$,
# the loss that behavior cloning minimises. The helper below returns the two parts separately.

# %%
def log_likelihood_parts(mdp, pi, states, actions):
    """(policy part, environment part) of log p_pi(xi), summed over a batch of trajectories
    states (n, T+1), actions (n, T), for a stationary pi (S, A). Assumes every term is > 0."""
    policy_part = environment_part = 0.0
    for s_, a_ in zip(states.tolist(), actions.tolist()):
        environment_part += math.log(mdp.p0[s_[0]])
        for t in range(len(a_)):
            policy_part += math.log(pi[s_[t], a_[t]])
            environment_part += math.log(mdp.P[s_[t], a_[t], s_[t + 1]])
    return policy_part, environment_part


# %% [markdown]
# ## 5. Why maximising the likelihood needs no dynamics
#
# **Claim: how two policies compare on the same data does not depend on $P$ or $p_0$.** The
# environment part is the same for every policy, so it cancels in any difference (any
# likelihood *ratio*):
#
# $$\log \frac{p_{\pi}(\mathcal D)}{p_{\pi'}(\mathcal D)}
#   = \sum_{i, t} \log \frac{\pi_t(a_t^i \mid s_t^i)}{\pi'_t(a_t^i \mid s_t^i)}.$$
#
# Experiment: take 60 candidate policies (mixtures of a noisy copy of the expert with random
# policies) and score them on the 100 demonstrations, once with the true world and once with a
# *wrong* model of it (slip 0.4 instead of 0.1, a different start distribution). The
# log-likelihoods change, their differences do not.

# %%
wrong_world = dataclasses.replace(M.gridworld_from_map(MAP, horizon=20, slip=0.4), p0=np.full(S, 1 / S))
guess = 0.6 * expert[0] + 0.4 / A  # a stationary guess at the expert, (S, A)
candidates = [(1 - w) * guess + w * rng.dirichlet(np.ones(A), size=S) for w in np.linspace(0, 1, 60)]
scores_true = np.array([sum(log_likelihood_parts(world, pi, demo_states, demo_actions)) for pi in candidates])
scores_wrong = np.array([sum(log_likelihood_parts(wrong_world, pi, demo_states, demo_actions)) for pi in candidates])
offset = scores_wrong - scores_true
print(f"log-likelihoods under the true world: {scores_true.min():.0f} .. {scores_true.max():.0f}")
print(f"wrong model minus true world: {offset.mean():.2f} for every candidate (spread {offset.std():.1e})")
assert offset.std() < 1e-9 * np.abs(scores_true).max()
assert np.array_equal(np.argsort(scores_true), np.argsort(scores_wrong))  # the same ranking

fig, ax = plt.subplots(figsize=(4.5, 3.6))
ax.plot(scores_true, scores_wrong, ".")
ax.set_xlabel("log-likelihood (nats), true dynamics")
ax.set_ylabel("log-likelihood (nats), wrong dynamics")
ax.set_title("60 policies: a line of slope 1")
plt.show()

# %% [markdown]
# So the best policy is the same whatever we believe about the dynamics:
#
# $$\arg\max_\pi \sum_i \log p_\pi(\xi_i) = \arg\max_\pi \sum_{i, t} \log \pi_t(a^i_t \mid s^i_t).$$
#
# This is **behavior cloning**: supervised learning of actions from states, maximum likelihood
# with no model of the world. (What the cloned policy *does* when it runs still depends on the
# world: section 7, and unit 03.)
#
# ## 6. Tabular BC is counting
#
# Let $N(s, a)$ be how often the demonstrations take $a$ in $s$ (at any $t < T$), $N(s) = \sum_a N(s, a)$
# and $M = \sum_s N(s)$ the number of (state, action) pairs. For a stationary policy the objective
# separates over states:
#
# $$\frac1M \sum_{i, t} \log \pi(a^i_t \mid s^i_t) = \sum_s \hat d(s) \sum_a q_s(a) \log \pi(a \mid s),
#   \qquad \hat d(s) = \frac{N(s)}{M},\quad q_s(a) = \frac{N(s, a)}{N(s)}.$$
#
# For each visited state, $\sum_a q_s(a) \log \pi(a \mid s) = -H(q_s) - \mathrm{KL}(q_s \,\|\, \pi(\cdot \mid s))$
# with $H$ the entropy, and the KL divergence is $\ge 0$ with equality only at $\pi(\cdot \mid s) = q_s$.
# So BC minimises an **expected KL divergence**, $\sum_s \hat d(s)\, \mathrm{KL}(q_s \,\|\, \pi(\cdot \mid s))$,
# and its solution is the **empirical frequency** $\hat\pi(a \mid s) = N(s, a) / N(s)$. In an
# unvisited state every choice has the same likelihood: the data say nothing there, and we need a
# rule; we use the uniform distribution. (The exercise has you implement this expected KL and the
# gradient of the likelihood, and check both against enumeration.)
#
# **Claim: the counted policy beats every other policy in likelihood.** Demonstrations of a
# *noisy* demonstrator make this non-trivial, the best policy is then not deterministic: a
# stationary policy that takes the expert's first-step action with probability 0.7 and a
# uniformly random action otherwise.

# %%
noisy = 0.7 * expert[0] + 0.3 / A  # (S, A), stationary
noisy_states, noisy_actions = M.sample_trajectories(world, noisy, 100, rng)

counts = np.zeros((S, A))
for s_, a_ in zip(noisy_states[:, :-1].ravel(), noisy_actions.ravel()):  # the final state takes no action
    counts[s_, a_] += 1
visits = counts.sum(axis=1, keepdims=True)
pi_hat = np.where(visits > 0, counts / np.maximum(visits, 1), 1 / A)

best = log_likelihood_parts(world, pi_hat, noisy_states, noisy_actions)[0]
others = []
for _ in range(300):
    w = rng.uniform(0.01, 1.0)
    other = (1 - w) * pi_hat + w * rng.dirichlet(np.ones(A), size=S)
    others.append(log_likelihood_parts(world, other, noisy_states, noisy_actions)[0])
others = np.array(others)
truth = log_likelihood_parts(world, noisy, noisy_states, noisy_actions)[0]
print(f"counted policy: {best:.1f}; 300 perturbations: at most {others.max():.1f}; "
      f"the demonstrator itself: {truth:.1f}")
assert best > others.max() and best >= truth

fig, ax = plt.subplots(figsize=(6, 2.8))
ax.hist(others, bins=40, color="0.6", label="perturbed policies")
ax.axvline(best, color="tab:red", label="counted policy $\\hat\\pi$")
ax.axvline(truth, color="tab:blue", linestyle="--", label="the demonstrator")
ax.set_xlabel("policy log-likelihood (nats) of the 100 noisy demonstrations")
ax.set_ylabel("number of policies")
ax.legend(loc="upper left")
plt.show()

# %% [markdown]
# The counted policy explains the data even better than the policy that produced it: maximum
# likelihood fits the sample, noise included. With more data the two get closer, measured
# on the states of the expert's path (visited often enough to estimate), over 10 independent draws
# of demonstrations per size:

# %%
on_path = np.unique(demo_states[:, :-1])  # states of the clean expert demonstrations
on_path = on_path[on_path != goal]
target = noisy[on_path]
sizes = [10, 30, 100, 300, 1000]
tv = np.zeros((len(sizes), 10))  # mean total-variation distance to the demonstrator, per draw
for i, n_demos in enumerate(sizes):
    for draw in range(10):
        s_n, a_n = M.sample_trajectories(world, noisy, n_demos, np.random.default_rng([n_demos, draw]))
        c = np.zeros((S, A))
        np.add.at(c, (s_n[:, :-1], a_n), 1)  # the vectorised form of the loop above
        estimate = np.where(c.sum(1, keepdims=True) > 0, c / np.maximum(c.sum(1, keepdims=True), 1), 1 / A)
        tv[i, draw] = np.abs(estimate[on_path] - target).sum(axis=1).mean() / 2
print("mean total-variation distance to the demonstrator (mean and range over 10 draws):")
for n_demos, row in zip(sizes, tv):
    print(f"  {n_demos:5d} demos: {row.mean():.3f} ({row.min():.3f} .. {row.max():.3f})")
assert (tv[-1].max() < tv[0].min()) and tv[-1].max() < 0.1
assert np.all(np.diff(tv.mean(1)) < 0)


# %% [markdown]
# ## 7. The state distribution, and what BC's objective leaves out
#
# The expected KL above weighs each state by $\hat d(s)$, the fraction of the demonstrations' steps
# spent in $s$. It estimates the **state distribution** of the expert, the distribution of states a
# policy visits, averaged over time:
#
# $$d_\pi(s) = \frac{1}{T} \sum_{t=0}^{T-1} p_t(s \mid \pi), \qquad p_t(s \mid \pi) = \Pr(s_t = s \text{ under } \pi).$$
#
# So BC minimises $\mathbb{E}_{s \sim d_{\pi^*}} \mathrm{KL}(\pi^*(\cdot \mid s) \,\|\, \pi(\cdot \mid s))$
# (with its sample version $\hat d$): a loss **on the expert's states**. When the learner acts, it
# visits states from its own $d_\pi$, and the loss that matters is measured there,
# $\mathbb{E}_{s \sim d_\pi} [\ell(\pi^*(s), \pi(s))]$: a distribution that depends on the policy
# being learned. Estimate both distributions by sampling 20 000 episodes, for the expert and for
# BC from 3 demonstrations, and ask how much of its time each spends in states the demonstrations
# never showed (where BC has only the uniform rule), over 10 draws of the 3 demonstrations.

# %%
def count_policy(states, actions):
    """Tabular BC, stationary: N(s, a) / N(s), uniform where N(s) = 0."""
    c = np.zeros((S, A))
    np.add.at(c, (states[:, :-1], actions), 1)
    return np.where(c.sum(1, keepdims=True) > 0, c / np.maximum(c.sum(1, keepdims=True), 1), 1 / A)


def state_distribution(policy, n, seed):
    """Monte Carlo estimate of d_pi (S,): the fraction of the steps t < T spent in each state."""
    states, _ = M.sample_trajectories(world, policy, n, np.random.default_rng(seed))
    return np.bincount(states[:, :-1].ravel(), minlength=S) / states[:, :-1].size


d_expert = state_distribution(expert, 20_000, seed=1)
off_data = {"expert": [], "BC": []}
for draw in range(10):
    s3, a3 = M.sample_trajectories(world, expert, 3, np.random.default_rng([3, draw]))
    unseen = np.setdiff1d(np.arange(S), s3[:, :-1])
    d_bc = state_distribution(count_policy(s3, a3), 20_000, seed=100 + draw)
    off_data["expert"].append(d_expert[unseen].sum())
    off_data["BC"].append(d_bc[unseen].sum())
off_data = {k: np.array(v) for k, v in off_data.items()}
print("time spent in states the 3 demonstrations never visited, over 10 draws:")
print(f"  the expert: {off_data['expert'].round(3)}\n  BC itself:  {off_data['BC'].round(3)}")
assert np.all(off_data["BC"] > off_data["expert"])

fig, axes = plt.subplots(1, 2, figsize=(12, 3.2), constrained_layout=True)
plot_grid(world, d_expert, ax=axes[0], cmap="Blues", vmin=0, vmax=0.1, label="$d_{\\pi^*}(s)$ (capped at 0.1)",
          title="the expert's state distribution (20 000 episodes)")
plot_grid(world, d_bc, ax=axes[1], cmap="Oranges", vmin=0, vmax=0.1, label="$d_{\\pi}(s)$ (capped at 0.1)",
          title="BC from 3 demonstrations (last draw; blue: its data)")
plot_trajectories(world, s3, ax=axes[1], color="tab:blue")
plt.show()

# %% [markdown]
# On every draw the BC policy spends more of its time off the demonstrations than the expert does
# (the colour scale is capped at 0.1: the absorbing goal holds most of the mass): its small loss on
# the expert's states says little about the states it actually visits. Unit 03 computes both
# distributions exactly and bounds what the difference can cost; unit 04 (DAgger) trains on the
# learner's own distribution.
#
# ## 8. BC from clean demonstrations
#
# The expert is time-indexed, the counted policy stationary: counting pools all time steps. By
# section 2 that costs nothing where it matters: on every visited (time, state) pair from which the
# goal can still be reached, the expert takes its usual action, so the counted policy's most
# frequent action in each visited state is the expert's choice there. (Only a hopeless visit, where
# the expert's action is a tie-break, can add another action to the counts.) A time-indexed count,
# $N_t(s, a)$, would fit the same data with $T$ times fewer samples per entry. Unvisited states get
# the uniform rule.

# %%
bc = count_policy(demo_states, demo_actions)
visited_states = np.unique(demo_states[:, :-1])
print(f"{len(visited_states)} of {S} states visited; BC is deterministic on "
      f"{(bc[visited_states].max(axis=1) == 1.0).sum()} of them")
steps_t = np.broadcast_to(np.arange(T), demo_actions.shape).ravel()
steps_s = demo_states[:, :-1].ravel()
matters = ~hopeless[steps_t, steps_s]  # the demonstrations' steps from which the goal can still be reached
agree = bc[steps_s].argmax(axis=1) == expert[steps_t, steps_s].argmax(axis=1)
print(f"on the {matters.sum()} demonstration steps that are not hopeless, BC's most frequent action is the "
      f"expert's on {agree[matters].sum()}")
assert agree[matters].all()

fig, ax = plt.subplots(figsize=(6.5, 3.6))
visit_counts = np.bincount(demo_states[:, :-1].ravel(), minlength=S)
plot_grid(world, np.log1p(visit_counts), ax=ax, cmap="Blues", vmin=0, label="log(1 + N(s))",
          title="BC from 100 demos: visits and the counted policy")
plot_policy(world, bc, ax=ax, color="tab:red")
plt.show()


# %% [markdown]
# How well does BC do when it runs? Measure it with what the expert optimises. The return counts
# the reward of $(s_t, a_t)$ for $t < T$: a step *into* the goal at the last step earns nothing. So
# the reward-aligned **success** is "in the goal at $t = T - 1$", the last state that earns a
# reward; we report it with the mean return (both from 20 000 episodes per policy, over 10 draws of
# demonstrations per size).
#
# Why not "in the goal at $s_T$"? Because the optimal expert does not try for it: from a state where
# the goal can be reached only at $T$, every action earns the same, the actions tie, and the expert
# takes "up". A stationary BC policy keeps walking and sometimes arrives at $T$, which that metric
# would credit, making BC look better than the expert that taught it (an earlier version of this
# lecture fell into that trap). The last line printed below counts those late arrivals.

# %%
def run(policy, seed, n=20_000):
    """(success at T-1, success at T, mean return, standard error of the mean return) of n episodes."""
    states, actions = M.sample_trajectories(world, policy, n, np.random.default_rng(seed))
    returns = world.r[states[:, :-1], actions].sum(axis=1)
    return (states[:, -2] == goal).mean(), (states[:, -1] == goal).mean(), returns.mean(), returns.std() / math.sqrt(n)


expert_run = run(expert, seed=7)
se = math.sqrt(expert_run[0] * (1 - expert_run[0]) / 20_000)
print(f"expert: in the goal at T-1 {expert_run[0]:.4f} (standard error {se:.4f}), at T {expert_run[1]:.4f}, "
      f"mean return {expert_run[2]:.3f}")
demo_sizes = [1, 3, 10, 30, 100]
results = np.zeros((len(demo_sizes), 10, 4))  # (size, draw, [success T-1, success T, return, its SE])
for i, n_demos in enumerate(demo_sizes):
    for draw in range(10):
        s_n, a_n = M.sample_trajectories(world, expert, n_demos, np.random.default_rng([n_demos, draw, 1]))
        results[i, draw] = run(count_policy(s_n, a_n), seed=1000 * i + draw)
    r = results[i]  # (printed as each size is done: the whole loop takes a while)
    print(f"BC from {n_demos:3d} demos: success at T-1 {r[:, 0].mean():.3f} "
          f"({r[:, 0].min():.3f} .. {r[:, 0].max():.3f}), "
          f"mean return {r[:, 2].mean():.2f} ({r[:, 2].min():.2f} .. {r[:, 2].max():.2f})")
late = results[:, :, 1] - results[:, :, 0]  # BC episodes that reach the goal only at T
print(f"expert episodes that arrive only at T: {expert_run[1] - expert_run[0]:.4f}; BC (10 or more demos): "
      f"{late[2:].mean():.4f} on average, up to {late[2:].max():.4f}")
# nobody beats the optimal expert, beyond 4 standard errors of the Monte Carlo difference
excess = (results[:, :, 2] - expert_run[2]) / np.sqrt(results[:, :, 3] ** 2 + expert_run[3] ** 2)
print(f"BC's mean return minus the expert's, in standard errors: at most {excess.max():.1f}")
assert np.all(excess < 4)
assert np.all(results[:, :, 0] <= expert_run[0] + 4 * (se + math.sqrt(0.25 / 20_000)))
assert results[0, :, 0].mean() < results[-1, :, 0].mean() and results[-1, :, 0].min() >= 0.95
assert late[2:].mean() > 10 * max(expert_run[1] - expert_run[0], 1e-4)

fig, ax = plt.subplots(figsize=(6, 3.2))
ax.semilogx(demo_sizes, results[:, :, 0], color="tab:blue", alpha=0.3, lw=1)  # one line per draw
ax.semilogx(demo_sizes, results[:, :, 0].mean(1), "o-", color="tab:blue", lw=2, label="BC (counting), mean of 10 draws")
ax.axhline(expert_run[0], color="k", linestyle="--", label="the expert")
ax.set_xlabel("number of demonstrations")
ax.set_ylabel("in the goal at t = T - 1")
ax.set_title("BC's success, one thin line per draw of demonstrations")
ax.set_xticks(demo_sizes, [str(n) for n in demo_sizes])
ax.minorticks_off()
ax.legend()
plt.show()

# %% [markdown]
# BC approaches the expert as the demonstrations cover more of the states it reaches, and never
# exceeds it (beyond Monte Carlo error), in return or in reward-aligned success; with few
# demonstrations, which states the draw happened to cover matters a lot (the spread of the thin
# lines).
#
# ## Summary
#
# - An MDP $(p_0, P, r, T)$ and a policy define
#   $p_\pi(\xi) = p_0(s_0) \prod_t \pi_t(a_t \mid s_t) P(s_{t+1} \mid s_t, a_t)$, a distribution over
#   trajectories (it sums to 1; sampling reproduces it).
# - Work with $\log p_\pi$: products of probabilities underflow.
# - The dynamics and the initial distribution add the same amount to the log-likelihood of every
#   policy. Maximising the likelihood of demonstrations over the policy needs no model:
#   behavior cloning is maximum likelihood on $(s_t, a_t)$ pairs.
# - In a tabular MDP the maximiser is the empirical frequency $N(s, a) / N(s)$, the minimiser of an
#   expected KL divergence under the demonstrations' state distribution; unvisited states need a rule.
# - That distribution estimates the expert's $d_{\pi^*}$; the learner runs on its own $d_\pi$ and
#   spends more time where the demonstrations say nothing. What that costs is unit 03.
#
# In the exercise you implement the log-likelihood of batches of trajectories, BC by counting, the
# expected-KL objective and the likelihood's gradient for a softmax policy, each checked against
# enumeration.
