"""The stride map P, touchdown to touchdown (eqs. 8, 9), with its exact Jacobian.

P = flight ∘ stance ∘ touchdown. The Jacobian is the closed-form derivative of flight times
the stance's sensitivity Φ·∂y0/∂x (variational equations started from the closed-form
derivative of the touchdown state) corrected by the saltation term at the liftoff surface. Where several legs reach
their rest lengths at once (conventions: pieces) the map is only piecewise smooth and every piece's
Jacobian is returned.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from ._jit import njit

from . import _stance as st
from ._status import GRAZING, MESSAGES, NO_LOAD, NO_TOUCHDOWN, NONFINITE, OK, REASONS, REVERSAL
from ._flight import flight, touchdown_state
from ._model import Model, Passive

DEFAULT_RTOL = 1e-12
DEFAULT_ATOL = 1e-12
DEFAULT_TIME_CAP = 50.0
MAX_SPEED = 1e3  # touchdown speeds above this, in units of the model's own, are not strides
MAX_TOL = 1e-3  # looser integration tolerances give strides that are not worth a fixed point
SIMULTANEOUS = st.SIMULTANEOUS
HALF_PI = math.pi / 2


class StrideFailure(RuntimeError):
    """A stride that does not reach the next touchdown.

    Raised by ``StrideMap`` and everything built on it when a stance or a flight does
    not end in a forward touchdown: the mass reaches the ground, no leg unloads before the
    time cap, a leg never loads, the body bounces back along its leg (a reversal,
    conventions: forward strides),
    the leg grazes its liftoff surface, the flight never comes down, the state becomes
    non-finite.

    Parameters
    ----------
    reason : str
        The failure's short code, a value of ``BATCH_REASONS``: ``"ground"``,
        ``"time_cap"``, ``"no_load"``, ``"step_underflow"``, ``"nonfinite"``,
        ``"no_touchdown"``, ``"reversal"`` or ``"grazing"``.
    message : str
        The error message: the start state, what failed and the time since touchdown at
        which it failed.
    x : array_like of shape (3,), optional
        The full touchdown state (v, δ1, δ2) the stride started from.

    Attributes
    ----------
    reason : str
        The short code, as given.
    x : ndarray of shape (3,) or None
        The start state (v, δ1, δ2) as floats: v in units of the reference touchdown speed
        v0, δ1 and δ2 in rad; None when not given.
    """

    def __init__(self, reason: str, message: str, x=None):
        super().__init__(message)
        self.reason = reason
        self.x = None if x is None else np.array(x, dtype=float)


@dataclass(frozen=True)
class CompiledModel:
    """The arrays the compiled kernels read (see ``_stance``)."""

    feet: np.ndarray
    kleg: np.ndarray
    law_T: np.ndarray
    cheb: np.ndarray
    chebd: np.ndarray
    breaks: np.ndarray
    kappa_h: float
    g_stance: float
    g: float
    beta1: float
    beta2: float
    gain: float
    rule: int
    alternate: bool  # the next stance on the feet's mirror image (M ∘ P, conventions: alternating legs)
    shares: np.ndarray  # each leg's share of k (the batches scale them by each element's k)
    par: np.ndarray  # (k, g, beta1, beta2, kappa_h, placement_gain): a batch's defaults


_COMPILED: dict[int, tuple[Model, CompiledModel]] = {}  # by id, with the model kept alive
_COMPILED_MAX = 64
_COMPILED_LOCK = threading.Lock()  # a Dask worker runs tasks in several threads


def compile_model(model: Model) -> CompiledModel:
    """The kernels' arrays for ``model``, made once per model object (a batch call or a
    solver reuses them; the arrays are never written)."""
    hit = _COMPILED.get(id(model))
    if hit is not None and hit[0] is model:
        return hit[1]
    c = _compile(model)
    with _COMPILED_LOCK:
        while len(_COMPILED) >= _COMPILED_MAX:
            _COMPILED.pop(next(iter(_COMPILED)))
        _COMPILED[id(model)] = (model, c)
    return c


def _compile(model: Model) -> CompiledModel:
    from numpy.polynomial import chebyshev

    n = len(model.legs)
    width = max([1] + [len(leg.rest_length.coefficients) for leg in model.legs
                       if not isinstance(leg.rest_length, Passive)])
    cheb = np.zeros((n, width))
    chebd = np.zeros((n, width))
    law_T = -np.ones(n)
    for i, leg in enumerate(model.legs):
        law = leg.rest_length
        if not isinstance(law, Passive):
            c = np.asarray(law.coefficients)
            cheb[i, : len(c)] = c
            d = chebyshev.chebder(c) if len(c) > 1 else np.zeros(1)
            chebd[i, : len(d)] = d
            law_T[i] = law.duration
    return CompiledModel(
        feet=np.array([leg.foot for leg in model.legs], dtype=float),
        kleg=np.array([model.k * leg.stiffness for leg in model.legs]),
        law_T=law_T, cheb=cheb, chebd=chebd,
        breaks=np.unique(law_T[law_T > 0]),
        kappa_h=model.kappa_h,
        g_stance=model.g if model.stance_gravity else 0.0,
        g=model.g, beta1=model.beta1, beta2=model.beta2, gain=model.placement_gain,
        rule=st.RULE_FIRST if model.liftoff == "first" else st.RULE_EACH,
        alternate=model.alternate,
        shares=np.array([leg.stiffness for leg in model.legs]),
        par=np.array([model.k, model.g, model.beta1, model.beta2, model.kappa_h,
                      model.placement_gain], dtype=float),
    )


@njit(cache=True)
def stride_kernel(x, want_jac, feet, kleg, law_T, cheb, chebd, breaks, kappa_h, g_stance, g,
                  beta1, beta2, gain, rule, alternate, rtol, atol, t_cap, t_eval, y_eval,
                  x_next, y_lo, jac, piece_leg, piece_side):
    """One stride from x = (v, δ1, δ2). Returns (status, stance time, flight time, leg that
    ended stance, number of Jacobian pieces, number of t_eval outputs filled).

    Piece p is leg ``piece_leg[p]`` ending stance, on ``piece_side[p]`` (−1 before, +1 after)
    of a prescribed law's end time when liftoff coincides with it (0 otherwise)."""
    n = feet.shape[0]
    y0 = np.zeros(6)
    dy0 = np.zeros((6, 3))
    b1 = touchdown_state(x, beta1, beta2, gain, y0, dy0)
    if not np.isfinite(b1):  # a placement law that sends the foot nowhere
        return NONFINITE, 0.0, -1.0, -1, 0, 0
    if y0[4] <= 0.0:  # touching down while moving backwards (conventions: forward strides)
        return REVERSAL, 0.0, -1.0, -1, 0, 0
    rest = np.zeros(n)
    # ∂l_i/∂x of passive rest lengths (through the foot placement); a prescribed law depends
    # on time alone, so its row stays zero
    dl = np.zeros((n, 3))
    for i in range(n):
        q0, q1, q2 = y0[0] - feet[i, 0], y0[1] - feet[i, 1], y0[2] - feet[i, 2]
        rest[i] = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        if law_T[i] < 0.0:
            for j in range(3):
                dl[i, j] = (q0 * dy0[0, j] + q1 * dy0[1, j] + q2 * dy0[2, j]) / rest[i]
    sens = np.empty((6, 3))
    f_lo = np.empty(6)
    roots = np.empty(n)
    active = np.empty(n, dtype=np.bool_)
    status, t_lo, leg, _, n_eval = st.integrate_stance(
        y0, dy0, dl, want_jac, rest, feet, kleg, law_T, cheb, chebd, kappa_h, g_stance, rule, rtol,
        atol, t_cap, breaks, t_eval, y_eval, y_lo, sens, f_lo, roots, active)
    if status != OK:
        return status, t_lo, -1.0, leg, 0, n_eval
    if y_lo[4] <= 0.0:  # lifting off backwards: a bounce back, not a stride (conventions: forward strides)
        return REVERSAL, t_lo, -1.0, leg, 0, n_eval
    dfl = np.zeros((3, 6))
    t_f = flight(y_lo, g, beta2, x_next, dfl)
    if t_f < 0.0:
        return NO_TOUCHDOWN, t_lo, -1.0, leg, 0, n_eval
    if alternate:  # the next stance on the feet's mirror image: δ1 → −δ1 (M ∘ P)
        x_next[1] = -x_next[1]
        for c in range(6):
            dfl[1, c] = -dfl[1, c]
    if not (np.isfinite(x_next[0]) and np.isfinite(x_next[1]) and np.isfinite(x_next[2])
            and x_next[2] < HALF_PI):
        return NONFINITE, t_lo, -1.0, leg, 0, n_eval
    if not want_jac:
        return OK, t_lo, t_f, leg, 0, n_eval

    # does liftoff fall on the end of a prescribed law? then both one-sided pieces
    on_break = False
    for b in range(breaks.shape[0]):
        if abs(t_lo - breaks[b]) <= SIMULTANEOUS:
            on_break = True
    n_pieces = 0
    grad = np.empty(3)
    dyx = np.empty((6, 3))
    for j in range(n):
        if not active[j]:
            continue
        # legs at their rest length and extending at liftoff lift "at once" with it
        q = y_lo[:3] - feet[j]
        qn = q / np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2)
        h_j = st._event_value(j, t_lo, y_lo, rest, feet, law_T, cheb)
        if j != leg and abs(h_j) > SIMULTANEOUS:
            continue
        for side in (-1, 1):
            if side == 1 and not on_break:
                continue
            ldot = 0.0
            if law_T[j] >= 0.0:
                if abs(t_lo - law_T[j]) <= SIMULTANEOUS:  # one-sided rate at the law's end
                    _, ldot = st.rest_length(j, law_T[j], side, law_T, cheb, chebd)
                else:
                    _, ldot = st.rest_length(j, t_lo, -1, law_T, cheb, chebd)
            hdot = qn[0] * y_lo[3] + qn[1] * y_lo[4] + qn[2] * y_lo[5] - ldot
            if hdot <= 0.0:
                continue
            # ∂t_lo/∂x = −∂h_j/∂x / ḣ_j, h_j = ζ_j − l_j (the liftoff surface of leg j)
            for b in range(3):
                dh = qn[0] * sens[0, b] + qn[1] * sens[1, b] + qn[2] * sens[2, b] - dl[j, b]
                grad[b] = -dh / hdot
            # ∂y_lo/∂x = Φ ∂y0/∂x + f ∂t_lo/∂x; J = Dflight · ∂y_lo/∂x (by hand: too small for BLAS)
            for a in range(6):
                for b in range(3):
                    dyx[a, b] = sens[a, b] + f_lo[a] * grad[b]
            big = 0.0
            for a in range(3):
                for b in range(3):
                    acc = 0.0
                    for c in range(6):
                        acc += dfl[a, c] * dyx[c, b]
                    jac[n_pieces, a, b] = acc
                    big = max(big, abs(acc))
            # legs on one liftoff surface (same foot and law) give one piece
            same = False
            for p in range(n_pieces):
                diff = 0.0
                for a in range(3):
                    for b in range(3):
                        diff = max(diff, abs(jac[p, a, b] - jac[n_pieces, a, b]))
                same = same or diff <= 1e-12 * (1.0 + big)
            if same:
                continue
            piece_leg[n_pieces] = j
            piece_side[n_pieces] = side if on_break else 0
            n_pieces += 1
    # a written but duplicate last piece is not a piece: leave nothing stale past n_pieces
    for p in range(n_pieces, jac.shape[0]):
        jac[p, :, :] = np.nan
    if n_pieces == 0:
        return GRAZING, t_lo, t_f, leg, 0, n_eval
    return OK, t_lo, t_f, leg, n_pieces, n_eval


