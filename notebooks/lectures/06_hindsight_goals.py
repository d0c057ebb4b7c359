# %% [markdown]
# # 06 · Hindsight goals: goal-conditioned imitation from trajectories without goal labels
#
# Behavior cloning (unit 02) needs demonstrations *of the task*: an expert drove the cart to the
# goal we care about. Often we have something cheaper: **play**, an operator (or a script) moving
# around with no task in mind, recorded without any label saying what it was trying to do. This
# lecture turns such data into a policy that drives to any goal we ask for.
#
# **Learning goals.** You will learn to
#
# 1. write a goal-conditioned policy $\pi(a \mid s, g)$ as conditional imitation, and relate it to
#    the command-conditioned driving policies of the decks (conditional imitation learning, the
#    branched network);
# 2. make goal-labelled training pairs out of unlabeled trajectories by **hindsight relabeling**:
#    every state a trajectory reaches is a goal for the states before it; the strategies
#    *final*, *future* and *episode*, and the remaining horizon $h = t' - t$ as an extra input;
# 3. measure, over 5 training seeds, that relabeled play reaches held-out CartNav goals where
#    behavior cloning of the same play does not, and *why* the strategies differ so much;
# 4. know where relabeling cannot help, and how it differs from HER and GCSL.
#
# **The picture.** The cart below wanders through five waypoints of its own, stopping on each; the
# recording carries no goal. Pick a moment $t$ (the black dot). Hindsight says: whatever the cart
# did next *was* a way to get to the states it reached later. So the pair
# "state $s_t$, goal $s_{t'}$ $\to$ action $a_t$" is a demonstration of reaching $s_{t'}$. The
# strategies differ in which $t'$ they pick: the last state (*final*), states later in the same
# trajectory (*future*), or any state of it, the past included (*episode*). The figure draws the
# goals each strategy would give to this one step.
#
# Every claim below is checked by an `assert` in the cell that measures it; every number quoted
# is printed by the notebook.

# %%
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.patches import Rectangle
from torch import nn

import il_course  # registers the environments
from il_course.ensemble import member_blocks, rollout_members
from il_course.envs import cartnav
from il_course.experts import TwoWayObstacleExpert, WaypointPDExpert, with_noise
from il_course.goals import goal_policy
from il_course.plotting import plot_cartnav
from il_course.rollout import evaluate, rollout
from il_course.train import GaussianMLPEnsemble, fit_ensemble, gaussian_mlp, input_scaling

torch.set_num_threads(1)  # small networks: one thread is faster, and every number reproducible

NAV, OBSTACLE = "il_course/CartNav-v0", "il_course/CartNavObstacle-v0"
SEEDS = list(range(5))  # training seeds: each has its own play data, relabeling draws, weights, minibatches
N_PLAY, PLAY_STEPS, N_WAYPOINTS, PLAY_NOISE = 100, 400, 5, 0.1  # play episodes, steps each, waypoints, action noise
N_EVAL, EVAL_SEED = 200, 10_000  # held-out CartNav episodes: env seeds 10_000 ... 10_199, never played on
K = 2  # goals per step for "future" and "episode"
H_CMD = 20  # the remaining horizon commanded at test time (steps)
STEPS, BATCH, LR = 1000, 128, 3e-3  # Adam steps, minibatch size and learning rate per network


def play(seed, n=N_PLAY, **expert_kwargs):
    """Play data: the waypoint wanderer with Gaussian action noise; returns (trajectories, its expert)."""
    wanderer = WaypointPDExpert(N_WAYPOINTS, **expert_kwargs)
    player = with_noise(wanderer, PLAY_NOISE, np.random.default_rng([6, seed]))
    return rollout(NAV, player, n, seed=1_000 * (seed + 1), max_steps=PLAY_STEPS), wanderer


plays = {s: play(s) for s in SEEDS}
demo, wanderer = plays[SEEDS[0]][0][0], plays[SEEDS[0]][1]
legs0 = wanderer.leg_history()[: len(demo), 0]  # the waypoint each action of episode 0 steers to


def draw_arena(ax):
    a = cartnav.ARENA_HALF
    ax.add_patch(Rectangle((-a, -a), 2 * a, 2 * a, fill=False, lw=3, ec="0.3"))
    ax.set(xlim=(-a - 0.1, a + 0.1), ylim=(-a - 0.1, a + 0.1), aspect="equal", xlabel="x (m)", ylabel="y (m)")


steps_on_leg_2 = np.flatnonzero(legs0 == 1)  # the steps steering to waypoint 2
t_pick, rng_pic = int(np.median(steps_on_leg_2)), np.random.default_rng(1)
picks = {"final": np.array([len(demo)]),
         "future": t_pick + 1 + rng_pic.integers(0, len(demo) - t_pick, 6),
         "episode": rng_pic.integers(0, len(demo) + 1, 6)}
