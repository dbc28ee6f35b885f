"""Designing for stability (docs: conventions, design): the design parameters, within a box,
that make a gait most stable, or fastest at a required stability margin.

The stability of a gait is the spectral radius ρ of its stride map's Jacobian, the largest
|λ| over every eigenvalue of every smooth piece. ρ is not smooth where two eigenvalues or two
pieces tie, nor where two real eigenvalues meet and become complex (there dλ/dp is
unbounded), and an optimum of ρ often lies at just such a point. So the search does not
differentiate ρ. It uses an epigraph variable t and asks that every eigenvalue of every piece
lie in the disk |λ| ≤ t, written as the Jury conditions on the characteristic polynomial of
J/t: polynomials in J's invariants (trace, principal minors, determinant), smooth in the
design everywhere, ties and coalescences included. SLSQP minimises t under them.

Their derivatives come from the stride map's own:

- ∂P/∂p from the variational equations of the parameters (``StrideMap.pieces(x,
  parameters=True)``: k, g, β1, β2, κ_h and the placement gain; a physical design parameter,
  such as a stiffness in N/m or the touchdown speed, maps onto them in closed form, and that
  map is differentiated by a complex step); other shape parameters of a family (foot
  offsets, stiffness shares) by central differences of P at the fixed point;
- dx*/dp = (I − J)⁻¹ ∂P/∂p on the gait's piece (eq. of the implicit function theorem);
- dJ/dp as a central difference of exact piece Jacobians along the fixed point's tangent
  (x* ± h dx*/dp, p ± h), both taken on the same piece: one-sided where that piece exists on
  one side only. Never a difference across a kink.

Measures of the stride (speed, peak force, duty factor) come from the trajectory, not from
variational equations; their gradients are central differences of gaits re-solved at each
side (Newton from the tangent's prediction).

The search is global in the sense a designer needs: a coarse grid of the box, each cell's gait
found from scratch on the chosen branch, then SLSQP from the best few cells.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..hoppers.family import Family, family
from ..kernels.status import StrideFailure
from ..maps.gait import Gait, GaitNotFound, find_gait, fold_side
from ..maps.stride import PARAMETERS, StrideMap
from ..model.model import Model
from ..model.units import KINDS, Scale, physical_values, si
from ..util.checks import is_number, short
from ..util.results import Result, plain

OBJECTIVES = ("spectral_radius", "speed")
# design parameters in physical units (a hopper with a scale): their kind, and the model field
# each one sets (the touchdown speed sets the scale, and with it k, g, κ_h and the gain)
PHYSICAL = {"stiffness": "stiffness", "gravity": "acceleration", "hip_stiffness": "stiffness",
            "touchdown_speed": "speed", "placement_gain": "gain", "beta1": "angle",
            "beta2": "angle"}
GRID_POINTS = 81  # the coarse grid: about this many cells in all
STARTS = 3  # SLSQP runs from the best cells
STEP = 2e-5  # the difference step of Jacobians, as a fraction of each parameter's range
JUMP = 0.2  # a gait farther than this (rad or v0) from its prediction is another gait
T_MIN = 1e-3  # the epigraph variable's floor


class DesignError(ValueError):
    """A design question that is malformed: a free parameter the hopper does not have, a box
    that is empty or inverted, a constraint without a unit, an unknown objective."""


class NoFeasibleDesign(ValueError):
    """A valid design question without an answer: the box has gaits, but none that keeps
    every constraint (the margin, a limit). The message names what binds and the least
    violation found."""


@dataclass(frozen=True)
class Free:
    """One free design parameter: its name, its box [low, high] in ``unit`` (model units for a
    family parameter, SI for a physical one) and whether it is ``physical``."""

    name: str
    low: float
    high: float
    unit: str
    physical: bool

    @property
    def span(self) -> float:
        return self.high - self.low


@dataclass(frozen=True, repr=False)
class Design(Result):
    """The result of ``design``: the optimum, its gait, its stability and how the search got
    there.

    Attributes
    ----------
    model : Model
        The hopper at the optimum (``model_toml`` writes it as a model file).
    gait : Gait
        Its gait on the chosen branch.
    objective : str
        ``"spectral_radius"`` or ``"speed"``.
    value : float
        The objective at the optimum: ρ, or the forward speed (m/s, or v0 without a scale).
    spectral_radius : float
        ρ at the optimum; ``margin`` is 1 − ρ.
    values, start, moved : dict
        Each free parameter at the optimum, at the best start, and the change, in the
        parameter's unit (``units``).
    units : dict
        Each free parameter's unit.
    active : tuple of str
        The constraints that hold with equality at the optimum: a bound (``"k = high"``),
        the stability margin, a limit, or a tie of eigenvalues or pieces at ρ.
    sensitivity : dict
        dρ/dp at the optimum per unit of each free parameter (where ρ is smooth there; NaN
        where eigenvalues or pieces tie, which ``active`` names).
    path : tuple of dict
        Every iterate of every local search: start, iteration, the parameters, ρ, the
        objective and the largest constraint violation.
    evaluations : int
        Gaits solved, the coarse grid's included.
    seconds : float
        Wall time.
    message : str
        How the best local search ended.
    """

    HEADLINE = ("objective", "value", "spectral_radius", "values", "active")

    model: Model
    gait: Gait
    objective: str
    value: float
    spectral_radius: float
    values: dict
    start: dict
    moved: dict
    units: dict
    active: tuple[str, ...]
    sensitivity: dict
    path: tuple[dict, ...]
    evaluations: int
    seconds: float
    message: str
    branch: str = "lower"
    free: tuple[Free, ...] = field(default=(), repr=False)

    @property
    def margin(self) -> float:
        """1 − ρ: how far inside the unit circle the least stable eigenvalue is."""
        return 1.0 - self.spectral_radius

    @property
    def eigenvalues(self) -> np.ndarray:
        """The least stable piece's eigenvalues at the optimum."""
        return self.gait.eigenvalues

    def path_table(self):
        """The path as a pandas DataFrame: one row per iterate of every local search (start,
        iteration, the free parameters in their units, ρ, the objective, the violation)."""
        import pandas as pd

        return pd.DataFrame(list(self.path))

    def to_dict(self) -> dict:
        """JSON-ready: the optimum, its stability, the active constraints, the sensitivity
        table and the path (NaN as None)."""
        return {"objective": self.objective, "value": plain(self.value),
                "spectral_radius": plain(self.spectral_radius), "margin": plain(self.margin),
                "stable": bool(self.gait.stable), "branch": self.branch,
                "eigenvalues": plain(self.gait.eigenvalues), "values": plain(self.values),
                "start": plain(self.start), "moved": plain(self.moved), "units": self.units,
                "active": list(self.active), "sensitivity": plain(self.sensitivity),
                "x": plain(self.gait.x), "evaluations": self.evaluations,
                "seconds": self.seconds, "message": self.message,
                "path": [plain(p) for p in self.path]}