_NO_TIMES = np.empty(0)
_NO_STATES = np.empty((0, 6))


@dataclass(frozen=True)
class _Buffers:
    """Kernel outputs, allocated once per stride map (copied out before they are returned)."""

    x_next: np.ndarray
    y_lo: np.ndarray
    jac: np.ndarray
    piece_leg: np.ndarray
    piece_side: np.ndarray

    @classmethod
    def for_legs(cls, n: int) -> _Buffers:
        return cls(np.empty(3), np.empty(6), np.empty((2 * n, 3, 3)),
                   np.empty(2 * n, dtype=np.int64), np.empty(2 * n, dtype=np.int64))


@dataclass(frozen=True)
class Piece:
    """One smooth piece of a piecewise-smooth stride map.

    Leg ``leg`` ends stance (on ``side`` −1/+1 of a prescribed law's end when liftoff
    coincides with it). Where several legs reach their rest lengths at the same instant
    (conventions: pieces), which one lifts first depends on the direction of the perturbation: each
    gives a piece of its own, with the exact Jacobian of that leg's liftoff surface.

    Attributes
    ----------
    leg : int
        Index in ``Model.legs`` of the leg whose liftoff ends stance on this piece.
    side : int
        −1 (before) or +1 (after) the end time of a prescribed rest-length law when
        liftoff falls on it; 0 otherwise.
    jacobian : ndarray of shape (d, d)
        ∂P/∂x of this piece in the stride's coordinates: d = 2 for (δ1, δ2) (the reduced
        map, eq. 9), d = 3 for (v, δ1, δ2) (the full map, eq. 8). Angles in rad, speeds in
        units of v0, so the (δ1, δ2) block is dimensionless.
    """

    leg: int
    side: int
    jacobian: np.ndarray