fig, axes = plt.subplots(1, 3, figsize=(13, 4.4), constrained_layout=True)
for ax, (name, goals) in zip(axes, picks.items()):
    draw_arena(ax)
    ax.plot(demo.state[:, 0], demo.state[:, 1], color="0.6", lw=1, label="play trajectory")
    for j, (wx, wy) in enumerate(wanderer.waypoints[0]):
        ax.annotate(str(j + 1), (wx, wy), xytext=(6, 6), textcoords="offset points", color="tab:purple",
                    fontsize=11, weight="bold")
    ax.plot(*demo.state[t_pick, :2], "ko", ms=7, label=f"state $s_t$, t = {t_pick}")
    later, past = goals[goals > t_pick], goals[goals <= t_pick]
    ax.plot(*demo.state[later, :2].T, "*", color="tab:orange", ms=13, label="relabeled goals $s_{t'}$, $t' > t$")
    if past.size:
        ax.plot(*demo.state[past, :2].T, "*", color="tab:red", ms=13, label="goals from the past, $t' \\leq t$")
    ax.set_title(f'"{name}": goals for step t = {t_pick}')
    ax.legend(loc="lower left", fontsize=8)
plt.show()
speed_pick = np.hypot(*demo.state[t_pick, 2:4])
print(f"episode 0: {len(demo)} steps, waypoints visited in order: {sorted(set(legs0.tolist()))}; "
      f"at t = {t_pick} it drives at {speed_pick:.2f} m/s towards waypoint {legs0[t_pick] + 1}")
assert len(demo) == PLAY_STEPS and legs0[-1] == N_WAYPOINTS - 1  # it reached all five and kept running
assert legs0[t_pick] == 1 and speed_pick > cartnav.STOP_SPEED


# %% [markdown]
# The numbers are the waypoints in the order the cart visits them (purple). At the step drawn the
# cart is on its way to waypoint 2. The *final* goal lies on waypoint 5: the action at $t$ heads for
# waypoint 2, nowhere near it. A *future* goal lies on the way to waypoint 2 only if it is drawn
# from the few steps left before the cart gets there; most lie beyond. *Episode* goals can also come
# from the past (red), behind the cart. Which of these pairs teach a policy to reach the goal it is
# given is the question of this lecture.
#
# ## 1. From commands to goals: conditional imitation
#
# The decks start from **inconsistent demonstrations**: different episodes pursue different goals,
# so the same state gets different actions and no single function $a = f(s)$ fits the data. The fix
# is to give the policy what explains the difference. Conditional imitation learning (Codevilla et
# al., 2018, in the EC500 deck) records, with each driving demonstration, the **command** $c$ the
# driver followed (left, right, straight at the next intersection) and fits
#
# $$\min_\theta \sum_{i} \mathcal{L}\big(a_i^*, \pi_\theta(s_i, c_i)\big), \qquad
#   \text{assuming } a^* = f(s, c) \text{ for some } f,$$
#
# which is a better assumption than $a^* = f(s)$: the command removes the ambiguity of the task
# (not the demonstrator's noise). The deck's two architectures feed $c$ as an input next to the
# image features ("cmd input") or use it as a switch between one output head per command
# ("branched"). Their CARLA results, as the deck's table reports them (success rate of
# goal-directed episodes in the training town / a new town): non-conditional 20% / 26%,
# "goal-conditional" (the network gets a vector pointing to the goal, a compass) 24% / 30%,
# command input 78% / 52%, branched 88% / 64%. Read precisely, this compares *conditioning
# signals* on one driving benchmark: a compass direction does not say which road to take at an
# intersection, a command does. It is not evidence that conditioning on goals is weak: on
# CartNav below, the goal fully determines what to do, and conditioning on it is what makes
# imitation work at all.
#
# A **goal-conditioned policy** $\pi(a \mid s, g)$ is the case where the condition is a state to
# reach (the CS 277 deck: "goal = state that the agent should reach"). Conditional imitation needs
# the condition *labelled* in every demonstration. Goals that are states can instead be read off
# the data, after the fact:
#
# ## 2. Hindsight relabeling
#
# A trajectory $\xi = (s_0, a_0, s_1, \dots, a_{T-1}, s_T)$ has $T$ actions and $T + 1$ states.
# For a step $t$ and any $t' > t$, the actions $a_t, \dots, a_{t'-1}$ took the system from $s_t$ to
# $s_{t'}$: so $((s_t, g = s_{t'}), a_t)$ is a demonstration of reaching $g$ (the CS 277 deck:
# "take each $s_t$ as the goal of the trajectory leading to it"). The strategies (named as in
# HER, Andrychowicz et al. 2017) pick the $t'$:
#
# | strategy | goal index $t'$ for step $t$ | pairs per trajectory |
# |---|---|---|
# | *final* | $t' = T$ | $T$ |
# | *future* | $k$ draws of $t'$ uniform on $\{t+1, \dots, T\}$ | $kT$ |
# | *episode* | $k$ draws of $t'$ uniform on $\{0, \dots, T\}$, the past included | $kT$ |
#
# and, optionally, the policy also gets the **remaining horizon** $h = t' - t$: "be there in $h$
# steps", $\pi(a \mid s, g, h)$. Behavior cloning on the relabeled pairs (goal-conditioned BC) is
#
# $$\min_\theta \; \mathbb{E}_{\xi,\, t,\, t'} \big\| \mu_\theta(s_t, s_{t'}, t' - t) - a_t \big\|^2,$$
#
# the Gaussian NLL with a fixed $\sigma$ (unit 02). Its minimiser is the conditional mean
# $\mathbb{E}[a_t \mid s_t = s, s_{t'} = g, t' - t = h]$ over the relabeled pairs: the *average* of
# what the data did on their way from $s$ to $g$. That is a good way to reach $g$ only if most of
# those pairs head for $g$. The deck's recipe ("data points $((s_t, g = s_{t'}), a_t)$ for
# $t' > t$") says nothing about which $t'$, and its definition of a goal as the "desired final
# state", read as a relabeling rule, is the *final* strategy. On play data that choice decides
# everything, and *final* is the wrong one (section 4).
#
# **What is a goal on CartNav?** CartNav-v0 succeeds when the cart *comes to rest* within 0.1 m of
# its goal. A goal position alone cannot say "and stop". So a goal here is a whole state,
# $g = s_{t'} = (x, y, v_x, v_y)$, and CartNav's task "rest on $(g_x, g_y)$" is the goal state
# $(g_x, g_y, 0, 0)$; `il_course.goals` fixes that layout and `goal_policy` runs such a policy on
# CartNav-v0's own goals. The relabeling itself is a few lines:

