"""An independent reference route for sagittal gaits: planar SLIP in plain numpy + scipy.

Nothing here imports hopperlab. It is the sagittal restriction of the 3D hoppers (docs/hoppers.md):
the state is (y, z, ẏ, ż) with y forward and z up, the foot at the origin during stance,
touchdown (TD) leg length 1, TD speed 1, mass 1.

- TD: r = (−cos β2, sin β2), ṙ = (cos δ2, −sin δ2) (δ1 = 0).
- Stance: r̈ = s k (l/ζ − 1) r − g_s e_z with ζ = √(D² + |r|²), l = √(D² + 1) the leg's length at
  TD. D = 0, s = 1 is 3D-SLIP (and RHex in the plane: three legs of k/3 at the origin, the hip
  spring idle at x = 0). D = 0.35, s = 1.15 is the kangaroo: two legs with feet at x = ±D of
  stiffness s k / 2 each, whose lateral forces cancel at x = 0 and whose sagittal forces add.
  g_s = g with gravity in stance, else 0.
- Liftoff (LO): ζ = l, i.e. |r| = 1, while extending — a solve_ivp event on |r|² − 1 with
  direction +1 (at t = 0 it is exactly 0 with a negative slope, so it is not a crossing).
- Flight: closed form, gravity g, to the next TD at z = sin β2 on the way down.
- Failures (reason strings): "ground" (z reaches 0 in stance), "reversal" (ẏ ≤ 0 at LO: the
  body bounces backwards, δ1' = ±π in 3D), "no_touchdown" (the flight never comes back down to
  TD height), "time_cap" (no LO before t = 50).

With gravity in stance energy is conserved over the stride, so v' = 1 and the reduced sagittal
map δ2 → δ2' is exact. Gravity-free stance conserves |v| in stance only: v' = √(1 + 2g(z_LO −
sin β2)), which is 1 at a gait (z_LO = sin β2 by the stance's symmetry); the reduced map, like
hopperlab's, ignores v'. :func:`sagittal_gaits` finds every fixed point in (0, β2) by a
skeptical scan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

RTOL = 1e-13
ATOL = 1e-13
TIME_CAP = 50.0
EDGE_TOL = 1e-9  # failure edges are bisected down to this (rad)


class Failure(Exception):
    """A stride that is not a valid forward stride; ``reason`` is the short code."""

    def __init__(self, reason: str, d2: float):
        super().__init__(f"stride from δ2 = {d2!r} failed: {reason}")
        self.reason = reason
        self.d2 = d2


@dataclass(frozen=True)
class Planar:
    """The planar hopper: k (total stiffness), g, β2 (TD leg angle above the ground),
    stance_gravity, foot offset D and stiffness factor s (net in-plane stiffness s k)."""

    k: float
    g: float
    beta2: float
    stance_gravity: bool = False
    D: float = 0.0
    stiffness: float = 1.0
    rtol: float = RTOL
    atol: float = ATOL
    counter: list = field(default_factory=lambda: [0], compare=False, repr=False)

    def __post_init__(self):
        ks, gs = self.stiffness * self.k, (self.g if self.stance_gravity else 0.0)
        D2 = self.D * self.D
        rest = math.sqrt(D2 + 1.0)

        def rhs(t, s):
            y, z = s[0], s[1]
            c = ks * (rest / math.sqrt(D2 + y * y + z * z) - 1.0)
            return [s[2], s[3], c * y, c * z - gs]

        def liftoff(t, s):
            return s[0] * s[0] + s[1] * s[1] - 1.0

        liftoff.terminal, liftoff.direction = True, 1

        def ground(t, s):
            return s[1]

        ground.terminal, ground.direction = True, -1
        object.__setattr__(self, "_rhs", rhs)
        object.__setattr__(self, "_events", [liftoff, ground])

    # --- one stride -------------------------------------------------------------------------
    def stance(self, d2: float):
        """(t_LO, (y, z, ẏ, ż) at LO) from the TD at angle δ2, or raise Failure."""
        self.counter[0] += 1
        b2 = self.beta2
        y0 = [-math.cos(b2), math.sin(b2), math.cos(d2), -math.sin(d2)]
        sol = solve_ivp(self._rhs, (0.0, TIME_CAP), y0, method="DOP853", rtol=self.rtol,
                        atol=self.atol, events=self._events)
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed from δ2 = {d2}: {sol.message}")
        lo, gr = sol.t_events
        if gr.size and (not lo.size or gr[0] <= lo[0]):
            raise Failure("ground", d2)
        if not lo.size:
            raise Failure("time_cap", d2)
        return float(lo[0]), sol.y_events[0][0].copy()

    def flight(self, s_lo, d2=float("nan")):
        """δ2' at the next TD from the LO state (closed-form ballistic flight)."""
        _, z, vy, vz = s_lo
        if vy <= 0.0:
            raise Failure("reversal", d2)
        zt = math.sin(self.beta2)
        disc = vz * vz + 2.0 * self.g * (z - zt)
        if disc < 0.0 or (z < zt and vz <= 0.0):
            raise Failure("no_touchdown", d2)
        vz_td = -math.sqrt(disc)
        return math.atan2(-vz_td, vy), math.hypot(vy, vz_td)

    def stride(self, d2: float) -> float:
        """δ2' = P(δ2) at v = 1, or raise Failure."""
        _, s_lo = self.stance(d2)
        return self.flight(s_lo, d2)[0]

    def stride_full(self, d2: float):
        """(δ2', v', t_LO, LO state) — for checking energy and the LO state."""
        t_lo, s_lo = self.stance(d2)
        d2n, v = self.flight(s_lo, d2)
        return d2n, v, t_lo, s_lo

    def residual(self, d2: float) -> float:
        return self.stride(d2) - d2

    def try_residual(self, d2: float):
        """(residual, None) or (None, reason)."""
        try:
            return self.residual(d2), None
        except Failure as e:
            return None, e.reason

    # --- derivatives --------------------------------------------------------------------------
    def eigenvalue(self, d2: float, h: float = 1e-5) -> float:
        """dδ2'/dδ2: the chain rule through the closed-form flight, with dy_LO/dδ2 from a
        Richardson pair of central differences (steps h, 2h) of the stance alone.

        The stance is smooth across the reversal and no_touchdown edges (they are liftoff /
        flight conditions), so this stays accurate for a gait a few 1e-6 rad from such an
        edge, where δ2' ~ √(distance) and a difference of the whole map cannot be taken."""
        _, z, vy, vz = self.stance(d2)[1]
        d = lambda x: self.stance(x)[1][1:]  # noqa: E731  (z, ẏ, ż) at LO
        c1 = (d(d2 + h) - d(d2 - h)) / (2 * h)
        c2 = (d(d2 + 2 * h) - d(d2 - 2 * h)) / (4 * h)
        dz, dvy, dvz = (4 * c1 - c2) / 3
        S = math.sqrt(vz * vz + 2.0 * self.g * (z - math.sin(self.beta2)))
        q = S * S + vy * vy
        return vy / q * (self.g * dz + vz * dvz) / S - S / q * dvy

    def eigenvalue_fd(self, d2: float, h: float = 1e-5) -> float:
        """dδ2'/dδ2 from a Richardson pair (h, 2h) of central differences of the whole map;
        every stride of the differences must succeed (a Failure propagates)."""
        c1 = (self.stride(d2 + h) - self.stride(d2 - h)) / (2 * h)
        c2 = (self.stride(d2 + 2 * h) - self.stride(d2 - 2 * h)) / (4 * h)
        return (4 * c1 - c2) / 3


