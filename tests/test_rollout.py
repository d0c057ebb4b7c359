"""Rollouts, evaluation and data containers: on a tiny point-mass env of our own, then the cart."""

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium import spaces

import il_course  # noqa: F401  (registers the course's envs)
from il_course.data import Trajectory, flatten
from il_course.rollout import evaluate, rollout, rollout_side_by_side, success_at_horizons, summarize, wilson_interval


class PointEnv(gymnasium.Env):
    """A 1-D point mass: state [x, v]; a = force in [-1, 1]; fails when |x| > 1.

    Reports ``is_success`` (|x| < 0.5 at the end) and, with ``obstacle=True``, ``collision``
    (terminates when x enters [0.8, 1]).
    """

    metadata = {"render_modes": []}

    def __init__(self, obs_noise: float = 0.0, obstacle: bool = False):
        self.observation_space = spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.obs_noise, self.obstacle = obs_noise, obstacle

    def _out(self):
        obs = self.s + self.obs_noise * self.np_random.normal(size=2)
        return obs.astype(np.float32)

    def _info(self, done):
        info = {"state": self.s.copy(), "is_success": bool(done and abs(self.s[0]) < 0.5)}
        if self.obstacle:
            info["collision"] = bool(0.8 <= self.s[0] <= 1.0)
        return info

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.s = self.np_random.uniform(-0.6, 0.6, size=2)
        return self._out(), self._info(False)

    def step(self, act):
        a = float(np.clip(act[0], -1, 1))
        x, v = self.s
        self.s = np.array([x + 0.1 * v, v + 0.1 * a])
        collided = self.obstacle and 0.8 <= self.s[0] <= 1.0
        terminated = bool(abs(self.s[0]) > 1.0 or collided)
        return self._out(), -float(self.s[0] ** 2), terminated, False, self._info(True)


for _id, _kw in [("il_course_test/Point-v0", {}), ("il_course_test/PointObstacle-v0", {"obstacle": True})]:
    if _id not in gymnasium.registry:
        gymnasium.register(_id, entry_point=PointEnv, max_episode_steps=40, kwargs=_kw)
POINT = "il_course_test/Point-v0"


def linear(k):
    """A learner on observations: a = -k . obs."""
    return lambda obs: -(np.asarray(obs) @ np.asarray(k, np.float32))[:, None]


class GainExpert:
    """A stateful expert on the true state: its gain is drawn per episode in ``reset``."""

    uses_state = True

    def reset(self, rng, n=1, index=None):
        if index is None:
            self.gain = rng.uniform(0.5, 3.0, size=n)
        else:
            self.gain[index] = rng.uniform(0.5, 3.0, size=len(index))

    def __call__(self, state):
        return (-self.gain[:, None] * (state[:, :1] + 2 * state[:, 1:])).astype(np.float32)


def same(a, b):
    assert len(a) == len(b)
    for s, t in zip(a, b):
        assert s.seed == t.seed and len(s) == len(t) and s.success == t.success
        for f in ("obs", "state", "act", "rew", "label"):
            x, y = getattr(s, f), getattr(t, f)
            assert (x is None) == (y is None)
            if x is not None:
                np.testing.assert_array_equal(x, y, err_msg=f)


def test_shapes_dtypes_and_flags():
    trajs = rollout(POINT, linear([0.3, 0.1]), 6, seed=3)
    assert len(trajs) == 6 and [t.seed for t in trajs] == list(range(3, 9))
    for t in trajs:
        T = len(t)
        assert 1 <= T <= 40
        assert t.obs.shape == (T + 1, 2) and t.obs.dtype == np.float32
        assert t.state.shape == (T + 1, 2) and t.state.dtype == np.float64
        assert t.act.shape == (T, 1) and t.act.dtype == np.float32
        assert t.rew.shape == (T,) and t.label is None and t.collision is None
        assert t.terminated != t.truncated
        assert t.truncated == (T == 40)
        with pytest.raises(ValueError):
            t.obs[0, 0] = 1.0  # read-only


