# %% [markdown]
# # 01 · MDPs and trajectory likelihoods
#
# Imitation learning starts from demonstrations: an expert acts, we record what it saw and what
# it did. This lecture sets up the language of the whole course and proves its first result:
#
# 1. an MDP and a policy define a **probability distribution over trajectories**;
# 2. its log, the **log-likelihood**, splits into a part that depends on the policy and a part
#    that depends only on the environment;
# 3. so maximising the likelihood of demonstrations over policies needs **no model of the
#    dynamics**: that is behavior cloning (BC), and in a tabular MDP its solution is **counting**.
#
# Every claim below is checked by an experiment whose outcome the notebook asserts.

# %%
import dataclasses
import math

import matplotlib.pyplot as plt
import numpy as np

from il_course import mdp as M
from il_course.plotting import plot_grid, plot_policy, plot_trajectories

rng = np.random.default_rng(0)  # every random draw below comes from this generator

# %% [markdown]
# ## 1. States, actions, dynamics
#
# A finite-horizon tabular MDP has $S$ states, $A$ actions, an initial distribution
# $p_0(s)$, dynamics $P(s' \mid s, a)$ and a horizon $T$: a **trajectory**
#
# $$\xi = (s_0, a_0, s_1, a_1, \dots, s_{T-1}, a_{T-1}, s_T)$$
#
# has $T$ actions and $T + 1$ states. `il_course.mdp` stores `P` as an array of shape
# `(S, A, S)`, `P[s, a, s2]` $= P(s_2 \mid s, a)$, and `p0` of shape `(S,)`.
#
# Our running example is a gridworld. Walls are not states; the goal `G` is absorbing. The
# actions are up, right, down, left; with probability 0.1 the agent slips to one of the two
# perpendicular directions. The expert is rewarded for every step it spends in the goal.

# %%
MAP = ["S...#....",
       ".##.#.##.",
       ".#.......",
       ".#.##.##.",
       "...#....G"]
world = M.gridworld_from_map(MAP, horizon=20, slip=0.1, step_reward=-0.01)
S, A, T = world.n_states, world.n_actions, world.horizon
start, goal = world.grid.state(0, 0), world.grid.state(4, 8)
print(world)

s = world.grid.state(2, 2)
print("from cell (2, 2), action 'right': next-state probabilities",
      {tuple(world.grid.cell_of_state[s2].tolist()): float(p) for s2, p in enumerate(world.P[s, M.RIGHT]) if p > 0})

# %% [markdown]
# Each row `P[s, a, :]` is a probability distribution over next states (the `TabularMDP`
# constructor rejects anything else). Moving right from (2, 2) goes right with probability 0.9
# and slips up or down with 0.05 each; a slip into a wall stays put.

# %%
assert np.allclose(world.P.sum(axis=-1), 1.0) and (world.P >= 0).all()
assert np.isclose(world.P[s, M.RIGHT].max(), 0.9)

# %% [markdown]
# ## 2. Policies and an expert
#
# A **policy** $\pi(a \mid s)$ is an array `(S, A)` whose rows are distributions over actions.
# In a finite-horizon problem the best behaviour may depend on the time left, so we also allow
# a **time-indexed** policy $\pi_t(a \mid s)$, shape `(T, S, A)`.
#
# Our expert is optimal: finite-horizon value iteration (backward induction,
# $Q_t = r + P V_{t+1}$, $V_t = \max_a Q_t$) gives a deterministic time-indexed policy.

# %%
vi = M.value_iteration(world)
expert = vi.policy  # (T, S, A), one-hot
demo_states, demo_actions = M.sample_trajectories(world, expert, 100, rng)  # (100, T+1), (100, T)

fig, axes = plt.subplots(1, 2, figsize=(12, 3.6))
plot_grid(world, vi.V[0], ax=axes[0], label="$V_0(s)$", title="value at t = 0 and the expert's actions")
plot_policy(world, expert, t=0, ax=axes[0])
plot_grid(world, ax=axes[1], title="15 of 100 expert demonstrations (slip 0.1)")
plot_trajectories(world, demo_states[:15], ax=axes[1])
plt.show()