# --- the gait search ----------------------------------------------------------------------------
@dataclass
class SearchInfo:
    n_strides: int = 0
    edges: list = field(default_factory=list)        # (δ2 valid side, δ2 failed side, reason)
    runs: list = field(default_factory=list)         # (lo, hi) of valid δ2 samples
    extrema: list = field(default_factory=list)      # (δ2*, residual there) of minimised humps
    reasons: dict = field(default_factory=dict)      # reason -> number of failed scan points
    notes: list = field(default_factory=list)


def _bisect_edge(P, a, b, reason_b):
    """a valid, b failed: shrink to |a − b| ≤ EDGE_TOL; returns (a, fa, b, reason)."""
    fa, _ = P.try_residual(a)
    while abs(b - a) > EDGE_TOL:
        m = 0.5 * (a + b)
        fm, rm = P.try_residual(m)
        if fm is None:
            b, reason_b = m, rm
        else:
            a, fa = m, fm
    return a, fa, b, reason_b


def _geometric(edge, toward, width, first=EDGE_TOL, ratio=4.0):
    """Points edge + sign·(first·ratio^j) up to width, on the side of ``toward``."""
    s = 1.0 if toward > edge else -1.0
    out, d = [], first
    while d < width:
        out.append(edge + s * d)
        d *= ratio
    return out