def test_no_autoreset_step_inside_an_episode():
    # every recorded transition follows the dynamics: the autoreset step after the end is dropped
    trajs = rollout(POINT, linear([-2.0, 0.0]), 8, seed=0)  # unstable: episodes end early
    assert any(t.terminated for t in trajs)
    for t in trajs:
        x, v = t.state[:-1, 0], t.state[:-1, 1]
        a = t.act[:, 0].astype(np.float64)
        np.testing.assert_allclose(t.state[1:, 0], x + 0.1 * v)
        np.testing.assert_allclose(t.state[1:, 1], v + 0.1 * a)
        np.testing.assert_array_equal(t.obs, t.state.astype(np.float32))  # no obs noise
        if t.terminated:
            assert abs(t.state[-1, 0]) > 1.0 and np.all(np.abs(t.state[:-1, 0]) <= 1.0)


@pytest.mark.parametrize("num_envs", [1, 3, 10])
def test_episodes_do_not_depend_on_batching(num_envs):
    kw = dict(env_kwargs={"obs_noise": 0.05})
    ref = rollout(POINT, GainExpert(), 10, seed=5, expert=GainExpert(), num_envs=10, **kw)
    same(rollout(POINT, GainExpert(), 10, seed=5, expert=GainExpert(), num_envs=num_envs, **kw), ref)
    # a sub-range of seeds reproduces the same episodes
    same(rollout(POINT, GainExpert(), 4, seed=8, expert=GainExpert(), num_envs=num_envs, **kw), ref[3:7])


def test_labels_are_the_expert_at_the_true_states():
    expert = GainExpert()
    trajs = rollout(POINT, linear([0.5, 0.5]), 5, seed=1, expert=expert,
                    env_kwargs={"obs_noise": 0.1})
    for t in trajs:
        assert t.label.shape == t.act.shape and t.label.dtype == np.float32
        assert not np.allclose(t.obs, t.state)  # the learner sees noise
        np.testing.assert_allclose(t.act, -(t.obs[:-1] @ np.float32([0.5, 0.5]))[:, None], rtol=1e-6)
        # recompute the labels from the state: the episode's gain is -label / (x + 2 v)
        lin = t.state[:-1, :1] + 2 * t.state[:-1, 1:]
        gain = -t.label / lin
        np.testing.assert_allclose(gain, gain[0, 0], rtol=1e-5)
        assert 0.5 <= gain[0, 0] <= 3.0


def test_beta_one_executes_the_expert_and_beta_zero_the_policy():
    pol = linear([5.0, 5.0])  # saturates: clipping shows in the executed actions
    for t in rollout(POINT, pol, 4, seed=0, expert=GainExpert(), beta=1.0):
        np.testing.assert_array_equal(t.act, np.clip(t.label, -1, 1))
    for t in rollout(POINT, pol, 4, seed=0, expert=GainExpert(), beta=0.0):
        np.testing.assert_allclose(t.act, np.clip(pol(t.obs[:-1]), -1, 1), rtol=1e-6)  # matmul rounding
    mixed = rollout(POINT, pol, 20, seed=0, expert=GainExpert(), beta=0.5)
    from_expert = np.concatenate([np.isclose(t.act, np.clip(t.label, -1, 1))[:, 0] for t in mixed])
    assert 0.35 < from_expert.mean() < 0.65


def test_expert_as_policy_and_as_labeller_is_called_once():
    calls = []
    expert = GainExpert()
    inner = expert.__call__
    expert_fn = type("Counted", (), {"uses_state": True, "reset": expert.reset,
                                     "__call__": lambda self, s: calls.append(1) or inner(s)})()
    trajs = rollout(POINT, expert_fn, 3, seed=0, expert=expert_fn)
    assert len(calls) == max(len(t) for t in trajs)
    for t in trajs:
        np.testing.assert_array_equal(t.act, np.clip(t.label, -1, 1))


def test_max_steps_caps_episodes():
    trajs = rollout(POINT, linear([1.0, 2.0]), 5, seed=0, max_steps=7)
    assert all(len(t) <= 7 for t in trajs) and any(len(t) == 7 and t.truncated for t in trajs)


def test_torch_module_policy():
    torch.manual_seed(0)
    net = torch.nn.Linear(2, 1)
    trajs = rollout(POINT, net, 3, seed=0)
    with torch.no_grad():
        want = np.clip(net(torch.tensor(trajs[0].obs[:-1])).numpy(), -1, 1)
    np.testing.assert_allclose(trajs[0].act, want, rtol=1e-6)


