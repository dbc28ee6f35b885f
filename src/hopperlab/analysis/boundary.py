"""Boundaries in two parameters: curves of folds, flips, +1 and torus points.

A special point of one kind on one smooth piece, located on a branch in P1 by
``analysis.follow``, lies on a curve in (P1, P2). The curve is the solution set of the
augmented system

    G(x, s1, s2) = {P(x; p) − x = 0 (the branch's free coordinates), ψ(x; p) = 0},

ψ the piece's test function of that kind (``eigen.test_functions``: det(B ∓ I), a ∓ 1 on the
out-of-plane eigenvalue, det(B ⊙ B − I)), with s = (p − lo) / span the scaled parameters. It
is traced by the branches' own pseudo-arclength continuation (``analysis.continuation.trace``): the
unknowns (x, s1) play a branch's state and s2 its parameter, so the curve's ends land exactly
on P2's bounds. ∂F/∂x is the piece's exact Jacobian; ∂F/∂p and ψ's gradient are central
differences of exact Jacobians (a Newton on them converges to G = 0 itself, to rounding).

Along the curve the piece's other test functions are watched; a sign change is located on
the curve and named by the eigenvalues there (codimension two):

- ``fold-flip``: eigenvalues +1 and −1;
- ``1:1 resonance`` / ``1:2 resonance``: a double +1 / −1 in one block (where a torus curve
  meets a fold / flip curve);
- ``double +1``, ``double flip``, ``fold-torus``, ``flip-torus``: two crossings in different
  blocks (in-plane and out-of-plane) at once;
- ``cusp``: the curve's tangent has no parameter component (its projection on (P1, P2) turns
  back); ``turn``: P2 alone turns back (an extremum of P2 along the curve).

Where the curve cannot be continued (the gait ceases to exist, a stride fails, the piece ends)
its last point is an ``edge`` row with the reason; where its points run out or it leaves the
range asked for, a ``stop`` row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, cast

import numpy as np

from ..kernels.newton import newton
from ..kernels.status import StrideFailure
from ..maps import eigen
from ..maps.gait import PieceStability
from ..maps.stride import DEFAULT_ATOL, DEFAULT_RTOL, StrideMap
from ..model.model import Model
from ..util.progress import Progress
from ..util.results import Result, to_json
from .continuation import CORRECTOR_TOL, ROW_RESIDUAL, correct_at, difference, root_on_chord, trace
from .follow import follow

KINDS = ("fold", "flip", "+1", "torus")
ALIASES = {"plus1": "+1"}  # the same kind spelt without a sign, accepted where a kind is given


def word(kind: str) -> str:
    """A kind as one word, for a file name or a CF flag meaning: ``+1`` is ``plus1``."""
    return "plus1" if kind == "+1" else kind
_TEST = {"fold": "+1", "+1": "+1", "flip": "flip", "torus": "torus"}
FD_STEP = 1e-6  # central-difference step in x (rad, speed) and in each scaled parameter
CUSP_TANGENT = 1e-4  # at a turn of P2, |ds1/ds| below this (unit tangent): a cusp
TURN_RESOLUTION = 1e-7  # a turn of P2 by less than this share of [A, B] is not resolved


@dataclass(frozen=True)
class Curve:
    """The augmented system G(x, s1; s2) as a continuation problem in s2 (see the module's
    docstring): ``trace`` sees its unknowns (x_free, s1) as a branch's state."""

    build: Callable[[float, float], Model]
    names: tuple[str, str]
    x_fixed: np.ndarray
    free_x: tuple[int, ...]
    key: tuple[int, int]  # the piece (leg, side)
    test: str  # its test function, e.g. "+1 in-plane"
    lo: tuple[float, float]
    span: tuple[float, float]
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    # (p1, p2, x) ↦ {(leg, side): Jacobian} of a hopper rebuilt around the traced one's gait x
    # at each point (the roach, paper §III-C), at its own gait; None: the traced hopper's own
    retrace: Callable | None = None
    _maps: dict = field(default_factory=dict, compare=False, repr=False)
    noun = "curve"

    @property
    def free(self) -> tuple[int, ...]:
        return tuple(range(len(self.free_x) + 1))

    def p_of(self, s) -> float:
        return self.lo[1] + float(s) * self.span[1]

    def params(self, u) -> tuple[float, float]:
        return self.lo[0] + float(u[-2]) * self.span[0], self.p_of(u[-1])

    def where(self, u) -> str:
        p1, p2 = self.params(u)
        return f"{self.names[0]} = {p1:.8g}, {self.names[1]} = {p2:.8g}"

    def embed(self, xc) -> np.ndarray:
        x = self.x_fixed.copy()
        x[list(self.free_x)] = xc[:-1]
        return x

    def stride_map(self, s1: float, s2: float) -> StrideMap:
        key = (float(s1), float(s2))
        if key not in self._maps:
            if len(self._maps) >= 64:
                self._maps.clear()
            p1, p2 = self.lo[0] + key[0] * self.span[0], self.p_of(key[1])
            self._maps[key] = StrideMap(self.build(p1, p2), rtol=self.rtol, atol=self.atol)
        return self._maps[key]

    def evaluate(self, u):
        """(x, the stride with every piece's Jacobian) at u."""
        x = self.embed(u[:-1])
        return x, self.stride_map(u[-2], u[-1]).evaluate(x, jacobian=True)

    def pieces(self, u):
        """(x, stride, {(leg, side): Jacobian}) at u: the pieces whose test functions are
        watched (a retracing hopper's, at its own gait, when ``retrace`` is set)."""
        x, st = self.evaluate(u)
        if self.retrace is not None:
            return x, st, self.retrace(*self.params(u), x)
        return x, st, {(q.leg, q.side): q.jacobian for q in st.pieces}

    def _followed(self, u):
        x, st, pieces = self.pieces(u)
        if self.key not in pieces:
            raise ValueError(f"there is no piece {self.key} at {self.where(u)}: that piece ends")
        return x, st, pieces[self.key]

    def _psi(self, J) -> dict[str, float]:
        return {k: float(v) for k, v in eigen.test_functions(
            J, J.shape[0] - 2, not self.test.endswith("mixed")).items()}

    def tests(self, u) -> dict[str, float]:
        """Every test function of the followed piece at u."""
        return self._psi(self._followed(u)[2])

    def _g(self, u):
        """(G, ∂F/∂x, stride) at u: ∂F/∂x is the followed piece's Jacobian (a retracing
        hopper's fixed points are those of the traced one: its stride's piece)."""
        x, st, J = self._followed(u)
        idx = list(self.free_x)
        G = np.append((st.x_next - x)[idx], self._psi(J)[self.test])
        return G, (J if self.retrace is None else st.jacobian), st

    def residual(self, u, *, jacobian=True):
        """(G, ∂G/∂(x, s1), ∂G/∂s2, stride) at u = (x_free, s1, s2)."""
        u = np.asarray(u, dtype=float)
        G, J, st = self._g(u)
        if not jacobian:
            return G, None, None, st
        n = len(self.free_x)
        D = np.empty((n + 1, n + 2))
        for j in range(n + 2):
            D[:, j] = self._difference(u, j, G)
        idx = list(self.free_x)
        D[:n, :n] = J[np.ix_(idx, idx)] - np.eye(n)  # exact
        return G, D[:, :-1], D[:, -1], st

    def _difference(self, u, j, here):
        """∂G/∂u_j by a central difference; one-sided where one side fails (a piece that
        ends, a stride that fails), with smaller steps if need be."""
        h = FD_STEP * (max(1.0, abs(u[j])) if j < len(self.free_x) else 1.0)

        def at(shift):
            v = u.copy()
            v[j] += shift
            try:
                return self._g(v)[0]
            except (StrideFailure, ValueError):
                return None

        return difference(at, here, h, f"no stride near {self.where(u)} to take the curve's "
                          "derivatives from")

    def tangent(self, u, reference) -> np.ndarray:
        """The unit tangent of the curve at u, oriented along ``reference``."""
        _, Dx, Ds, _ = self.residual(u)
        A = np.vstack([np.hstack([Dx, Ds[:, None]]), reference])
        t = np.linalg.solve(A, np.eye(u.size)[-1])
        return t / np.linalg.norm(t)


