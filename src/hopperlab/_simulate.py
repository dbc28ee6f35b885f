"""Multi-stride simulation: the whole hybrid trajectory in inertial space.

Built from the stride map's own kernel (each stride is one stride-map evaluation, its stance
sampled from the integrator's dense output, its flight in closed form), so a simulated
touchdown equals the stride map's result exactly.

A start given as (δ1, δ2) follows the paper's reduced dynamics (eq. 9): every touchdown is at
speed 1. A start (v, δ1, δ2) follows the full physics, speed included.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._model import Model, Passive
from ._stride import StrideFailure, StrideMap


@dataclass(frozen=True)
class Event:
    kind: str  # "touchdown" or "liftoff"
    stride: int
    t: float
    position: np.ndarray
    velocity: np.ndarray
    leg: int | None = None  # the leg whose liftoff ended stance


@dataclass(frozen=True)
class Simulation:
    model: Model
    t: np.ndarray  # (M,)
    position: np.ndarray  # (M, 3) inertial; the first virtual foot at the origin
    velocity: np.ndarray  # (M, 3)
    stance: np.ndarray  # (M,) bool: in stance (else flight)
    stride: np.ndarray  # (M,) the stride each sample belongs to
    leg_forces: np.ndarray  # (M, N, 3) each leg's force on the mass (zero in flight)
    feet: np.ndarray  # (strides, N, 3) where each leg's foot stands, stride by stride
    touchdowns: np.ndarray  # (strides + 1 or fewer, d) touchdown states, starting with x0
    events: tuple[Event, ...]
    failure: tuple[str, int, str] | None  # (reason, stride, message), or None

    @property
    def net_force(self) -> np.ndarray:
        return self.leg_forces.sum(axis=1)

    def to_xarray(self):
        """xarray Dataset with time and legs as dimensions (``_tables.simulation_dataset``)."""
        from ._tables import simulation_dataset

        return simulation_dataset(self)


MAX_STRIDES = 100_000
MAX_SAMPLES = 1_000_000  # path samples (strides × points per phase): about 0.2 GB at most

def simulate(model: Model, x0, strides: int = 10, *, points: int = 40,
             stride_map: StrideMap | None = None) -> Simulation:
    """``strides`` strides from touchdown state ``x0``; stops at a failed stride with its
    reason and index. ``points`` samples per stance and per flight."""
    if not (isinstance(strides, (int, np.integer)) and 1 <= strides <= MAX_STRIDES):
        raise ValueError(f"strides = {strides!r} must be a whole number from 1 to {MAX_STRIDES}")
    if not (isinstance(points, (int, np.integer)) and 2 <= points <= 10_000):
        raise ValueError(f"points = {points!r} must be a whole number from 2 to 10000")
    if strides * points > MAX_SAMPLES:
        raise ValueError(f"strides × points = {strides * points} samples is more than "
                         f"{MAX_SAMPLES}: fewer strides or points per phase")
    P = stride_map or StrideMap(model)
    if P.model != model:
        raise ValueError("stride_map must be a StrideMap of the same model")
    x = np.asarray(x0, dtype=float)
    reduced = x.shape == (2,)
    n_legs = len(model.legs)
    t0, origin = 0.0, np.zeros(3)
    T, R, V, S, K, F, feet, events = [], [], [], [], [], [], [], []
    touchdowns = [x.copy()]
    failure = None
    feet_at = np.array([leg.foot for leg in model.legs])

    def frame(n):  # stride n's feet: the mirror image (x → −x) every other step when alternating
        return np.array([-1.0, 1.0, 1.0]) if model.alternate and n % 2 else np.ones(3)

    for n in range(strides):
        m = frame(n)
        full = np.array([1.0, *x]) if reduced else x
        try:
            s = P.evaluate(x)
        except StrideFailure as e:
            failure = (e.reason, n, str(e))
            break
        r_td = np.array(model.placed_touchdown_position(full))
        rest = [np.linalg.norm(r_td - np.array(leg.foot)) for leg in model.legs]
        # stance, from the dense output
        ts = np.linspace(0.0, s.stance_time, points)
        y = P.stance_trajectory(x, ts)
        q = y[:, None, :3] - np.array([leg.foot for leg in model.legs])[None]  # (M, N, 3)
        zeta = np.linalg.norm(q, axis=2)
        l = np.column_stack([np.full(len(ts), rest[i]) if isinstance(leg.rest_length, Passive)
                             else leg.rest_length(ts) for i, leg in enumerate(model.legs)])
        force = (model.k * np.array([leg.stiffness for leg in model.legs]))[None, :, None] \
            * (l / zeta - 1.0)[:, :, None] * q
        # a leg pushes only while compressed (it has left the ground once at rest length)
        force[(l - zeta) < -1e-12] = 0.0
        T.append(t0 + ts)
        R.append(m * y[:, :3] + origin)
        V.append(m * y[:, 3:])
        S.append(np.ones(len(ts), bool))
        K.append(np.full(len(ts), n))
        F.append(m * force)
        feet.append(m * feet_at + origin)
        events.append(Event("touchdown", n, t0, m * y[0, :3] + origin, m * y[0, 3:]))
        r_lo, u_lo = m * s.liftoff_state[:3] + origin, m * s.liftoff_state[3:]
        events.append(Event("liftoff", n, t0 + s.stance_time, r_lo, u_lo, s.leg))
        # flight, closed form (eq. 3)
        tf = np.linspace(0.0, s.flight_time, points)[1:]
        pos = r_lo + np.outer(tf, u_lo)
        pos[:, 2] -= 0.5 * model.g * tf**2
        vel = np.tile(u_lo, (len(tf), 1))
        vel[:, 2] -= model.g * tf
        T.append(t0 + s.stance_time + tf)
        R.append(pos)
        V.append(vel)
        S.append(np.zeros(len(tf), bool))
        K.append(np.full(len(tf), n))
        F.append(np.zeros((len(tf), n_legs, 3)))
        t0 += s.stance_time + s.flight_time
        x = s.x_next
        touchdowns.append(x.copy())
        # the next virtual foot: the touchdown point less r_TD of the next touchdown
        nxt = np.array([1.0, *x]) if reduced else x
        origin = pos[-1] - frame(n + 1) * np.array(model.placed_touchdown_position(nxt))
    if not T:
        T, R, V, S, K, F = [np.zeros(0)], [np.zeros((0, 3))], [np.zeros((0, 3))], \
            [np.zeros(0, bool)], [np.zeros(0, int)], [np.zeros((0, n_legs, 3))]
    return Simulation(model, np.concatenate(T), np.vstack(R), np.vstack(V), np.concatenate(S),
                      np.concatenate(K), np.vstack(F),
                      np.array(feet) if feet else np.zeros((0, n_legs, 3)),
                      np.array(touchdowns), tuple(events), failure)