def test_flatten():
    trajs = rollout(POINT, linear([0.5, 0.5]), 4, seed=0, expert=GainExpert())
    obs, act = flatten(trajs)
    M = sum(len(t) for t in trajs)
    assert obs.shape == (M, 2) and act.shape == (M, 1) and obs.dtype == act.dtype == np.float32
    np.testing.assert_array_equal(obs[: len(trajs[0])], trajs[0].obs[:-1])
    np.testing.assert_array_equal(act[: len(trajs[0])], trajs[0].label)
    np.testing.assert_array_equal(flatten(trajs, target="act")[1][: len(trajs[0])], trajs[0].act)
    with pytest.raises(ValueError, match="expert="):
        flatten(rollout(POINT, linear([0.5, 0.5]), 2, seed=0))


def test_input_errors_say_what_is_wrong():
    pol = linear([0.5, 0.5])
    with pytest.raises(ValueError, match="unknown env id 'il_course/Nope-v0'"):
        rollout("il_course/Nope-v0", pol, 1, seed=0)
    with pytest.raises(ValueError, match="n_episodes must be an int >= 1, got 0"):
        rollout(POINT, pol, 0, seed=0)
    with pytest.raises(ValueError, match=r"shape \(3,\), expected \(3, 1\)"):
        rollout(POINT, lambda obs: obs[:, 0], 3, seed=0)
    with pytest.raises(ValueError, match="non-finite"):
        rollout(POINT, lambda obs: np.full((len(obs), 1), np.nan), 2, seed=0)
    with pytest.raises(TypeError, match="callable"):
        rollout(POINT, "expert", 1, seed=0)
    with pytest.raises(ValueError, match="pass expert="):
        rollout(POINT, pol, 1, seed=0, beta=0.5)
    with pytest.raises(ValueError, match=r"beta must be in \[0, 1\]"):
        rollout(POINT, pol, 1, seed=0, expert=GainExpert(), beta=1.5)


def test_wilson_interval_known_values():
    # reference values (statsmodels proportion_confint(k, n, method="wilson"))
    np.testing.assert_allclose(wilson_interval(5, 10), (0.236593, 0.763407), atol=1e-6)
    np.testing.assert_allclose(wilson_interval(0, 10), (0.0, 0.277533), atol=1e-6)
    np.testing.assert_allclose(wilson_interval(10, 10), (0.722467, 1.0), atol=1e-6)


@pytest.mark.parametrize("k,n", [(0, 1), (3, 7), (81, 263), (199, 200)])
def test_wilson_interval_inverts_the_score_test(k, n):
    # the endpoints are the p0 at which |k/n - p0| = z sqrt(p0 (1 - p0) / n)
    z, p = 1.959963984540054, k / n
    lo, hi = wilson_interval(k, n)
    for p0 in (lo, hi):
        assert abs(abs(p - p0) - z * np.sqrt(p0 * (1 - p0) / n)) < 1e-9
    assert lo <= p <= hi
    with pytest.raises(ValueError):
        wilson_interval(n + 1, n)


def test_evaluate_and_summarize():
    ev = evaluate(POINT, linear([1.0, 2.0]), 30, seed=0)
    trajs = rollout(POINT, linear([1.0, 2.0]), 30, seed=0)
    assert ev.n_success == sum(t.success for t in trajs) and ev.n_episodes == 30
    assert ev.success_rate == ev.n_success / 30
    assert ev.success_ci == wilson_interval(ev.n_success, 30)
    assert ev.collision_rate is None
    np.testing.assert_array_equal(ev.lengths, [len(t) for t in trajs])
    np.testing.assert_allclose(ev.mean_return, np.mean([t.rew.sum() for t in trajs]))
    assert "success" in str(ev) and "over 30 episodes" in str(ev)


def test_collision_rate_where_the_env_has_collisions():
    trajs = rollout("il_course_test/PointObstacle-v0", lambda o: np.ones((len(o), 1), np.float32), 5, seed=0)
    ev = summarize(trajs)
    assert all(t.collision is not None for t in trajs)
    assert ev.collision_rate == np.mean([t.collision for t in trajs]) and ev.collision_rate > 0
    for t in trajs:
        if t.collision:
            assert t.terminated and 0.8 <= t.state[-1, 0] <= 1.0


def test_trajectory_validates_lengths():
    with pytest.raises(ValueError, match="obs must have length 3"):
        Trajectory(obs=np.zeros((2, 1)), state=np.zeros((3, 1)), act=np.zeros((2, 1)), rew=np.zeros(2),
                   label=None, terminated=True, truncated=False, success=False, collision=None, seed=0)


