"""The stride map P, touchdown to touchdown (eqs. 8, 9), with its exact Jacobian.

P = flight ∘ stance ∘ touchdown. The Jacobian is the closed-form derivative of flight times
the stance's sensitivity Φ·∂y0/∂x (variational equations started from the closed-form
derivative of the touchdown state) corrected by the saltation term at the liftoff surface. Where several legs reach
their rest lengths at once (conventions: pieces) the map is only piecewise smooth and every piece's
Jacobian is returned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import numpy as np

from ..kernels.status import MESSAGES, NO_LOAD, OK, REASONS, StrideFailure
from ..kernels.stride import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    DEFAULT_TIME_CAP,
    GROUND,
    HALF_PI,
    MAX_SPEED,
    NO_STATES,
    NO_TIMES,
    check_tolerances,
    compile_model,
    stride_kernel,
)
from ..model.model import Model
from ..util.checks import is_number
from ..util.perthread import PerThread
from ..util.results import Result


@dataclass(frozen=True)
class _Buffers:
    """Kernel outputs, allocated once per stride map and thread (copied out before they are
    returned)."""

    x_next: np.ndarray
    y_lo: np.ndarray
    jac: np.ndarray
    piece_leg: np.ndarray
    piece_side: np.ndarray

    @classmethod
    def for_legs(cls, n: int) -> _Buffers:
        return cls(np.empty(3), np.empty(6), np.empty((2 * n, 3, 3)),
                   np.empty(2 * n, dtype=np.int64), np.empty(2 * n, dtype=np.int64))


@dataclass(frozen=True, repr=False)
class Piece(Result):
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
    parameters : ndarray of shape (d, 6) or None
        ∂P/∂p of this piece for p = ``PARAMETERS`` (k, g, β1, β2, κ_h, placement gain), from
        the variational equations of the parameters (``StrideMap.pieces(x, parameters=True)``);
        None unless asked for.
    ground : ndarray of shape (d,) or None
        ∂P/∂h, the derivative with respect to the next touchdown's ground height h (in L0;
        conventions: uneven ground), given with ``parameters``; None unless asked for.
    """

    HEADLINE = ('leg', 'side', 'jacobian')

    leg: int
    side: int
    jacobian: np.ndarray
    parameters: np.ndarray | None = None
    ground: np.ndarray | None = None


PARAMETERS = ("k", "g", "beta1", "beta2", "kappa_h", "placement_gain")  # the kernels' par


