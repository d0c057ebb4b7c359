"""A small, reproducible torch training loop and the MLPs the units train.

The pieces, in the order a notebook uses them:

| name | what |
|---|---|
| `mlp(in_dim, out_dim, ...)` | an MLP with a fixed input scaling ``(x - in_shift) / in_scale`` |
| `gaussian_mlp(obs_dim, act_dim, ...)` | an MLP whose ``forward`` returns ``(mean, log_std)`` |
| `input_scaling(x)` | ``(shift, scale)`` = mean and std of a data set, for the two above |
| `fit(model, data, loss_fn, ...)` | minibatch Adam, seeded shuffling, a silenceable progress bar |
| `as_policy(model)` | a torch model as a numpy policy ``act = policy(obs)`` |

Reproducibility: `mlp` initialises its weights from its own seeded ``torch.Generator``, `fit`
shuffles with another one and runs torch on one thread, so the same call twice gives bit-identical
weights. Nothing here touches torch's global random state.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence

import numpy as np
import torch
from torch import nn

__all__ = ["MLP", "GaussianMLP", "mlp", "gaussian_mlp", "input_scaling", "fit", "as_policy", "one_thread"]

_ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "gelu": nn.GELU}


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """Run torch on one thread inside the block (small nets are faster and bit-reproducible)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _as_buffer(value, dim: int, name: str, default: float) -> torch.Tensor:
    if value is None:
        return torch.full((dim,), default, dtype=torch.float32)
    t = torch.as_tensor(np.asarray(value, dtype=np.float32)).reshape(-1)
    if t.numel() == 1:
        t = t.expand(dim).clone()
    if t.shape != (dim,):
        raise ValueError(f"{name} must be a scalar or have shape ({dim},), got shape {tuple(t.shape)}")
    if name == "in_scale" and not bool(torch.all(t > 0)):
        raise ValueError(f"in_scale must be positive in every dimension, got {t.tolist()}")
    return t


def _layers(in_dim: int, out_dim: int, hidden: Sequence[int], activation: str) -> nn.Sequential:
    if activation not in _ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(_ACTIVATIONS)}, got {activation!r}")
    dims = [in_dim, *hidden]
    layers: list[nn.Module] = []
    for a, b in zip(dims[:-1], dims[1:]):
        layers += [nn.Linear(a, b), _ACTIVATIONS[activation]()]
    layers.append(nn.Linear(dims[-1], out_dim))
    return nn.Sequential(*layers)


def _init(module: nn.Module, seed: int) -> None:
    # PyTorch's default Linear init (uniform +-1/sqrt(fan_in)), drawn from our own generator.
    gen = torch.Generator().manual_seed(int(seed))
    with torch.no_grad():
        for layer in module.modules():
            if isinstance(layer, nn.Linear):
                bound = 1.0 / np.sqrt(layer.in_features)
                nn.init.uniform_(layer.weight, -bound, bound, generator=gen)
                nn.init.uniform_(layer.bias, -bound, bound, generator=gen)


def _check_dims(**dims) -> None:
    for name, d in dims.items():
        if not isinstance(d, (int, np.integer)) or d < 1:
            raise ValueError(f"{name} must be a positive int, got {d!r}")


class MLP(nn.Module):
    """``y = net((x - in_shift) / in_scale)``; ``x: (B, in_dim)`` -> ``y: (B, out_dim)``.

    ``in_shift`` and ``in_scale`` are buffers (saved with the model, never trained).
    """

    def __init__(self, in_dim: int, out_dim: int, hidden: Sequence[int] = (64, 64), *,
                 in_shift=None, in_scale=None, activation: str = "tanh"):
        super().__init__()
        _check_dims(in_dim=in_dim, out_dim=out_dim)
        self.in_dim, self.out_dim = int(in_dim), int(out_dim)
        self.register_buffer("in_shift", _as_buffer(in_shift, in_dim, "in_shift", 0.0))
        self.register_buffer("in_scale", _as_buffer(in_scale, in_dim, "in_scale", 1.0))
        self.net = _layers(in_dim, out_dim, hidden, activation)

    def scale(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] != self.in_dim:
            raise ValueError(f"expected inputs of shape (B, {self.in_dim}), got {tuple(x.shape)}")
        return (x - self.in_shift) / self.in_scale

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(self.scale(x))