reached = (demo_states[:, -1] == goal).mean()
print(f"{reached:.0%} of the demonstrations end in the goal")
assert reached == 1.0  # the horizon leaves enough slack for slips

# %% [markdown]
# The demonstrations are not all the same even though the expert is deterministic: the
# world slips, and the expert reacts to wherever it lands.
#
# ## 3. The probability of a trajectory
#
# Sampling a trajectory draws $s_0 \sim p_0$, then alternately $a_t \sim \pi_t(\cdot \mid s_t)$
# and $s_{t+1} \sim P(\cdot \mid s_t, a_t)$. By the chain rule of probability, each draw depending
# only on the previous state (the Markov property),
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
ax.set_xlabel("the 20 most likely trajectories")
ax.set_ylabel("probability")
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
    math.log(uniform[s_, a_]) + math.log(long_world.P[s_, a_, s2])
    for s_, a_, s2 in zip(long_states[0, :-1], long_actions[0], long_states[0, 1:]))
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
# $$\log \frac{p_{\pi}(\mathcal D)}{p_{\pi'}(\mathcal D)} = \sum_{i, t} \log \frac{\pi(a_t^i \mid s_t^i)}{\pi'(a_t^i \mid s_t^i)}.$$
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
ax.set_xlabel("log-likelihood, true dynamics")
ax.set_ylabel("log-likelihood, wrong dynamics")
ax.set_title("60 policies: a line of slope 1")
plt.show()

# %% [markdown]
# So the best policy is the same whatever we believe about the dynamics:
#
# $$\arg\max_\pi \sum_i \log p_\pi(\xi_i) = \arg\max_\pi \sum_{i, t} \log \pi_t(a^i_t \mid s^i_t).$$
#
# This is **behavior cloning**: supervised learning of actions from states, maximum likelihood
# with no model of the world. (Knowing the world still matters for what the cloned policy
# *does* when it runs: that is unit 03.)
#
# ## 6. Tabular BC is counting
#
# Let $N(s, a)$ be how often the demonstrations take $a$ in $s$, and $N(s) = \sum_a N(s, a)$.
# For a stationary policy the objective separates over states:
#
# $$\sum_{i, t} \log \pi(a^i_t \mid s^i_t) = \sum_s N(s) \sum_a q_s(a) \log \pi(a \mid s),
#   \qquad q_s(a) = \frac{N(s, a)}{N(s)}.$$
#
# For each visited state, $\sum_a q_s(a) \log \pi(a \mid s) = \sum_a q_s(a) \log q_s(a) -
# \mathrm{KL}(q_s \,\|\, \pi(\cdot \mid s))$, and the KL divergence is $\ge 0$ with equality
# only at $\pi(\cdot \mid s) = q_s$. So the maximum-likelihood policy is the **empirical
# frequency** $\hat\pi(a \mid s) = N(s, a) / N(s)$. In an unvisited state every choice has the same
# likelihood: the data say nothing there, and we need a rule; we use the uniform distribution.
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
ax.set_xlabel("policy log-likelihood of the 100 noisy demonstrations")
ax.legend(loc="upper left")
plt.show()

# %% [markdown]
# The counted policy explains the data even better than the policy that produced it: maximum
# likelihood fits the sample, noise included. With more data the two get closer, measured
# on the states of the expert's path (visited often enough to estimate):

# %%
on_path = np.unique(demo_states[:, :-1])  # states of the clean expert demonstrations
on_path = on_path[on_path != goal]
target = noisy[on_path]
errors = []
sizes = [10, 30, 100, 300, 1000]
for n_demos in sizes:
    s_n, a_n = M.sample_trajectories(world, noisy, n_demos, np.random.default_rng(n_demos))
    c = np.zeros((S, A))
    np.add.at(c, (s_n[:, :-1], a_n), 1)  # the vectorised form of the loop above
    estimate = np.where(c.sum(1, keepdims=True) > 0, c / np.maximum(c.sum(1, keepdims=True), 1), 1 / A)
    errors.append(float(np.abs(estimate[on_path] - target).sum(axis=1).mean() / 2))  # total variation