@dataclass(frozen=True, repr=False)
class Stride(Result):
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

    HEADLINE = ('x', 'x_next', 'stance_time', 'leg')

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
        c = compile_model(model)
        # the kernel's arguments, gathered once (a call then costs what numba's dispatch does)
        self._model_args = (c.record, c.par, self.rtol, self.atol, self.time_cap)
        self._local = PerThread(partial(_Buffers.for_legs, len(model.legs)))  # kernel outputs
        self._solver = None
        self.dim = 2 if model.conservative else 3

    def __reduce__(self):  # pickled as its model and tolerances (buffers are per process)
        return (partial(StrideMap, self.model, rtol=self.rtol, atol=self.atol,
                        time_cap=self.time_cap), ())

    def _buffers(self) -> _Buffers:
        """This thread's output buffers (a map called from several threads at once gives each
        its own, so that no call reads another's results)."""
        return self._local.get()

    @property
    def solver(self):
        """The compiled Newton on this map (``maps.batch.Solver``), made on first use.

        Returns
        -------
        Solver
            Gait solves of this map's model at its tolerances.
        """
        if self._solver is None:
            from .batch import Solver

            self._solver = Solver(self.model, self.rtol, self.atol, self.time_cap)
        return self._solver

    def _full_state(self, x) -> tuple[np.ndarray, bool]:
        """(v, δ1, δ2) from a reduced or full touchdown state, validated."""
        if not (isinstance(x, np.ndarray) and x.dtype == np.float64):  # else: the hot path
            from ..util.checks import numbers_array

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

    def _ground(self, h, reduced: bool) -> np.ndarray:
        """The kernel's parameter vector with the next touchdown's ground at height ``h``."""
        if not (is_number(h) and math.isfinite(h)):
            raise ValueError(f"ground height h = {h!r} must be a finite number (in leg "
                             "lengths L0; h > 0 a step up)")
        if reduced and h != 0.0:
            raise ValueError(f"a step of h = {h!r} changes the touchdown speed: give the full "
                             "state (v, δ1, δ2), not the reduced (δ1, δ2) of level ground")
        par = self._model_args[1].copy()
        par[GROUND] = h
        return par

    def _kernel(self, full, want_jac, t_eval=NO_TIMES, y_eval=NO_STATES, jac=None, par=None):
        b = self._buffers()
        m, p, rtol, atol, t_cap = self._model_args
        status, t_lo, t_f, leg, n_pieces, n_eval = stride_kernel(
            full, want_jac, m, p if par is None else par, rtol, atol, t_cap, t_eval, y_eval,
            b.x_next, b.y_lo, b.jac if jac is None else jac, b.piece_leg, b.piece_side)
        if status != OK:
            where = f" (leg {leg})" if status == NO_LOAD and leg >= 0 else ""
            x = full.tolist()
            raise StrideFailure(REASONS[status], f"stride from {x} failed: "
                                f"{MESSAGES[status]}{where} at t = {t_lo:.6g}", x)
        return t_lo, t_f, leg, n_pieces, n_eval, b

    def _run(self, x, want_jac, t_eval=None, h=None):
        full, reduced = self._full_state(x)
        par = None if h is None else self._ground(h, reduced)
        t_eval = NO_TIMES if t_eval is None else np.ascontiguousarray(t_eval, dtype=float)
        y_eval = np.empty((len(t_eval), 6))
        t_lo, t_f, leg, n_pieces, n_eval, b = self._kernel(full, want_jac, t_eval, y_eval,
                                                           par=par)
        sl = slice(1, 3) if reduced else slice(0, 3)
        pieces = tuple(Piece(int(b.piece_leg[p]), int(b.piece_side[p]), b.jac[p][sl, sl].copy())
                       for p in range(n_pieces))
        stride = Stride(x=full[sl].copy(), x_next=b.x_next[sl].copy(), v_next=float(b.x_next[0]),
                        stance_time=float(t_lo), flight_time=float(t_f),
                        liftoff_state=b.y_lo.copy(), leg=int(leg), pieces=pieces)
        return stride, y_eval[:n_eval]

    def evaluate(self, x, *, jacobian: bool = False, h: float | None = None) -> Stride:
        """The stride from ``x`` with its stance time, liftoff state, the leg that ended
        stance and, if asked, the Jacobian of every smooth piece.

        Parameters
        ----------
        x : array_like of shape (2,) or (3,)
            Touchdown state, (δ1, δ2) at v = 1 or (v, δ1, δ2); v in v0, angles in rad.
        jacobian : bool
            Also integrate the variational equations and return every piece's Jacobian
            (``Stride.pieces``).
        h : float, optional
            The next touchdown's ground height above the stance's, in L0 (h > 0 a step up;
            conventions: uneven ground); level ground when not given. A step changes the
            touchdown speed, so ``x`` must then be the full state (v, δ1, δ2).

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
        return self._run(x, jacobian, h=h)[0]

    def __call__(self, x, h: float | None = None) -> np.ndarray:
        """P(x), the next touchdown state.

        Parameters
        ----------
        x : array_like of shape (2,) or (3,)
            Touchdown state, (δ1, δ2) at v = 1 or (v, δ1, δ2); v in v0, angles in rad.
        h : float, optional
            The next touchdown's ground height above the stance's, in L0 (h > 0 a step up;
            conventions: uneven ground); level ground when not given. A step changes the
            touchdown speed, so ``x`` must then be the full state (v, δ1, δ2).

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
        par = None if h is None else self._ground(h, reduced)
        b = self._kernel(full, False, par=par)[-1]
        return b.x_next[1:].copy() if reduced else b.x_next.copy()

    def step(self, x, h: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(P(x), ∂P/∂x of the piece the stride took) as plain arrays, in x's coordinates: the
        lean call an iteration makes (no ``Stride`` is built).

        Parameters
        ----------
        x : array_like of shape (d,)
            Touchdown state, (δ1, δ2) (d = 2) or (v, δ1, δ2) (d = 3).
        h : float, optional
            The next touchdown's ground height above the stance's, in L0 (h > 0 a step up;
            conventions: uneven ground); level ground when not given. A step changes the
            touchdown speed, so ``x`` must then be the full state (v, δ1, δ2).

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
        par = None if h is None else self._ground(h, reduced)
        _, _, leg, n_pieces, _, b = self._kernel(full, True, par=par)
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

    def pieces(self, x, *, parameters: bool = False, h: float | None = None
               ) -> tuple[Piece, ...]:
        """Every smooth piece of the map at ``x``: one where the map is smooth, one per leg
        that reaches its rest length at the liftoff instant otherwise (conventions: pieces).

        Parameters
        ----------
        x : array_like of shape (d,)
            Touchdown state, (δ1, δ2) (d = 2) or (v, δ1, δ2) (d = 3).
        parameters : bool
            Also each piece's ∂P/∂p for p = ``PARAMETERS`` (k, g, β1, β2, κ_h, placement
            gain), in ``Piece.parameters`` (d × 6): the stance's variational equations carry
            six more columns, and touchdown and flight add their own derivatives; and ∂P/∂h
            in ``Piece.ground`` (flight's own derivative: the stance does not depend on h).
        h : float, optional
            The next touchdown's ground height above the stance's, in L0 (h > 0 a step up;
            conventions: uneven ground); level ground when not given. A step changes the
            touchdown speed, so ``x`` must then be the full state (v, δ1, δ2).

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
        if not parameters:
            return self._run(x, True, h=h)[0].pieces
        full, reduced = self._full_state(x)
        par = None if h is None else self._ground(h, reduced)
        jac = np.empty((2 * len(self.model.legs), 3, 4 + GROUND))  # x, the parameters, h
        _, _, _, n_pieces, _, b = self._kernel(full, True, jac=jac, par=par)
        sl = slice(1, 3) if reduced else slice(0, 3)
        return tuple(Piece(int(b.piece_leg[p]), int(b.piece_side[p]), jac[p, sl, sl].copy(),
                           jac[p, sl, 3:3 + GROUND].copy(), jac[p, sl, 3 + GROUND].copy())
                     for p in range(n_pieces))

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