@dataclass(frozen=True, repr=False)
class CurvePoint(Result):
    """A codimension-two point on a boundary curve, or where the curve ends (``edge``).

    Attributes
    ----------
    kind : str
        ``"fold-flip"``, ``"1:1 resonance"``, ``"1:2 resonance"``, ``"double +1"``,
        ``"double flip"``, ``"fold-torus"``, ``"flip-torus"``, ``"double torus"``,
        ``"cusp"``, ``"turn"``, or ``"edge"`` / ``"stop"`` where the curve ends.
    p : tuple of float
        (along, across) there, in the parameters' units.
    x : ndarray of shape (d,)
        The gait there, (δ1, δ2) or (v, δ1, δ2): v in v0, angles in rad.
    eigenvalues : ndarray of shape (m,)
        The followed piece's eigenvalues (complex; NaN where the piece is absent).
    after_row : int
        Located between rows ``after_row`` and ``after_row + 1`` of the curve.
    residual : float
        max |P(x) − x| over every coordinate.
    note : str
        The test function that vanishes there, or why the curve ends.
    """

    HEADLINE = ('kind', 'p', 'x')

    kind: str
    p: tuple[float, float]
    x: np.ndarray
    eigenvalues: np.ndarray  # of the followed piece
    after_row: int
    residual: float
    note: str = ""