# ---- the design space ----------------------------------------------------------------------


def _bound(value, kind: str | None, name: str) -> float:
    if kind is None:
        if not (is_number(value) and math.isfinite(value)):
            raise DesignError(f"free {name}: bound {short(value)} must be a finite number in "
                              "the model's units")
        return float(value)
    try:
        return si(value, kind, f"free {name}")
    except ValueError as e:
        raise DesignError(str(e)) from None


def parse_free(fam: Family, base: Model, free: dict, empty: bool = False) -> tuple[Free, ...]:
    """The free parameters of a design question, checked: each a family parameter (model
    units: numbers, or an angle with its unit) or, for a hopper with a physical scale, a
    physical one (quantities such as ``"3 kN/m"``)."""
    if not isinstance(free, dict) or not free:
        raise DesignError("free must be a dict of at least one name: (low, high)")
    out = []
    for name, box in free.items():
        if not (isinstance(box, (tuple, list)) and len(box) == 2):
            raise DesignError(f"free {name} = {short(box)} must be a pair (low, high)")
        quantity = any(not is_number(b) for b in box)
        if name == "placement_gain" and base.scale is not None and not quantity:
            raise DesignError(f"free placement_gain = {short(box)}: the hopper has a physical "
                              "scale, so give the gain with its unit, such as "
                              "('0 rad*s/m', '1 rad*s/m')")
        if name in PHYSICAL and (name not in fam.parameters or quantity):
            if name not in ("beta1", "beta2") and base.scale is None:
                    raise DesignError(f"free {name}: a physical design parameter needs a hopper "
                                      "with a physical scale (physical_model or a [physical] "
                                      "table); or use its model-unit name")
            kind = PHYSICAL[name]
            low, high = (_bound(b, kind, name) for b in box)
            unit = KINDS[kind][0]
            out.append(Free(name, low, high, unit, name not in ("beta1", "beta2")))
        elif name in fam.parameters:
            low, high = (_bound(b, None, name) for b in box)
            out.append(Free(name, low, high, fam.describe(name)[1], False))
        else:
            allowed = sorted(set(fam.parameters) | (set(PHYSICAL) if base.scale else set()))
            raise DesignError(f"free {name!r} is not a design parameter of {fam.name}: it has "
                              f"{', '.join(allowed)}")
        if not empty and not out[-1].low < out[-1].high:
            raise DesignError(f"free {name}: the box [{out[-1].low:g}, {out[-1].high:g}] is "
                              "empty: give low < high")
    names = [f.name for f in out]
    if len(set(names)) != len(names):
        raise DesignError("free names one parameter twice")
    return tuple(out)


class _Space:
    """The map from the normalised design s ∈ [0, 1]ⁿ to hoppers, and its derivative onto
    the kernels' parameters (k, g, β1, β2, κ_h, gain)."""

    def __init__(self, fam: Family, base: Model, free: tuple[Free, ...]):
        self.fam, self.base, self.free = fam, base, free
        self.lo = np.array([f.low for f in free])
        self.span = np.array([f.span for f in free])
        self.physical = base.scale is not None and any(f.physical for f in free)
        if self.physical:
            self.si = physical_values(base)
            both = [f.name for f in free if f.name in ("k", "g", "kappa_h") or (
                f.name == "placement_gain" and not f.physical)]
            if both:
                raise DesignError(f"free {both[0]} (model units) and a physical parameter both "
                                  "set it: free either the model-unit or the physical names")
        self.shape = [i for i, f in enumerate(free)
                      if not f.physical and f.name not in PARAMETERS]

    def check_corners(self) -> None:
        """Every corner of the box is a hopper (else DesignError: a bound out of range, such
        as an angle given in degrees without its unit)."""
        n = len(self.free)
        for corner in np.array(np.meshgrid(*[[0.0, 1.0]] * n, indexing="ij")).reshape(n, -1).T:
            try:
                self.model(corner)
            except (ValueError, OverflowError, ZeroDivisionError) as e:
                at = ", ".join(f"{f.name} = {u:g} {f.unit}" for f, u in
                               zip(self.free, self.user(corner)))
                raise DesignError(f"the box's corner {at} is not a hopper: "
                                  f"{' '.join(str(e).split())}") from None

    def user(self, s) -> np.ndarray:
        return self.lo + np.asarray(s) * self.span

    def values(self, u) -> tuple[dict, float | None]:
        """The family's values (model units) at the design ``u`` (user units; complex for
        the complex step), and the touchdown speed where it is free."""
        vals, speed = {}, None
        phys = dict(self.si) if self.physical else {}
        for f, x in zip(self.free, u):
            if f.physical:
                phys[f.name] = x
            else:
                vals[f.name] = x
        if self.physical:
            s = self.base.scale
            assert s is not None  # physical: the base hopper has a scale
            v = phys["touchdown_speed"]
            speed = v if any(f.name == "touchdown_speed" for f in self.free) else None
            unit_k = s.mass * v * v / (s.length * s.length)
            shares = sum(leg.stiffness for leg in self.base.legs)
            vals["k"] = phys["stiffness"] / unit_k / shares
            vals["g"] = phys["gravity"] * s.length / (v * v)
            vals["kappa_h"] = phys["hip_stiffness"] / unit_k
            vals["placement_gain"] = phys["placement_gain"] * v
        return vals, speed

    def model(self, s) -> Model:
        vals, speed = self.values(self.user(s))
        m = self.fam.model(**{k: float(np.real(v)) for k, v in vals.items()})
        if speed is not None:
            assert self.base.scale is not None  # a speed is given only where physical
            m = m.with_(scale=Scale(self.base.scale.mass, self.base.scale.length,
                                    float(np.real(speed))))
        return m

    def dpar(self, s) -> np.ndarray:
        """∂(k, g, β1, β2, κ_h, gain)/∂s (6 × n), by a complex step on ``values`` (closed
        form, so exact); zero columns for shape parameters."""
        u = self.user(s).astype(complex)
        out = np.zeros((len(PARAMETERS), len(self.free)))
        h = 1e-30
        for i in range(len(self.free)):
            if i in self.shape:
                continue
            w = u.copy()
            w[i] += 1j * h
            vals, _ = self.values(w)
            for j, p in enumerate(PARAMETERS):
                if p in vals:
                    out[j, i] = np.imag(vals[p]) / h * self.span[i]
        return out


