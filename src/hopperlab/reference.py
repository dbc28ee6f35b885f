"""An independent route to the stride map: scipy's ``solve_ivp`` with events, written the way a
researcher would, in plain numpy. Slow; used to check the compiled core and as the baseline
of the benchmarks. Shares nothing with the compiled path but the :class:`Model`."""

from __future__ import annotations

import numpy as np
from numpy.polynomial import chebyshev
from scipy.integrate import solve_ivp

from .model.model import Model, Passive


def touchdown(model: Model, x):
    """(r, ṙ) at touchdown, eqs. (6), (7)."""
    v, d1, d2 = x
    b1 = model.beta1 + model.placement_gain * v * np.cos(d2) * np.sin(d1)  # eq. 6
    b2 = model.beta2
    r = np.array([np.cos(b2) * np.sin(b1), -np.cos(b2) * np.cos(b1), np.sin(b2)])
    u = v * np.array([-np.cos(d2) * np.sin(d1), np.cos(d2) * np.cos(d1), -np.sin(d2)])
    return r, u


def _law(leg, rest0):
    """(l(t), l'(t)) of one leg as Python functions."""
    law = leg.rest_length
    if isinstance(law, Passive):
        return (lambda t: rest0), (lambda t: 0.0)
    c = np.asarray(law.coefficients)
    dc = chebyshev.chebder(c) if len(c) > 1 else np.zeros(1)
    T = law.duration
    return ((lambda t: chebyshev.chebval(2 * min(t, T) / T - 1, c)),
            (lambda t: 0.0 if t >= T else chebyshev.chebval(2 * t / T - 1, dc) * 2 / T))


def stance_scipy(model: Model, x, *, method="DOP853", rtol=1e-13, atol=1e-13, t_cap=50.0):
    """Stance from touchdown state x = (v, δ1, δ2) to liftoff: (t_lo, y_lo)."""
    r0, u0 = touchdown(model, x)
    feet = np.array([leg.foot for leg in model.legs])
    kleg = model.k * np.array([leg.stiffness for leg in model.legs])
    laws = [_law(leg, np.linalg.norm(r0 - leg.foot)) for leg in model.legs]
    g_s = model.g if model.stance_gravity else 0.0
    active = [True] * len(model.legs)

    def rhs(t, y):
        r = y[:3]
        a = np.array([-model.kappa_h * r[0], 0.0, -g_s])
        for i, on in enumerate(active):
            if on:
                q = r - feet[i]
                a += kleg[i] * (laws[i][0](t) / np.linalg.norm(q) - 1.0) * q
        return np.concatenate([y[3:], a])

    def leg_event(i):
        def h(t, y):
            return np.linalg.norm(y[:3] - feet[i]) - laws[i][0](t)
        h.terminal, h.direction = True, 1.0
        return h

    def ground(t, y):
        return y[2]
    ground.terminal, ground.direction = True, -1.0  # type: ignore[attr-defined]  # solve_ivp's event

    for i in range(len(model.legs)):  # legs extending, or longer than their rest length
        q = r0 - feet[i]                # (they would pull), at touchdown do not load
        longer = np.linalg.norm(q) - laws[i][0](0.0) > 1e-9
        if q @ u0 / np.linalg.norm(q) - laws[i][1](0.0) >= 0.0 or longer:
            if model.liftoff == "first":
                raise RuntimeError(f"leg {i} extends at touchdown")
            active[i] = False
    breaks = sorted({leg.rest_length.duration for leg in model.legs
                     if not isinstance(leg.rest_length, Passive)})
    t, y = 0.0, np.concatenate([r0, u0])
    while True:
        t_end = next((b for b in breaks if b > t), t_cap)
        events = [leg_event(i) for i in range(len(active)) if active[i]]
        idx = [i for i in range(len(active)) if active[i]]
        sol = solve_ivp(rhs, (t, t_end), y, method=method, rtol=rtol, atol=atol,
                        events=events + [ground])
        if sol.t_events[-1].size:
            raise RuntimeError("the mass reached the ground during stance")
        hit = [(te[0], j) for j, te in enumerate(sol.t_events[:-1]) if te.size]
        if hit:
            t_hit, j = min(hit)
            y = sol.y_events[j][0]
            if model.liftoff == "first" or sum(active) == 1:
                return t_hit, y
            active[idx[j]] = False
            # legs at their rest length at the same instant (to 1e-9) lift with it
            for i in range(len(active)):
                if active[i] and abs(np.linalg.norm(y[:3] - feet[i]) - laws[i][0](t_hit)) <= 1e-9:
                    active[i] = False
            if not any(active):
                return t_hit, y
            t = t_hit
            continue
        if sol.t[-1] >= t_cap:
            raise RuntimeError("stance time cap")
        t, y = sol.t[-1], sol.y[:, -1]


def flight_scipy(model: Model, y_lo):
    """Closed-form ballistic flight to z = sin β2, ż ≤ 0 (eqs. 3, 4): x_next = (v, δ1, δ2)."""
    z, u = y_lo[2], y_lo[3:]
    w_z = -np.sqrt(u[2] ** 2 + 2 * model.g * (z - np.sin(model.beta2)))
    v = np.sqrt(u[0] ** 2 + u[1] ** 2 + w_z**2)
    return np.array([v, np.arctan2(-u[0], u[1]), np.arcsin(-w_z / v)])


def stride_scipy(model: Model, x, **kw):
    """The full stride map (eq. 8) by solve_ivp; x = (δ1, δ2) (v = 1) or (v, δ1, δ2)."""
    x = np.asarray(x, dtype=float)
    full = np.array([1.0, *x]) if x.size == 2 else x
    t_lo, y_lo = stance_scipy(model, full, **kw)
    out = flight_scipy(model, y_lo)
    return (out[1:] if x.size == 2 else out), t_lo, y_lo