@dataclass(frozen=True)
class Stride:
    """One evaluated stride, touchdown to touchdown.

    Units are the model's (see ``Model``): lengths in L0 (the touchdown leg length),
    speeds in v0 (the reference touchdown speed, v = 1), times in L0/v0, angles in rad.
    Axes: x lateral, y forward, z up.

    Attributes
    ----------
    x : ndarray of shape (d,)
        Touchdown state, (δ1, δ2) (d = 2, the reduced map at v = 1) or (v, δ1, δ2)
        (d = 3), δ1 and δ2 the touchdown velocity's angles of eq. (7).
    x_next : ndarray of shape (d,)
        The next touchdown state, same coordinates (for an alternating hopper, measured in
        the frame of the mirrored feet it lands on).
    v_next : float
        Speed at the next touchdown, in v0 (also when ``x`` is reduced).
    stance_time : float
        Time from touchdown to liftoff, in L0/v0.
    flight_time : float
        Time from liftoff to the next touchdown, in L0/v0.
    liftoff_state : ndarray of shape (6,)
        (r, ṙ) at liftoff, with the virtual foot at the origin: position (x, y, z) in L0,
        velocity in v0.
    leg : int
        Index in ``Model.legs`` of the leg whose liftoff ended stance.
    pieces : tuple of Piece
        Every smooth piece's Jacobian at ``x`` (empty unless Jacobians were asked for).
    """

    x: np.ndarray  # touchdown state, (δ1, δ2) or (v, δ1, δ2)
    x_next: np.ndarray  # next touchdown state, same coordinates
    v_next: float  # speed at the next touchdown
    stance_time: float
    flight_time: float
    liftoff_state: np.ndarray  # (r, ṙ) at liftoff, virtual foot at the origin
    leg: int  # the leg whose liftoff ended stance
    pieces: tuple[Piece, ...]  # Jacobians (empty unless asked for)

    @property
    def jacobian(self) -> np.ndarray:
        """The Jacobian of the piece this stride took (the leg that ended stance).

        Returns
        -------
        ndarray of shape (d, d)
            ∂P/∂x of that piece, in the coordinates of ``x``.

        Raises
        ------
        ValueError
            If the stride was evaluated without Jacobians.
        """
        if not self.pieces:
            raise ValueError("this stride was evaluated without Jacobians: use "
                             "StrideMap.evaluate(x, jacobian=True)")
        for p in self.pieces:
            if p.leg == self.leg:
                return p.jacobian
        return self.pieces[0].jacobian