@dataclass(frozen=True, repr=False)
class Boundary(Result):
    """A curve of special points in (``along``, ``across``), one row per point in arclength
    order.

    Shapes: n rows, d state coordinates, m = d eigenvalues of the followed piece.

    Attributes
    ----------
    model : Model
        The hopper at the curve's first row.
    kind : str
        ``"fold"``, ``"flip"``, ``"+1"`` (or ``"plus1"``) or ``"torus"``.
    block : str
        ``"in-plane"``, ``"out-of-plane"`` or ``"mixed"``.
    piece : tuple of int
        The followed piece (leg, side).
    along : str
        The first parameter (the one the first point is located in).
    across : str
        The second parameter (the one the curve is followed in).
    p : ndarray of shape (n, 2)
        (along, across) at each row, in the parameters' units (``Family.describe``).
    x : ndarray of shape (n, d)
        Fixed points (a retracing hopper's: the traced gaits), v in v0, angles in rad.
    test : ndarray of shape (n,)
        The test function ψ at each row (zero on the curve, to rounding).
    residual : ndarray of shape (n,)
        max |P(x) − x| over every coordinate.
    eigenvalues : complex ndarray of shape (n, m)
        The followed piece's eigenvalues, by modulus.
    special : tuple of CurvePoint
        Codimension-two points, edges and stops, in row order.
    stops : tuple of str
        Why each end of the curve is where it is (``"range"``: on a bound of ``interval``).
    half : ndarray of shape (n,) or None
        ``"lower"`` / ``"upper"``: the side of the fold (conventions: branches).
    """

    HEADLINE = ('model', 'kind', 'block', 'along', 'across', 'p', 'stops')

    model: Model  # the hopper at the first row
    kind: str  # fold, flip, +1 or torus
    block: str  # in-plane, out-of-plane or mixed
    piece: tuple[int, int]
    along: str
    across: str
    p: np.ndarray  # (n, 2): (along, across)
    x: np.ndarray  # (n, d) fixed points (a retracing hopper's: the traced gaits)
    test: np.ndarray  # (n,) the test function ψ
    residual: np.ndarray  # (n,) max |P(x) − x| over every coordinate
    eigenvalues: np.ndarray  # (n, m) complex, the followed piece's, by modulus
    special: tuple[CurvePoint, ...] = ()
    stops: tuple[str, ...] = ()
    half: np.ndarray | None = None  # (n,) "lower" / "upper": the side of the fold (conventions: branches)

    def __len__(self):
        return self.p.shape[0]


def _pair(values, label: str) -> tuple[float, float]:
    """(lo, hi), two finite numbers with lo < hi, or a ValueError naming ``label``."""
    try:
        lo, hi = (float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"boundary {label} = {values!r} must be two numbers (lo, hi)") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"boundary {label} = {values!r} must be finite with lo < hi")
    return lo, hi


def _search_range(fam, name: str, value: float) -> tuple[float, float]:
    """Where to look for the first special point: from value/4 to 4·value (value ∓ 1 about
    zero), narrowed until both ends are valid hoppers."""
    def ok(v):
        try:
            fam.check(name, v)
            return True
        except ValueError:
            return False

    if value > 0:
        lows = [value / f for f in (4, 2, 1.5, 1.2, 1.1, 1.02)]
        highs = [value * f for f in (4, 2, 1.5, 1.2, 1.1, 1.02)]
    else:
        lows = [value - d for d in (1.0, 0.5, 0.2, 0.1, 0.02)]
        highs = [value + d for d in (1.0, 0.5, 0.2, 0.1, 0.02)]
    lo = next((v for v in lows if ok(v)), value)
    hi = next((v for v in highs if ok(v)), value)
    return lo, hi