class GaussianMLP(MLP):
    """A diagonal Gaussian policy ``pi(a | o) = N(mean(o), diag(exp(log_std(o)))^2)``.

    ``forward(obs: (B, obs_dim))`` returns ``(mean: (B, act_dim), log_std: (B, act_dim))``; one
    network with ``2 * act_dim`` outputs. ``log_std`` is clamped to ``[log_std_min, log_std_max]``
    so that a near-deterministic expert cannot drive the variance to zero and the loss to -inf.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (64, 64), *,
                 in_shift=None, in_scale=None, activation: str = "tanh",
                 log_std_min: float = -5.0, log_std_max: float = 2.0):
        _check_dims(act_dim=act_dim)
        super().__init__(obs_dim, 2 * int(act_dim), hidden, in_shift=in_shift, in_scale=in_scale,
                         activation=activation)
        if not log_std_min < log_std_max:
            raise ValueError(f"need log_std_min < log_std_max, got {log_std_min} and {log_std_max}")
        self.act_dim = int(act_dim)
        self.log_std_min, self.log_std_max = float(log_std_min), float(log_std_max)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = super().forward(x)  # (B, 2 * act_dim)
        mean, log_std = out[..., : self.act_dim], out[..., self.act_dim :]
        return mean, log_std.clamp(self.log_std_min, self.log_std_max)


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int] = (64, 64), *, in_shift=None,
        in_scale=None, activation: str = "tanh", seed: int = 0) -> MLP:
    """An `MLP` with weights drawn from ``seed`` (same seed, same weights).

    ``in_shift``/``in_scale``: scalars or ``(in_dim,)`` arrays, e.g. ``input_scaling(obs)``.
    """
    with torch.random.fork_rng(devices=[]):  # nn.Linear's own init draws from the global RNG
        model = MLP(in_dim, out_dim, hidden, in_shift=in_shift, in_scale=in_scale, activation=activation)
    _init(model, seed)
    return model


def gaussian_mlp(obs_dim: int, act_dim: int, hidden: Sequence[int] = (64, 64), *, in_shift=None,
                 in_scale=None, activation: str = "tanh", log_std_min: float = -5.0,
                 log_std_max: float = 2.0, seed: int = 0) -> GaussianMLP:
    """A `GaussianMLP` (``forward`` -> ``(mean, log_std)``, each ``(B, act_dim)``) seeded like `mlp`."""
    with torch.random.fork_rng(devices=[]):
        model = GaussianMLP(obs_dim, act_dim, hidden, in_shift=in_shift, in_scale=in_scale,
                            activation=activation, log_std_min=log_std_min, log_std_max=log_std_max)
    _init(model, seed)
    return model


def input_scaling(x, min_scale: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """``(shift, scale)``: per-dimension mean and std of ``x: (N, dim)``, std floored at ``min_scale``.

    Pass them as ``in_shift=shift, in_scale=scale`` to `mlp` or `gaussian_mlp`.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or len(x) == 0:
        raise ValueError(f"input_scaling expects a non-empty (N, dim) array, got shape {x.shape}")
    return x.mean(0).astype(np.float32), np.maximum(x.std(0), min_scale).astype(np.float32)


def _to_tensor(a, name: str) -> torch.Tensor:
    if isinstance(a, torch.Tensor):
        t = a.detach()
    else:
        arr = np.asarray(a)
        if arr.dtype == object:
            raise TypeError(f"{name} must be a numeric array, got dtype object")
        t = torch.from_numpy(np.array(arr))  # a copy: trajectories hold read-only arrays
    if t.is_floating_point():
        t = t.float()
    return t