# %%
def relabel(trajs, strategy, k=K, rng=None, horizon=True):
    """Hindsight pairs from unlabeled trajectories (draws with replacement; the exercise asks for more).

    Returns x (M, 8) = [s_t, s_t'] or (M, 9) = [s_t, s_t', t' - t], a (M, 2) = a_t, and for the
    analysis below the trajectory index, t and t' of every pair, each (M,).
    """
    xs, acts, index = [], [], []
    for j, traj in enumerate(trajs):
        T = len(traj)
        t = np.arange(T)
        if strategy == "final":
            t_goal = np.full(T, T)
        elif strategy == "future":
            t = np.repeat(t, k)
            t_goal = t + 1 + rng.integers(0, T - t)  # uniform on {t+1, ..., T}
        elif strategy == "episode":
            t = np.repeat(t, k)
            t_goal = rng.integers(0, T + 1, size=t.size)  # uniform on {0, ..., T}
        else:
            raise ValueError(f"unknown strategy {strategy!r}")
        cols = [traj.obs[t, 0:4], traj.obs[t_goal, 0:4]] + ([(t_goal - t)[:, None]] if horizon else [])
        xs.append(np.concatenate(cols, axis=1).astype(np.float32))
        acts.append(traj.act[t])  # the executed action: no expert label is needed
        index.append(np.stack([np.full(t.size, j), t, t_goal], axis=1))
    return np.concatenate(xs), np.concatenate(acts), np.concatenate(index)


x, a, idx = relabel(plays[SEEDS[0]][0][:3], "future", rng=np.random.default_rng(0))
T0 = len(demo)
print(f"3 trajectories x {T0} steps -> 'future' with k = {K}: x {x.shape}, a {a.shape}")
assert x.shape == (3 * K * T0, 9) and a.shape == (3 * K * T0, 2)
assert np.all(idx[:, 2] > idx[:, 1]) and np.all(x[:, 8] == idx[:, 2] - idx[:, 1])  # goals from the future
rows = idx[:, 0] == 0  # the pairs of trajectory 0 (demo): state, goal and action come from the right steps
assert np.array_equal(x[rows, 0:4], demo.obs[idx[rows, 1], 0:4]) and np.array_equal(a[rows], demo.act[idx[rows, 1]])
assert np.array_equal(x[rows, 4:8], demo.obs[idx[rows, 2], 0:4])


