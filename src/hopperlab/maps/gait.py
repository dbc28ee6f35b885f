"""Periodic gaits: fixed points of the stride map and their stability (paper §III)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..kernels.newton import GRAZE, GRAZE_REL, MAX_ITER, RISE_MIN
from ..kernels.status import APEX, FIRST_FAILS, MESSAGES, NO_DECREASE, OK, OUTSIDE, REASONS, SINGULAR
from ..model.model import Model
from ..util.checks import flag, is_number, numbers_array
from ..util.results import Result
from .discovery import Scan, certify, scans
from .eigen import by_modulus, decoupled
from .stride import DEFAULT_ATOL, DEFAULT_RTOL, Piece, Stride, StrideMap

BRANCHES = ("lower", "upper")
LABELS = ("lower", "upper", "middle", "askew", "design")
SAME_GAIT = 1e-8  # gaits closer than this (max norm, rad) are one gait
ASKEW_MIN = 1e-6  # |δ1| above this is not a sagittal gait
# δ2 of the Newton starts off the sagittal plane, geometric towards grazing touchdowns
START_DELTA1 = np.linspace(-1.2, 1.2, 17)  # about the heading β1, for asymmetric hoppers
START_DELTA2 = np.concatenate([np.geomspace(1e-4, 1e-2, 4), np.linspace(0.03, 1.5, 14)])


class GaitNotFound(ValueError):
    """No fixed point where one was asked for; ``residual`` is the last |P(x) − x|.

    The message says what was searched: the scan's sign changes and closest approach, or
    why Newton stopped (a failing first stride, a singular Jacobian, no decrease, too many
    iterations, a graze at the apex of the flight).

    Parameters
    ----------
    message : str
        What was searched and why no gait was found.
    residual : float
        The last max |P(x) − x| (rad; NaN when unknown).

    Attributes
    ----------
    residual : float
        As given.
    """

    def __init__(self, message: str, residual: float = float("nan")):
        super().__init__(message)
        self.residual = residual


@dataclass(frozen=True, repr=False)
class PieceStability(Result):
    """Eigen-decomposition of one smooth piece of the stride map at a fixed point.

    For a mirror-symmetric hopper on a sagittal gait the Jacobian decouples into an in-plane
    block (δ2, or (v, δ2)) and the out-of-plane δ1 eigenvalue (paper §III); elsewhere
    ``in_plane`` and ``out_of_plane`` are None.

    Attributes
    ----------
    leg : int
        Index in ``Model.legs`` of the leg whose liftoff ends stance on this piece.
    side : int
        −1 / +1 on either side of a prescribed law's end when liftoff falls on it, else 0.
    jacobian : ndarray of shape (d, d)
        The piece's ∂P/∂x at the gait, in the gait's coordinates (d = 2: (δ1, δ2);
        d = 3: (v, δ1, δ2)).
    eigenvalues : ndarray of shape (d,)
        Its eigenvalues, largest modulus first (complex where a pair is).
    eigenvectors : ndarray of shape (d, d)
        The eigenvectors as columns, in the order of ``eigenvalues``.
    spectral_radius : float
        max |λ|.
    in_plane : ndarray of shape (d - 1,) or None
        Eigenvalues of the sagittal block, largest modulus first (real unless a complex
        pair), where it decouples.
    out_of_plane : complex or None
        The δ1 eigenvalue, where it decouples.
    """

    HEADLINE = ('leg', 'side', 'eigenvalues', 'spectral_radius')

    leg: int
    side: int
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray  # columns
    spectral_radius: float
    in_plane: np.ndarray | None  # eigenvalues of the sagittal block, where it decouples
    out_of_plane: complex | None  # the δ1 eigenvalue, where it decouples

    @classmethod
    def of(cls, leg, side, jacobian, i_delta1, split=None):
        """The decomposition of one Jacobian: ``maps.eigen.spectrum``'s split, for one matrix
        (the in-plane block's eigenvalues from the block itself, where it decouples).

        Parameters
        ----------
        leg : int
            The piece's leg.
        side : int
            The piece's side (−1, 0 or +1).
        jacobian : ndarray of shape (d, d)
            The piece's Jacobian at the gait.
        i_delta1 : int
            The index of δ1 in the state (0 for (δ1, δ2), 1 for (v, δ1, δ2)).
        split : bool, optional
            Whether the Jacobian splits into in-plane and out-of-plane blocks by structure
            (a mirror-symmetric hopper on a sagittal gait); None: where the δ1 row vanishes
            off the diagonal (``maps.eigen.decoupled``).

        Returns
        -------
        PieceStability
            The piece's eigenvalues, eigenvectors and blocks.
        """
        return cls.of_many([(leg, side, jacobian)], i_delta1, split)[0]

    @classmethod
    def of_many(cls, pieces, i_delta1, split=None) -> list:
        """``of`` for every (leg, side, jacobian) of ``pieces`` (each of one shape), with one
        eigen-decomposition call for all of them (LAPACK per matrix, as one by one)."""
        if not pieces:
            return []
        Js = np.array([J for _, _, J in pieces])
        W, V = np.linalg.eig(Js)
        d = Js.shape[-1]
        others = [j for j in range(d) if j != i_delta1]
        splits = [decoupled(J, i_delta1) if split is None else split for _, _, J in pieces]
        blocks = [i for i, sp in enumerate(splits) if sp]
        inner = {}
        if blocks and len(others) > 1:
            sub = Js[blocks][:, others][:, :, others]
            inner = dict(zip(blocks, np.linalg.eigvals(sub)))
        out = []
        for i, ((leg, side, jacobian), w, vec) in enumerate(zip(pieces, W, V)):
            order = np.argsort(-np.abs(w), kind="stable")
            w, vec = w[order], vec[:, order]
            in_plane = out_of_plane = None
            if splits[i]:
                inp = jacobian[others[0], others] if len(others) == 1 else by_modulus(inner[i])
                in_plane = inp.real if not np.any(np.imag(inp)) else inp.astype(complex)
                out_of_plane = complex(jacobian[i_delta1, i_delta1])
            out.append(cls(leg, side, jacobian, w, vec, float(np.max(np.abs(w))), in_plane,
                           out_of_plane))
        return out


@dataclass(frozen=True, eq=False, repr=False)
class Gait(Result):
    """A periodic gait: fixed point x* = P(x*) of the stride map and its stability.

    Made by ``find_gait`` and ``find_gaits``. Where several legs lift off at once the map is
    only piecewise smooth (conventions: pieces): ``stability`` holds every piece, and a gait is
    ``stable`` only if every piece is; ``eigenvalues`` and the blocks are the least stable
    piece's.

    Attributes
    ----------
    model : Model
        The hopper.
    x : ndarray of shape (d,)
        The fixed point: (δ1, δ2) for conservative models (d = 2, at v = 1), else
        (v, δ1, δ2) (d = 3); v in v0, angles in rad.
    stride : Stride
        The stride from ``x``, with every piece's Jacobian.
    stability : tuple of PieceStability
        Each smooth piece's eigen-decomposition.
    residual : float
        max |P(x) − x| over every coordinate.
    branch : str or None
        ``"lower"``, ``"upper"``, ``"middle"``, ``"askew"``, ``"design"``, or None for a
        sagittal gait ``find_gait`` reached from ``delta2`` or ``guess`` (naming its side
        takes the whole search of ``find_gaits``).
    """

    HEADLINE = ('model', 'branch', 'x', 'eigenvalues', 'spectral_radius', 'stable')

    model: Model
    x: np.ndarray  # (δ1, δ2) for conservative models, else (v, δ1, δ2)
    stride: Stride
    stability: tuple[PieceStability, ...]  # each smooth piece's eigen-decomposition
    residual: float  # max |P(x) − x| over every coordinate
    branch: str | None = None  # "lower", "upper", "middle", "askew", "design" or None

    def __post_init__(self):
        self.x.flags.writeable = False  # a result: read-only (compare gaits by their x)

    @property
    def v(self) -> float:
        """Touchdown speed, in v0 (1 for a gait of the reduced map)."""
        return 1.0 if self.x.size == 2 else float(self.x[0])

    @property
    def delta1(self) -> float:
        """δ1 of the touchdown velocity (eq. 7), in rad: 0 on a sagittal gait."""
        return float(self.x[-2])

    @property
    def delta2(self) -> float:
        """δ2 of the touchdown velocity (eq. 7), in rad: its angle below the horizontal."""
        return float(self.x[-1])

    @property
    def worst(self) -> PieceStability:
        """The least stable piece (largest spectral radius)."""
        return max(self.stability, key=lambda p: p.spectral_radius)

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the least stable piece (of the only piece where the map is smooth),
        shape (d,), largest modulus first."""
        return self.worst.eigenvalues

    @property
    def eigenvectors(self) -> np.ndarray:
        """Eigenvectors of the least stable piece, as columns, shape (d, d)."""
        return self.worst.eigenvectors

    @property
    def in_plane(self):
        """In-plane eigenvalues of the least stable piece, shape (d − 1,), or None where the
        map does not decouple."""
        return self.worst.in_plane

    @property
    def out_of_plane(self):
        """Out-of-plane (δ1) eigenvalue of the least stable piece, or None where the map
        does not decouple."""
        return self.worst.out_of_plane

    @property
    def spectral_radius(self) -> float:
        """Largest |λ| over every piece."""
        return max(p.spectral_radius for p in self.stability)

    @property
    def stable(self) -> bool:
        """True only if every smooth piece has all eigenvalues inside the unit circle."""
        return all(p.spectral_radius < 1.0 for p in self.stability)

    @property
    def smooth(self) -> bool:
        """True where the map is smooth at the gait (one piece)."""
        return len(self.stability) == 1

    def measures(self, si: bool | None = None):
        """The stride as measured on a runner: period, stance and flight time, duty factor,
        speeds, stride length, apex height, each leg's peak and mean force (``Measures``),
        in SI units where the model has a physical scale (or if ``si``), else in model
        units."""
        from .measures import measures

        return measures(self, si)

    @property
    def full_stride(self) -> tuple[np.ndarray, ...]:
        """For an alternating hopper (``Model.alternate``), whose stride map is the half-stride
        M ∘ P: the eigenvalues of the full stride (M ∘ P)² at the gait, J_b J_a for every pair
        (a, b) of the half-stride's pieces, largest modulus first (one piece: the squares):
        P² complex arrays of shape (d,) for P pieces."""
        return tuple(by_modulus(np.linalg.eigvals(b.jacobian @ a.jacobian).astype(complex))
                     for a in self.stability for b in self.stability)


def check_gait(gait) -> None:
    """Raise ValueError unless ``gait`` is a Gait (what an analysis of one gait is given)."""
    if not isinstance(gait, Gait):
        raise ValueError(f"gait = {gait!r} must be a Gait (from find_gait or find_gaits)")


def _state(model: Model, dim: int, d2: float, d1: float = 0.0) -> np.ndarray:
    return np.array([d1, d2]) if dim == 2 else np.array([1.0, d1, d2])


def _heading(model: Model) -> float:
    """δ1 of the scan: 0 (sagittal) for a mirror-symmetric hopper, else the feet's heading β1."""
    return 0.0 if model.mirror_symmetric else model.beta1


def _free(model: Model, dim: int, x0: np.ndarray) -> list[int]:
    """The coordinates Newton moves: a mirror-symmetric hopper started on the sagittal plane
    (δ1 = 0) stays on it exactly; otherwise every coordinate."""
    if model.mirror_symmetric and x0[dim - 2] == 0.0:
        return [dim - 1] if dim == 2 else [0, 2]
    return list(range(dim))


def _solve(P: StrideMap, x0: np.ndarray):
    """Newton on P(x) − x from x0 over the free coordinates (the compiled Newton of
    ``maps.batch``, one call). Returns (x, stride with every piece's Jacobian, full residual) or
    raises GaitNotFound."""
    try:
        full, _ = P._full_state(x0)
    except ValueError as e:
        raise GaitNotFound(f"Newton from {x0.tolist()} did not reach a gait: the first "
                           f"evaluation fails ({e})", math.inf) from None
    off = 3 - P.dim
    free = np.array(_free(P.model, P.dim, x0)) + off
    sv = P.solver
    (code, norm, _, n_pieces, t_lo, t_f, leg, why, failed), b = sv.run(full, None, free)
    if why == APEX:
        raise GaitNotFound(f"Newton from {x0.tolist()} ended at δ1 = {b.x[1]:.4g}, δ2 = "
                           f"{b.x[2]:.3g} with stance time {t_lo:.3g} and residual "
                           f"{norm:.2g}: a graze at the apex of the flight, not a gait (a "
                           f"flight rising at most {RISE_MIN:g} L0 above touchdown height, a "
                           f"stance time at most {GRAZE:g}, or a residual above {GRAZE_REL:g} "
                           "δ2)", norm)
    if code != OK:
        trials = ("trial states leave the map's domain (v in (0, 1000], δ2 in (−π/2, π/2))"
                  if failed == OUTSIDE else f"trial strides fail: {REASONS.get(failed, '')}")
        reason = {FIRST_FAILS: f"the first evaluation fails ({MESSAGES.get(failed, '')})",
                  SINGULAR: "the Jacobian is singular",
                  NO_DECREASE: "no step reduces the residual" + (
                      f" ({trials})" if failed != OK else ""),
                  }.get(why, f"no convergence in {MAX_ITER} iterations")
        raise GaitNotFound(f"Newton from {x0.tolist()} did not reach a gait: {reason} "
                           f"(last residual {norm:.3g})", norm)
    x = b.x[off:].copy()
    sl = slice(off, 3)
    pieces = tuple(Piece(int(b.legs[p]), int(b.sides[p]), b.jac[p][sl, sl].copy())
                   for p in range(n_pieces))
    s = Stride(x=x, x_next=b.x_next[sl].copy(), v_next=float(b.x_next[0]), stance_time=float(t_lo),
               flight_time=float(t_f), liftoff_state=b.y_lo.copy(), leg=int(leg),
               pieces=pieces)
    residual = float(np.max(np.abs(s.x_next - x)))
    if not all(np.all(np.isfinite(p.jacobian)) for p in s.pieces):
        raise GaitNotFound(f"the stride map's Jacobian at the gait {x.tolist()} is not finite: "
                           "check the model's gains", residual)
    return x, s, residual


def _gait(P: StrideMap, x: np.ndarray, s: Stride, residual: float, branch) -> Gait:
    i_delta1 = P.dim - 2
    split = P.model.mirror_symmetric and x[i_delta1] == 0.0  # by structure, never a threshold
    pieces = tuple(PieceStability.of_many([(p.leg, p.side, p.jacobian) for p in s.pieces],
                                          i_delta1, split))
    return Gait(model=P.model, x=x, stride=s, stability=pieces, residual=residual, branch=branch)


def fold_side(gait: Gait) -> str:
    """The side of the fold a lone gait lies on (conventions: branches): its in-plane eigenvalue nearest
    +1 is below 1 on the lower side, above 1 on the upper."""
    lam = gait.in_plane if gait.in_plane is not None else gait.eigenvalues
    real = [z.real for z in np.atleast_1d(lam) if abs(complex(z).imag) < 1e-9] or [0.0]
    return "lower" if min(real, key=lambda z: abs(z - 1.0)) < 1.0 else "upper"


def _label(gaits: list[Gait]) -> list[Gait]:
    from dataclasses import replace

    if len(gaits) == 1:
        return [replace(gaits[0], branch=fold_side(gaits[0]))]
    names = ["lower"] + ["middle"] * (len(gaits) - 2) + ["upper"]
    return [replace(g, branch=b) for g, b in zip(gaits, names)]


def sagittal_scan(P: StrideMap) -> Scan:
    """The adaptive scan of δ2 ∈ (0, π/2) at δ1 = heading, v = 1 (see ``maps.discovery``)."""
    return sagittal_scans([(P.solver, P.solver.par)], _heading(P.model))[0]


def sagittal_scans(problems, heading: float = 0.0) -> list[Scan]:
    """The scans of many hoppers in lockstep, all at δ1 = ``heading``: ``problems`` holds
    (a ``maps.batch.Solver``, its kernel parameter vector (``kernels.batch.PARAMS``)) per
    hopper. Each stage makes one compiled call per distinct compiled record (one for hoppers
    that differ only in parameters), all scans' strides in it at once."""
    return scans(_sagittal_residuals(problems, heading), len(problems), 0.0, math.pi / 2)


def sagittal_certificates(problems, refs: list[Scan], heading: float = 0.0) -> list[Scan | None]:
    """``maps.discovery.certify`` for many hoppers in lockstep (``problems`` as for
    ``sagittal_scans``), each against its neighbour's full scan ``refs[k]``: a Scan without
    roots where hopper k is shown to have none, else None."""
    return certify(_sagittal_residuals(problems, heading), refs)


def _sagittal_residuals(problems, heading: float):
    """``evaluate(k, d)`` of ``maps.discovery``: δ2′ − δ2 of hoppers k from (1, heading, d)."""
    from .batch import run_strides

    index: dict[tuple, int] = {}  # one group per kernel call: a record and its tolerances
    group = np.array([index.setdefault((id(s.c.record), s.rtol, s.atol, s.time_cap), len(index))
                      for s, _ in problems])
    first = [problems[int(np.argmax(group == g))][0] for g in range(len(index))]
    pars = np.array([par for _, par in problems])

    def evaluate(k, d):
        X = np.empty((d.size, 3))
        X[:, 0], X[:, 1], X[:, 2] = 1.0, heading, d
        x_next, status = np.empty(d.size), np.empty(d.size, dtype=np.int64)
        for g in np.unique(group[k]):
            sel = np.nonzero(group[k] == g)[0]
            s = first[g]
            xn, _, st, _, _ = run_strides(s.c, X[sel], pars[k[sel]], s.rtol, s.atol,
                                          s.time_cap)
            x_next[sel], status[sel] = xn[:, 2], st
        return x_next - d, [None if s == 0 else REASONS[s] for s in status.tolist()]

    return evaluate


def sagittal_gaits(P: StrideMap, *, listing: bool = False,
                   scanned: Scan | None = None) -> tuple[list[Gait], Scan]:
    """The labelled gaits of the scan (a mirror-symmetric hopper) or of their continuation
    (a hopper without mirror symmetry, see ``_asymmetric_gaits``); with ``listing``, an
    asymmetric hopper's other gaits too (a grid of Newton starts, labelled ``askew``).
    ``scanned``: a mirror-symmetric hopper's scan, when it was run already (``sagittal_scans``)."""
    if not P.model.mirror_symmetric:
        return _asymmetric_gaits(P, listing)
    sc = scanned if scanned is not None else sagittal_scan(P)
    found: list[Gait] = []
    for i, d2 in enumerate(sc.roots):
        gap = min([abs(d2 - r) for j, r in enumerate(sc.roots) if j != i] + [math.inf])
        try:
            x, s, res = _solve(P, _state(P.model, P.dim, d2))
        except GaitNotFound:
            continue
        if abs(x[-1] - d2) > min(0.5 * gap, 1e-6):  # Newton walked to another root
            raise GaitNotFound(f"Newton started at the root δ2 = {d2:.10g} of the scan ended at "
                               f"δ2 = {x[-1]:.10g}, too far from it to be its gait (another "
                               "root lies nearer, or the integration tolerance is too loose "
                               "to separate them)", res)
        if _new(x, found):
            found.append(_gait(P, x, s, res, None))
    found.sort(key=lambda g: g.delta2)
    return _label(found), sc


def _relative(model: Model) -> Model | None:
    """The mirror-symmetric hopper that ``model`` turns into at β1 = 0, if there is one."""
    try:
        m0 = model.with_(beta1=0.0)
    except ValueError:
        return None
    return m0 if m0.mirror_symmetric else None


def _asymmetric_gaits(P: StrideMap, listing: bool) -> tuple[list[Gait], Scan]:
    """A hopper without mirror symmetry has no sagittal plane to scan: its fixed points need
    not lie on the scan's slice δ1 = β1, and Newton from a root of that slice can end far
    from it (at a touchdown sliding sideways, |δ1 − β1| > ``SIDEWAYS``, which is not taken).

    Where the hopper is a mirror-symmetric one turned by β1 (``_relative``), its ``lower`` /
    ``upper`` gaits are first the sagittal gaits of that hopper (found by the exact scan)
    followed in β1 from 0 (``_continue``). Then the gaits Newton reaches from the slice's
    roots: one that is new (a branch whose fold has moved past this point as β1 grew) takes
    the label of its side of the fold, sign det(J − I) against that of the relative's lower
    gait (the side rule of a lone gait where the relative has none), or ``askew`` where that
    label is taken. Other hoppers (asymmetric feet) label the slice's gaits by δ2, as a
    symmetric hopper's. With ``listing``, the gaits a grid of Newton starts reaches besides
    them are added as ``askew``."""
    model = P.model
    m0 = _relative(model)
    found: list[Gait] = []
    lower_sign = None  # sign det(J − I) on the lower side of the fold
    if m0 is not None:
        base, _ = sagittal_gaits(StrideMap(m0, rtol=P.rtol, atol=P.atol, time_cap=P.time_cap))
        for g in base:
            if g.branch in BRANCHES:
                s = _det_sign(g.stability[0].jacobian)
                lower_sign = s if g.branch == "lower" else -s
            x = _continue(P, g.x)
            if x is None:
                continue
            try:
                xs, st, res = _solve(P, x)
            except GaitNotFound:
                continue
            if _new(xs, found):
                found.append(_gait(P, xs, st, res, g.branch))
    sc = sagittal_scan(P)
    grid = _grid_gaits(P)
    more: list[Gait] = []
    for x0 in [_state(model, P.dim, d2, model.beta1) for d2 in sc.roots] + grid:
        try:
            x, st, res = _solve(P, x0)
        except GaitNotFound:
            continue
        if abs(x[-2] - model.beta1) <= SIDEWAYS and _new(x, found + more):
            more.append(_gait(P, x, st, res, None))
    more.sort(key=lambda g: g.delta2)
    if m0 is None:
        found = _label(more)
    else:
        for g in more:
            side = (fold_side(g) if lower_sign is None
                    else "lower" if _det_sign(g.stability[0].jacobian) == lower_sign
                    else "upper")
            taken = any(f.branch == side for f in found)
            found.append(replace(g, branch="askew" if taken else side))
    found.sort(key=lambda g: g.delta2)
    if listing:  # the sideways ones too
        for x0 in grid:
            try:
                x, st, res = _solve(P, x0)
            except GaitNotFound:
                continue
            if _new(x, found):
                found.append(_gait(P, x, st, res, "askew"))
    return found, sc


def _grid_gaits(P: StrideMap) -> list[np.ndarray]:
    """The distinct fixed points the compiled Newton reaches from the starts
    ``START_DELTA1`` (about the heading) × ``START_DELTA2``, in one batch call."""
    from .batch import gaits

    d1s = np.clip(P.model.beta1 + START_DELTA1, -1.45, 1.45)
    X0 = np.array([_state(P.model, P.dim, float(d2), float(d1)) for d1 in d1s
                   for d2 in START_DELTA2])
    b = gaits(P.model, X0, rtol=P.rtol, atol=P.atol, time_cap=P.time_cap, parallel=False)
    out: list[np.ndarray] = []
    for x, code in zip(b.x, b.status):
        if code == 0 and all(np.max(np.abs(x - y)) > SAME_GAIT for y in out):
            out.append(np.array(x))
    return out


SIDEWAYS = math.pi / 4  # rad: a gait of an asymmetric hopper this far from its heading is askew


def _new(x: np.ndarray, gaits: list[Gait]) -> bool:
    return all(np.max(np.abs(x - g.x)) > SAME_GAIT for g in gaits)


def _det_sign(J: np.ndarray) -> float:
    """sign det(J − I): it changes where a real eigenvalue of J crosses +1, as at a fold."""
    return float(np.sign(np.linalg.det(J - np.eye(J.shape[0]))))


CONTINUE_STEPS = 8  # first step of the β1 continuation: β1 / CONTINUE_STEPS
CONTINUE_MIN = 1e-7  # the smallest step, relative to max(1, |β1|): a fold in β1 below it
CONTINUE_JUMP = 0.05  # rad: a step that lands farther from its prediction is refused


def _continue(P: StrideMap, x0: np.ndarray) -> np.ndarray | None:
    """The gait x0 of the hopper at β1 = 0 followed in β1 to the model's β1 by the compiled
    Newton (secant predictor, steps halved where Newton fails, jumps farther than
    ``CONTINUE_JUMP`` from its prediction, or crosses a fold: sign det(J − I) changes), as a
    start for ``_solve``; None where the steps shrink below ``CONTINUE_MIN`` (the branch
    folds, or its strides fail, before β1)."""
    from .batch import Solver

    target = P.model.beta1
    sv = Solver(P.model, P.rtol, P.atol, P.time_cap)
    full = np.concatenate([[1.0], x0]) if x0.size == 2 else np.array(x0, dtype=float)
    sl = slice(3 - P.dim, 3)

    def side(pieces):
        return _det_sign(pieces[0][2][sl, sl])

    code, x, _, pieces = sv.solve(full, sv.params(beta1=0.0))
    if code != OK:
        return None
    b, prev = 0.0, None
    sgn = side(pieces)
    h = target / CONTINUE_STEPS
    h_min = CONTINUE_MIN * max(1.0, abs(target))
    while b != target:
        b_try = target if abs(target - b) <= abs(h) * (1 + 1e-12) else b + h
        pred = x if prev is None else x + (x - prev[1]) * (b_try - b) / (b - prev[0])
        code, xn, _, pieces = sv.solve(pred, sv.params(beta1=b_try))
        if (code == OK and np.max(np.abs(xn - pred)) <= CONTINUE_JUMP and pieces
                and side(pieces) == sgn):
            prev, b, x = (b, x), b_try, xn
            h *= 1.5
        else:
            h *= 0.5
            if abs(h) < h_min:
                return None
    return x[sl].copy()


def _grid_search(P: StrideMap, d1_values) -> list[Gait]:
    """The gaits off the sagittal plane of a mirror-symmetric hopper that Newton reaches, in
    every coordinate, from the starts d1_values × START_DELTA2 (δ2 spaced geometrically
    towards grazing touchdowns), each with its mirror image, labelled ``askew``. A search,
    not a proof: what it does not start near it can miss."""
    out: list[Gait] = []
    for d1 in d1_values:
        for d2 in START_DELTA2:
            try:
                x, s, res = _solve(P, _state(P.model, P.dim, float(d2), float(d1)))
            except GaitNotFound:
                continue
            if abs(x[P.dim - 2]) <= ASKEW_MIN:
                continue
            for cand in (x, _mirror(x, P.dim)):
                if not _new(cand, out):
                    continue
                try:
                    xc, sc, rc = (x, s, res) if cand is x else _solve(P, cand)
                except GaitNotFound:
                    continue
                out.append(_gait(P, xc, sc, rc, "askew"))
    return out


def _askew_gaits(P: StrideMap) -> list[Gait]:
    """Gaits of a mirror-symmetric hopper with δ1 ≠ 0 (running steadily at an angle to the
    feet's line), in mirror pairs, from an 8 × 18 grid of starts with δ1 > 0."""
    return sorted(_grid_search(P, np.linspace(0.05, 1.2, 8)),
                  key=lambda g: (g.delta2, g.delta1))


def _design_label(model: Model, x: np.ndarray) -> str | None:
    """``design`` for the gait a model was built around (v = 1, δ2 = design_delta2, to 1e-6);
    None for another gait of it (say at another k, where the laws no longer retrace)."""
    v = 1.0 if x.size == 2 else x[0]
    return "design" if abs(x[-1] - model.design_delta2) <= 1e-6 and abs(v - 1.0) <= 1e-6 else None


def _mirror(x: np.ndarray, dim: int) -> np.ndarray:
    y = x.copy()
    y[dim - 2] = -y[dim - 2]
    return y


def _stride_map(model: Model, stride_map, rtol, atol) -> StrideMap:
    if not isinstance(model, Model):
        raise ValueError(f"model = {model!r} must be a hopperlab Model")
    if stride_map is None:
        return StrideMap(model, rtol=rtol, atol=atol)
    if not isinstance(stride_map, StrideMap) or stride_map.model != model:
        raise ValueError("stride_map must be a StrideMap of the same model")
    return stride_map


def find_gaits(model: Model, *, askew: bool = False, rtol: float = DEFAULT_RTOL,
               atol: float = DEFAULT_ATOL) -> tuple[Gait, ...]:
    """Every forward sagittal gait of ``model`` found by the adaptive scan, ascending in δ2
    and labelled ``lower`` (smallest δ2), ``upper`` (largest), ``middle``; a lone gait is
    labelled by its side of the fold (in-plane eigenvalue below or above 1). With
    ``askew=True`` and a mirror-symmetric hopper, then the askew gaits (δ1 ≠ 0, in mirror
    pairs), labelled ``askew``. Empty when there is none; ``find_gait`` says why.

    A hopper without mirror symmetry that is a mirror-symmetric one turned by β1 (the
    presets) labels ``lower`` / ``upper`` the gaits that continue, in β1 from 0, the sagittal
    gaits of that hopper; other asymmetric hoppers label the gaits Newton reaches from the
    roots of the scan at δ1 = β1. A grid of Newton starts about the heading then adds what
    else it finds, labelled ``askew``. Fixed points that only graze the ground at the
    flight's apex are not gaits (``GaitNotFound`` says so when Newton ends at one). A model
    built around a design gait (prescribed rest lengths) gives that gait alone, labelled
    ``design``.

    Parameters
    ----------
    model : Model
        The hopper.
    askew : bool
        Also search for askew gaits (δ1 ≠ 0) of a mirror-symmetric hopper.
    rtol : float
        Relative tolerance of the stance integrator; default 1e-12.
    atol : float
        Absolute tolerance of the stance integrator; default 1e-12.

    Returns
    -------
    tuple of Gait
        The gaits found, sagittal ones ascending in δ2, then askew ones; empty when there
        is none.

    Raises
    ------
    ValueError
        If ``model`` is not a Model.
    GaitNotFound
        If Newton started at a root of the scan ends nearer another root (the integration
        tolerance is too loose to separate them), or a design gait is not reached.

    Examples
    --------
    >>> import hopperlab as hl
    >>> [(g.branch, round(g.delta2, 4)) for g in hl.find_gaits(hl.preset("slip3d", k=10))]
    [('lower', 0.1705), ('upper', 0.7371)]
    """

    askew = flag("find_gaits", "askew", askew)
    P = _stride_map(model, None, rtol, atol)
    if model.design_delta2 is not None:
        return (find_gait(model, stride_map=P),)
    gaits, _ = sagittal_gaits(P, listing=True)
    if askew and model.mirror_symmetric:
        gaits = gaits + _askew_gaits(P)
    return tuple(gaits)


def _describe(model: Model) -> str:
    return (f"{model.name} at k = {model.k:g}, g = {model.g:g}, beta2 = {model.beta2:g}"
            + (f", beta1 = {model.beta1:g}" if model.beta1 else "")
            + (", gravity in stance" if model.stance_gravity else ""))


def fixed_point(model: Model, delta2: float) -> np.ndarray:
    """The fixed point that ``find_gait(model, delta2=delta2)`` reaches, without the
    eigen-decomposition of its pieces: what a hopper built on another's gait needs of it (the
    roach, ``hoppers.presets.roach``). Raises ``GaitNotFound`` as ``find_gait`` does."""
    if not is_number(delta2):
        raise ValueError(f"delta2 = {delta2!r} must be a number (rad)")
    P = _stride_map(model, None, DEFAULT_RTOL, DEFAULT_ATOL)
    x, _, _ = _solve(P, _state(model, P.dim, float(delta2), _heading(model)))
    return x


def find_gait(model: Model, *, branch: str | None = None, delta2: float | None = None,
              guess=None, stride_map: StrideMap | None = None, rtol: float = DEFAULT_RTOL,
              atol: float = DEFAULT_ATOL) -> Gait:
    """A periodic gait of ``model``.

    - ``branch="lower"`` / ``"upper"``: the sagittal gait with the smallest / largest δ2 of
      ``find_gaits``; with one gait, the side of the fold decides, and asking for the
      other side is an error that names the gait that exists;
    - ``delta2=...``: Newton from the sagittal state with that δ2;
    - ``guess=...``: Newton from a general state ((δ1, δ2) or (v, δ1, δ2));
    - none: the model's design gait (``design_delta2``) if it has one, else the only sagittal
      gait when there is one, else ``"lower"``.

    Conservative models use the reduced map on (δ1, δ2) (eq. 9), others the full map (eq. 8).
    A mirror-symmetric hopper started on the sagittal plane stays on it exactly.
    Raises ``GaitNotFound`` with what was searched when there is no such gait.

    Parameters
    ----------
    model : Model
        The hopper.
    branch : str, optional
        ``"lower"`` or ``"upper"``.
    delta2 : float, optional
        δ2 (rad) of the sagittal touchdown state Newton starts from (δ1 = 0, or β1 for a
        hopper without mirror symmetry; v = 1).
    guess : array_like of shape (d,), optional
        A general start: (δ1, δ2) for a conservative model (d = 2), else (v, δ1, δ2)
        (d = 3); v in v0, angles in rad.
    stride_map : StrideMap, optional
        A stride map of ``model`` to reuse (its tolerances then apply).
    rtol : float
        Relative tolerance of the stance integrator; default 1e-12.
    atol : float
        Absolute tolerance of the stance integrator; default 1e-12.

    Returns
    -------
    Gait
        The gait: its fixed point ``x``, shape (d,), and every piece's eigenvalues.

    Raises
    ------
    GaitNotFound
        If there is no such gait, or Newton does not converge from the start given.
    ValueError
        If more than one of ``branch``, ``delta2`` and ``guess`` is given, ``branch`` is
        not lower or upper (or is given for a model built around a design gait),
        ``guess`` has the wrong length, or ``model`` or ``stride_map`` is not a Model or a
        stride map of it.

    Examples
    --------
    >>> import hopperlab as hl
    >>> gait = hl.find_gait(hl.preset("slip3d", k=10), branch="lower")
    >>> gait.x.round(6)                         # (δ1, δ2) in rad, at v = 1
    array([0.      , 0.170513])
    >>> gait.eigenvalues.round(4), gait.stable  # out-of-plane λ > 1: unstable
    (array([1.1185, 0.035 ]), False)
    >>> roach = hl.find_gait(hl.preset("roach"))  # the full map: (v, δ1, δ2)
    >>> roach.branch, roach.x.shape, round(roach.delta2, 4), round(roach.spectral_radius, 4)
    ('design', (3,), 0.7371, 0.7301)
    """
    P = _stride_map(model, stride_map, rtol, atol)
    dim = P.dim
    if sum(a is not None for a in (branch, delta2, guess)) > 1:
        raise ValueError("give at most one of branch, delta2 and guess")
    if guess is not None or delta2 is not None:
        if guess is not None:

            x0 = numbers_array(guess)
            if x0 is None:
                raise ValueError(f"guess = {guess!r} must be real numbers (no bools or strings)")
            if x0.shape != (dim,):
                raise ValueError(f"guess must have {dim} components for this model, "
                                 f"got shape {x0.shape}")
        else:

            if not is_number(delta2):
                raise ValueError(f"delta2 = {delta2!r} must be a number (rad)")
            assert delta2 is not None  # guess is None here, so delta2 is not
            x0 = _state(model, dim, float(delta2), _heading(model))
        x, s, res = _solve(P, x0)
        if model.design_delta2 is not None:
            label = _design_label(model, x)
        elif model.mirror_symmetric and abs(x[dim - 2]) > ASKEW_MIN:
            label = "askew"
        else:  # unlabelled: naming it needs the whole search (``find_gaits``)
            label = None
        return _gait(P, x, s, res, label)
    if branch is not None and branch not in BRANCHES:
        raise ValueError(f"branch = {branch!r} must be one of {BRANCHES}")
    if model.design_delta2 is not None:
        if branch is None:
            x, s, res = _solve(P, _state(model, dim, model.design_delta2, _heading(model)))
            return _gait(P, x, s, res, _design_label(model, x))
        raise ValueError(f"{model.name} is built around its design gait (δ2 = "
                         f"{model.design_delta2:.6g}): its rest-length laws retrace that gait "
                         "alone, so lower / upper do not apply: the design gait is the "
                         "default, and a delta2 starts Newton elsewhere")
    gaits, sc = sagittal_gaits(P)
    if branch is None:  # the only gait whichever its side, else the lower one
        if len(gaits) == 1:
            return gaits[0]
        branch = "lower"
    hit = [g for g in gaits if g.branch == branch]
    if hit:
        return hit[0]
    kind = "sagittal gait" if model.mirror_symmetric else "gait"
    searched = sc.describe()
    if not model.mirror_symmetric and _relative(model) is not None:
        searched = (f"the {branch} gait of the same hopper at beta1 = 0, followed in beta1, "
                    f"does not reach beta1 = {model.beta1:g} (it folds, or there is none at "
                    "beta1 = 0), and Newton from the roots of the slice delta1 = beta1 and "
                    f"from a grid of starts reaches no other gait on the {branch} side of the "
                    f"fold ({searched})")
    if not gaits:
        raise GaitNotFound(f"no {kind} of {_describe(model)}: {searched}", sc.closest[0])
    if len(gaits) == 1 and gaits[0].branch in BRANCHES:
        g = gaits[0]
        raise GaitNotFound(f"no {branch} gait of {_describe(model)}: the only {kind}, δ2 = "
                           f"{g.delta2:.10g}, is on the {g.branch} side of the fold; {searched}",
                           0.0)
    here = ", ".join(f"{g.branch} (δ2 = {g.delta2:.10g})" for g in gaits)
    raise GaitNotFound(f"no {branch} gait of {_describe(model)}: the {kind}s here are {here}; "
                       f"{searched}", 0.0)