def _mse(model: nn.Module, inputs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    out = model(inputs)
    if isinstance(out, tuple):
        out = out[0]
    if out.shape != targets.shape:
        raise ValueError(f"model output has shape {tuple(out.shape)} but targets have shape "
                         f"{tuple(targets.shape)}; pass a loss_fn if they are not meant to match")
    return ((out - targets) ** 2).mean()


def fit(model: nn.Module, data: Sequence, loss_fn: Callable[..., torch.Tensor] | None = None, *,
        steps: int | None = None, epochs: int | None = None, batch_size: int = 256,
        lr: float = 1e-3, weight_decay: float = 0.0, seed: int = 0, progress: bool = True,
        desc: str = "fit") -> np.ndarray:
    """Train ``model`` in place with minibatch Adam; return the loss of every step.

    Args:
        model: a torch module.
        data: a tuple of arrays or tensors with one leading length N, e.g. ``(obs, act)`` with
            ``obs: (N, obs_dim)``, ``act: (N, act_dim)``. Float arrays become float32 tensors.
        loss_fn: ``loss_fn(model, *batch) -> scalar tensor``; ``None`` means the mean squared error
            between ``model(data[0])`` (its first output if it returns a tuple) and ``data[1]``.
        steps / epochs: the budget, exactly one of them. An epoch is ``N // batch_size`` steps (the short
            remainder of each shuffle is skipped).
        batch_size: minibatch size; with N <= batch_size every step uses all data.
        lr, weight_decay: Adam's.
        seed: seeds the shuffling (a ``torch.Generator`` of its own).
        progress: show a ``tqdm.auto`` bar; ``progress=False`` silences it.

    Returns:
        losses: ``(steps,)`` float64, the minibatch loss before each update.

    Same model weights, data and arguments give bit-identical results (torch runs on one thread).
    """
    from tqdm.auto import tqdm

    if not isinstance(model, nn.Module):
        raise TypeError(f"model must be a torch.nn.Module, got {type(model).__name__}")
    if isinstance(data, (np.ndarray, torch.Tensor)) or not isinstance(data, Sequence) or not data:
        raise TypeError("data must be a non-empty tuple of arrays, e.g. (obs, act)")
    tensors = [_to_tensor(a, f"data[{i}]") for i, a in enumerate(data)]
    n = len(tensors[0])
    if n == 0:
        raise ValueError("data is empty (N = 0): there is nothing to fit")
    for i, t in enumerate(tensors):
        if t.ndim == 0 or len(t) != n:
            raise ValueError(f"every array in data needs the same leading length; data[0] has {n}, "
                             f"data[{i}] has shape {tuple(t.shape)}")
    if loss_fn is None:
        if len(tensors) != 2:
            raise ValueError("the default loss (MSE) needs data = (inputs, targets); pass loss_fn otherwise")
        loss_fn = _mse
    if not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
        raise ValueError(f"batch_size must be a positive int, got {batch_size!r}")
    if (steps is None) == (epochs is None):
        raise ValueError("give exactly one of steps= or epochs=")
    batch_size = min(int(batch_size), n)
    per_epoch = n // batch_size
    total = int(steps) if steps is not None else int(epochs) * per_epoch
    if total < 1:
        raise ValueError(f"the budget must be at least one step, got steps={steps}, epochs={epochs}")
    if not lr > 0:
        raise ValueError(f"lr must be positive, got {lr}")

    gen = torch.Generator().manual_seed(int(seed))
    opt = torch.optim.Adam(model.parameters(), lr=lr, weight_decay=weight_decay)
    losses = np.empty(total)
    model.train()
    with one_thread(), tqdm(total=total, desc=desc, disable=not progress, leave=False,
                            mininterval=0.5) as bar:
        perm, pos = torch.randperm(n, generator=gen), 0
        for step in range(total):
            if pos + batch_size > n:  # a new epoch
                perm, pos = torch.randperm(n, generator=gen), 0
            idx = perm[pos : pos + batch_size]
            pos += batch_size
            loss = loss_fn(model, *(t[idx] for t in tensors))
            if not isinstance(loss, torch.Tensor) or loss.ndim != 0:
                raise TypeError(f"loss_fn must return a scalar tensor, got {loss!r:.80}")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            losses[step] = loss.item()
            if not np.isfinite(losses[step]):
                raise FloatingPointError(f"the loss became {losses[step]} at step {step}; "
                                         "lower lr or check the loss function")
            if progress and (step % 50 == 0 or step == total - 1):
                bar.set_postfix(loss=f"{losses[step]:.4g}", refresh=False)
            bar.update()
    model.eval()
    return losses


def as_policy(model: nn.Module) -> Callable[[np.ndarray], np.ndarray]:
    """A numpy policy ``act = policy(obs)`` from a torch model, for `il_course.rollout`.

    ``obs: (N, obs_dim)`` -> ``act: (N, act_dim)`` float32. A model that returns a tuple (like
    `GaussianMLP`'s ``(mean, log_std)``) acts with its first output: the mean, deterministically.
    Runs under ``torch.no_grad()`` on one thread.
    """
    if not isinstance(model, nn.Module):
        raise TypeError(f"as_policy expects a torch.nn.Module, got {type(model).__name__}")

    def policy(obs: np.ndarray) -> np.ndarray:
        x = torch.from_numpy(np.array(obs, dtype=np.float32))  # a copy (obs may be read-only)
        with torch.no_grad(), one_thread():
            out = model(x)
        if isinstance(out, tuple):
            out = out[0]
        return out.numpy().astype(np.float32, copy=False)

    policy.model = model  # type: ignore[attr-defined]
    return policy
