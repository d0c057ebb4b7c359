"""Batched ensembles of MLPs: each member is exactly il_course.train.mlp(seed=s), and trains as it would alone."""

import matplotlib
import numpy as np
import pytest
import torch

from il_course.ensemble import EnsembleMLP, ensemble_mlp, member, stack_members
from il_course.train import fit, mlp

matplotlib.use("Agg")


def test_members_are_the_seeded_mlps():
    shift, scale = np.arange(12.0).reshape(3, 4), np.full((3, 4), 2.0)
    model = ensemble_mlp(4, 3, seeds=[5, 6, 7], hidden=(16, 8), in_shift=shift, in_scale=scale, activation="relu")
    x = torch.randn(9, 4, generator=torch.Generator().manual_seed(0))
    out = model(x)  # one input for all members
    assert out.shape == (9, 3, 3)
    xs = torch.randn(9, 3, 4, generator=torch.Generator().manual_seed(1))  # one input per member
    per_member = model(xs)
    for s, seed in enumerate([5, 6, 7]):
        ref = mlp(4, 3, (16, 8), in_shift=shift[s], in_scale=scale[s], activation="relu", seed=seed)
        torch.testing.assert_close(out[:, s], ref(x), rtol=0, atol=1e-6)
        torch.testing.assert_close(per_member[:, s], ref(xs[:, s]), rtol=0, atol=1e-6)
        torch.testing.assert_close(member(model, s)(x), ref(x), rtol=0, atol=1e-6)


def test_member_shares_the_weights():
    model = ensemble_mlp(2, 1, seeds=[0, 1])
    m1 = member(model, 1)
    x = torch.ones(1, 2)
    before = m1(x).item()
    with torch.no_grad():
        model.biases[-1][1] += 1.0
    assert m1(x).item() == pytest.approx(before + 1.0)
    assert model(x)[0, 0].item() == pytest.approx(mlp(2, 1, seed=0)(x).item(), abs=1e-6)


def test_training_together_is_training_alone():
    rng = np.random.default_rng(0)
    data = [(rng.normal(size=(300, 3)).astype(np.float32), rng.normal(size=(300, 2)).astype(np.float32))
            for _ in range(2)]
    x, y = stack_members(data)
    assert x.shape == (300, 2, 3) and y.shape == (300, 2, 2)
    model = ensemble_mlp(3, 2, seeds=[0, 1], hidden=(8,))
    fit(model, (x, y), lambda m, a, b: ((m(a) - b) ** 2).sum(-1).mean(), steps=50, batch_size=32, seed=4,
        progress=False)
    for s in range(2):
        alone = mlp(3, 2, (8,), seed=s)
        fit(alone, data[s], lambda m, a, b: ((m(a) - b) ** 2).sum(-1).mean(), steps=50, batch_size=32, seed=4,
            progress=False)
        # the same minibatches (same shuffling seed), the same Adam steps up to epsilon and rounding
        torch.testing.assert_close(member(model, s)(torch.as_tensor(data[s][0])), alone(torch.as_tensor(data[s][0])),
                                   rtol=1e-3, atol=1e-4)


def test_stack_members_cuts_to_the_shortest():
    a = (np.zeros((5, 2)), np.ones((5,)))
    b = (np.ones((3, 2)), np.zeros((3,)))
    x, y = stack_members([a, b])
    assert x.shape == (3, 2, 2) and y.shape == (3, 2)
    np.testing.assert_array_equal(x[:, 1], 1.0)
    with pytest.raises(ValueError, match="same number"):
        stack_members([a, (np.zeros((3, 2)),)])
    with pytest.raises(ValueError, match="different lengths"):
        stack_members([(np.zeros((3, 2)), np.zeros(4))])
    with pytest.raises(ValueError, match="non-empty"):
        stack_members([])


def test_errors_say_what_is_wrong():
    with pytest.raises(ValueError, match="n_members"):
        EnsembleMLP(2, 1, 0)
    with pytest.raises(ValueError, match="activation"):
        EnsembleMLP(2, 1, 2, activation="sigmoid")
    with pytest.raises(ValueError, match="in_shift"):
        ensemble_mlp(2, 1, seeds=[0, 1], in_shift=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="positive"):
        ensemble_mlp(2, 1, seeds=[0], in_scale=0.0)
    model = ensemble_mlp(2, 1, seeds=[0, 1])
    with pytest.raises(ValueError, match=r"\(B, 2, 2\)"):
        model(torch.zeros(4, 3, 2))
    with pytest.raises(ValueError, match="s must be"):
        member(model, 2)
    with pytest.raises(TypeError, match="EnsembleMLP"):
        member(mlp(2, 1), 0)
    with pytest.raises(ValueError, match="at least one"):
        ensemble_mlp(2, 1, seeds=[])