# %% [markdown]
# ## 3. Play, relabeled, against behavior cloning of the same play
#
# **The data.** `WaypointPDExpert` (in `il_course.experts`) is the player: each episode draws five
# waypoints uniformly in CartNav's start-and-goal square, PD-steers to them in order, **stops** on
# each (CartNav's own test: within 0.1 m, slower than 0.1 m/s), stays 10 steps (0.5 s) and goes on
# to the next; on the last one it stays until the episode ends after 400 steps. The recording keeps
# running after every target is reached, so the relabeled goals include many states at rest (their
# share is printed below), each with the steps that led into it: how to stop. Demonstrations that
# end on reaching their target, as CartNav's expert episodes do (they terminate on success), have
# one state at rest each, the last; their other future goals are states the cart passed through
# moving. The player ignores the env's goal entirely, and it executes its actions with Gaussian
# noise (std 0.1 per axis), as a human player would not repeat a motion exactly. Only what happened
# is kept: states and executed actions. Each training seed gets its own 100 play episodes (40,000
# steps).
#
# **The policies**, all 2x64 tanh MLPs fit by MSE (Adam, 1000 steps of 128 pairs, lr 3e-3):
#
# - **BC**: $\pi(a \mid s)$ on the play's (state, executed action) pairs, with no goal;
# - **goal-conditioned BC** with each strategy, without and with the remaining horizon.
#
# The goal-conditioned networks see the goal *relative to the cart*, $(v, g_{xy} - p, g_v)$ (and
# $h$): the physics is the same everywhere in the arena, so where the cart is should not matter,
# only where the goal is from it (with absolute coordinates the network could also fit *where* the
# wanderer tends to go from each place, a habit of the data, not of the task). At test time a policy
# gets CartNav-v0's own 200 held-out goals, each as the rest state $(g_x, g_y, 0, 0)$, and with the
# horizon the constant command $h = 20$ steps (1 s) at every step. The 5 training seeds of all
# methods train side by side in one batched `GaussianMLPEnsemble` and are evaluated on the same 200
# episodes (`il_course.ensemble.rollout_members`), so every comparison is paired.

# %%
class Relative(nn.Module):
    """[s, g(, h)] -> [v, g_xy - p, g_v(, h)]: the goal as seen from the cart."""

    def forward(self, x):
        return torch.cat([x[:, 2:4], x[:, 4:6] - x[:, 0:2], x[:, 6:]], dim=1)


class CartState(nn.Module):
    """A CartNav observation -> the cart's state (x, y, vx, vy): what BC sees."""

    def forward(self, obs):
        return obs[:, 0:4]


def train(datasets, seeds):
    """One 2x64 network per (inputs, actions) data set, all trained side by side (MSE, Adam)."""
    members = [gaussian_mlp(x.shape[1], 2, **dict(zip(("in_shift", "in_scale"), input_scaling(x))), seed=s)
               for (x, _), s in zip(datasets, seeds)]
    ensemble = GaussianMLPEnsemble(members)
    print(f"training {len(members)} networks side by side ({STEPS} Adam steps) ...", flush=True)
    fit_ensemble(ensemble, datasets, "mse", steps=STEPS, batch_size=BATCH, lr=LR, seeds=list(seeds), progress=False)
    return ensemble


METHODS = [("final", False), ("episode", False), ("future", False), ("final", True), ("future", True)]
LABEL = {(s, h): s + (" + h" if h else "") for s, h in METHODS}
pairs = {}  # (strategy, horizon, seed) -> (x, a, index)
for seed in SEEDS:
    for strategy, horizon in METHODS:
        pairs[strategy, horizon, seed] = relabel(plays[seed][0], strategy, rng=np.random.default_rng([seed, 1]),
                                                 horizon=horizon)
relative = Relative()
with torch.no_grad():
    features = {key: (relative(torch.as_tensor(x)).numpy(), a) for key, (x, a, _) in pairs.items()}
bc_data = [(np.concatenate([t.obs[:-1, 0:4] for t in plays[s][0]]), np.concatenate([t.act for t in plays[s][0]]))
           for s in SEEDS]

ensembles = {"BC": train(bc_data, SEEDS)}  # and one per horizon setting: its strategies' 5 seeds each, in METHODS order
policies = {"BC": [nn.Sequential(CartState(), m) for m in ensembles["BC"].members()]}
for horizon in (False, True):
    keys = [(s, h, seed) for s, h in METHODS if h == horizon for seed in SEEDS]
    ensembles[horizon] = train([features[key] for key in keys], [key[2] for key in keys])
    for key, member in zip(keys, ensembles[horizon].members()):
        policies.setdefault(LABEL[key[:2]], []).append(nn.Sequential(Relative(), member))
goal_speed = np.hypot(*pairs["future", True, SEEDS[0]][0][:, 6:8].T)
print(f"future goals at rest (speed <= 0.1 m/s, CartNav's kind of goal): {100 * np.mean(goal_speed <= 0.1):.1f}%")
assert np.mean(goal_speed <= cartnav.STOP_SPEED) > 0.2
print({name: len(p) for name, p in policies.items()}, "networks;",
      f"pairs per seed: final {len(pairs['final', False, SEEDS[0]][0]):,}, "
      f"future {len(pairs['future', False, SEEDS[0]][0]):,}")