# ---- the gait at a design, with its derivatives --------------------------------------------


def _key(piece) -> tuple[int, int]:
    return (piece.leg, piece.side)


@dataclass
class _Point:
    s: np.ndarray
    model: Model
    gait: Gait
    pieces: tuple  # each piece, with its ∂P/∂x and ∂P/∂p
    dx: np.ndarray | None = None  # dx*/ds (d × n)
    dJ: list | None = None  # each piece's dJ/ds: (n, d, d)

    @property
    def J(self) -> list:
        """Each piece's ∂P/∂x."""
        return [p.jacobian for p in self.pieces]

    @property
    def keys(self) -> list:
        """Each piece's (leg, side)."""
        return [_key(p) for p in self.pieces]


class _Problem:
    """Gaits along the design space, on one branch, each solved once (cached by s)."""

    def __init__(self, space: _Space, branch: str, rtol: float, atol: float):
        self.space, self.branch = space, branch
        self.rtol, self.atol = rtol, atol
        self.cache: dict[bytes, _Point | None] = {}
        self.side: str | None = None
        self.solved = 0

    # the gait: from scratch (a grid cell) or by Newton from the nearest known point
    def point(self, s, seed: _Point | None = None, scratch: bool = False) -> _Point | None:
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        key = s.tobytes()
        if key in self.cache:
            return self.cache[key]
        try:
            model = self.space.model(s)
        except ValueError:
            self.cache[key] = None
            return None
        gait = None
        self.solved += 1
        try:
            if scratch or seed is None:
                gait = find_gait(model, branch=self.branch, rtol=self.rtol, atol=self.atol)
            else:
                guess = seed.gait.x + (seed.dx @ (s - seed.s) if seed.dx is not None else 0.0)
                gait = find_gait(model, guess=guess, rtol=self.rtol, atol=self.atol)
                if np.max(np.abs(gait.x - guess)) > JUMP:
                    gait = None
        except (GaitNotFound, StrideFailure, ValueError):
            gait = None
        if gait is not None and self.side is not None and fold_side(gait) != self.side:
            gait = None  # Newton reached the other side of the fold
        if gait is None:
            self.cache[key] = None
            return None
        P = StrideMap(model, rtol=self.rtol, atol=self.atol)
        pieces = P.pieces(gait.x, parameters=True)
        pt = _Point(s, model, gait, pieces)
        self.cache[key] = pt
        return pt

    def derivatives(self, pt: _Point) -> _Point:
        """dx*/ds and each piece's dJ/ds at ``pt``."""
        if pt.dJ is not None:
            return pt
        sp = self.space
        dpar = sp.dpar(pt.s)
        d = pt.gait.x.size
        I = np.eye(d)
        shape = {}  # a shape parameter: central differences of P at x*, one per parameter
        for i in sp.shape:
            lo, hi = pt.s.copy(), pt.s.copy()
            lo[i] = max(0.0, lo[i] - STEP)
            hi[i] = min(1.0, hi[i] + STEP)
            Pp = StrideMap(sp.model(hi), rtol=self.rtol, atol=self.atol)(pt.gait.x)
            Pm = StrideMap(sp.model(lo), rtol=self.rtol, atol=self.atol)(pt.gait.x)
            shape[i] = (Pp - Pm) / (hi[i] - lo[i])
        dP = []
        for piece in pt.pieces:
            cols = piece.parameters @ dpar
            for i, col in shape.items():
                cols[:, i] = col
            dP.append(cols)
        dxs = [np.linalg.solve(I - J, c) for J, c in zip(pt.J, dP)]
        dx = dxs[0]
        if len(dxs) > 1 and max(np.max(np.abs(a - dx)) for a in dxs) > 1e-8 * (1 + np.max(np.abs(dx))):
            dx = self._consistent(pt, dxs)
        pt.dx = dx
        pt.dJ = [self._dJ(pt, k, dx) for k in range(len(pt.keys))]
        return pt

    def _consistent(self, pt: _Point, dxs) -> np.ndarray:
        """At a kink a change that breaks the symmetry moves the gait onto one piece: for each
        parameter, the piece whose leg does end stance at the moved fixed point."""
        out = dxs[0].copy()
        eps = 1e-6
        for i in range(len(self.space.free)):
            s = pt.s.copy()
            s[i] = min(1.0, s[i] + eps) if s[i] < 1.0 else s[i] - eps
            step = s[i] - pt.s[i]
            model = self.space.model(s)
            P = StrideMap(model, rtol=self.rtol, atol=self.atol)
            for piece, dx in zip(pt.pieces, dxs):
                try:
                    if P.evaluate(pt.gait.x + dx[:, i] * step).leg == piece.leg:
                        out[:, i] = dx[:, i]
                        break
                except StrideFailure:
                    continue
        return out

    def _dJ(self, pt: _Point, k: int, dx: np.ndarray) -> np.ndarray:
        """dJ_k/ds along the fixed point's tangent, from exact Jacobians of piece k on both
        sides (central), or on the side that has the piece (one-sided, second order)."""
        key = pt.keys[k]
        n = len(self.space.free)
        d = pt.gait.x.size
        out = np.zeros((n, d, d))
        for i in range(n):
            def J_at(sign, mult):
                s = pt.s.copy()
                s[i] += sign * mult * STEP
                if not 0.0 <= s[i] <= 1.0:
                    return None
                try:
                    model = self.space.model(s)
                    P = StrideMap(model, rtol=self.rtol, atol=self.atol)
                    x = pt.gait.x + dx[:, i] * (sign * mult * STEP)
                    for p in P.pieces(x):
                        if _key(p) == key:
                            return p.jacobian
                    if len(pt.keys) == 1:  # a smooth gait: the piece that exists there
                        ps = P.pieces(x)
                        return ps[0].jacobian if len(ps) == 1 else None
                except (StrideFailure, ValueError):
                    return None
                return None

            plus, minus = J_at(1, 1), J_at(-1, 1)
            if plus is not None and minus is not None:
                out[i] = (plus - minus) / (2 * STEP)
                continue
            sign = 1 if plus is not None else -1
            first = plus if plus is not None else minus
            second = J_at(sign, 2)
            if first is None or second is None:
                out[i] = np.nan
                continue
            out[i] = sign * (-3.0 * pt.J[k] + 4.0 * first - second) / (2 * STEP)
        return out