def _roots_in_run(P, xs, fs, info, depth=0):
    """Every root of the residual on the sorted valid samples (xs, fs) of one run."""
    roots = []

    def safe_brentq(a, fa, b, fb):
        try:
            return [brentq(P.residual, a, b, xtol=1e-15, rtol=1e-15, maxiter=200)]
        except Failure:
            # a failure island inside the cell: rescan it finely
            info.notes.append(f"failure inside bracket [{a}, {b}]: rescanned")
            return _rescan(P, a, b, info, depth + 1)

    for i in range(len(xs) - 1):
        a, b, fa, fb = xs[i], xs[i + 1], fs[i], fs[i + 1]
        if fa == 0.0:
            roots.append(a)
        elif fa * fb < 0.0:
            roots += safe_brentq(a, fa, b, fb)
    if fs[-1] == 0.0:
        roots.append(xs[-1])
    # near-zero local extrema of the residual: a hump that may hide two close roots. A run's
    # end sample counts too when |residual| falls toward it (the hump could sit in the last cell).
    n = len(xs)
    for i in range(n):
        lo, hi = max(i - 1, 0), min(i + 1, n - 1)
        if hi - lo < 1:
            continue
        f0, f1, f2 = fs[lo], fs[i], fs[hi]
        if not (f0 * f1 > 0.0 and f1 * f2 > 0.0):
            continue
        if not (abs(f1) <= abs(f0) and abs(f1) <= abs(f2)):
            continue
        s = 1.0 if f1 > 0 else -1.0
        a, c = xs[lo], xs[hi]
        penalty = 10.0 * (abs(f0) + abs(f2) + 1.0)

        def obj(x):
            r, _ = P.try_residual(x)
            return penalty if r is None else s * r

        res = minimize_scalar(obj, bounds=(a, c), method="bounded",
                              options=dict(xatol=1e-13, maxiter=200))
        xm = float(res.x)
        fm, _ = P.try_residual(xm)
        if fm is None:
            info.notes.append(f"extremum search hit a failure at {xm}")
            roots += _rescan(P, a, c, info, depth + 1)
            continue
        info.extrema.append((xm, fm))
        if fm * s < 0.0:
            roots += safe_brentq(a, f0, xm, fm)
            roots += safe_brentq(xm, fm, c, f2)
        elif fm == 0.0:
            roots.append(xm)
            info.notes.append(f"double root at {xm}")
    return roots


def _rescan(P, a, b, info, depth, n=64):
    if depth > 3:
        info.notes.append(f"gave up refining [{a}, {b}]")
        return []
    return _scan(P, list(np.linspace(a, b, n)), info, depth)


def _find_island(P, a, ra, b, rb, tol=1e-12):
    """Between two failures of different kinds there may be a valid island narrower than a
    scan cell (e.g. between no_touchdown and reversal, where δ2' sweeps (0, π/2) and a gait
    must lie): bisect on the failure reason until a valid stride turns up. Returns
    (x, (residual, None)) or None when the two failure kinds simply meet."""
    while b - a > tol:
        m = 0.5 * (a + b)
        fm, rm = P.try_residual(m)
        if fm is not None:
            return m, (fm, None)
        if rm == ra:
            a = m
        elif rm == rb:
            b = m
        else:  # a third kind: search both halves
            return _find_island(P, a, ra, m, rm, tol) or _find_island(P, m, rm, b, rb, tol)
    return None