def _classify(kind: str, test: str, tf: str, lam: np.ndarray) -> str:
    """The name of the codimension-two point where ``tf`` vanishes on a ``kind`` curve."""
    own_block, other_block = test.split(" ", 1)[1], tf.split(" ", 1)[1]
    other = tf.split(" ", 1)[0]
    mine = "+1" if kind in ("fold", "+1") else kind
    if own_block == other_block and "torus" in (mine, other):
        crossing = other if mine == "torus" else mine
        return "1:1 resonance" if crossing == "+1" else "1:2 resonance"
    pair = cast("tuple[str, str]", tuple(sorted((mine, other))))  # two sorted: two
    return {("+1", "+1"): "double +1", ("flip", "flip"): "double flip",
            ("+1", "flip"): "fold-flip", ("+1", "torus"): "fold-torus",
            ("flip", "torus"): "flip-torus", ("torus", "torus"): "double torus"}[pair]


def _pieces_at(curve: Curve):
    def stability(u):
        x, _, pieces = curve.pieces(u)
        keys = list(pieces)
        i_delta1 = pieces[keys[0]].shape[0] - 2 if keys else 0
        return x, dict(zip(keys, PieceStability.of_many(
            [(*key, pieces[key]) for key in keys], i_delta1)))
    return stability