# ---- the Jury conditions: every eigenvalue of J in |λ| ≤ t, smoothly ----------------------


def _invariants(J: np.ndarray):
    """c_1 … c_d of det(λI − J) = λ^d − c_1 λ^{d−1} + c_2 λ^{d−2} − …, and ∂c_k/∂J (d, d)."""
    d = J.shape[0]
    c1 = float(np.trace(J))
    I = np.eye(d)
    if d == 1:
        return [c1], [I]
    if d == 2:
        c2 = float(np.linalg.det(J))
        return [c1, c2], [I, (c1 * I - J).T]
    c2 = 0.5 * (c1 * c1 - float(np.trace(J @ J)))
    c3 = float(np.linalg.det(J))
    adj = J @ J - c1 * J + c2 * I
    return [c1, c2, c3], [I, c1 * I - J.T, adj.T]


def jury(J: np.ndarray, t: float):
    """The Jury conditions g ≥ 0 that put every eigenvalue of ``J`` (d = 1, 2 or 3) in the
    closed disk |λ| ≤ t, on the monic polynomial of J/t: values g (m,), ∂g/∂J (m, d, d) and
    ∂g/∂t (m,). All hold with equality only on the circle, so min t under them is ρ(J)."""
    d = J.shape[0]
    c, dc = _invariants(J)
    # a_{d−k} = (−1)^k c_k / t^k: the polynomial μ^d + a_{d−1} μ^{d−1} + … + a_0 of μ = λ/t
    a = {d - k: (-1) ** k * c[k - 1] / t ** k for k in range(1, d + 1)}
    da_dc = {d - k: (-1) ** k / t ** k for k in range(1, d + 1)}
    da_dt = {d - k: -k * a[d - k] / t for k in range(1, d + 1)}
    if d == 1:
        g = [1.0 + a[0], 1.0 - a[0]]
        dg = [{0: 1.0}, {0: -1.0}]
    elif d == 2:
        g = [1.0 + a[1] + a[0], 1.0 - a[1] + a[0], 1.0 - a[0]]
        dg = [{1: 1.0, 0: 1.0}, {1: -1.0, 0: 1.0}, {0: -1.0}]
    else:
        b = a[0] * a[2] - a[1]
        g = [1.0 + a[2] + a[1] + a[0], 1.0 - a[2] + a[1] - a[0], 1.0 - a[0], 1.0 + a[0],
             1.0 - a[0] ** 2 - b, 1.0 - a[0] ** 2 + b]
        dg = [{2: 1.0, 1: 1.0, 0: 1.0}, {2: -1.0, 1: 1.0, 0: -1.0}, {0: -1.0}, {0: 1.0},
              {0: -2 * a[0] - a[2], 2: -a[0], 1: 1.0}, {0: -2 * a[0] + a[2], 2: a[0], 1: -1.0}]
    gJ = np.zeros((len(g), d, d))
    gt = np.zeros(len(g))
    for r, row in enumerate(dg):
        for i, w in row.items():
            k = d - i
            gJ[r] += w * da_dc[i] * dc[k - 1]
            gt[r] += w * da_dt[i]
    return np.array(g), gJ, gt


# ---- the search ----------------------------------------------------------------------------


def _grid(n: int) -> np.ndarray:
    per = max(2, int(round(GRID_POINTS ** (1.0 / n))))
    axes = [np.linspace(0.0, 1.0, per)] * n
    return np.array(np.meshgrid(*axes, indexing="ij")).reshape(n, -1).T