def test_plot_action_density():
    import matplotlib.pyplot as plt

    from il_course.plotting import action_grid, plot_action_density

    gx, gy, acts = action_grid(5, 1.0)
    assert acts.shape == (25, 2) and acts.dtype == np.float32
    np.testing.assert_array_equal(acts.reshape(5, 5, 2)[1, 3], [gx[3], gy[1]])

    def log_density(a):  # a bimodal density: two bumps at (0.5, +-0.5)
        a = torch.as_tensor(a)
        d = torch.stack([((a - torch.tensor(c)) ** 2).sum(-1) for c in ([0.5, 0.5], [0.5, -0.5])])
        return torch.logsumexp(-d / 0.02, 0)

    ax = plot_action_density(log_density, points={"expert": [[0.5, 0.5], [0.5, -0.5]], "mean": [0.5, 0.0]},
                             n=41, title="t")
    mesh = ax.collections[0].get_array().reshape(41, 41)
    assert mesh.max() == pytest.approx(1.0) and mesh[20, 20] < 1e-3  # the mean of the modes has ~no density
    assert ax.get_title() == "t" and len(ax.get_legend().get_texts()) == 2
    plot_action_density(None, points={"a": [0.1, 0.2]})
    with pytest.raises(ValueError, match="one value per action"):
        plot_action_density(lambda a: np.zeros(3))
    with pytest.raises(ValueError, match="\\(k, 2\\)"):
        plot_action_density(None, points={"a": [[1, 2, 3]]})
    with pytest.raises(ValueError, match="n must be"):
        action_grid(1)
    plt.close("all")


def test_one_batched_implementation_under_both_ensembles():
    """EnsembleMLP and train.GaussianMLPEnsemble are both train.MemberStack: the same seeds and scalings give
    bit-identical outputs, and one fit step moves both the same way."""
    from il_course.train import GaussianMLPEnsemble, MemberStack, gaussian_mlp

    shift, scale = np.arange(12.0).reshape(3, 4) / 10, np.full((3, 4), 1.5)
    seeds = [3, 4, 5]
    ours = ensemble_mlp(4, 4, seeds, hidden=(16,), in_shift=shift, in_scale=scale)
    theirs = GaussianMLPEnsemble([gaussian_mlp(4, 2, hidden=(16,), in_shift=shift[k], in_scale=scale[k], seed=s,
                                               log_std_min=-100.0, log_std_max=100.0) for k, s in enumerate(seeds)])
    assert isinstance(ours, MemberStack) and isinstance(theirs, MemberStack)
    assert type(ours).scaled_layers is type(theirs).scaled_layers is MemberStack.scaled_layers
    xs = torch.randn(9, 3, 4, generator=torch.Generator().manual_seed(2))  # (B, S, in_dim)
    mean, log_std = theirs(xs.transpose(0, 1).contiguous())  # (S, B, .)
    assert torch.equal(ours(xs), torch.cat([mean, log_std], -1).transpose(0, 1))
    for p, q in zip(ours.parameters(), theirs.parameters()):
        assert torch.equal(p.reshape(-1), q.reshape(-1))


def test_member_stack_errors():
    from il_course.train import MemberStack

    with pytest.raises(ValueError, match=r"in_shift must have shape \(K, in_dim\) = \(2, 3\)"):
        MemberStack(2, [3, 1], in_shift=np.zeros(3))
    with pytest.raises(ValueError, match=r"dims must be"):
        MemberStack(2, [3])
    stack = MemberStack(2, [3, 8, 1])
    with pytest.raises(ValueError, match="do not match dims"):
        stack.load_member(0, mlp(3, 1, hidden=(9,)))
    with pytest.raises(ValueError, match=r"\(K, B, in_dim\) = \(2, B, 3\)"):
        stack(torch.zeros(5, 3))
    stack.load_member(1, ref := mlp(3, 1, hidden=(8,), seed=4))
    x = torch.randn(5, 3, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(stack(torch.stack([x, x]))[1], ref(x), rtol=0, atol=1e-6)
    assert torch.equal(stack(torch.stack([x, x]))[0], torch.zeros(5, 1))  # member 0 was never loaded: zeros


def test_rollout_members_is_each_members_own_rollout():
    """One rollout of S blocks through member_blocks makes, block by block, the episodes (and the sampled draws) of
    S separate rollouts through member(model, s), bit for bit; a GaussianMLPEnsemble's blocks act with their mean."""
    from il_course.ensemble import member_blocks, rollout_members
    from il_course.rollout import rollout
    from il_course.stochastic import StochasticPolicy
    from il_course.train import GaussianMLPEnsemble, gaussian_mlp

    env, n, seed = "il_course/CartNavObstacle-v0", 4, 100
    net = ensemble_mlp(6, 2, seeds=[0, 1])

    def noisy(model):  # a sampling policy: the member's action plus a draw from each episode's own stream
        return StochasticPolicy(lambda obs, streams: model(torch.from_numpy(obs)).detach().numpy()
                                + 0.3 * streams.normal(2))

    runs = rollout_members(env, noisy(member_blocks(net)), 2, n, seed=seed, max_steps=25)
    assert [len(r) for r in runs] == [n] * 2
    for s, run in enumerate(runs):
        ref = rollout(env, noisy(member(net, s)), n, seed=seed, max_steps=25)
        for t, r in zip(run, ref):
            assert t.seed == r.seed and np.array_equal(t.obs, r.obs) and np.array_equal(t.act, r.act)
    gauss = GaussianMLPEnsemble([gaussian_mlp(6, 2, seed=s) for s in range(2)])
    for run, m in zip(rollout_members(env, member_blocks(gauss), 2, n, seed=seed, max_steps=10), gauss.members()):
        for t, r in zip(run, rollout(env, m, n, seed=seed, max_steps=10)):
            assert np.array_equal(t.obs, r.obs)
    with pytest.raises(ValueError, match="S n"):
        member_blocks(net)(torch.zeros(5, 6))
    with pytest.raises(TypeError, match="EnsembleMLP or a GaussianMLPEnsemble"):
        member_blocks(mlp(6, 2))