def boundary(model, kind: str, along: str, across: str, interval, *, branch: str = "lower",
             piece: int | None = None, search=None, fixed: dict | None = None, at=(),
             within=None, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
             max_points: int = 300,
             progress: Progress | None = None) -> Boundary:
    """The curve of ``kind`` points (fold, flip, +1, torus) in (``along``, ``across``).

    The first point is the ``kind`` point on the ``branch`` gait's branch in ``along``
    (searched over ``search`` = (lo, hi), default value/4 to 4·value, nearest the model's
    value) at the model's value of ``across``; with ``piece`` = j, the one on the branch's
    j-th piece (``Branch.keys``). The curve is then followed both ways while ``across`` stays
    in ``interval`` = (A, B): its ends lie exactly on A and B, unless the curve ends first
    (``Boundary.stops`` says why). ``at``: values of ``across`` at which to add points
    located exactly there; ``within`` = (lo, hi): also stop where ``along`` leaves it.
    ``+1`` is the out-of-plane +1 (symmetry breaking) of a
    mirror-symmetric hopper, ``flip`` any −1, ``torus`` a complex pair on the unit circle.

    Parameters
    ----------
    model : str or Model or Family
        A preset's name, a model file (``*.toml``), a Model or a Family.
    kind : str
        ``"fold"``, ``"flip"``, ``"+1"`` (or ``"plus1"``) or ``"torus"``.
    along : str
        The parameter the first point is located in.
    across : str
        The parameter the curve is followed in.
    interval : tuple of float
        (A, B), A < B: the range of ``across``, which must contain the model's value.
    branch : str
        ``"lower"`` or ``"upper"``: the branch the first point lies on.
    piece : int, optional
        Index of the branch's piece (``Branch.keys``) whose point to follow.
    search : tuple of float, optional
        (lo, hi): the range of ``along`` for the first point.
    fixed : dict, optional
        Values of other parameters (and flags) held on the curve.
    at : float or sequence of float
        Values of ``across`` in ``interval`` at which to add points located exactly there.
    within : tuple of float, optional
        (lo, hi): also stop where ``along`` leaves this range.
    rtol : float
        Relative tolerance of the stance integrator; default 1e-12.
    atol : float
        Absolute tolerance of the stance integrator; default 1e-12.
    max_points : int
        Most rows (≥ 4), shared between the two directions.
    progress : callable, optional
        Called with a line of text as the search and continuation advance.

    Returns
    -------
    Boundary
        The curve's rows and its codimension-two points.

    Raises
    ------
    ValueError
        If ``kind``, a parameter name, a range or an option is invalid, there is no such
        point on the branch, or a ``+1`` is asked of a hopper without mirror symmetry.
    GaitNotFound
        If there is no gait on ``branch`` to start from.

    Examples
    --------
    >>> import hopperlab as hl
    >>> bd = hl.boundary("slip3d", "fold", "k", "beta2", (1.2, 1.3))
    >>> bd.p[[0, -1]].round(4)  # (k, β2) at the curve's two ends
    array([[ 8.9574,  1.2   ],
           [18.6228,  1.3   ]])
    >>> bd.block, bd.stops
    ('in-plane', ('range', 'range'))
    """
    from ..hoppers.family import family

    kind = ALIASES.get(kind, kind)
    if kind not in KINDS:
        raise ValueError(f"boundary kind = {kind!r} must be one of {', '.join(KINDS)} (or "
                         "plus1 for +1)")
    fixed = dict(fixed or {})
    fam = family(model, **fixed)
    for name, label in ((along, "along"), (across, "across")):
        if not isinstance(name, str) or name not in fam.parameters:
            raise ValueError(f"boundary {label} = {name!r}: {fam.name} has no such parameter; "
                             f"its parameters are {', '.join(fam.parameters)}")
    if along == across:
        raise ValueError(f"boundary: along and across are both {along!r}: give two parameters")
    a, b = _pair(interval, "interval")
    for end in (a, b):
        fam.check(across, end)
    v1, v2 = float(fam.defaults[along]), float(fam.defaults[across])
    if not a <= v2 <= b:
        raise ValueError(f"boundary: the model's {across} = {v2:g} lies outside the interval "
                         f"[{a:g}, {b:g}]: the curve starts there")
    lo1, hi1 = _search_range(fam, along, v1) if search is None else _pair(search, "search")
    if search is not None:
        for end in (lo1, hi1):
            fam.check(along, end)
    if within is not None:
        within = _pair(within, "within")
    at = (at,) if isinstance(at, (int, float)) else at
    try:
        at = tuple(float(v) for v in at)
    except (TypeError, ValueError):
        raise ValueError(f"boundary at = {at!r} must be a value or values of {across}") from None
    for v in at:
        if not a <= v <= b:
            raise ValueError(f"boundary at = {v:g} lies outside the interval [{a:g}, {b:g}]")
    if piece is not None and (isinstance(piece, bool) or not isinstance(piece, (int, np.integer))):
        raise ValueError(f"boundary piece = {piece!r} must be a piece's index (an integer)")
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 4:
        raise ValueError(f"boundary max_points = {max_points!r} must be an integer ≥ 4")

    if progress:
        progress(f"the {branch} branch of {fam.name} in {along} from {lo1:g} to {hi1:g}")
    br = follow(fam, along, lo1, hi1, branch=branch, start=min(max(v1, lo1), hi1), rtol=rtol,
                atol=atol, progress=progress)
    found = [sp for sp in br.special if sp.kind == kind
             and (kind != "+1" or sp.block == "out-of-plane" or sp.block == "mixed")]
    if kind == "+1" and not fam.retraces and \
            not _two(fam, along, across)(v1, v2).mirror_symmetric:
        raise ValueError(f"boundary: {fam.name} has no mirror symmetry, so no out-of-plane "
                         "eigenvalue: a +1 of its stride map is a fold (--kind fold)")
    if piece is not None:
        if not 0 <= piece < len(br.keys):
            raise ValueError(f"boundary piece = {piece!r}: the branch has pieces 0 to "
                             f"{len(br.keys) - 1}")
        found = [sp for sp in found if br.keys[piece] in sp.pieces or not sp.pieces]
    if not found:
        listed = ", ".join(f"{sp.kind} ({sp.block}) at {sp.p:.6g}" for sp in br.special) or "none"
        raise ValueError(f"boundary: no {kind} on the {branch} branch of {fam.name} in {along} "
                         f"from {lo1:g} to {hi1:g} at {across} = {v2:g} (its special points: "
                         f"{listed})")
    sp = min(found, key=lambda s: abs(s.p - v1))
    key = br.keys[piece] if piece is not None else None
    return boundary_through(fam, br, sp, across, (a, b), span=(lo1, hi1), piece=key, at=at,
                            within=within, rtol=rtol, atol=atol, max_points=max_points,
                            progress=progress)


