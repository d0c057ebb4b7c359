"""il_course.dart against independent truth: Monte Carlo of the z-scores' distribution, and a closed form."""

import numpy as np
import pytest

from il_course.dart import noise_zscores


def test_zscores_are_standard_normal_for_a_correct_sampler():
    # 2000 replicates of n = 400 draws from a correlated 2-D Gaussian: each z-score's mean should be
    # 0 +- 4 / sqrt(2000) and its std 1 +- 0.1 (normal approximation of a second moment at n = 400)
    rng = np.random.default_rng(0)
    cov = np.array([[0.5, 0.3], [0.3, 0.4]])
    L = np.linalg.cholesky(cov)
    zs = [noise_zscores(rng.standard_normal((400, 2)) @ L.T, cov) for _ in range(2000)]
    mean_z = np.array([m for m, _ in zs])
    moment_z = np.array([s for _, s in zs])
    assert np.all(np.abs(mean_z.mean(0)) < 4 / np.sqrt(2000)) and np.all(np.abs(mean_z.std(0) - 1) < 0.1)
    assert np.all(np.abs(moment_z.mean(0)) < 0.15) and np.all(np.abs(moment_z.std(0) - 1) < 0.1)


def test_zscores_closed_form_one_dimension():
    # d = 1: S = mean(e^2), var = 2 sigma^4 / n, so z = (S - sigma^2) / (sigma^2 sqrt(2 / n))
    e = np.array([[1.0], [-2.0], [0.5], [3.0]])
    mean_z, moment_z = noise_zscores(e, [[2.0]])
    assert np.isclose(mean_z[0], e.mean() / np.sqrt(2.0 / 4))
    assert np.isclose(moment_z[0, 0], ((e**2).mean() - 2.0) / (2.0 * np.sqrt(2 / 4)))


def test_zscores_detect_a_wrong_covariance_and_zero_noise():
    rng = np.random.default_rng(1)
    e = rng.standard_normal((5000, 2))
    assert np.abs(noise_zscores(e, np.diag([2.0, 1.0]))[1][0, 0]) > 10
    z_mean, z_moment = noise_zscores(np.c_[e[:, :1], np.zeros(5000)], np.diag([1.0, 0.0]))
    assert z_mean[1] == 0 and z_moment[1, 1] == 0 and np.isinf(noise_zscores(e, np.diag([1.0, 0.0]))[1][1, 1])


def test_zscores_reject_bad_input():
    with pytest.raises(ValueError, match="shape"):
        noise_zscores(np.zeros((10, 2)), np.eye(3))
    with pytest.raises(ValueError, match="n >= 2"):
        noise_zscores(np.zeros((1, 2)), np.eye(2))
    with pytest.raises(ValueError, match="finite"):
        noise_zscores(np.full((3, 1), np.nan), np.eye(1))


# ---- unit 05's ring plumbing: the restoring gain (il_course.dart) and select_members (il_course.tasks) ----
def test_restoring_gain_of_the_ring_expert_closed_form():
    # on the line's two sides at 1 m/s: radial action = -(k_v k_r d + 1 / (R + d)) m / F, so the finite
    # difference over +-d is (k_v k_r - 1 / (R^2 - d^2)) m / F; a radial velocity v adds (ln 2 - k_v) v m / F
    from il_course.dart import restoring_gain
    from il_course.envs import cartnav
    from il_course.envs.cartring import RING_RADIUS
    from il_course.experts import RingExpert

    scale = cartnav.CART_MASS / cartnav.MAX_FORCE
    for d in (0.02, 0.05, 0.1):
        gain = restoring_gain(RingExpert(), offset=d, n_angles=16)
        assert gain.shape == (16,) and gain.dtype == np.float64
        assert np.allclose(gain, (4.5 - 1 / (RING_RADIUS**2 - d**2)) * scale, rtol=1e-5)
    damping = restoring_gain(RingExpert(), offset=0.1, n_angles=7, along="velocity")
    assert np.allclose(damping, (3.0 - np.log(1 / cartnav.DAMPING)) * scale, rtol=1e-5)


def test_restoring_gain_signs_and_bad_input():
    from il_course.dart import restoring_gain

    def outward(obs):  # pushes along r_hat with force 2 * (r - R): a gain of -2 per m
        r = np.hypot(obs[:, 0], obs[:, 1])[:, None]
        return (2 * (r - 1.2) * obs[:, :2] / r).astype(np.float32)

    assert np.allclose(restoring_gain(outward, n_angles=5), -2.0, rtol=1e-4)
    assert np.allclose(restoring_gain(lambda o: np.zeros((len(o), 2), np.float32), along="velocity"), 0.0)
    for kw in ({"offset": 0.0}, {"offset": 0.2}, {"n_angles": 0}, {"speed": -1.0}, {"along": "radial"}):
        with pytest.raises(ValueError):
            restoring_gain(outward, **kw)
    with pytest.raises(ValueError, match="shape"):
        restoring_gain(lambda o: np.zeros((len(o), 1)))