def check_tolerances(owner: str, rtol, atol, time_cap) -> None:
    """The integration tolerances every route accepts: 1e-15 ≤ rtol ≤ 1e-3, 0 < atol ≤ 1e-3,
    a finite time cap > 0."""
    from ._checks import is_number

    for name, value, low in (("rtol", rtol, 1e-15), ("atol", atol, 0.0)):
        if not (is_number(value) and math.isfinite(value)
                and low <= value <= MAX_TOL and value > 0):
            raise ValueError(f"{owner}.{name} = {value!r} must be a number in "
                             f"[{low:g}, {MAX_TOL:g}]" + (" (and > 0)" if low == 0 else ""))
    if not (is_number(time_cap) and math.isfinite(time_cap)
            and time_cap > 0):
        raise ValueError(f"{owner}.time_cap = {time_cap!r} must be a finite number > 0")


class StrideMap:
    """P: touchdown state → next touchdown state, with its exact Jacobian.

    Eq. (8) for x = (v, δ1, δ2) or eq. (9) for x = (δ1, δ2) at v = 1 (the input's length
    decides). P = flight ∘ stance ∘ touchdown: one compiled stance integration to the
    liftoff surface (with the variational equations when a Jacobian is asked for), the
    flight in closed form. The Jacobian is the closed-form derivative of flight times the
    stance's sensitivity, corrected by the saltation term at liftoff; where several legs
    reach their rest lengths at once (conventions: pieces) every smooth piece's Jacobian is given.

    States: v in units of v0 (the reference touchdown speed), δ1 and δ2 in rad (eq. 7),
    with 0 < v ≤ 1000 and −π/2 < δ2 < π/2; the speed at the next touchdown of a reduced
    stride is ``Stride.v_next``.

    Parameters
    ----------
    model : Model
        The hopper.
    rtol : float
        Relative tolerance of the stance integrator (DOP853), in [1e-15, 1e-3];
        default 1e-12.
    atol : float
        Absolute tolerance of the stance integrator, in (0, 1e-3]; default 1e-12.
    time_cap : float
        Longest stance, in L0/v0 (finite, > 0; default 50): a stance that lasts longer
        fails with ``"time_cap"``.

    Attributes
    ----------
    model : Model
        The hopper.
    rtol : float
        Relative integration tolerance.
    atol : float
        Absolute integration tolerance.
    time_cap : float
        Longest stance, in L0/v0.
    dim : int
        The dimension of the map's natural coordinates: 2 for an energy-conserving model,
        (δ1, δ2) of eq. (9); 3 otherwise, (v, δ1, δ2) of eq. (8).

    Raises
    ------
    ValueError
        If ``model`` is not a ``Model`` or a tolerance or the time cap is out of range.

    Examples
    --------
    >>> import numpy as np
    >>> import hopperlab as hl
    >>> P = hl.StrideMap(hl.preset("slip3d", k=10))
    >>> P(np.array([0.0, 0.17])).round(6)           # reduced map, (δ1, δ2) in rad
    array([-0.      ,  0.170496])
    >>> P.jacobian(np.array([0.0, 0.17])).round(6)
    array([[1.118241, 0.      ],
           [0.      , 0.032855]])
    """

    def __init__(self, model: Model, *, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
                 time_cap: float = DEFAULT_TIME_CAP):
        if not isinstance(model, Model):
            raise ValueError(f"model = {model!r} must be a hopperlab Model (hl.preset, "
                             "hl.load_model or hl.Model)")
        check_tolerances("StrideMap", rtol, atol, time_cap)
        self.model = model
        self.rtol, self.atol, self.time_cap = float(rtol), float(atol), float(time_cap)
        self._c = compile_model(model)
        self._buf = b = _Buffers.for_legs(len(model.legs))
        c = self._c
        # the kernel's arguments, gathered once (a call then costs what numba's dispatch does)
        self._model_args = (c.feet, c.kleg, c.law_T, c.cheb, c.chebd, c.breaks, c.kappa_h,
                            c.g_stance, c.g, c.beta1, c.beta2, c.gain, c.rule, c.alternate, self.rtol,
                            self.atol, self.time_cap)
        self._out_args = (b.x_next, b.y_lo, b.jac, b.piece_leg, b.piece_side)
        self._solver = None
        self.dim = 2 if model.conservative else 3

    @property
    def solver(self):
        """The compiled Newton on this map (``_batch.Solver``), made on first use.

        Returns
        -------
        Solver
            Gait solves of this map's model at its tolerances.
        """
        if self._solver is None:
            from ._batch import Solver

            self._solver = Solver(self.model, self.rtol, self.atol, self.time_cap)
        return self._solver

    def _full_state(self, x) -> tuple[np.ndarray, bool]:
        """(v, δ1, δ2) from a reduced or full touchdown state, validated."""
        if not (isinstance(x, np.ndarray) and x.dtype == np.float64):  # else: the hot path
            from ._checks import numbers_array

            arr = numbers_array(x)
            if arr is None:
                raise ValueError(f"touchdown state {x!r} must be real numbers (no bools or "
                                 "strings)")
            x = arr
        if x.shape == (2,):
            d1, d2 = x.tolist()
            v = 1.0
            full = np.array((1.0, d1, d2))
        elif x.shape == (3,):
            v, d1, d2 = x.tolist()
            full = x.copy()
        else:
            raise ValueError(f"touchdown state must be (δ1, δ2) or (v, δ1, δ2), got shape {x.shape}")
        if 0.0 < v <= MAX_SPEED and -HALF_PI < d2 < HALF_PI and -math.inf < d1 < math.inf:
            return full, x.shape == (2,)  # the usual case, in three comparisons
        if not (math.isfinite(v) and math.isfinite(d1) and math.isfinite(d2)):
            raise ValueError(f"touchdown state {x.tolist()} is not finite")
        if not 0.0 < v <= MAX_SPEED:
            raise ValueError(f"touchdown speed v = {v!r} must be in (0, {MAX_SPEED:g}] "
                             "(in units of the design touchdown speed)")
        if not -HALF_PI < d2 < HALF_PI:
            raise ValueError(f"δ2 = {d2!r} must lie in (−π/2, π/2)")
        return full, x.shape == (2,)

    def _kernel(self, full, want_jac, t_eval=_NO_TIMES, y_eval=_NO_STATES):
        status, t_lo, t_f, leg, n_pieces, n_eval = stride_kernel(
            full, want_jac, *self._model_args, t_eval, y_eval, *self._out_args)
        if status != OK:
            where = f" (leg {leg})" if status == NO_LOAD and leg >= 0 else ""
            x = full.tolist()
            raise StrideFailure(REASONS[status], f"stride from {x} failed: "
                                f"{MESSAGES[status]}{where} at t = {t_lo:.6g}", x)
        return t_lo, t_f, leg, n_pieces, n_eval

    def _run(self, x, want_jac, t_eval=None):
        full, reduced = self._full_state(x)
        t_eval = _NO_TIMES if t_eval is None else np.ascontiguousarray(t_eval, dtype=float)
        y_eval = np.empty((len(t_eval), 6))
        t_lo, t_f, leg, n_pieces, n_eval = self._kernel(full, want_jac, t_eval, y_eval)
        b = self._buf
        sl = slice(1, 3) if reduced else slice(0, 3)
        pieces = tuple(Piece(int(b.piece_leg[p]), int(b.piece_side[p]), b.jac[p][sl, sl].copy())
                       for p in range(n_pieces))
        stride = Stride(x=full[sl].copy(), x_next=b.x_next[sl].copy(), v_next=float(b.x_next[0]),
                        stance_time=float(t_lo), flight_time=float(t_f),
                        liftoff_state=b.y_lo.copy(), leg=int(leg), pieces=pieces)
        return stride, y_eval[:n_eval]

    def evaluate(self, x, *, jacobian: bool = False) -> Stride:
        """The stride from ``x`` with its stance time, liftoff state, the leg that ended
        stance and, if asked, the Jacobian of every smooth piece.

        Parameters
        ----------
        x : array_like of shape (2,) or (3,)
            Touchdown state, (δ1, δ2) at v = 1 or (v, δ1, δ2); v in v0, angles in rad.
        jacobian : bool
            Also integrate the variational equations and return every piece's Jacobian
            (``Stride.pieces``).

        Returns
        -------
        Stride
            The stride, in the coordinates of ``x``.

        Raises
        ------
        StrideFailure
            If the stride does not reach a forward touchdown.
        ValueError
            If ``x`` has the wrong shape or lies outside the map's domain.
        """
        return self._run(x, jacobian)[0]

    def __call__(self, x) -> np.ndarray:
        """P(x), the next touchdown state.

        Parameters
        ----------
        x : array_like of shape (2,) or (3,)
            Touchdown state, (δ1, δ2) at v = 1 or (v, δ1, δ2); v in v0, angles in rad.

        Returns
        -------
        ndarray of shape (2,) or (3,)
            The next touchdown state, in the coordinates of ``x``.

        Raises
        ------
        StrideFailure
            If the stride does not reach a forward touchdown.
        ValueError
            If ``x`` has the wrong shape or lies outside the map's domain.
        """
        full, reduced = self._full_state(x)
        self._kernel(full, False)
        return self._buf.x_next[1:].copy() if reduced else self._buf.x_next.copy()

    def step(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(P(x), ∂P/∂x of the piece the stride took) as plain arrays, in x's coordinates: the
        lean call an iteration makes (no ``Stride`` is built).

        Parameters
        ----------
        x : array_like of shape (d,)
            Touchdown state, (δ1, δ2) (d = 2) or (v, δ1, δ2) (d = 3).

        Returns
        -------
        x_next : ndarray of shape (d,)
            The next touchdown state.
        jacobian : ndarray of shape (d, d)
            ∂P/∂x of the piece the stride took (the leg that ended stance).

        Raises
        ------
        StrideFailure
            If the stride does not reach a forward touchdown.
        ValueError
            If ``x`` has the wrong shape or lies outside the map's domain.
        """
        full, reduced = self._full_state(x)
        _, _, leg, n_pieces, _ = self._kernel(full, True)
        b = self._buf
        p = next((i for i in range(n_pieces) if b.piece_leg[i] == leg), 0)
        sl = slice(1, 3) if reduced else slice(0, 3)
        return b.x_next[sl].copy(), b.jac[p][sl, sl].copy()

    def jacobian(self, x) -> np.ndarray:
        """∂P/∂x of the piece the stride takes; ``pieces`` gives every piece.

        Parameters
        ----------
        x : array_like of shape (d,)
            Touchdown state, (δ1, δ2) (d = 2) or (v, δ1, δ2) (d = 3).

        Returns
        -------
        ndarray of shape (d, d)
            The Jacobian, in the coordinates of ``x``.

        Raises
        ------
        StrideFailure
            If the stride does not reach a forward touchdown.
        ValueError
            If ``x`` has the wrong shape or lies outside the map's domain.
        """
        return self.step(x)[1]

    def pieces(self, x) -> tuple[Piece, ...]:
        """Every smooth piece of the map at ``x``: one where the map is smooth, one per leg
        that reaches its rest length at the liftoff instant otherwise (conventions: pieces).

        Parameters
        ----------
        x : array_like of shape (d,)
            Touchdown state, (δ1, δ2) (d = 2) or (v, δ1, δ2) (d = 3).

        Returns
        -------
        tuple of Piece
            Each piece's leg, side and Jacobian, shape (d, d).

        Raises
        ------
        StrideFailure
            If the stride does not reach a forward touchdown.
        ValueError
            If ``x`` has the wrong shape or lies outside the map's domain.
        """
        return self._run(x, True)[0].pieces

    def stance_trajectory(self, x, t) -> np.ndarray:
        """Stance states (r, ṙ) at times ``t`` since touchdown (finite, ≥ 0, ascending; times
        after liftoff are dropped), from the integrator's dense output.

        Parameters
        ----------
        x : array_like of shape (2,) or (3,)
            Touchdown state, (δ1, δ2) at v = 1 or (v, δ1, δ2).
        t : array_like of shape (M,)
            Times since touchdown, in L0/v0.

        Returns
        -------
        ndarray of shape (K, 6)
            (x, y, z, ẋ, ẏ, ż) at the first K ≤ M times (those up to liftoff), the virtual
            foot at the origin: positions in L0, velocities in v0.

        Raises
        ------
        StrideFailure
            If the stride does not reach a forward touchdown.
        ValueError
            If ``t`` is not 1-D, finite, ≥ 0 and ascending, or ``x`` is not a touchdown
            state.
        """
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(t < 0) or np.any(np.diff(t) < 0):
            raise ValueError("stance times t must be a 1-D array of finite times ≥ 0 since "
                             "touchdown, in ascending order")
        return self._run(x, False, t_eval=t)[1]