def boundary_through(fam, br, sp, across: str, interval, *, span, piece=None, at=(),
                     within=None, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
                     max_points: int = 300, progress=None) -> Boundary:
    """The curve through the special point ``sp`` of the branch ``br`` (of the family
    ``fam``, in ``br.param``), followed in ``across`` over ``interval``; ``span`` = (lo, hi)
    scales the branch's parameter; ``within``: stop where it leaves (lo, hi) of it."""
    along = br.param
    a, b = interval
    lo1, hi1 = span
    v2 = float(fam.defaults[across])
    kind = sp.kind
    build = _two(fam, along, across)
    symmetric = _symmetric(fam, along, across, (a, b), (lo1, hi1))
    if kind == "+1" and not symmetric and not fam.retraces:
        raise ValueError(f"boundary: {across} or {along} breaks {fam.name}'s mirror symmetry, "
                         "so an out-of-plane +1 (a symmetry-breaking bifurcation) has no curve "
                         "across it; follow a fold, flip or torus")
    if within is not None and not within[0] <= sp.p <= within[1]:
        raise ValueError(f"boundary within = {within!r} must contain the curve's first point, "
                         f"{along} = {sp.p:.10g}")
    span = (hi1 - lo1, b - a)
    retrace = None
    if fam.retraces:  # the curve of the traced hopper's gaits; ψ from the one built on them
        from ..maps.gait import find_gait

        x0 = find_gait(build(sp.p, v2), delta2=float(sp.x[-1]), rtol=rtol, atol=atol).x
        free = ((x0.size - 1,) if x0.size == 2 else (0, x0.size - 1)) if symmetric else \
            tuple(range(x0.size))

    if fam.retraces and kind != "fold":  # (a fold is the traced branch's own)
        def retrace(p1, p2, x):
            g = fam.retraced_gait(x, rtol=rtol, atol=atol, **{along: p1, across: p2})
            return {(q.leg, q.side): q.jacobian for q in g.stability}
    elif not fam.retraces:
        x0 = np.asarray(sp.x, dtype=float)
        free = _free_of(br, sp) if symmetric else tuple(range(x0.size))
    if piece is not None:
        key = piece
    elif sp.pieces:
        key = sp.pieces[0]
    else:  # a fold of the branch itself: the piece the stride takes there
        st = StrideMap(build(sp.p, v2), rtol=rtol, atol=atol).evaluate(x0, jacobian=True)
        key = next(((q.leg, q.side) for q in st.pieces if q.leg == st.leg),
                   (st.pieces[0].leg, st.pieces[0].side))
    block = sp.block if symmetric or fam.retraces else "mixed"  # off the plane: no blocks
    test = f"{_TEST[kind]} {block}"
    curve = Curve(build, (along, across), x0.copy(), free, key, test, (lo1, a), span, rtol, atol,
                  retrace)
    u0 = np.concatenate([x0[list(free)], [(sp.p - lo1) / span[0], (v2 - a) / span[1]]])
    ok, u0 = correct_at(curve, u0, u0[-1])
    if not ok:
        raise ValueError(f"boundary: the {kind} at {along} = {sp.p:.8g} does not solve the "
                         "augmented system (a degenerate crossing)")
    if progress:
        progress(f"{kind} at {curve.where(u0)}: following it in {across} over [{a:g}, {b:g}]")
    stability = _pieces_at(curve)
    s0 = u0[-1]
    budget = max_points if s0 in (0.0, 1.0) else max_points // 2
    stop = None
    if within is not None:
        w_lo, w_hi = ((w - lo1) / (hi1 - lo1) for w in within)

        def stop(u):
            if not w_lo <= u[-2] <= w_hi:
                return (f"the curve leaves {along} in [{within[0]:g}, {within[1]:g}] at "
                        f"{curve.where(u)}")
            return ""
    kwargs = dict(stability=stability, max_points=budget, progress=progress, h0=0.01, h_max=0.02,
                  stop=stop)
    def one_way(direction):
        pts, rws, why = trace(curve, s0, u0[:-1], direction=direction, **kwargs)
        if within is not None and why.startswith("the curve leaves") and len(pts) >= 2:
            # the last point is past a bound of ``within``: put it on the bound
            bound = w_hi if pts[-1][-2] > w_hi else w_lo
            a_, b_ = pts[-2], pts[-1]
            w = (bound - a_[-2]) / (b_[-2] - a_[-2])
            ok, u = _correct_along(curve, (1 - w) * a_ + w * b_, bound)
            if ok:
                pts, rws = pts[:-1] + [u], rws[:-1] + [stability(u)]
                why = (f"the curve leaves {along} in [{within[0]:g}, {within[1]:g}] at "
                       f"{curve.where(u)}")
        return pts, rws, why

    points, rows, why = one_way(1 if s0 < 1.0 else -1)
    stops: tuple[str, ...] = (why,)
    if 0.0 < s0 < 1.0:
        back, back_rows, why_back = one_way(-1)
        points, rows, stops = back[:0:-1] + points, back_rows[:0:-1] + rows, (why_back, why)
    points, rows = _add_at(curve, points, rows, stability, [(v - a) / span[1] for v in at])
    return _analyse(fam, kind, block, curve, points, rows, stops, progress)