# --------------------------------------------------------------------------- the course's carts

def test_cart_labels_are_the_expert_at_true_states_under_obs_noise():
    from il_course.experts import expert_for

    expert = expert_for("il_course/CartPole-v0")
    learner = lambda obs: -(obs.astype(np.float64) @ expert.K.T).astype(np.float32)  # noqa: E731
    trajs = rollout("il_course/CartPole-v0", learner, 3, seed=0, expert=expert, max_steps=60,
                    env_kwargs={"obs_noise": (0.02, 0.05, 0.02, 0.05)})
    for t in trajs:
        np.testing.assert_array_equal(t.label, expert(t.state[:-1]))  # labels: expert(TRUE state)
        np.testing.assert_array_equal(t.act, np.clip(learner(t.obs[:-1]), -1, 1))  # executed: learner(obs)
        assert np.abs(t.obs - t.state).max() > 0.01  # the learner saw noise


def test_cart_stateful_expert_is_batching_invariant_and_reports_collisions():
    from il_course.experts import expert_for

    env_id = "il_course/CartNavObstacle-v0"
    ref = rollout(env_id, expert_for(env_id), 6, seed=40, expert=expert_for(env_id), num_envs=6)
    same(rollout(env_id, expert_for(env_id), 6, seed=40, expert=expert_for(env_id), num_envs=4), ref)
    assert all(t.collision is not None for t in ref)
    sides = {np.sign(t.state[len(t) // 2, 1]) for t in ref}
    assert sides == {-1.0, 1.0}  # both ways round the obstacle among 6 episodes
    nav = rollout("il_course/CartNav-v0", expert_for("il_course/CartNav-v0"), 2, seed=0)
    assert all(t.collision is None for t in nav) and summarize(nav).collision_rate is None


def test_two_instances_of_a_stateful_expert_make_the_same_choices():
    from il_course.experts import expert_for, with_noise

    env_id = "il_course/CartNavObstacle-v0"
    for t in rollout(env_id, expert_for(env_id), 4, seed=3, expert=expert_for(env_id)):
        np.testing.assert_array_equal(t.act, t.label)  # same side, same state -> same action
    clean = expert_for(env_id)
    noisy = with_noise(clean, 0.2, np.random.default_rng(0))
    for t in rollout(env_id, noisy, 4, seed=3, expert=expert_for(env_id)):  # a separate clean copy
        residual = t.act - t.label
        assert 0.1 < residual.std() < 0.3  # the executed actions carry the noise, labels do not


def test_success_at_horizons_equals_separate_evaluations():
    """One rollout to the longest horizon gives the success rate of each shorter one: the same as
    evaluating with max_steps=h, seed for seed (CartRing, and CartPole with a weak policy)."""
    from il_course.experts import expert_for

    ring = "il_course/CartRing-v0"
    ring_expert = expert_for(ring)

    def wobbly(obs):  # the ring expert, perturbed: leaves the road sooner or later
        return (ring_expert(obs.astype(np.float64)) + np.sin(25 * obs[:, :2])).astype(np.float32)

    def push(obs):  # a constant push: the pole falls, sooner or later
        return np.full((len(obs), 1), 0.05, np.float32)

    for env_id, policy, horizons in ((ring, wobbly, [10, 40, 80, 160]), ("il_course/CartPole-v0", push, [5, 20, 60])):
        trajs = rollout(env_id, policy, 30, seed=3, max_steps=max(horizons))
        got = success_at_horizons(trajs, horizons)
        want = [evaluate(env_id, policy, 30, seed=3, max_steps=h).success_rate for h in horizons]
        np.testing.assert_array_equal(got, want)
        assert got[0] > got[-1], "the scenario should fail more often at longer horizons"
        assert got.dtype == np.float64 and got.shape == (len(horizons),)
    with pytest.raises(ValueError, match="max_steps=50"):
        success_at_horizons(rollout(ring, expert_for(ring), 2, seed=0, max_steps=10), [5, 50])
    with pytest.raises(ValueError, match="horizon"):
        success_at_horizons(trajs, [0, 5])
    with pytest.raises(ValueError, match="Trajectory"):
        success_at_horizons([], [5])


def test_cartring_data_for_bc_dagger_and_dart():
    """What units 03-05 collect on the ring road: expert demos (labels = executed actions), a
    learner's episodes labelled by the expert at the learner's states (DAgger, with a beta
    mixture), noisy demos with clean labels (DART); expert labels counted as the steps collected."""
    from il_course.experts import RingExpert, expert_for, with_noise

    ring = "il_course/CartRing-v0"
    expert = expert_for(ring)
    demos = rollout(ring, expert, 3, seed=0, expert=expert, max_steps=120)
    obs, act = flatten(demos)
    assert obs.shape == (360, 4) and act.shape == (360, 2)  # 3 demos x 120 steps = 360 labels
    assert all(t.success and t.truncated and not t.terminated for t in demos)
    np.testing.assert_array_equal(act, flatten(demos, target="act")[1])

    def drifting(o):  # a learner that pushes outwards: it leaves the road within a few dozen steps
        return (0.5 * o[:, :2] / np.linalg.norm(o[:, :2], axis=1, keepdims=True)).astype(np.float32)

    learner_trajs = rollout(ring, drifting, 4, seed=10, expert=RingExpert(), max_steps=400)
    for t in learner_trajs:
        assert t.terminated and not t.success and len(t) < 400  # left the road: the episode ended there
        np.testing.assert_array_equal(t.label, expert(t.state[:-1]))  # expert labels at the learner's states
        assert np.abs(t.act - t.label).max() > 0.1
    assert sum(len(t) for t in learner_trajs) == len(flatten(learner_trajs)[0])  # labels = steps collected
    mixed = rollout(ring, drifting, 4, seed=10, expert=RingExpert(), max_steps=400, beta=1.0)
    assert all(t.success for t in mixed)  # beta = 1: the expert drives
    noisy = rollout(ring, with_noise(expert, 0.2, np.random.default_rng(0)), 3, seed=0, expert=expert, max_steps=120)
    for t in noisy:
        np.testing.assert_array_equal(t.label, expert(t.state[:-1]))  # clean labels
        assert 0.1 < (t.act - t.label).std() < 0.3  # noisy executed actions


# --------------------------------------------------------------------------- several policies at once

def test_rollout_side_by_side_equals_separate_rollouts():
    """Each policy's episodes are those of its own rollout call, bit for bit, whatever the chunking."""
    from il_course.experts import expert_for
    from il_course.train import GaussianMLPEnsemble, gaussian_mlp

    policies = [linear([g, 0.5]) for g in (0.3, 0.8, 1.5)]
    refs = [rollout(POINT, p, 4, seed=5, expert=GainExpert(), env_kwargs={"obs_noise": 0.05}) for p in policies]
    for num_envs in (4, 8, 100):
        runs = rollout_side_by_side(POINT, policies, 4, seed=5, expert=GainExpert(), env_kwargs={"obs_noise": 0.05},
                            num_envs=num_envs)
        assert len(runs) == 3
        for run, ref in zip(runs, refs):
            same(run, ref)
    env_id = "il_course/CartPole-v0"
    expert = expert_for(env_id)
    ensemble = GaussianMLPEnsemble([gaussian_mlp(4, 1, seed=s) for s in range(3)])
    kw = dict(expert=expert, env_kwargs={"obs_noise": (0.02, 0.05, 0.02, 0.05)}, max_steps=40)
    for run, member in zip(rollout_side_by_side(env_id, ensemble, 5, seed=7, **kw), ensemble.members()):
        ref = rollout(env_id, member, 5, seed=7, **kw)
        for t, r in zip(run, ref):  # a batched forward pass: equal up to rounding
            assert len(t) == len(r) and t.success == r.success
            np.testing.assert_allclose(t.obs, r.obs, atol=1e-5)
            np.testing.assert_array_equal(t.label, expert(t.state[:-1]))


def test_rollout_side_by_side_input_errors():
    with pytest.raises(TypeError, match="non-empty list"):
        rollout_side_by_side(POINT, [], 2, seed=0)
    with pytest.raises(TypeError, match="non-empty list"):
        rollout_side_by_side(POINT, linear([1.0, 1.0]), 2, seed=0)
    with pytest.raises(ValueError, match="stateful policies"):
        rollout_side_by_side(POINT, [linear([1.0, 1.0]), GainExpert()], 2, seed=0)
    on_state = lambda state: -state[:, :1].astype(np.float32)  # noqa: E731
    on_state.uses_state = True
    with pytest.raises(ValueError, match="all act on observations or all on states"):
        rollout_side_by_side(POINT, [linear([1.0, 1.0]), on_state], 2, seed=0)
