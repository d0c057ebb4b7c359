"""Statistics for checking injected noise (units 05's tests): is a sample's second moment Sigma?

For ``n`` independent draws ``e ~ N(0, Sigma)``, the entries of the sample second moment
``S = e^T e / n`` have mean ``Sigma`` and variance ``(Sigma_ij^2 + Sigma_ii Sigma_jj) / n`` (Isserlis:
``E[e_i^2 e_j^2] = Sigma_ii Sigma_jj + 2 Sigma_ij^2``), and the sample mean has variance
``Sigma_ii / n``. `noise_zscores` turns both into z-scores, which are approximately standard
normal for large ``n``: a test that accepts ``|z| <= 4.5`` for every entry rejects a correct
sampler with probability below ``1e-5`` per entry.
"""

from __future__ import annotations

import numpy as np

__all__ = ["noise_zscores"]


def noise_zscores(deviations, cov) -> tuple[np.ndarray, np.ndarray]:
    """z-scores of the sample mean and second moment of ``deviations`` against ``N(0, cov)``.

    Args:
        deviations: ``(n, d)`` samples, e.g. executed minus clean actions; ``n >= 2``.
        cov: ``(d, d)`` the covariance they should have (symmetric positive semi-definite).

    Returns:
        ``(mean_z (d,), moment_z (d, d))`` float64. Entries whose standard error is 0 (a direction
        with no noise) are 0 where the statistic is exactly 0 and ``inf`` otherwise.
    """
    e = np.asarray(deviations, dtype=np.float64)
    c = np.asarray(cov, dtype=np.float64)
    if e.ndim != 2 or e.shape[0] < 2:
        raise ValueError(f"deviations must have shape (n, d) with n >= 2, got {e.shape}")
    if c.shape != (e.shape[1], e.shape[1]):
        raise ValueError(f"cov must have shape ({e.shape[1]}, {e.shape[1]}) for deviations of shape {e.shape}, "
                         f"got {c.shape}")
    if not (np.all(np.isfinite(e)) and np.all(np.isfinite(c))):
        raise ValueError("deviations and cov must be finite")
    n = e.shape[0]
    var = np.diag(c)
    mean_se = np.sqrt(np.clip(var, 0.0, None) / n)
    moment_se = np.sqrt(np.clip(c**2 + np.outer(var, var), 0.0, None) / n)
    return _ratio(e.mean(axis=0), mean_se), _ratio(e.T @ e / n - c, moment_se)


def _ratio(diff: np.ndarray, se: np.ndarray) -> np.ndarray:
    out = np.zeros_like(diff)
    ok = se > 0
    out[ok] = diff[ok] / se[ok]
    out[~ok & (np.abs(diff) > 1e-12)] = np.inf
    return out


__all__ += ["restoring_gain"]


def restoring_gain(policy, offset: float = 0.05, n_angles: int = 64, speed: float = 1.0, *,
                   along: str = "position") -> np.ndarray:
    """How hard a CartRing policy pushes back towards the road's centre line, per m of offset.

    At ``n_angles`` angles round the ring (evenly spaced from 0), the cart is placed ``offset`` m
    outside and inside the centre line, moving counter-clockwise at ``speed`` m/s; the gain is
    minus the change of the outward (radial) component of the action between the two, divided by
    the distance ``2 offset`` between them: ``> 0`` pushes back, ``< 0`` pushes further off. (A
    finite difference: the policy need not be differentiable.) For the ring's expert it is
    ``(k_v k_r - 1 / (R^2 - offset^2)) CART_MASS / MAX_FORCE`` while no action is clipped (tested).

    ``along="velocity"``: the cart is on the centre line instead, with an outward and an inward radial
    velocity of ``offset`` m/s added to its tangential one, and the gain is per m/s (a damping of the
    radial motion); for the expert ``(k_v - ln(1 / DAMPING)) CART_MASS / MAX_FORCE``.

    Args:
        policy: ``act = policy(obs)``, ``(N, 4) -> (N, 2)``, on CartRing observations (x, y, vx, vy);
            an expert with ``uses_state = True`` gets the same array (CartRing observes its state).
        offset: m, in ``(0, ROAD_HALF_WIDTH]``.
        n_angles: angles, >= 1.
        speed: m/s along the road, >= 0.
        along: ``"position"`` (offset in m) or ``"velocity"`` (offset in m/s).

    Returns:
        ``(n_angles,)`` float64, action units (a fraction of the cart's maximum force) per m (per m/s).
    """
    from il_course.envs.cartring import RING_RADIUS, ROAD_HALF_WIDTH

    if isinstance(n_angles, bool) or not isinstance(n_angles, (int, np.integer)) or n_angles < 1:
        raise ValueError(f"n_angles must be an int >= 1, got {n_angles!r}")
    if not (np.isfinite(offset) and 0 < offset <= ROAD_HALF_WIDTH):
        raise ValueError(f"offset must be in (0, {ROAD_HALF_WIDTH}] m, got {offset!r}")
    if not (np.isfinite(speed) and speed >= 0):
        raise ValueError(f"speed must be a finite number >= 0, got {speed!r}")
    angle = 2 * np.pi * np.arange(n_angles) / n_angles
    r_hat = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    t_hat = np.stack([-r_hat[:, 1], r_hat[:, 0]], axis=1)
    if along not in ("position", "velocity"):
        raise ValueError(f"along must be 'position' or 'velocity', got {along!r}")
    radial = []
    for sign in (1.0, -1.0):
        if along == "position":
            obs = np.c_[(RING_RADIUS + sign * offset) * r_hat, speed * t_hat].astype(np.float32)
        else:
            obs = np.c_[RING_RADIUS * r_hat, speed * t_hat + sign * offset * r_hat].astype(np.float32)
        act = np.asarray(policy(obs), dtype=np.float64)
        if act.shape != (n_angles, 2):
            raise ValueError(f"policy must map (N, 4) observations to (N, 2) actions, got shape {act.shape}")
        radial.append(np.einsum("ij,ij->i", act, r_hat))
    return -(radial[0] - radial[1]) / (2 * offset)
