"""Step time of the course's cart envs next to gymnasium's CartPole, measured in one process.

    python benchmarks/bench_envs.py          (``make bench``)

Single envs come from ``gymnasium.make`` (with its wrappers), batched ones from
``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``; the reference for batched
stepping is gymnasium's numpy ``CartPoleVectorEnv``. Actions are uniform random (fixed seed), so
episodes are short and resets frequent: the single-env numbers exclude ``reset()``, the batched
ones include the autoresets that happen inside ``step()``. Each number is the best of a few
interleaved repeats (the machine is shared). Targets (issue 3):

- a single ``il_course/CartPole-v0`` step costs at most 3x a ``CartPole-v1`` step;
- a batched ``il_course/CartPole-v0`` step at N = 200 costs at most 0.5x a ``CartPole-v1`` step
  per env.

Prints PASS/FAIL per target and always exits 0 (timings are not tests).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

import il_course  # noqa: F401  (registers the envs)
from il_course.envs import ENV_IDS

SIZES = (1, 50, 200)
REFERENCE_SINGLE = "CartPole-v1"
REFERENCE_VECTOR = "CartPoleVectorEnv"


def _actions(space: gym.Space, shape: tuple, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if isinstance(space, gym.spaces.Discrete):
        return rng.integers(0, space.n, shape)
    return rng.uniform(-1, 1, shape + space.shape).astype(np.float32)


def time_single(env_id: str, steps: int) -> float:
    """us per ``env.step`` of ``gym.make(env_id)``, resets excluded."""
    env = gym.make(env_id)
    env.reset(seed=0)
    actions = _actions(env.action_space, (steps,), 0)
    step, reset_time = env.step, 0.0
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            t = time.perf_counter()
            env.reset()
            reset_time += time.perf_counter() - t
    elapsed = time.perf_counter() - start - reset_time
    env.close()
    return elapsed / steps * 1e6


def time_vector(env_id: str, n: int, steps: int) -> float:
    """us per env-step of a batched env with n envs (autoresets included)."""
    if env_id == REFERENCE_VECTOR:
        venv = CartPoleVectorEnv(num_envs=n)
        actions = _actions(venv.single_action_space, (steps, n), 0)
    else:
        venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
        actions = _actions(venv.single_action_space, (steps, n), 0)
    venv.reset(seed=0)
    step = venv.step
    start = time.perf_counter()
    for a in actions:
        step(a)
    elapsed = time.perf_counter() - start
    venv.close()
    return elapsed / (steps * n) * 1e6


def best_of(fn, repeats: int) -> float:
    return min(fn() for _ in range(repeats))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repeats; the best is kept")
    parser.add_argument("--scale", type=float, default=1.0, help="multiply the number of steps (longer, steadier)")
    args = parser.parse_args(argv)
    single_ids = (REFERENCE_SINGLE, *ENV_IDS)
    vector_ids = (REFERENCE_VECTOR, *ENV_IDS)
    single_steps = int(5000 * args.scale)
    vector_steps = {n: max(20, int(args.scale * 3000 / n**0.75)) for n in SIZES}

    single = {i: [] for i in single_ids}
    vector = {(i, n): [] for i in vector_ids for n in SIZES}
    for _ in range(args.repeats):  # interleave, so a burst of load hits every row alike
        for env_id in single_ids:
            single[env_id].append(time_single(env_id, single_steps))
        for n in SIZES:
            for env_id in vector_ids:
                vector[env_id, n].append(time_vector(env_id, n, vector_steps[n]))
    single = {k: min(v) for k, v in single.items()}
    vector = {k: min(v) for k, v in vector.items()}

    ref = single[REFERENCE_SINGLE]
    width = max(len(i) for i in (*single_ids, *vector_ids)) + 2
    print(f"single env: us per step (gymnasium.make, random actions, resets excluded, best of {args.repeats})")
    for env_id in single_ids:
        print(f"  {env_id:<{width}} {single[env_id]:8.2f}   {single[env_id] / ref:5.2f}x {REFERENCE_SINGLE}")
    print(f"\nbatched: us per env-step (make_vec vector_entry_point, random actions, autoresets included)")
    print(f"  {'':<{width}} " + "".join(f"{'N=' + str(n):>10}" for n in SIZES) + f"   N={SIZES[-1]} vs {REFERENCE_SINGLE}")
    for env_id in vector_ids:
        row = "".join(f"{vector[env_id, n]:10.3f}" for n in SIZES)
        print(f"  {env_id:<{width}} {row}   {vector[env_id, SIZES[-1]] / ref:5.2f}x")

    ours = ENV_IDS[0]
    checks = [
        (f"single {ours} step <= 3x {REFERENCE_SINGLE} step", single[ours] / ref, 3.0),
        (f"batched {ours} at N={SIZES[-1]} <= 0.5x {REFERENCE_SINGLE} step per env", vector[ours, SIZES[-1]] / ref, 0.5),
    ]
    print("\ntargets")
    for what, ratio, limit in checks:
        print(f"  {'PASS' if ratio <= limit else 'FAIL'}  {what}: {ratio:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