print("mean total-variation distance to the demonstrator:", dict(zip(sizes, np.round(errors, 3))))
assert errors[-1] < errors[0] and errors[-1] < 0.1

# %% [markdown]
# ## 7. BC from clean demonstrations
#
# The expert is time-indexed, the counted policy stationary: counting pools all time steps. In
# this world that costs nothing: on every state its demonstrations pass through, the expert
# takes the same action whatever the time, so counting gives a deterministic policy on every
# visited state, identical to the expert's choice there. (A time-indexed count, $N_t(s, a)$,
# fits the same data with $T$ times fewer samples per entry.) Unvisited states get the uniform rule.

# %%
counts = np.zeros((S, A))
np.add.at(counts, (demo_states[:, :-1], demo_actions), 1)
visits = counts.sum(axis=1)
bc = np.where(visits[:, None] > 0, counts / np.maximum(visits[:, None], 1), 1 / A)
visited = visits > 0
print(f"{visited.sum()} of {S} states visited; on them BC is deterministic: "
      f"{bool(np.all(bc[visited].max(axis=1) == 1.0))}")
assert np.all(bc[visited].max(axis=1) == 1.0)
agree = [np.argmax(bc[s_]) == np.argmax(expert[t, s_]) for s_, t in
         zip(demo_states[:, :-1].ravel(), np.tile(np.arange(T), len(demo_states)))]
assert all(agree)  # on the data, BC takes the expert's action at every step

fig, ax = plt.subplots(figsize=(6.5, 3.6))
plot_grid(world, np.log1p(visits), ax=ax, cmap="Blues", vmin=0, label="log(1 + N(s))",
          title="BC from 100 demos: visits and the counted policy")
plot_policy(world, bc, ax=ax, color="tab:red")
plt.show()

# %% [markdown]
# Where the expert never went, BC has only the uniform rule. How much that matters depends on
# how often the learner ends up there: roll out BC policies learnt from few and many
# demonstrations.

# %%
success = {}
for n_demos in [1, 3, 10, 30, 100]:
    s_n, a_n = demo_states[:n_demos], demo_actions[:n_demos]
    c = np.zeros((S, A))
    np.add.at(c, (s_n[:, :-1], a_n), 1)
    policy_n = np.where(c.sum(1, keepdims=True) > 0, c / np.maximum(c.sum(1, keepdims=True), 1), 1 / A)
    rollouts, _ = M.sample_trajectories(world, policy_n, 2000, rng)
    success[n_demos] = float((rollouts[:, -1] == goal).mean())
expert_rollouts, _ = M.sample_trajectories(world, expert, 2000, rng)
success_expert = (expert_rollouts[:, -1] == goal).mean()
print("BC success rate by number of demonstrations:", success, f"expert: {success_expert:.3f}")
assert success[1] < success[100] and success[100] >= 0.95

fig, ax = plt.subplots(figsize=(5, 3))
ax.semilogx(list(success), list(success.values()), "o-", label="BC (counting)")
ax.axhline(success_expert, color="k", linestyle="--", label="expert")
ax.set_xlabel("number of demonstrations")
ax.set_ylabel("reaches the goal")
ax.legend()
plt.show()

# %% [markdown]
# ## Summary
#
# - An MDP and a policy define $p_\pi(\xi) = p_0(s_0) \prod_t \pi_t(a_t \mid s_t) P(s_{t+1} \mid s_t, a_t)$,
#   a distribution over trajectories (it sums to 1; sampling reproduces it).
# - Work with $\log p_\pi$: products of probabilities underflow.
# - The dynamics and the initial distribution add the same amount to the log-likelihood of every
#   policy. Maximising the likelihood of demonstrations over the policy needs no model:
#   behavior cloning is maximum likelihood on $(s_t, a_t)$ pairs.
# - In a tabular MDP the maximiser is the empirical frequency $N(s, a) / N(s)$; unvisited states
#   need a rule. How often the learner reaches states the expert never showed is what the next
#   units are about.
#
# In the exercise you implement the log-likelihood of batches of trajectories (time-indexed
# policies, impossible trajectories), its policy part, and BC by counting.