# %%
def side_by_side(env_id, ensemble, n_episodes, horizon=None, bc=False):
    """Every member of a trained ensemble on the same n_episodes episodes, in one rollout (member s acts on
    block s of the batch, exactly as it would alone): one list of trajectories per member."""
    print(f"{ensemble.n_members} policies x {n_episodes} held-out episodes ...", flush=True)
    blocks = member_blocks(ensemble)
    policy = nn.Sequential(CartState(), blocks) if bc else goal_policy(nn.Sequential(Relative(), blocks), horizon)
    return rollout_members(env_id, policy, ensemble.n_members, n_episodes, seed=EVAL_SEED)


names = list(policies)  # BC, then the strategies in METHODS order: the members' order in `ensembles`
results = (side_by_side(NAV, ensembles["BC"], N_EVAL, bc=True) + side_by_side(NAV, ensembles[False], N_EVAL)
           + side_by_side(NAV, ensembles[True], N_EVAL, horizon=H_CMD))
success = {name: np.array([np.mean([t.success for t in results[i * len(SEEDS) + j]]) for j in range(len(SEEDS))])
           for i, name in enumerate(names)}
print(f"{'method':14} {'success per training seed (%)':38} mean +- std")
for name in names:
    r = 100 * success[name]
    print(f"{name:14} {str(np.round(r, 1)):38} {r.mean():5.1f} +- {r.std():4.1f}")

# %%
fig, ax = plt.subplots(figsize=(8, 3.6), constrained_layout=True)
for i, name in enumerate(names):
    r = 100 * success[name]
    ax.bar(i, r.mean(), color="tab:blue" if "future" in name else "0.7", alpha=0.6)
    ax.errorbar(i, r.mean(), yerr=r.std(), color="k", capsize=4)
    ax.plot(np.full(len(r), i) + np.linspace(-0.15, 0.15, len(r)), r, "o", color="k", ms=3)
ax.axhline(80, color="tab:green", ls="--", lw=1, label="80%")
ax.set_xticks(range(len(names)), names)
ax.set(xlabel="goal-relabeling strategy", ylabel="success on 200 held-out goals (%)", ylim=(0, 105),
       title="CartNav goals reached from relabeled play (5 training seeds: dots; bar = mean, line = std)")
ax.legend(loc="center left")
plt.show()

# %% [markdown]
# Relabeled play with the *future* strategy and the horizon reaches the held-out goals on every
# training seed; behavior cloning of the very same play almost never does: it has learned to
# wander like the play, and ends wherever the wandering took it. Both claims, checked:

# %%
gcbc, bc = success["future + h"], success["BC"]
print(f"goal-conditioned BC (future + h): {np.round(100 * gcbc, 1)} %; BC: {np.round(100 * bc, 1)} %")
assert gcbc.min() >= 0.8, "goal-conditioned BC reaches >= 80% of held-out goals on every training seed"
assert bc.max() <= 0.2, "BC of the same play reaches <= 20% on every training seed"

# %% [markdown]
# Where do they end up? The goals of the 200 held-out episodes (the first training seed), marked by whether
# the policy came to rest on them, and where each episode ended:

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), constrained_layout=True)
for ax, name in zip(axes, ("future + h", "BC")):
    trajs = results[names.index(name) * len(SEEDS)]
    draw_arena(ax)
    goals = np.array([t.state[0, 4:6] for t in trajs])
    ends = np.array([t.state[-1, 0:2] for t in trajs])
    ok = np.array([t.success for t in trajs])
    ax.plot(goals[ok, 0], goals[ok, 1], "o", mfc="none", color="tab:green", ms=6, label=f"goal reached ({ok.sum()})")
    ax.plot(goals[~ok, 0], goals[~ok, 1], "o", mfc="none", color="tab:red", ms=6, label=f"goal missed ({(~ok).sum()})")
    ax.plot(ends[:, 0], ends[:, 1], ".", color="k", ms=3, label="where the episode ended")
    ax.set_title(f"{name}, training seed {SEEDS[0]}: the 200 held-out goals")
    ax.legend(loc="lower left", fontsize=8)
plt.show()
bc_ends = np.array([t.state[-1, 0:2] for t in results[names.index("BC") * len(SEEDS)]])
bc_goals = np.array([t.state[0, 4:6] for t in results[names.index("BC") * len(SEEDS)]])
print(f"BC: median distance from goal at the end {np.median(np.hypot(*(bc_ends - bc_goals).T)):.2f} m")