def _symmetric(fam, along, across, interval, span) -> bool:
    """Whether the traced hopper stays mirror symmetric over the box span × interval (its
    corners and centre): else the curve is followed in every coordinate, on mixed blocks."""
    build = _two(fam, along, across)
    for p1 in (span[0], 0.5 * (span[0] + span[1]), span[1]):
        for p2 in (interval[0], 0.5 * (interval[0] + interval[1]), interval[1]):
            try:
                if not build(p1, p2).mirror_symmetric:
                    return False
            except ValueError:
                continue
    return True


def _correct_along(curve: Curve, u, s1: float):
    """(converged, u) with the along-parameter held at s1 and (x, s2) corrected onto the
    curve: where a curve meets a bound of ``within``."""
    n = len(curve.free_x)

    def fun(v):
        u = np.concatenate([v[:n], [s1], v[n:]])

        def jacobian():  # only where Newton steps from u
            _, Dx, Ds, _ = curve.residual(u)
            return np.hstack([Dx[:, :n], Ds[:, None]])
        return curve.residual(u, jacobian=False)[0], jacobian

    r = newton(fun, np.concatenate([u[:n], u[n + 1:]]), tol=CORRECTOR_TOL, max_iter=12,
               accept=ROW_RESIDUAL)
    return r.converged, np.concatenate([r.x[:n], [s1], r.x[n:]])


def _free_of(br, sp) -> tuple[int, ...]:
    """The branch's free coordinates: the sagittal ones where it stayed on the plane."""
    d = br.x.shape[1]
    sagittal = np.all(br.x[:, -2] == 0.0) and sp.x[-2] == 0.0
    if sagittal:
        return (d - 1,) if d == 2 else (0, d - 1)
    return tuple(range(d))


def _two(fam, along, across):
    from .continuation import builder

    return builder(fam, (along, across), {})


def _add_at(curve, points, rows, stability, values):
    """Points located exactly at the scaled across values ``values``, between the rows that
    bracket them, inserted in order."""
    for s in values:
        for i in range(len(points) - 1):
            a, b = points[i][-1], points[i + 1][-1]
            if (a - s) * (b - s) > 0 or a == b:
                continue
            if s in (a, b):
                break
            w = (s - a) / (b - a)
            ok, u = correct_at(curve, (1 - w) * points[i] + w * points[i + 1], s)
            if ok:
                points = points[:i + 1] + [u] + points[i + 1:]
                rows = rows[:i + 1] + [stability(u)] + rows[i + 1:]
            break
    return points, rows


def _analyse(fam, kind, block, curve: Curve, points, rows, stops, progress) -> Boundary:
    n = len(points)
    key = curve.key
    tests = [curve._psi(r[1][key].jacobian) for r in rows]  # the rows' own pieces
    special: list[CurvePoint] = []

    m = next(r[1][key].eigenvalues.size for r in rows if key in r[1])

    def point(kind_, u, row, note=""):
        x, pieces = _pieces_at(curve)(u)
        ps = pieces.get(key)
        lam = ps.eigenvalues if ps is not None else np.full(m, np.nan + 0j)
        res = float(np.max(np.abs(curve.evaluate(u)[1].x_next - x)))
        return CurvePoint(kind_, curve.params(u), x, lam, row, res, note)

    for i in range(n - 1):
        for tf, va in tests[i].items():
            vb = tests[i + 1].get(tf)
            if tf == curve.test or vb is None or not va * vb < 0:
                continue
            if progress:
                progress(f"locating where {tf} vanishes near {curve.where(points[i])}")

            def psi(u, tf=tf):
                return curve.tests(u)[tf]

            u = root_on_chord(curve, points[i], points[i + 1], psi)
            if u is None:
                continue
            cp = point("", u, i)
            special.append(CurvePoint(_classify(kind, curve.test, tf, cp.eigenvalues), cp.p,
                                      cp.x, cp.eigenvalues, i, cp.residual, tf))
    s2 = np.array([u[-1] for u in points])
    ds = np.diff(s2)
    for i in range(1, n - 1):
        if not ds[i - 1] * ds[i] < 0 or min(abs(ds[i - 1]), abs(ds[i])) < TURN_RESOLUTION:
            continue
        ref = points[i + 1] - points[i - 1]
        ref /= np.linalg.norm(ref)
        try:
            f = [curve.tangent(points[j], ref)[-1] for j in (i - 1, i, i + 1)]
        except (StrideFailure, ValueError, np.linalg.LinAlgError):
            continue
        j = i - 1 if f[0] * f[1] <= 0 else i
        u = root_on_chord(curve, points[j], points[j + 1],
                           lambda v: curve.tangent(v, ref)[-1])
        if u is None:
            continue
        t = curve.tangent(u, ref)
        special.append(point("cusp" if abs(t[-2]) < CUSP_TANGENT else "turn", u, j))
    for end, why in zip((0, n - 1) if len(stops) == 2 else (n - 1,), stops):
        if why != "range":  # the curve ends (edge), or its points or its range run out (stop)
            special.append(point("stop" if why.startswith(("stopped", "the curve leaves"))
                                 else "edge",
                                 points[end], end, " ".join(why.split())))
    special.sort(key=lambda c: c.after_row)
    xs = np.array([r[0] for r in rows])
    eig = np.array([r[1][key].eigenvalues if key in r[1] else np.full(m, np.nan + 0j)
                    for r in rows])
    p = np.array([curve.params(u) for u in points])
    test = np.array([t[curve.test] for t in tests])
    residual, half = [], []
    for u in points:
        x, st = curve.evaluate(u)
        residual.append(float(np.max(np.abs(st.x_next - x))))
        half.append(_side(st.jacobian, curve.free_x))
    first = fam.model_on(xs[0], **dict(zip(curve.names, p[0])))  # the hopper at the first row
    return Boundary(first, kind, block, key, *curve.names, p, xs, test, np.array(residual), eig,
                    tuple(special), tuple(stops), np.array(half))