def test_select_members_copies_the_chosen_members():
    import torch

    from il_course.ensemble import ensemble_mlp
    from il_course.tasks import numpy_member, select_members
    from il_course.train import fit

    rng = np.random.default_rng(0)
    model = ensemble_mlp(3, 2, seeds=[0, 1, 2], hidden=(5, 4), in_shift=rng.normal(size=(3, 3)),
                         in_scale=rng.uniform(0.5, 2, size=(3, 3)), activation="elu")
    obs = rng.normal(size=(11, 3)).astype(np.float32)
    picked = select_members(model, [2, 0, 2])
    assert picked.n_members == 3 and type(picked.activation) is type(model.activation)
    for j, s in enumerate([2, 0, 2]):
        assert np.array_equal(numpy_member(picked, j)(obs), numpy_member(model, s)(obs))
    before = numpy_member(model, 2)(obs)
    fit(picked, (np.repeat(obs[:, None], 3, 1), np.zeros((11, 3, 2), np.float32)), steps=5, progress=False)
    assert np.array_equal(numpy_member(model, 2)(obs), before)  # the copies share nothing with the original
    assert not np.array_equal(numpy_member(picked, 0)(obs), numpy_member(model, 2)(obs))
    for bad in ([], [3], [True], "0"):
        with pytest.raises(ValueError):
            select_members(model, bad)
    with pytest.raises(TypeError):
        select_members(torch.nn.Linear(3, 2), [0])


def test_ring_converged_is_ring_with_longer_fitting():
    import dataclasses

    from il_course.tasks import RING, RING_CONVERGED

    differ = {f.name for f in dataclasses.fields(RING) if getattr(RING, f.name) != getattr(RING_CONVERGED, f.name)}
    assert differ == {"name", "train_steps", "lr", "batch_size", "n_eval"}
    assert RING_CONVERGED.train_steps * RING_CONVERGED.lr > RING.train_steps * RING.lr  # fitted further


def _ring_learners(n_members=3):
    import torch

    from il_course.ensemble import ensemble_mlp
    from il_course.tasks import numpy_member

    model = ensemble_mlp(4, 2, seeds=list(range(n_members)), hidden=(32, 32),
                         in_shift=np.tile([[1.0, 0.0, 0.0, 1.0]], (n_members, 1)), in_scale=np.full((n_members, 4), 0.7))
    with torch.no_grad():
        for w in model.weights:
            w.mul_(3.0)  # large enough weights that some episodes leave the road within the horizon
    return [numpy_member(model, j) for j in range(n_members)]


def test_stacked_members_is_side_by_side_bit_for_bit():
    from il_course.tasks import side_by_side, stacked_members

    policies = _ring_learners(3)
    obs = np.random.default_rng(0).standard_normal((3 * 7, 4)).astype(np.float32)
    stacked = stacked_members(policies, 7)(obs)
    assert stacked.dtype == np.float32 and np.array_equal(stacked, side_by_side(policies, 7)(obs))
    with pytest.raises(TypeError, match="numpy_member"):
        stacked_members([lambda o: o[:, :2]], 7)
    with pytest.raises(ValueError, match="21 episodes in one vector env"):
        stacked_members(policies, 7)(obs[:20])


def test_rollout_seeds_and_episode_ends_are_rollouts_episodes():
    from il_course.rollout import episode_ends, rollout, rollout_seeds
    from il_course.tasks import side_by_side, stacked_members

    env_id, policies, n = "il_course/CartRing-v0", _ring_learners(2), 4
    reference = rollout(env_id, side_by_side(policies, n), 2 * n, seed=30, max_steps=18, num_envs=2 * n)
    seeds = list(range(30, 30 + 2 * n))
    trajs = rollout_seeds(env_id, stacked_members(policies, n), seeds, max_steps=18)
    for a, b in zip(reference, trajs):
        assert np.array_equal(a.obs, b.obs) and np.array_equal(a.act, b.act) and a.terminated == b.terminated
    length, terminated = episode_ends(env_id, stacked_members(policies, n), seeds, max_steps=18)
    assert np.array_equal(length, [len(t) for t in reference])
    assert np.array_equal(terminated, [t.terminated for t in reference])
    assert terminated.any() and not terminated.all()  # the check sees both kinds of episode
    # any order of seeds: the episodes follow their seeds (one policy for every row here)
    one = stacked_members(policies[:1] * 2, n)
    flipped = rollout_seeds(env_id, one, seeds[::-1], max_steps=18)
    straight = rollout_seeds(env_id, one, seeds, max_steps=18)
    assert all(np.array_equal(a.obs, b.obs) for a, b in zip(straight[::-1], flipped))
    with pytest.raises(ValueError, match="env_seeds"):
        rollout_seeds(env_id, one, [], max_steps=10)
    with pytest.raises(TypeError, match="experts"):
        from il_course.experts import expert_for

        episode_ends(env_id, expert_for(env_id), seeds, max_steps=10)