def _scan(P, xs, info, depth=0):
    xs = sorted(set(xs))
    vals = [P.try_residual(x) for x in xs]
    for _, r in vals:
        if r is not None:
            info.reasons[r] = info.reasons.get(r, 0) + 1
    found = []
    for i in range(len(xs) - 1):
        (fa, ra), (fb, rb) = vals[i], vals[i + 1]
        if fa is None and fb is None and ra != rb:
            hit = _find_island(P, xs[i], ra, xs[i + 1], rb)
            if hit is not None:
                info.notes.append(f"valid island between {ra} and {rb} found at {hit[0]}")
                found.append(hit)
    if found:
        pairs = sorted(list(zip(xs, vals)) + found)
        xs, vals = [p[0] for p in pairs], [p[1] for p in pairs]
    extra = []
    for i in range(len(xs) - 1):
        (fa, ra), (fb, rb) = vals[i], vals[i + 1]
        if (fa is None) == (fb is None):
            continue
        if fa is None:  # failed at xs[i], valid at xs[i+1]
            v, fv, f, reason = _bisect_edge(P, xs[i + 1], xs[i], ra)
        else:
            v, fv, f, reason = _bisect_edge(P, xs[i], xs[i + 1], rb)
        info.edges.append((v, f, reason))
        extra.append((v, fv))
        for x in _geometric(v, -1 if f > v else 1, abs(xs[i + 1] - xs[i]))[1:]:
            extra.append((x, P.try_residual(x)[0]))
    pts = sorted([(x, f) for x, (f, _) in zip(xs, vals)] + extra)
    roots, run = [], []
    for x, f in pts + [(None, None)]:
        if f is not None:
            run.append((x, f))
            continue
        if len(run) >= 1:
            rx, rf = [p[0] for p in run], [p[1] for p in run]
            info.runs.append((rx[0], rx[-1]))
            roots += _roots_in_run(P, rx, rf, info, depth)
        run = []
    return roots


def sagittal_gaits(k, g, beta2, stance_gravity, *, D=0.0, stiffness=1.0, n_scan=120,
                   h=1e-5, rtol=RTOL):
    """Every forward sagittal gait δ2* ∈ (0, β2) and its in-plane eigenvalue dδ2'/dδ2.

    Returns ([(δ2*, eigenvalue), ...] ascending in δ2, SearchInfo). The scan has ``n_scan``
    uniform cells on (0, β2) plus geometric points down to 1e-9 rad from 0 and β2; failure
    edges are bisected to 1e-9 rad and their valid side sampled geometrically; every local
    extremum of the residual that approaches zero is minimised to split double-root cells."""
    P = Planar(k, g, beta2, stance_gravity, D, stiffness, rtol=rtol, atol=rtol)
    info = SearchInfo()
    width = beta2 / n_scan
    xs = list(np.linspace(0.0, beta2, n_scan + 1)[1:-1])
    xs += _geometric(0.0, 1.0, width) + _geometric(beta2, 0.0, width)
    roots = sorted(_scan(P, xs, info))
    uniq = []
    for r in roots:
        if not uniq or r - uniq[-1] > 1e-11:
            uniq.append(r)
        else:
            info.notes.append(f"duplicate root {r} dropped")
    gaits = [(r, P.eigenvalue(r, h)) for r in uniq if 0.0 < r < beta2]
    info.n_strides = P.counter[0]
    return gaits, info


def fold_k(g, beta2, stance_gravity, k_lo, k_hi, *, D=0.0, stiffness=1.0, window=None,
           xtol=1e-11):
    """The stiffness of the fold where the two gaits of the residual's hump merge.

    On [k_lo, k_hi] the residual δ2' − δ2 must have a single interior minimum (its hump
    between the lower and upper gaits) whose value changes sign: F(k) = min over δ2 of the
    residual, bracketed by brentq in k. ``window`` = (a, b) is the δ2 interval of the hump."""
    a, b = window

    def F(k):
        P = Planar(k, g, beta2, stance_gravity, D, stiffness)
        res = minimize_scalar(P.residual, bounds=(a, b), method="bounded",
                              options=dict(xatol=1e-12, maxiter=300))
        x = float(res.x)
        if not (a + 1e-6 < x < b - 1e-6):
            raise RuntimeError(f"the hump's minimum {x} sits at the window edge at k = {k}")
        return P.residual(x)

    return brentq(F, k_lo, k_hi, xtol=xtol, rtol=1e-15)
