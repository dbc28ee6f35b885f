"""Rest-length laws that make a multi-legged hopper retrace a target gait (eqs. 10–12).

Along the target stance trajectory r(t), choose l(t) so that the legs together push with the
target's net force f_d(t) = k (1/|r| − 1) r: with A = [q_i/ζ_i] (eq. 11) and leg stiffness
k·s_i, solve A diag(k s_i) l = f_d + Σ k s_i q_i (eqs. 10, 12; with s_i = 1/N this is
A l = (N/k) f_d + Σ q_i as in conventions: roach).
"""

from __future__ import annotations

import numpy as np

from ..maps.stride import StrideMap
from ..model.model import Leg, Prescribed


def rest_length_laws(target_map: StrideMap, x_target, feet, stiffness,
                     duration: float) -> tuple[Prescribed, ...]:
    """Prescribed laws l_i(t) for legs with ``feet`` and stiffness shares along the stance of
    ``target_map`` (a one-leg hopper, foot at the origin) from ``x_target``, which lasts
    ``duration``."""
    k = target_map.model.k
    feet = np.asarray(feet, dtype=float)
    kleg = k * np.asarray(stiffness, dtype=float)
    for i in range(len(feet)):
        for j in range(i):
            if np.max(np.abs(feet[i] - feet[j])) <= 1e-9:
                raise ValueError(
                    f"feet {j + 1} and {i + 1} coincide at {tuple(round(float(c), 9) for c in feet[i])}: "
                    "the rest-length laws that make the legs' net force the target's (eqs. "
                    "10-12) need the feet at distinct points (each leg's own direction)")

    def laws_at(t):
        """l(t) for every leg at the sorted times t: (len(t), N)."""
        r = target_map.stance_trajectory(x_target, t)[:, :3]
        q = r[:, None, :] - feet[None, :, :]  # (n, N, 3)
        zeta = np.linalg.norm(q, axis=2)
        f_d = k * (1.0 / np.linalg.norm(r, axis=1) - 1.0)[:, None] * r
        A = np.transpose(q / zeta[..., None], (0, 2, 1)) * kleg  # columns k s_i q_i/ζ_i
        rhs = f_d + np.einsum("i,nij->nj", kleg, q)
        return np.linalg.solve(A, rhs[..., None])[..., 0]

    return Prescribed.fit_many(laws_at, duration)


def midstance_height(target_map: StrideMap, x_target, duration: float) -> float:
    """z_m: the target's height at half its stance time ``duration``."""
    return float(target_map.stance_trajectory(x_target, [0.5 * duration])[0, 2])


S3 = np.sqrt(3.0) / 2.0
# the paper's foot directions, exactly (cos and sin of ±2π/3 round differently)
PAPER_DIRECTIONS = {2 * np.pi / 3: (-0.5, S3, 0.0), 0.0: (1.0, 0.0, 0.0),
                    -2 * np.pi / 3: (-0.5, -S3, 0.0)}


def tripod_legs(target_map: StrideMap, x_target, radius=1.0,
                azimuths=(2 * np.pi / 3, 0.0, -2 * np.pi / 3), shares=(1 / 3, 1 / 3, 1 / 3)
                ) -> tuple[Leg, ...]:
    """The roach's legs (paper §III-C): feet radius · z_m (cos a_i, sin a_i, 0), by default
    z_m(−1/2, √3/2, 0), z_m(1, 0, 0), z_m(−1/2, −√3/2, 0), stiffness k/3 each, laws retracing
    the target."""
    duration = target_map.evaluate(x_target).stance_time
    z_m = midstance_height(target_map, x_target, duration)
    feet = radius * z_m * np.array([PAPER_DIRECTIONS.get(float(a), (np.cos(a), np.sin(a), 0.0))
                                    for a in azimuths])
    shares = np.asarray(shares, dtype=float)
    if not np.all(np.isfinite(shares) & (shares > 0)):
        raise ValueError(f"roach shares = {shares.tolist()} must be finite shares of k > 0")
    laws = rest_length_laws(target_map, x_target, feet, shares, duration)
    return tuple(Leg(tuple(f), s, law) for f, s, law in zip(feet, shares, laws))