# %% [markdown]
# ## 4. Why the strategies differ so much
#
# The ranking (checked below): *episode* reaches almost no goal and *final* few, *future* without
# the horizon does much better but varies from seed to seed, and *future* with the horizon reaches
# nearly every goal. Since the policy learns the average action over the relabeled pairs that share
# its $(s, g)$ (and $h$), what matters is how many of those pairs show an action that *heads for
# the goal*. Call a pair **direct** when the goal $s_{t'}$ is reached before the cart turns to
# another waypoint: the waypoint the action $a_t$ steers to is still the one steered to at step
# $t' - 1$ (`WaypointPDExpert.leg_history()` records it; it is the analysis's privilege, the
# learner never sees it). An indirect pair teaches "to get to $g$, first drive somewhere else".

# %%
def direct_fraction(strategy, horizon, seed):
    """Per relabeled pair: is it direct? (the goal is reached before the cart turns to another waypoint)"""
    _, _, index = pairs[strategy, horizon, seed]
    legs = plays[seed][1].leg_history()  # (steps, N_PLAY)
    j, t, t_goal = index.T
    return (t_goal > t) & (legs[np.maximum(t_goal - 1, 0), j] == legs[t, j])


direct = {(s, seed): direct_fraction(s, False, seed) for s in ("final", "future", "episode") for seed in SEEDS}
driving = {}  # per seed and step: is the cart still before its last leg? (final has one pair per step)
for seed in SEEDS:
    j, t, _ = pairs["final", False, seed][2].T
    driving[seed] = plays[seed][1].leg_history()[t, j] < N_WAYPOINTS - 1
for s in ("final", "future", "episode"):
    share = [direct[s, seed].mean() for seed in SEEDS]
    print(f"{s:8}: direct pairs {100 * np.mean(share):5.1f}% (seeds {100 * min(share):.1f}-{100 * max(share):.1f}%)")
final_early = np.mean([direct["final", seed][driving[seed]].mean() for seed in SEEDS])
print(f"final, steps before the last leg (the driving to waypoints 1 to 4): {100 * final_early:.1f}% direct")
assert all(direct["future", seed].mean() > direct["final", seed].mean() > direct["episode", seed].mean()
           for seed in SEEDS)
assert final_early < 0.05  # final labels nearly all the driving with a goal the action does not head for
past = np.mean([np.mean(idx[:, 2] <= idx[:, 1]) for idx in (pairs["episode", False, seed][2] for seed in SEEDS)])
print(f"episode: goals from the past or the present (t' <= t): {100 * past:.1f}%")
assert 0.4 < past < 0.6 and all(direct["future", seed].mean() < 0.5 for seed in SEEDS)

# %% [markdown]
# *Final* wastes most of the data: the only direct pairs are those of the last leg and of the
# stay on the last waypoint; every step of the driving to waypoints 1 to 4 is labelled with
# a goal the action does not head for. *Episode* is worse still: the goals from the past (about
# half of them, printed above) are never direct. *Future* has the most direct pairs, but still fewer than half,
# since most future states lie beyond the next waypoint.
#
# **The horizon separates direct from indirect pairs.** Among *future* pairs with a small remaining
# horizon nearly all are direct: what the cart does in the next 20 steps heads for where it will be
# in 20 steps. With $h$ as an input, the network can fit the near-future pairs and the far ones
# separately, and the command $h = 20$ asks for the near-future, direct behaviour.

# %%
bins = [1, 11, 21, 41, 81, 161, PLAY_STEPS + 1]
bin_names = [f"{lo}-{hi - 1}" for lo, hi in zip(bins, bins[1:])]
fig, (ax_d, ax_n) = plt.subplots(1, 2, figsize=(12, 3.8), constrained_layout=True)
p_direct = {}
for s, color in (("future", "tab:blue"), ("final", "tab:orange"), ("episode", "tab:green")):
    h = np.concatenate([pairs[s, False, seed][2][:, 2] - pairs[s, False, seed][2][:, 1] for seed in SEEDS])
    d = np.concatenate([direct[s, seed] for seed in SEEDS])
    in_bin = [(h >= lo) & (h < hi) for lo, hi in zip(bins, bins[1:])]
    p_direct[s] = dict(zip(zip(bins, bins[1:]), [d[b].mean() for b in in_bin]))
    ax_n.plot(range(len(in_bin)), [100 * b.mean() for b in in_bin], "o-", color=color, label=s)
    if s != "final":  # final's few small-h pairs all sit on the last waypoint (see below)
        ax_d.plot(range(len(in_bin)), [100 * d[b].mean() for b in in_bin], "o-", color=color, label=s)
for ax in (ax_d, ax_n):
    ax.set_xticks(range(len(bin_names)), bin_names)
    ax.set_xlabel("remaining horizon h = t' - t (steps)")
    ax.legend()