def _side(J, free) -> str:
    """The side of the fold a gait lies on (conventions: branches): the real eigenvalue nearest +1 of the
    traced map on the branch's coordinates is below 1 on the lower side, above on the upper."""
    lam = np.linalg.eigvals(J[np.ix_(free, free)])
    real = [z.real for z in lam if abs(z.imag) < 1e-9] or [0.0]
    return "lower" if min(real, key=lambda z: abs(z - 1.0)) < 1.0 else "upper"


def boundary_metadata(bd) -> dict:
    """What a curve's table does not say: the hopper, the kind and block, the piece and why
    each end is where it is (``write_boundary_csv`` puts it beside the CSV)."""
    from ..model.toml import model_toml

    return {"format": "hopperlab boundary", "model": bd.model.name,
            "model_toml": model_toml(bd.model), "kind": bd.kind, "block": bd.block,
            "piece": f"{bd.piece[0]}:{bd.piece[1]}", "along": bd.along, "across": bd.across,
            "stops": [" ".join(s.split()) for s in bd.stops]}


def write_boundary_csv(bd, path) -> list:
    """The curve as ``path`` (CSV: a plain ``pandas.read_csv(path)`` reads it) and its
    metadata as ``NAME.meta.json`` beside it, each whole or not at all."""
    from ..util.atomic import write_atomic
    from .branch import metadata_path

    meta = write_atomic(metadata_path(path), to_json(boundary_metadata(bd), indent=2) + "\n")
    return [meta, write_atomic(path, boundary_csv(bd))]


def boundary_csv(bd: Boundary) -> str:
    """One row per curve point, then the codimension-two points and edges as rows of their
    own: ``point`` (regular or its kind), the two parameters by name, ``kind``, ``piece``,
    ``v``, ``delta1``, ``delta2``, ``test`` (ψ), ``residual`` (max |P(x) − x|), the piece's
    eigenvalues (_re/_im) and a ``note``; 17 significant digits."""
    import csv
    import io

    d = bd.x.shape[1]
    cols = (["point", bd.along, bd.across, "kind", "block", "piece", "v", "delta1", "delta2",
             "test", "residual"]
            + [f"ev{i}_{c}" for i in range(bd.eigenvalues.shape[1]) for c in ("re", "im")]
            + ["note"])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)

    def num(z):
        return "" if z is None or not math.isfinite(z) else repr(float(z))

    def row(label, p, x, psi, res, lam, note):
        v = x[0] if d == 3 else 1.0
        w.writerow([label, num(p[0]), num(p[1]), bd.kind, bd.block, f"{bd.piece[0]}:{bd.piece[1]}",
                    num(v), num(x[-2]), num(x[-1]), num(psi), num(res)]
                   + [num(c) for z in lam for c in (z.real, z.imag)] + [note])

    for i in range(len(bd)):
        row("regular", bd.p[i], bd.x[i], bd.test[i], bd.residual[i], bd.eigenvalues[i], "")
    for c in bd.special:
        row(c.kind, c.p, c.x, None, c.residual, c.eigenvalues, c.note)
    return buf.getvalue()
