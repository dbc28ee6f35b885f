"""Many strides or gait solves in one compiled call, parallel over cores.

Each element has its own touchdown state and, optionally, its own k, g, beta1, beta2,
kappa_h and placement_gain; legs, feet and rest-length laws are the model's. A failing element gets a status
code (see ``REASONS``) and NaNs; the others are unaffected.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from functools import partial

import numpy as np

from ..kernels.batch import PARAMS, gaits_kernel, newton_kernel, strides_kernel
from ..kernels.newton import ACCEPT_TOL, MAX_ITER, NEWTON_TOL
from ..kernels.status import OK, REASONS
from ..kernels.stride import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    DEFAULT_TIME_CAP,
    GROUND,
    MAX_SPEED,
    check_tolerances,
    compile_model,
    stride_kernel,
)
from ..model.model import Model
from ..util.checks import is_number, numbers_array, short
from ..util.perthread import PerThread
from ..util.results import Result

BATCH_REASONS = REASONS
"""Status code → short reason, the codes of ``BatchResult.status`` and the reasons of
``StrideFailure.reason``: 0 ``"ok"``, 1 ``"ground"`` (the mass reached the ground in stance),
2 ``"time_cap"`` (no leg unloaded before the stance time cap), 3 ``"no_load"`` (a leg never
loads), 4 ``"step_underflow"``, 5 ``"nonfinite"``, 6 ``"no_touchdown"`` (the flight never reaches
touchdown height on its way down), 7 ``"reversal"`` (a backward touchdown or liftoff), 8 ``"grazing"`` (a grazing
liftoff: no derivative), 9 ``"newton"`` (a gait solve that did not converge)."""
# One parallel kernel at a time per process: each spreads over every core, and numba's
# workqueue threading layer (the fallback where neither OpenMP nor TBB is found) must not be
# entered from two threads at once. Calls from several threads queue here.
PARALLEL = threading.Lock()
# batches of at most this many strides run one after another in the calling thread: waking
# numba's threads for them costs more than they save (about 40 µs on a quiet machine, a
# millisecond or more when the other cores are busy)
SERIAL_MAX = 4


@dataclass(frozen=True, repr=False)
class BatchResult(Result):
    """Per-element results; ``status`` 0 is success, else a code of ``BATCH_REASONS``.

    Returned by ``stride_batch`` and ``gait_batch``. States have d = 2 coordinates
    (δ1, δ2) when the batch was given reduced states, else d = 3 (v, δ1, δ2): v in units of
    v0 (the reference touchdown speed), angles in rad. A failed element holds NaNs and leaves
    the others unaffected.

    Attributes
    ----------
    x : ndarray of shape (n, d)
        The input states of a stride batch, or the fixed points of a gait batch (NaN where
        the solve failed).
    x_next : ndarray of shape (n, d) or None
        The next touchdown states of a stride batch (NaN where failed); None for a gait
        batch.
    status : int ndarray of shape (n,)
        0 where the element succeeded, else its code in ``BATCH_REASONS``.
    jacobians : ndarray of shape (n, P, d, d) or None
        Every smooth piece's Jacobian ∂P/∂x, P = 2 × (number of legs) slots per element,
        NaN beyond ``n_pieces``; None for a stride batch run without Jacobians.
    n_pieces : int ndarray of shape (n,) or None
        How many of the P slots hold a piece (0 where failed); None without Jacobians.
    stance_time : ndarray of shape (n,) or None
        Each stride's stance time in L0/v0 (stride batches; not meaningful where failed).
    residual : ndarray of shape (n,) or None
        Each gait solve's last max |P(x) − x| over the solved coordinates (gait batches).
    iterations : int ndarray of shape (n,) or None
        Newton iterations of each gait solve (gait batches).
    """

    HEADLINE = ('x', 'status')

    x: np.ndarray  # (n, d) input states, or the fixed points of a gait batch
    x_next: np.ndarray | None  # (n, d) next touchdown states (NaN where failed)
    status: np.ndarray  # (n,) int
    jacobians: np.ndarray | None  # (n, P, d, d) every piece (NaN beyond n_pieces)
    n_pieces: np.ndarray | None  # (n,)
    stance_time: np.ndarray | None = None
    residual: np.ndarray | None = None
    iterations: np.ndarray | None = None

    @property
    def ok(self) -> np.ndarray:
        """``status == 0``, shape (n,) bool: the elements that succeeded."""
        return self.status == 0

    @property
    def reasons(self) -> list[str]:
        """Each element's status as its short reason (``"ok"``, ``"reversal"``, ...), n
        strings."""
        return [BATCH_REASONS[int(s)] for s in self.status]

    @property
    def spectral_radius(self) -> np.ndarray:
        """Largest |λ| over every piece, per element (NaN where failed).

        Returns
        -------
        ndarray of shape (n,)
            The spectral radius of the least stable piece of each element.

        Raises
        ------
        ValueError
            If the batch was run without Jacobians.
        """
        if self.jacobians is None:
            raise ValueError("this batch was run without Jacobians: use stride_batch(..., "
                             "jacobian=True) or gait_batch")
        assert self.n_pieces is not None  # given with the Jacobians (stride_batch, gait_batch)
        J = np.where(np.isnan(self.jacobians), 0.0, self.jacobians)
        lam = np.abs(np.linalg.eigvals(J)).max(axis=2)
        P = np.arange(J.shape[1])[None, :]
        lam = np.where(P < self.n_pieces[:, None], lam, -np.inf).max(axis=1)
        return np.where(self.ok, lam, np.nan)


def _prepare(model: Model, X, params: dict | None, compiled=None, h=None):
    if not isinstance(model, Model):
        raise ValueError(f"model = {model!r} must be a hopperlab Model")

    given = numbers_array(X)
    if given is None:
        raise ValueError("states must be real numbers in an array of shape (n, 2) or (n, 3)")
    X = np.atleast_2d(given)
    if X.ndim != 2 or X.shape[1] not in (2, 3) or X.shape[0] == 0:
        raise ValueError(f"states must have shape (n, 2) or (n, 3) with n ≥ 1, got {given.shape}")
    c = compiled or compile_model(model)
    reduced = X.shape[1] == 2
    if reduced and not model.conservative:
        raise ValueError(f"{model.name} does not conserve energy (prescribed rest lengths): "
                         "its states are (v, δ1, δ2), shape (n, 3), not (n, 2)")
    if reduced:
        full = np.empty((len(X), 3))
        full[:, 0] = 1.0
        full[:, 1:] = X
    else:
        full = X.copy()
    n = len(full)
    columns = {}
    heights = None
    if h is not None:
        heights = numbers_array(h)
        if (heights is None or heights.ndim > 1 or heights.size == 0
                or not np.all(np.isfinite(heights))):
            raise ValueError(f"ground heights h = {short(h)} must be a finite number or a 1-D "
                             "array of finite numbers (in leg lengths L0; h > 0 a step up)")
        if reduced and np.any(heights != 0.0):
            raise ValueError("a step (h ≠ 0) changes the touchdown speed: give full states "
                             "(v, δ1, δ2), shape (n, 3), not the reduced (δ1, δ2) of level "
                             "ground")
        heights = heights.ravel()
        n = max(n, heights.size)
    if params:
        unknown = set(params) - set(PARAMS)
        if unknown:
            raise ValueError(f"unknown batch parameter(s) {sorted(unknown)}: allowed are "
                             f"{PARAMS}")

        for name, values in params.items():
            col = numbers_array(values) if values is not None else np.empty(0)
            if col is None:
                col = np.empty((0, 0))
            if col.ndim > 1 or col.size == 0:
                raise ValueError(f"batch parameter {name} = {values!r} must be a number or a "
                                 "1-D array of numbers")
            columns[name] = col.ravel()
        n = max([n] + [col.size for col in columns.values()])
        for name, col in columns.items():
            if col.size not in (1, n):
                raise ValueError(f"batch parameter {name} has {col.size} values where {n} are "
                                 "needed (one per state, or one for all)")
    if len(full) == 1 and n > 1:
        full = np.repeat(full, n, axis=0)
    PAR = np.empty((n, len(c.par)))  # the design parameters, then the ground height
    PAR[:] = c.par
    if heights is not None:
        if heights.size not in (1, n):
            raise ValueError(f"ground heights h has {heights.size} values where {n} are "
                             "needed (one per state, or one for all)")
        PAR[:, GROUND] = heights
    for name, col in columns.items():
        col = np.broadcast_to(col, (n,))
        PAR[:, PARAMS.index(name)] = col
        for v in np.unique(col):  # the Model's own checks, on the first offending value
            try:
                model.with_(**{name: float(v)})
            except ValueError as e:
                raise ValueError(f"batch parameter {e}") from None
    if len(full) != n:
        raise ValueError(f"{len(full)} states but {n} parameter values")
    # one pass for every state's range (NaN fails every comparison); the messages only on failure
    ok = (full[:, 0] > 0) & (full[:, 0] <= MAX_SPEED) & (np.abs(full[:, 2]) < np.pi / 2)
    ok &= np.abs(full[:, 1]) < np.inf
    if not ok.all():
        i = int(np.argmin(ok))
        given = (X[i] if len(X) == n else X[0]).tolist()  # the state as the caller gave it
        v, _, d2 = full[i].tolist()
        if not np.all(np.isfinite(full[i])):
            raise ValueError(f"state {i} = {given} is not finite")
        if not 0.0 < v <= MAX_SPEED:
            raise ValueError(f"state {i} = {given}: v = {v!r} must be in (0, {MAX_SPEED:g}]")
        raise ValueError(f"state {i} = {given}: δ2 = {d2!r} must lie in (−π/2, π/2)")
    return full, reduced, PAR, c


def strides(model: Model, X, *, params: dict | None = None, h=None, jacobian: bool = False,
            rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
            time_cap: float = DEFAULT_TIME_CAP) -> BatchResult:
    """The stride map of ``model`` at every row of ``X`` ((n, 2) reduced or (n, 3) full), with
    per-element parameters ``params`` (arrays of k, g, beta1, beta2, kappa_h, placement_gain,
    broadcast),
    parallel over the cores numba is allowed (``numba.set_num_threads``).

    Public as ``hopperlab.stride_batch``. Each element has its own touchdown state and,
    optionally, its own parameter values; legs, feet and rest-length laws are the model's.
    A failing element gets a status code and NaNs; the others are unaffected.

    Parameters
    ----------
    model : Model
        The hopper.
    X : array_like of shape (n, 2) or (n, 3)
        Touchdown states: (δ1, δ2) at v = 1 (energy-conserving models only) or
        (v, δ1, δ2); v in v0, angles in rad. A single state is repeated to match
        ``params``.
    params : dict, optional
        Per-element values of the Model fields ``k``, ``g``, ``beta1``, ``beta2`` (rad),
        ``kappa_h`` and ``placement_gain`` (rad per v0): each a number for every element or
        a 1-D array with one value per element; the model's own values for the rest.
    h : float or array_like, optional
        The next touchdown's ground height above the stance's, in L0 (h > 0 a step up;
        conventions: uneven ground): a number for every element or one per element; level
        ground when not given. A step changes the touchdown speed, so the states must then
        be full, (v, δ1, δ2).
    jacobian : bool
        Also compute every smooth piece's Jacobian (``BatchResult.jacobians``).
    rtol : float
        Relative tolerance of the stance integrator, in [1e-15, 1e-3]; default
        1e-12.
    atol : float
        Absolute tolerance of the stance integrator, in (0, 1e-3]; default 1e-12.
    time_cap : float
        Longest stance, in L0/v0; default 50.

    Returns
    -------
    BatchResult
        ``x``, ``x_next``, ``status``, ``stance_time`` and, with ``jacobian``, ``jacobians``
        and ``n_pieces``, one row per element.

    Raises
    ------
    ValueError
        If the states are not of shape (n, 2) or (n, 3) or lie outside the map's domain,
        reduced states are given for a model that does not conserve energy, a parameter is
        unknown, has the wrong length or a value the Model refuses, or a tolerance is out
        of range.

    Examples
    --------
    >>> import hopperlab as hl
    >>> r = hl.stride_batch(hl.preset("slip3d"), [[0.0, 0.17], [0.0, 0.5]],
    ...                     params={"k": [10, 20]}, jacobian=True)
    >>> r.x_next.round(6)
    array([[-0.      ,  0.170496],
           [-0.      ,  0.636153]])
    >>> r.reasons, r.spectral_radius.round(6)
    (['ok', 'ok'], array([1.118241, 1.497693]))
    """
    check_tolerances("stride_batch", rtol, atol, time_cap)
    full, reduced, PAR, c = _prepare(model, X, params, h=h)
    X_next, T, status, JAC, NP = run_strides(c, full, PAR, rtol, atol, time_cap, jacobian)
    P = JAC.shape[1]
    sl = slice(1, 3) if reduced else slice(0, 3)
    if not jacobian:
        return BatchResult(full[:, sl], X_next[:, sl], status, None, None, stance_time=T)
    JAC[np.arange(P)[None, :] >= NP[:, None]] = np.nan
    return BatchResult(full[:, sl], X_next[:, sl], status, JAC[:, :, sl, sl], NP, stance_time=T)


def run_strides(c, full: np.ndarray, PAR: np.ndarray, rtol: float, atol: float,
                time_cap: float, jacobian: bool = False):
    """The parallel stride kernel on checked inputs: the compiled model ``c``, full states
    (n, 3) and parameter rows PAR (n, len(PARAMS) + 1: the ground height last). Returns (X_next, stance time, status,
    JAC, n_pieces); JAC is NaN-filled only with ``jacobian``."""
    n, P = len(full), 2 * c.legs
    X_next = np.empty((n, 3))
    T = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    JAC = np.full((n, P, 3, 3), np.nan) if jacobian else np.empty((n, P, 3, 3))
    NP = np.empty(n, dtype=np.int64)
    LEGS = np.empty((n, P), dtype=np.int64)
    SIDES = np.empty((n, P), dtype=np.int64)
    if n <= SERIAL_MAX:  # the same stride kernel, one element after another, in this thread
        y_lo, t_eval, y_eval = np.empty(6), np.empty(0), np.empty((0, 6))
        for e in range(n):
            res = stride_kernel(full[e], jacobian, c.record, PAR[e], rtol, atol, time_cap,
                                t_eval, y_eval, X_next[e], y_lo, JAC[e], LEGS[e], SIDES[e])
            status[e], T[e], NP[e] = res[0], res[1], res[4]
            if res[0] != OK:
                X_next[e] = np.nan
        return X_next, T, status, JAC, NP
    with PARALLEL:
        strides_kernel(full, jacobian, c.record, PAR, rtol, atol, time_cap, X_next, T, status,
                       JAC, NP, LEGS, SIDES)
    return X_next, T, status, JAC, NP


def gaits(model: Model, X0, *, params: dict | None = None, tol: float = NEWTON_TOL,
          max_iter: int = MAX_ITER, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
          time_cap: float = DEFAULT_TIME_CAP, parallel: bool = True,
          compiled=None) -> BatchResult:
    """Fixed points by Newton from every guess in ``X0`` (reduced (n, 2) for conservative
    models, full (n, 3) otherwise), with per-element ``params``; every piece's Jacobian.
    ``parallel=False`` runs the elements one after another without the parallel kernel.

    Public as ``hopperlab.gait_batch``. Newton moves every coordinate of the state (δ1
    included) with the Jacobian of the piece each stride takes, backtracking on failed or
    worse strides; a solve that does not converge gets status ``"newton"`` and NaNs.

    Parameters
    ----------
    model : Model
        The hopper.
    X0 : array_like of shape (n, 2) or (n, 3)
        Starting guesses: (δ1, δ2) for energy-conserving models, else (v, δ1, δ2); v in
        v0, angles in rad. A single guess is repeated to match ``params``.
    params : dict, optional
        Per-element values of ``k``, ``g``, ``beta1``, ``beta2``, ``kappa_h`` and
        ``placement_gain``, as for ``stride_batch``.
    tol : float
        Newton's tolerance on max |P(x) − x|, in (0, 1e-9]; default 1e-12.
    max_iter : int
        Most Newton iterations, 1 to 10000; default 40.
    rtol : float
        Relative tolerance of the stance integrator, in [1e-15, 1e-3]; default
        1e-12.
    atol : float
        Absolute tolerance of the stance integrator, in (0, 1e-3]; default 1e-12.
    time_cap : float
        Longest stance, in L0/v0; default 50.
    parallel : bool
        Run the elements in parallel over the cores numba is allowed.
    compiled : CompiledModel, optional
        The model's kernel arrays, when already made (``kernels.stride.compile_model``).

    Returns
    -------
    BatchResult
        ``x`` (the fixed points), ``status``, ``jacobians``, ``n_pieces``, ``residual`` and
        ``iterations``, one row per element.

    Raises
    ------
    ValueError
        If the guesses or parameters are malformed (as for ``stride_batch``), or ``tol``,
        ``max_iter`` or a tolerance is out of range.

    Examples
    --------
    >>> import hopperlab as hl
    >>> r = hl.gait_batch(hl.preset("slip3d"), [0.0, 0.17], params={"k": [8.0, 10.0, 12.0]})
    >>> r.x.round(6)
    array([[0.      , 0.117471],
           [0.      , 0.170513],
           [0.      , 0.255108]])
    >>> r.spectral_radius.round(4)
    array([1.0797, 1.1185, 1.1852])
    """
    check_tolerances("gait_batch", rtol, atol, time_cap)

    if not (is_number(tol) and math.isfinite(tol) and 0 < tol <= ACCEPT_TOL):
        raise ValueError(f"gait_batch tol = {tol!r} must be a number in (0, {ACCEPT_TOL:g}]")
    if not (isinstance(max_iter, int) and 1 <= max_iter <= 10_000):
        raise ValueError(f"gait_batch max_iter = {max_iter!r} must be an integer from 1 to 10000")
    full, reduced, PAR, c = _prepare(model, X0, params, compiled)
    n, P = len(full), 2 * c.legs
    X_out = np.empty((n, 3))
    status = np.empty(n, dtype=np.int64)
    RES = np.empty(n)
    JAC = np.full((n, P, 3, 3), np.nan)
    NP = np.zeros(n, dtype=np.int64)
    LEGS = np.empty((n, P), dtype=np.int64)
    SIDES = np.empty((n, P), dtype=np.int64)
    ITERS = np.empty(n, dtype=np.int64)
    free = np.arange(1 if reduced else 0, 3)
    if parallel:
        with PARALLEL:
            gaits_kernel(full, free, c.record, PAR, rtol, atol, time_cap, tol, max_iter, X_out,
                         status, RES, JAC, NP, LEGS, SIDES, ITERS)
    else:
        xn, y_lo = np.empty(3), np.empty(6)
        for e in range(n):
            status[e], RES[e], ITERS[e], NP[e] = newton_kernel(
                full[e], free, c.record, PAR[e], rtol, atol, time_cap, tol, max_iter, X_out[e],
                xn, y_lo, JAC[e], LEGS[e], SIDES[e])[:4]
            if status[e] != OK:
                X_out[e] = np.nan
    sl = slice(1, 3) if reduced else slice(0, 3)
    JAC = JAC[:, :, sl, sl]
    JAC[np.arange(P)[None, :] >= NP[:, None]] = np.nan
    return BatchResult(X_out[:, sl], None, status, JAC, NP, residual=RES, iterations=ITERS)


@dataclass(frozen=True)
class SolveBuffers:
    """The compiled Newton's outputs: the last state, its stride and every piece's Jacobian
    (one set per solver and thread)."""

    x: np.ndarray  # (3,) the last iterate (v, δ1, δ2)
    x_next: np.ndarray  # (3,) P(x)
    y_lo: np.ndarray  # (6,) the liftoff state of the stride from x
    jac: np.ndarray  # (P, 3, 3) each piece's Jacobian
    legs: np.ndarray  # (P,) each piece's leg
    sides: np.ndarray  # (P,) each piece's side of a prescribed law's end

    @classmethod
    def for_pieces(cls, P: int) -> SolveBuffers:
        return cls(np.empty(3), np.empty(3), np.empty(6), np.empty((P, 3, 3)),
                   np.empty(P, dtype=np.int64), np.empty(P, dtype=np.int64))


class Solver:
    """Gait solves of one model by the compiled Newton, at per-call parameters, with no
    per-call checks: for loops that checked their model and parameter values once (atlas
    rows, the boundaries between their points, ``find_gait``). States are full (v, δ1, δ2).
    One solver may be called from several threads at once: each has its own buffers."""

    def __init__(self, model: Model, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
                 time_cap: float = DEFAULT_TIME_CAP):
        self.model = model
        self.c = compile_model(model)
        self.reduced = model.conservative
        self.free = np.arange(1 if self.reduced else 0, 3)
        self.par = self.c.par
        self.rtol, self.atol, self.time_cap = rtol, atol, time_cap
        self.P = 2 * len(model.legs)
        self._local = PerThread(partial(SolveBuffers.for_pieces, self.P))

    def __reduce__(self):  # pickled as its model and tolerances (buffers are per process)
        return (Solver, (self.model, self.rtol, self.atol, self.time_cap))

    def buffers(self) -> SolveBuffers:
        """This thread's output buffers."""
        return self._local.get()

    def params(self, **values) -> np.ndarray:
        """The kernel's parameter vector with some Model fields changed."""
        par = self.par.copy()
        for name, v in values.items():
            par[PARAMS.index(name)] = v
        return par

    def run(self, x0, par=None, free=None):
        """The compiled Newton from x0 over ``free`` (default: every coordinate the model's
        map has): its result tuple (see ``kernels.batch.newton_kernel``) and this thread's
        buffers holding the stride at the last iterate."""
        b = self.buffers()
        result = newton_kernel(
            x0, self.free if free is None else free, self.c.record,
            self.par if par is None else par, self.rtol, self.atol, self.time_cap, NEWTON_TOL,
            MAX_ITER, b.x, b.x_next, b.y_lo, b.jac, b.legs, b.sides)
        return result, b

    def solve(self, x0, par=None):
        """(status, x (3,), residual, pieces: list of (leg, side, J (3, 3)))."""
        result, b = self.run(np.asarray(x0, dtype=float), par)
        code, norm, _, npc = result[:4]
        if code != OK:
            return code, None, norm, []
        pieces = [(int(b.legs[i]), int(b.sides[i]), b.jac[i].copy()) for i in range(npc)]
        return code, b.x.copy(), norm, pieces