ax_d.set(ylabel="direct pairs (%)", title="Pairs that head for their goal, by remaining horizon")
ax_n.set(ylabel="share of the strategy's pairs (%)", title="How each strategy spreads its pairs over h (h > 0)")
plt.show()
far = p_direct["future"][161, PLAY_STEPS + 1]
print(f"future: direct {100 * p_direct['future'][1, 11]:.1f}% for h = 1-10, {100 * p_direct['future'][11, 21]:.1f}% "
      f"for h = 11-20, {100 * far:.1f}% for h > 160")
assert p_direct["future"][1, 11] > 0.9 and p_direct["future"][11, 21] > 0.8 and far < 0.3

# %% [markdown]
# So *future + h* does at least as well as *future* on every seed, and better on average.
# *Final + h* is a different story: final's pairs with a small horizon come only from the end of each
# episode, when the cart sits on its last waypoint. Conditioning lets final separate those from the
# rest, but it has *no* driving example with a small horizon, so the command $h = 20$ from a standing
# start far from the goal is outside its data: it sometimes extrapolates well and sometimes not (its
# spread across seeds is far larger than that of *future + h*).

# %%
_, _, idx_final = pairs["final", True, SEEDS[0]]
small_h = (idx_final[:, 2] - idx_final[:, 1]) <= H_CMD
speed = np.concatenate([np.hypot(*t.obs[:-1, 2:4].T) for t in plays[SEEDS[0]][0]])  # one final pair per step
print(f"final pairs with h <= {H_CMD}: {small_h.sum():,} of {len(small_h):,}; at rest (speed <= 0.1 m/s): "
      f"{100 * np.mean(speed[small_h] <= cartnav.STOP_SPEED):.1f}%")
assert np.mean(speed[small_h] <= cartnav.STOP_SPEED) > 0.9
for strategy_pair in (("future + h", "future"), ("future", "final")):
    better, worse = (success[n] for n in strategy_pair)
    print(f"{strategy_pair[0]} vs {strategy_pair[1]}: at least as good on {np.sum(better >= worse)} of "
          f"{len(SEEDS)} seeds, mean {100 * better.mean():.1f}% vs {100 * worse.mean():.1f}%")
    assert np.all(better >= worse) and better.mean() > worse.mean()
assert success["final"].mean() <= 0.3 and success["episode"].max() <= 0.05  # final reaches few, episode none
assert success["final + h"].std() > success["future + h"].std()
assert success["final + h"].mean() < success["future + h"].mean() - 0.15

# %% [markdown]
# ### The horizon is a command
#
# The policy was trained to be at $g$ in $h$ steps, so $h$ is ours to choose at test time. Commanded
# horizons of 5 and 20 steps work on every seed and 80 steps (longer than one leg of play) on
# average; a command far beyond the length of a leg asks for pairs that are mostly indirect (the
# figure above), and success collapses (the first 100 held-out goals for each command; $h = 20$ as
# measured above):

# %%
leg_steps = np.concatenate([np.diff(np.flatnonzero(np.diff(plays[s][1].leg_history()[: len(t), j]))) for s in SEEDS
                            for j, t in enumerate(plays[s][0])])
print(f"one leg of play (waypoint to waypoint): median {np.median(leg_steps):.0f} steps")
H_SWEEP, N_SWEEP = [5, 80, 320], 100  # and 20, measured above; the first 100 of the held-out goals
future_h = GaussianMLPEnsemble([m[1] for m in policies["future + h"]])  # the 5 seeds of future + h
rate_h = {H_CMD: success["future + h"]}
for h in H_SWEEP:
    sweep = side_by_side(NAV, future_h, N_SWEEP, horizon=h)
    rate_h[h] = np.array([np.mean([t.success for t in trajs]) for trajs in sweep])
for h in sorted(rate_h):
    print(f"commanded h = {h:3d}: success {np.round(100 * rate_h[h], 1)} %, mean {100 * rate_h[h].mean():.1f}%")
assert rate_h[5].min() >= 0.8 and rate_h[20].min() >= 0.8 and rate_h[80].mean() >= 0.8
assert 320 > 3 * np.median(leg_steps) and rate_h[320].mean() < 0.2

# %% [markdown]
# ## 5. Limits: goals that need a skill the data never show
#
# Relabeling can only label what the data did. A goal is reachable by the learned policy when the
# data contain ways of getting to such goals; relabeling never *invents* a way. The cleanest case
# on our cart: `CartNavObstacle-v0` puts a round no-go zone between start and goal, so every
# episode needs a **detour**. Its observations have the same layout as CartNav's, and its goals lie
# inside the square the play covered. But the play only ever drove straight from waypoint to
# waypoint: it never showed a detour. Our best policy, the 5 seeds of *future + h*, on 200
# obstacle episodes, next to the two-way expert that goes round:

# %%
detour = side_by_side(OBSTACLE, future_h, N_EVAL, horizon=H_CMD)
obstacle_success = np.array([np.mean([t.success for t in trajs]) for trajs in detour])
obstacle_collision = np.array([np.mean([t.collision for t in trajs]) for trajs in detour])
expert_detour = evaluate(OBSTACLE, TwoWayObstacleExpert(), N_EVAL, seed=EVAL_SEED)
print(f"future + h on CartNavObstacle: success {np.round(100 * obstacle_success, 1)} % "
      f"(mean {100 * obstacle_success.mean():.1f}%), collisions {np.round(100 * obstacle_collision, 1)} % "
      f"(mean {100 * obstacle_collision.mean():.1f}%)")
print("two-way expert:", expert_detour)
assert obstacle_collision.mean() >= 0.7 and obstacle_collision.min() >= 0.5 and obstacle_success.mean() <= 0.25
assert expert_detour.success_rate >= 0.99 and expert_detour.collision_rate == 0.0
ax = plot_cartnav(detour[0][:20])
ax.set_title(f"future + h (training seed {SEEDS[0]}) on 20 obstacle episodes");
plt.show()

# %% [markdown]
# The policy heads for the goal as the play would, and runs into the obstacle in most episodes
# (on every seed in at least half of them); the expert, shown detours, never does. The successes
# are not detours it learned: the obstacle is not in the policy's input, and it is not a physical
# body (touching it ends the episode), so every path is exactly the one the policy drives on the
# open arena, and a success is a path that happens to bend round the no-go zone (aiming at a goal
# 3 m away is imprecise; how often it bends enough depends on the seed). Nothing in the relabeled
# pairs says "go round": the goal was visited by the data, the *skill* of getting there was not.
#
# The other limit is the mirror image: **goals never visited**. Relabeling produces only goals the
# data reached; for a goal unlike every relabeled goal (a speed the cart never had, a move it never
# made) there are no training pairs, and the network can only extrapolate. What "unlike" means is
# set by the input: our policy sees the goal relative to the cart, so the question is whether the
# play made similar *moves*, not whether it visited that place of the arena. In both cases what
# helps is data that contain the missing behaviour: play that goes round obstacles, or
# demonstrations of the detour (unit 07 learns both ways round).
#
# ## 6. HER, GCSL, and what we did
#
# The strategies' names come from **HER** (hindsight experience replay, Andrychowicz et al. 2017),
# which is reinforcement learning, not imitation: it trains a goal-conditioned Q-function off-policy
# (with DDPG) and relabels the goals of stored transitions while *recomputing the reward* for the
# new goal. A transition is a fact about the dynamics whatever goal it is labelled with, so for HER
# any relabeled goal is a correct training example; "episode" and even random goals are valid, and
# the value function, not the data, decides what is a good action. HER needs a reward function of
# the goal and can do better than its data. Goal-conditioned BC has no reward and no value: it
# treats the relabeled action as *the* action for the goal, which is why the goals must come after
# the action (*episode*'s past goals fail) and why indirect pairs hurt.
#
# **GCSL** (goal-conditioned supervised learning, Ghosh et al. 2021) is our relabeling, *future*
# goals with the remaining horizon as an optional input, but **iterated**: command goals, collect
# trajectories with the current policy, relabel them, fit again. Its own trajectories become its
# data, so it improves over rounds, and it needs no demonstrations at all. What we did is one round
# of it on a fixed set of play data (the "Play-GCBC" baseline of Lynch et al. 2019, who relabel
# short windows of play with their last state: a small horizon again). Conditional imitation
# learning, finally, is the labelled case: its commands come from the demonstrator, not from
# hindsight, and the branched network is one way to feed a discrete condition; with a continuous
# goal we feed it as input.
#
# ## Summary
#
# - A goal-conditioned policy $\pi(a \mid s, g)$ is conditional imitation with a state as the
#   condition; hindsight relabeling gets the goal labels for free: every state a trajectory reaches
#   is a goal for the states before it.
# - On CartNav, 100 play episodes relabeled with *future* goals and the remaining horizon reach
#   nearly every held-out goal, on every training seed; BC of the same play almost never does.
# - The strategy decides what the average action means. *Final* wastes most of the data (it labels
#   all the driving before the last leg with a goal the action does not head for), *episode* adds
#   goals from the past, *future* has the most direct pairs, and the horizon input lets the network
#   tell the direct ones apart.
# - The goal is a state: CartNav's "rest on $g$" is $(g, 0)$.
# - Relabeling imitates what the data did: a goal that needs a skill the data never show (a detour)
#   stays out of reach; HER (a reward and a value function) and GCSL (collecting its own data) can
#   go beyond the data, goal-conditioned BC cannot.