def design(hopper, free: dict, *, objective: str = "spectral_radius", branch: str | None = None,
           margin: float = 0.0, max_peak_force=None, duty_factor=None, min_speed=None,
           starts: int = STARTS, rtol: float = 1e-12, atol: float = 1e-12,
           progress=None) -> Design:
    """The design within a box that makes a gait most stable, or fastest at a margin.

    Parameters
    ----------
    hopper : str, Model or Family
        A preset's name, a model file, a Model or a Family.
    free : dict
        ``{name: (low, high)}``: the free parameters and their box. A name is any parameter
        the atlas accepts (``k``, ``beta2``, ``D``, ``share1``, ``kappa_h``, ...), in model
        units (angles also as ``"70 deg"``), or for a hopper with a physical scale a physical
        one: ``stiffness``, ``hip_stiffness`` (N/m), ``gravity``, ``touchdown_speed``,
        ``placement_gain`` (rad per m/s), with quantities such as ``("1 kN/m", "4 kN/m")``.
    objective : str
        ``"spectral_radius"`` (minimise ρ) or ``"speed"`` (maximise the forward speed with
        ρ ≤ 1 − margin).
    branch : str, optional
        The gait's branch: ``"lower"`` or ``"upper"`` (conventions: branches); the gait is
        followed from each start and stays on that side of the fold. Default: both are
        searched on the coarse grid, and the one with the best cell is kept.
    margin : float
        Require ρ ≤ 1 − margin (0 ≤ margin < 1): with ``"spectral_radius"`` only if given.
    max_peak_force, duty_factor, min_speed
        Limits on the stride (``Gait.measures``): the largest leg force (``"300 N"``, or in
        model units without a scale), a duty factor range (low, high) and the least forward
        speed (``"1 m/s"``).
    starts : int
        Local searches, from the best cells of the coarse grid (1 to 20).
    rtol, atol : float
        The stride's integration tolerances.
    progress : callable, optional
        ``progress(message, done=None, total=None)``.

    Returns
    -------
    Design
        The optimum, its gait and eigenvalues, its margin, how far it moved, the active
        constraints, the sensitivity of ρ to each parameter and the search's path.

    Raises
    ------
    DesignError
        For a malformed question (one line: which value, why, what is allowed).
    GaitNotFound
        If no cell of the box has a gait on the branch.
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    if objective not in OBJECTIVES:
        raise DesignError(f"objective = {objective!r} must be one of {', '.join(OBJECTIVES)}")
    if branch not in (None, "lower", "upper"):
        raise DesignError(f"branch = {branch!r} must be lower, upper or None (both)")
    if not (is_number(margin) and 0.0 <= margin < 1.0):
        raise DesignError(f"margin = {short(margin)} must be a number in [0, 1)")
    if not (isinstance(starts, int) and not isinstance(starts, bool) and 1 <= starts <= 20):
        raise DesignError(f"starts = {short(starts)} must be a whole number from 1 to 20")
    fam = hopper if isinstance(hopper, Family) else family(hopper)
    base = fam.model()
    space = _Space(fam, base, parse_free(fam, base, free))
    space.check_corners()
    limits = _limits(base, max_peak_force, duty_factor, min_speed)
    need_margin = objective == "speed" or margin > 0.0
    n = len(space.free)
    say = progress or (lambda *a, **k: None)
    cells = _grid(n)
    # the coarse grid, each cell from scratch, on the branch asked for (or on each branch,
    # keeping the one whose best cell is best)
    scored, prob = None, None
    for side in ((branch,) if branch is not None else ("lower", "upper")):
        p = _Problem(space, side, rtol, atol)
        rows = []
        for i, s in enumerate(cells):
            pt = p.point(s, scratch=True)
            say(f"coarse grid, {side} branch", i + 1, len(cells))
            if pt is None:
                continue
            if p.side is None:
                p.side = fold_side(pt.gait)
            if fold_side(pt.gait) != p.side:
                continue
            violation = max([0.0] + [-v for v in _limit_values(pt, limits)])
            key = -_speed(pt) if objective == "speed" else pt.gait.spectral_radius
            excess = max(0.0, pt.gait.spectral_radius - (1.0 - margin)) if need_margin else 0.0
            rows.append((violation + excess > 0, violation + excess, key, i, pt))
        if rows and (scored is None or min(r[:3] for r in rows) < min(r[:3] for r in scored)):
            scored, prob = rows, p
    if not scored:
        raise GaitNotFound(f"no {branch or 'sagittal'} gait of {fam.name} in any of the "
                           f"{len(cells)} cells of the box {_box_text(space.free)}")
    assert prob is not None  # set together with scored
    branch = prob.branch
    scored.sort(key=lambda r: (r[0], r[1], r[2]))
    pieces_max = max(len(r[4].keys) for r in scored)

    path: list[dict] = []
    runs = []
    for run, (_, _, _, _, start) in enumerate(scored[:starts]):
        say(f"local search {run + 1} of {min(starts, len(scored))}")
        runs.append(_local(prob, start, objective, margin, need_margin, limits, pieces_max,
                           path, run, minimize))
    feasible = [r for r in runs if r[2] <= 1e-7]
    if not feasible:
        least = min(runs, key=lambda r: r[2])
        wanted = ([f"spectral radius <= {1 - margin:g}"] if need_margin else []) + [
            f"{name} {'<=' if sense < 0 else '>='} {bound:g}" for name, bound, sense in limits]
        raise NoFeasibleDesign(
            f"no design of {fam.name} in the box {_box_text(space.free)} keeps "
            f"{' and '.join(wanted) or 'its constraints'}: the least violation found is "
            f"{least[2]:.3g} (relative), at spectral radius {least[0].gait.spectral_radius:.6g}")
    best = min(feasible, key=lambda r: (r[1], r[2]))
    pt, _, violation, message, first = best
    prob.derivatives(pt)
    value = pt.gait.spectral_radius if objective == "spectral_radius" else _speed(pt)
    rho = pt.gait.spectral_radius
    vals = dict(zip((f.name for f in space.free), space.user(pt.s).tolist()))
    startv = dict(zip((f.name for f in space.free), space.user(first.s).tolist()))
    active = _active(pt, space, limits, margin if need_margin else None, objective)
    sens = _sensitivity(pt, space)
    return Design(model=pt.model, gait=pt.gait, objective=objective, value=float(value),
                  spectral_radius=float(rho), values=vals, start=startv,
                  moved={k: vals[k] - startv[k] for k in vals},
                  units={f.name: f.unit for f in space.free}, active=tuple(active),
                  sensitivity=sens, path=tuple(path), evaluations=prob.solved,
                  seconds=time.perf_counter() - t0, message=message, branch=branch,
                  free=space.free)


def _box_text(free) -> str:
    return ", ".join(f"{f.name} in [{f.low:g}, {f.high:g}] {f.unit}" for f in free)


def _speed(pt: _Point) -> float:
    return pt.gait.measures().forward_speed


def _limits(base: Model, max_peak_force, duty_factor, min_speed) -> list:
    """The stride limits as (name, kind, bound, sense): measures in SI where the hopper has a
    scale (quantities required), else in model units (numbers)."""
    out = []
    for name, value, kind, sense in (("peak_force", max_peak_force, "force", -1),
                                     ("forward_speed", min_speed, "speed", 1)):
        if value is None:
            continue
        if base.scale is not None:
            try:
                bound = si(value, kind, name)
            except ValueError as e:
                raise DesignError(str(e)) from None
        elif is_number(value) and math.isfinite(value):
            bound = float(value)
        else:
            raise DesignError(f"{name} = {short(value)}: the hopper has no physical scale, so "
                              "the limit is a number in model units")
        if not bound > 0.0:
            raise DesignError(f"{name} limit {short(value)} must be > 0")
        out.append((name, bound, sense))
    if duty_factor is not None:
        if not (isinstance(duty_factor, (tuple, list)) and len(duty_factor) == 2
                and all(is_number(v) for v in duty_factor) and 0 <= duty_factor[0] < duty_factor[1] <= 1):
            raise DesignError(f"duty_factor = {short(duty_factor)} must be a pair 0 <= low < high <= 1")
        out += [("duty_factor", float(duty_factor[0]), 1), ("duty_factor", float(duty_factor[1]), -1)]
    return out


def _limit_values(pt: _Point, limits) -> list[float]:
    """Each limit as g ≥ 0, scaled by its bound."""
    if not limits:
        return []
    m = pt.gait.measures()
    out = []
    for name, bound, sense in limits:
        value = max(getattr(m, name)) if name == "peak_force" else getattr(m, name)
        out.append(sense * (value - bound) / max(abs(bound), 1e-12))
    return out


def _local(prob: _Problem, start: _Point, objective, margin, need_margin, limits, pieces_max,
           path, run, minimize):
    """One SLSQP run from ``start``; returns (point, objective, violation, message, start)."""
    space = prob.space
    n = len(space.free)
    state = {"last": start}
    t_cap = 1.0 - margin

    def at(s):
        s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
        pt = prob.point(s, seed=state["last"])
        if pt is not None:
            prob.derivatives(pt)
            state["last"] = pt
        return pt

    # a mirror-symmetric gait whose free parameters keep it sagittal: J is block-triangular
    # (δ1′ is odd in δ1, so ∂δ1′/∂(v, δ2) = 0; the pieces differ in the other coupling), its
    # eigenvalues are those of the out-of-plane (δ1) and in-plane blocks, and each block has
    # its own conditions (a tie between the blocks is then two constraints, each with its own
    # gradient, not a degenerate corner of one polynomial's conditions)
    d = start.gait.x.size
    i1 = d - 2
    rest = [i for i in range(d) if i != i1]
    prob.derivatives(start)
    assert start.dJ is not None  # set by derivatives
    split = start.gait.in_plane is not None and all(
        np.max(np.abs(J[i1, rest])) <= 1e-12 and np.max(np.abs(dJ[:, i1, rest])) <= 1e-9
        for J, dJ in zip(start.J, start.dJ))
    blocks = [[i1], rest] if split else [list(range(d))]

    def jury_all(pt, t):
        g, gs, gt = [], [], []
        keys = list(range(len(pt.keys)))
        keys += [max(keys, key=lambda k: max(abs(np.linalg.eigvals(pt.J[k]))))] * (pieces_max - len(keys))
        for k in keys:
            for b in blocks:
                v, vJ, vt = jury(pt.J[k][np.ix_(b, b)], t)
                g.append(v)
                gs.append(np.einsum("mab,nab->mn", vJ, pt.dJ[k][:, b][:, :, b]))
                gt.append(vt)
        return np.concatenate(g), np.vstack(gs), np.concatenate(gt)

    m_jury = pieces_max * sum({1: 2, 2: 3, 3: 6}[len(b)] for b in blocks)

    def measures_grad(pt):
        """Central differences of the limits (and the speed) of gaits re-solved at each side."""
        names = ["speed"] if objective == "speed" else []
        base = np.array(([_speed(pt)] if names else []) + _limit_values(pt, limits))
        grads = np.zeros((base.size, n))
        for i in range(n):
            vals = []
            for sign in (1, -1):
                s = pt.s.copy()
                s[i] = np.clip(s[i] + sign * 50 * STEP, 0.0, 1.0)
                q = prob.point(s, seed=pt)
                if q is None:
                    vals.append(None)
                    continue
                vals.append((s[i], np.array(([_speed(q)] if names else []) + _limit_values(q, limits))))
            got = [v for v in vals if v is not None]
            if len(got) == 2 and got[0][0] != got[1][0]:
                grads[:, i] = (got[0][1] - got[1][1]) / (got[0][0] - got[1][0])
            elif got and got[0][0] != pt.s[i]:
                grads[:, i] = (got[0][1] - base) / (got[0][0] - pt.s[i])
        return base, grads

    if objective == "spectral_radius":
        y0 = np.concatenate([start.s, [max(start.gait.spectral_radius * 1.0001, T_MIN)]])

        def fun(y):
            return y[-1]

        def fun_jac(y):
            g = np.zeros(n + 1)
            g[-1] = 1.0
            return g

        def cons(y):
            pt = at(y[:n])
            if pt is None:
                return -np.ones(m_jury + len(limits))
            g, _, _ = jury_all(pt, max(y[-1], T_MIN))
            return np.concatenate([g, _limit_values(pt, limits)])

        def cons_jac(y):
            pt = at(y[:n])
            if pt is None:
                return np.zeros((m_jury + len(limits), n + 1))
            g, gs, gt = jury_all(pt, max(y[-1], T_MIN))
            rows = np.hstack([gs, gt[:, None]])
            if limits:
                _, lg = measures_grad(pt)
                rows = np.vstack([rows, np.hstack([lg, np.zeros((len(limits), 1))])])
            return rows

        bounds = [(0.0, 1.0)] * n + [(T_MIN, t_cap if need_margin else None)]
    else:
        y0 = start.s.copy()
        ref = max(abs(_speed(start)), 1e-9)

        def fun(y):
            pt = at(y)
            return -_speed(pt) / ref if pt is not None else 0.0

        def fun_jac(y):
            pt = at(y)
            if pt is None:
                return np.zeros(n)
            _, grads = measures_grad(pt)
            return -grads[0] / ref

        def cons(y):
            pt = at(y)
            if pt is None:
                return -np.ones(m_jury + len(limits))
            g, _, _ = jury_all(pt, t_cap)
            return np.concatenate([g, _limit_values(pt, limits)])

        def cons_jac(y):
            pt = at(y)
            if pt is None:
                return np.zeros((m_jury + len(limits), n))
            _, gs, _ = jury_all(pt, t_cap)
            if limits:
                _, lg = measures_grad(pt)
                return np.vstack([gs, lg[1:]])
            return gs

        bounds = [(0.0, 1.0)] * n

    count = [0]

    def record(y):
        pt = at(y[:n])
        count[0] += 1
        row = {"start": run, "iteration": count[0], **dict(zip((f.name for f in space.free),
                                                              space.user(np.clip(y[:n], 0, 1)).tolist()))}
        row["spectral_radius"] = pt.gait.spectral_radius if pt is not None else float("nan")
        row["objective"] = (pt.gait.spectral_radius if objective == "spectral_radius"
                            else _speed(pt)) if pt is not None else float("nan")
        c = cons(y)
        row["violation"] = float(max(0.0, -np.min(c))) if c.size else 0.0
        path.append(row)

    record(y0)
    res = minimize(fun, y0, jac=fun_jac, bounds=bounds, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                   callback=record, options={"maxiter": 100, "ftol": 1e-12})
    pt = at(res.x[:n])
    if pt is None:
        pt = state["last"]
    c = cons(np.concatenate([pt.s, [pt.gait.spectral_radius]]) if objective == "spectral_radius"
             else pt.s)
    violation = float(max(0.0, -np.min(c))) if c.size else 0.0
    if need_margin:  # the margin is the epigraph's bound: ρ itself must keep it
        violation = max(violation, (pt.gait.spectral_radius - t_cap) / t_cap)
    key = pt.gait.spectral_radius if objective == "spectral_radius" else -_speed(pt)
    return pt, key, violation, str(res.message), start


def _leading(pt: _Point):
    """The eigenvalues of largest modulus over every piece, as (piece, eigenvalue, right
    eigenvector) of each distinct one: the same value in two pieces (a block the pieces
    share) counts once, and of a conjugate pair the one with Im ≥ 0."""
    rows = []
    for k, J in enumerate(pt.J):
        lam, V = np.linalg.eig(J)
        rows += [(abs(z), k, z, V[:, i]) for i, z in enumerate(lam)]
    top = max(r[0] for r in rows)
    tol = 1e-9 * max(1.0, top)
    out: list[tuple] = []
    for r in sorted(rows, key=lambda r: (r[1], -r[2].imag)):
        if top - r[0] > 1e-6 * max(1.0, top):
            continue
        # the same value in another piece is the block they share; a conjugate is the pair
        if any((o[0] != r[1] and abs(r[2] - o[1]) <= tol)
               or (abs(r[2].imag) > tol and abs(np.conj(r[2]) - o[1]) <= tol) for o in out):
            continue
        out.append((r[1], r[2], r[3]))
    return out, top


def rho_gradient(pt: _Point, space: _Space) -> np.ndarray:
    """dρ/ds where ρ is the modulus of one simple eigenvalue (NaN where distinct eigenvalues,
    of one piece or of two, share the largest modulus: a tie, where ρ has a kink):
    dλ = wᴴ dJ v / (wᴴ v), d|λ| = Re(λ̄ dλ)/|λ|."""
    leading, _ = _leading(pt)
    if len(leading) != 1:
        return np.full(len(space.free), np.nan)
    k, z, v = leading[0]
    wl, W = np.linalg.eig(pt.J[k].T)
    w = W[:, np.argmin(np.abs(wl - z))].conj()  # left eigenvector: wᴴ J = λ wᴴ
    assert pt.dJ is not None  # both callers run derivatives(pt) first
    dl = np.array([(w @ pt.dJ[k][j] @ v) / (w @ v) for j in range(len(space.free))])
    return np.real(np.conj(z) * dl) / abs(z)


def _sensitivity(pt: _Point, space: _Space) -> dict:
    """dρ/dp per unit of each free parameter at the optimum."""
    grad = rho_gradient(pt, space)
    return {f.name: float(g / f.span) for f, g in zip(space.free, grad)}


def _active(pt: _Point, space: _Space, limits, margin, objective) -> list[str]:
    out = []
    for f, s in zip(space.free, pt.s):
        unit = "" if f.unit == "1" else f" {f.unit}"
        if s <= 1e-6:
            out.append(f"{f.name} = low ({f.low:g}{unit})")
        elif s >= 1 - 1e-6:
            out.append(f"{f.name} = high ({f.high:g}{unit})")
    rho = pt.gait.spectral_radius
    if margin is not None and abs(rho - (1.0 - margin)) <= 1e-6:
        out.append(f"spectral radius = 1 - margin ({1 - margin:g})")
    for (name, bound, sense), g in zip(limits, _limit_values(pt, limits)):
        if abs(g) <= 1e-5:
            out.append(f"{name} = {bound:g}")
    leading, top = _leading(pt)
    if len(leading) > 1:
        kinds = "pieces" if len({k for k, _, _ in leading}) > 1 else "eigenvalues"
        out.append(f"tie of {kinds} at rho = {top:.6g}: "
                   + ", ".join(f"{complex(z):.6g}" for _, z, _ in leading))
    return out


@dataclass(frozen=True, repr=False)
class Sensitivity(Result):
    """How a gait moves with its design parameters (``sensitivity``).

    Attributes
    ----------
    gait : Gait
        The gait at the design.
    names : tuple of str
        The parameters, in the order of the columns.
    dx : ndarray of shape (d, n)
        dx*/dp: the fixed point's derivative, (I − J)⁻¹ ∂P/∂p on the gait's piece.
    drho : ndarray of shape (n,)
        dρ/dp, NaN where distinct eigenvalues share the largest modulus (ρ has a kink).
    dJ : tuple of ndarray
        Each piece's total derivative dJ/dp along the fixed point, shape (n, d, d).
    units : dict
        Each parameter's unit.
    """

    HEADLINE = ("names", "drho")

    gait: Gait
    names: tuple[str, ...]
    dx: np.ndarray
    drho: np.ndarray
    dJ: tuple
    units: dict


def sensitivity(hopper, at: dict, *, branch: str = "lower", rtol: float = 1e-12,
                atol: float = 1e-12) -> Sensitivity:
    """The derivatives of a gait, its Jacobians and its spectral radius with respect to the
    design parameters ``at`` (names and values, as ``design``'s free parameters), there.

    Raises
    ------
    DesignError
        For a name the hopper does not have, or a value without its unit where one is needed.
    GaitNotFound
        If the hopper has no gait on ``branch`` there.
    """
    fam = hopper if isinstance(hopper, Family) else family(hopper)
    base = fam.model()
    if not isinstance(at, dict) or not at:
        raise DesignError("at must be a dict of at least one name: value")
    free: list[Free] | tuple[Free, ...]
    free = []
    for name, value in at.items():
        f = parse_free(fam, base, {name: (value, value)}, empty=True)[0]
        half = 0.05 * max(1.0, abs(f.low))  # the difference step is STEP of the span
        free.append(Free(f.name, f.low - half, f.low + half, f.unit, f.physical))
    free = tuple(free)
    space = _Space(fam, base, free)
    prob = _Problem(space, branch, rtol, atol)
    pt = prob.point(np.full(len(free), 0.5), scratch=True)
    if pt is None:
        raise GaitNotFound(f"no {branch} gait of {fam.name} at "
                           + ", ".join(f"{f.name} = {0.5 * (f.low + f.high):g} {f.unit}" for f in free))
    prob.derivatives(pt)
    assert pt.dJ is not None  # set by derivatives
    span = space.span
    return Sensitivity(gait=pt.gait, names=tuple(f.name for f in free), dx=pt.dx / span,
                       drho=rho_gradient(pt, space) / span,
                       dJ=tuple(d / span[:, None, None] for d in pt.dJ),
                       units={f.name: f.unit for f in free})


@dataclass(frozen=True, repr=False)
class Landscape(Result):
    """ρ of the design's gait over two of its free parameters (the others at the optimum).

    Attributes
    ----------
    names : tuple of str
        The two parameters (x, then y).
    x, y : ndarray
        Their values, in their units (``units``).
    rho : ndarray of shape (len(y), len(x))
        The spectral radius, NaN where the branch has no gait.
    units : tuple of str
    """

    HEADLINE = ("names",)

    names: tuple[str, str]
    x: np.ndarray
    y: np.ndarray
    rho: np.ndarray
    units: tuple[str, str]


def landscape(result: Design, x: str | None = None, y: str | None = None, n: int = 41,
              hopper=None) -> Landscape:
    """ρ over the box of two free parameters of ``result`` (default its first two), on an
    n × n grid: each row's first gait found from scratch on the design's branch, the rest by
    Newton from their neighbour (from scratch again where that fails), every one checked to
    lie on the branch's side of the fold.

    ``hopper`` is the design's hopper (default: the optimum's model, whose family has the
    same parameters for a Model or a model file)."""
    free = result.free
    names = [f.name for f in free]
    x = x or names[0]
    y = y or (names[1] if len(names) > 1 else None)
    if y is None or x not in names or y not in names or x == y:
        raise DesignError(f"landscape needs two distinct free parameters of the design "
                          f"({', '.join(names)})")
    if not (isinstance(n, int) and 3 <= n <= 401):
        raise DesignError(f"n = {short(n)} must be a whole number from 3 to 401")
    fam = family(hopper if hopper is not None else result.model)
    base = fam.model()
    space = _Space(fam, base, free)
    prob = _Problem(space, result.branch, 1e-11, 1e-11)
    prob.side = fold_side(result.gait)
    ix, iy = names.index(x), names.index(y)
    s_opt = (np.array([result.values[f.name] for f in free]) - space.lo) / space.span
    grid = np.linspace(0.0, 1.0, n)
    rho = np.full((n, n), np.nan)
    for r, sy in enumerate(grid):
        prev = None
        for c, sx in enumerate(grid):
            s = s_opt.copy()
            s[ix], s[iy] = sx, sy
            pt = prob.point(s, seed=prev) if prev is not None else None
            if pt is None:
                pt = prob.point(s, scratch=True)
            if pt is not None:
                rho[r, c] = pt.gait.spectral_radius
            prev = pt
    f_x, f_y = free[ix], free[iy]
    return Landscape((x, y), f_x.low + grid * f_x.span, f_y.low + grid * f_y.span, rho,
                     (f_x.unit, f_y.unit))
