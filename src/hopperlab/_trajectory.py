"""A hopper's path in inertial space over successive strides (stance and flight)."""

from __future__ import annotations

import numpy as np

from ._stride import StrideMap


def stride_path(P: StrideMap, x, strides: int = 3, points: int = 60):
    """Positions (M, 3) in inertial space and the phase of each ("stance" / "flight") over
    ``strides`` strides from touchdown state ``x``; the first foot at the origin. Also returns
    the virtual foot of each stride (strides, 3)."""
    x = np.asarray(x, dtype=float)
    model = P.model
    r_td = np.array(model.touchdown_position)
    foot = np.zeros(3)
    path, phase, feet = [], [], []
    for _ in range(strides):
        s = P.evaluate(x)
        t = np.linspace(0.0, s.stance_time, points)
        y = P.stance_trajectory(x, t)
        path.append(y[:, :3] + foot)
        phase += ["stance"] * len(y)
        feet.append(foot.copy())
        r, u = s.liftoff_state[:3] + foot, s.liftoff_state[3:]
        tf = np.linspace(0.0, s.flight_time, points)[1:]
        fl = r + np.outer(tf, u)
        fl[:, 2] -= 0.5 * model.g * tf**2
        path.append(fl)
        phase += ["flight"] * len(fl)
        foot = fl[-1] - r_td
        x = s.x_next
    return np.vstack(path), np.array(phase), np.array(feet)
