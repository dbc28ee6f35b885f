"""Many strides or gait solves in one compiled call, parallel over cores.

Each element has its own touchdown state and, optionally, its own k, g, beta1, beta2,
kappa_h and placement_gain; legs, feet and rest-length laws are the model's. A failing element gets a status
code (see ``REASONS``) and NaNs; the others are unaffected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ._jit import njit, prange

from ._model import Model
from ._newton import ACCEPT_TOL, BACKTRACKS, GRAZE, GRAZE_REL, MAX_ITER, NEWTON_TOL, RISE_MIN
from ._status import NEWTON as NEWTON_FAILED
from ._status import OK, REASONS
from ._stride import (DEFAULT_ATOL, DEFAULT_RTOL, DEFAULT_TIME_CAP, MAX_SPEED, check_tolerances,
                      compile_model, stride_kernel)

BATCH_REASONS = REASONS
"""Status code → short reason, the codes of ``BatchResult.status`` and the reasons of
``StrideFailure.reason``: 0 ``"ok"``, 1 ``"ground"`` (the mass reached the ground in stance),
2 ``"time_cap"`` (no leg unloaded before the stance time cap), 3 ``"no_load"`` (a leg never
loads), 4 ``"step_underflow"``, 5 ``"nonfinite"``, 6 ``"no_touchdown"`` (the flight never comes
back down), 7 ``"reversal"`` (a backward touchdown or liftoff), 8 ``"grazing"`` (a grazing
liftoff: no derivative), 9 ``"newton"`` (a gait solve that did not converge)."""
PARAMS = ("k", "g", "beta1", "beta2", "kappa_h", "placement_gain")


@njit(cache=True, inline="always")
def _one(x, want_jac, shares, feet, law_T, cheb, chebd, breaks, par, stance_gravity, rule, alternate, rtol,
         atol, t_cap, x_next, y_lo, jac, legs, sides, kleg):
    """One stride with element parameters par = (k, g, beta1, beta2, kappa_h, placement_gain)."""
    for i in range(shares.shape[0]):
        kleg[i] = par[0] * shares[i]
    g_s = par[1] if stance_gravity else 0.0
    return stride_kernel(x, want_jac, feet, kleg, law_T, cheb, chebd, breaks, par[4], g_s, par[1],
                         par[2], par[3], par[5], rule, alternate, rtol, atol, t_cap, np.empty(0),
                         np.empty((0, 6)),
                         x_next, y_lo, jac, legs, sides)


@njit(cache=True, parallel=True)
def _strides(X, want_jac, shares, feet, law_T, cheb, chebd, breaks, PAR, stance_gravity, rule, alternate,
             rtol, atol, t_cap, X_next, T, status, JAC, NP, LEGS, SIDES):
    n = X.shape[0]
    for e in prange(n):
        kleg = np.empty(shares.shape[0])
        y_lo = np.empty(6)
        res = _one(X[e], want_jac, shares, feet, law_T, cheb, chebd, breaks, PAR[e],
                   stance_gravity, rule, alternate, rtol, atol, t_cap, X_next[e], y_lo, JAC[e], LEGS[e],
                   SIDES[e], kleg)
        status[e] = res[0]
        T[e] = res[1]
        NP[e] = res[4]
        if res[0] != OK:
            X_next[e, :] = np.nan


@njit(cache=True, inline="always")
def _solve(A, b, n, out):
    """out = A⁻¹ b for n ≤ 3 by Gaussian elimination with partial pivoting; False if singular."""
    M = np.empty((3, 4))
    for i in range(n):
        for j in range(n):
            M[i, j] = A[i, j]
        M[i, n] = b[i]
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(M[r, c]) > abs(M[p, c]):
                p = r
        if M[p, c] == 0.0:
            return False
        for j in range(n + 1):
            M[c, j], M[p, j] = M[p, j], M[c, j]
        for r in range(c + 1, n):
            f = M[r, c] / M[c, c]
            for j in range(c, n + 1):
                M[r, j] -= f * M[c, j]
    for i in range(n - 1, -1, -1):
        acc = M[i, n]
        for j in range(i + 1, n):
            acc -= M[i, j] * out[j]
        out[i] = acc / M[i, i]
    return True


# why a compiled Newton stopped without a gait (``newton``'s ``why``)
FIRST_FAILS, SINGULAR, NO_DECREASE, MAX_ITERATIONS, APEX = 1, 2, 3, 4, 5
OUTSIDE = -1  # ``failed`` for trial states outside the map's domain (v, δ2 out of range)


@njit(cache=True)
def newton(x0, free, shares, feet, law_T, cheb, chebd, breaks, par, stance_gravity, rule, alternate,
           rtol, atol, t_cap, tol, max_iter, x, xn, y_lo, jac, legs, sides):
    """Newton on P(x) − x over the coordinates ``free`` of x = (v, δ1, δ2) from ``x0``, with
    the Jacobian of the piece each stride takes, backtracking on failed or worse strides.

    Fills ``x`` and, from the stride at x: ``xn`` = P(x), ``y_lo`` and every piece's
    Jacobian. Returns (status, residual, iterations, pieces, stance time, flight time, leg
    that ended stance, why it stopped (0, or FIRST_FAILS ...), the last failed stride's
    status)."""
    d = free.shape[0]
    kleg = np.empty(shares.shape[0])
    x_try = np.empty(3)
    A = np.empty((3, 3))
    r = np.empty(3)
    dx = np.zeros(3)
    for i in range(3):
        x[i] = x0[i]
    res = _one(x, True, shares, feet, law_T, cheb, chebd, breaks, par, stance_gravity, rule, alternate,
               rtol, atol, t_cap, xn, y_lo, jac, legs, sides, kleg)
    code = res[0]
    if code != OK:
        return code, np.inf, 0, 0, 0.0, 0.0, -1, FIRST_FAILS, code
    norm = np.inf
    it = 0
    why = 0
    failed = OK
    while it < max_iter:
        norm = 0.0
        for i in range(d):
            r[i] = -(xn[free[i]] - x[free[i]])
            norm = max(norm, abs(r[i]))
        if norm <= tol:
            break
        taken = 0  # the piece of the leg that ended stance
        for p in range(res[4]):
            if legs[p] == res[3]:
                taken = p
                break
        for i in range(d):
            for j in range(d):
                A[i, j] = jac[taken, free[i], free[j]] - (1.0 if i == j else 0.0)
        if not _solve(A, r, d, dx):
            why = SINGULAR
            break
        lam = 1.0
        accepted = False
        failed = OK  # why this iteration's trials failed, if they did
        for _ in range(BACKTRACKS):
            for i in range(3):
                x_try[i] = x[i]
            for i in range(d):
                x_try[free[i]] = x[free[i]] + lam * dx[i]
            if not (0.0 < x_try[0] <= MAX_SPEED and abs(x_try[2]) < 0.5 * np.pi):
                failed = OUTSIDE  # not a touchdown state: not evaluated
                lam *= 0.5
                continue
            res = _one(x_try, True, shares, feet, law_T, cheb, chebd, breaks, par, stance_gravity,
                       rule, alternate, rtol, atol, t_cap, xn, y_lo, jac, legs, sides, kleg)
            if res[0] == OK:
                n_try = 0.0
                for i in range(d):
                    n_try = max(n_try, abs(xn[free[i]] - x_try[free[i]]))
                if n_try < norm or n_try <= tol:
                    accepted = True
                    break
            else:
                failed = res[0]
            lam *= 0.5
        it += 1
        if not accepted:  # no step reduces the residual: at rounding, or lost
            why = NO_DECREASE
            break
        for i in range(3):
            x[i] = x_try[i]
    if why == 0 and not norm <= tol:  # iterations ran out
        why = MAX_ITERATIONS
    if why != 0:  # the buffers hold a trial's stride: the outputs are x's
        res = _one(x, True, shares, feet, law_T, cheb, chebd, breaks, par, stance_gravity, rule, alternate,
                   rtol, atol, t_cap, xn, y_lo, jac, legs, sides, kleg)
        norm = 0.0
        for i in range(d):
            norm = max(norm, abs(xn[free[i]] - x[free[i]]))
        code = NEWTON_FAILED if norm > ACCEPT_TOL else OK
        if code == OK:
            why = 0
    if code == OK and not ((x[0] * math.sin(x[2])) ** 2 > 2.0 * par[1] * RISE_MIN
                           and res[1] > GRAZE and norm <= GRAZE_REL * x[2]):
        code, why = NEWTON_FAILED, APEX  # a graze at the flight's apex, not a gait (_newton)
    return code, norm, it, (res[4] if code == OK else 0), res[1], res[2], res[3], why, failed


@njit(cache=True, parallel=True)
def _gaits(X0, free, shares, feet, law_T, cheb, chebd, breaks, PAR, stance_gravity, rule, alternate,
           rtol, atol, t_cap, tol, max_iter, X_out, status, RES, JAC, NP, LEGS, SIDES, ITERS):
    for e in prange(X0.shape[0]):
        xn = np.empty(3)
        y_lo = np.empty(6)
        res = newton(X0[e], free, shares, feet, law_T, cheb, chebd, breaks, PAR[e],
                     stance_gravity, rule, alternate, rtol, atol, t_cap, tol, max_iter, X_out[e], xn, y_lo,
                     JAC[e], LEGS[e], SIDES[e])
        code, norm, it, npc = res[0], res[1], res[2], res[3]
        status[e] = code
        RES[e] = norm
        NP[e] = npc
        ITERS[e] = it
        if code != OK:
            X_out[e, :] = np.nan


@dataclass(frozen=True)
class BatchResult:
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
        J = np.where(np.isnan(self.jacobians), 0.0, self.jacobians)
        lam = np.abs(np.linalg.eigvals(J)).max(axis=2)
        P = np.arange(J.shape[1])[None, :]
        lam = np.where(P < self.n_pieces[:, None], lam, -np.inf).max(axis=1)
        return np.where(self.ok, lam, np.nan)


def _prepare(model: Model, X, params: dict | None, compiled=None):
    if not isinstance(model, Model):
        raise ValueError(f"model = {model!r} must be a hopperlab Model")
    from ._checks import numbers_array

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
    if params:
        unknown = set(params) - set(PARAMS)
        if unknown:
            raise ValueError(f"unknown batch parameter(s) {sorted(unknown)}: allowed are "
                             f"{PARAMS}")
        from ._checks import numbers_array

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
    PAR = np.empty((n, len(PARAMS)))
    PAR[:] = c.par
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
    return full, reduced, PAR, c, c.shares


def strides(model: Model, X, *, params: dict | None = None, jacobian: bool = False,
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
    full, reduced, PAR, c, shares = _prepare(model, X, params)
    n, P = len(full), 2 * len(shares)
    X_next = np.empty((n, 3))
    T = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    JAC = np.full((n, P, 3, 3), np.nan) if jacobian else np.empty((n, P, 3, 3))
    NP = np.empty(n, dtype=np.int64)
    LEGS = np.empty((n, P), dtype=np.int64)
    SIDES = np.empty((n, P), dtype=np.int64)
    _strides(full, jacobian, shares, c.feet, c.law_T, c.cheb, c.chebd, c.breaks, PAR,
             model.stance_gravity, c.rule, c.alternate, rtol, atol, time_cap, X_next, T, status, JAC, NP,
             LEGS, SIDES)
    sl = slice(1, 3) if reduced else slice(0, 3)
    if not jacobian:
        return BatchResult(full[:, sl], X_next[:, sl], status, None, None, stance_time=T)
    JAC[np.arange(P)[None, :] >= NP[:, None]] = np.nan
    return BatchResult(full[:, sl], X_next[:, sl], status, JAC[:, :, sl, sl], NP, stance_time=T)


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
        The model's kernel arrays, when already made (``_stride.compile_model``).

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
    from ._checks import is_number

    if not (is_number(tol) and math.isfinite(tol) and 0 < tol <= ACCEPT_TOL):
        raise ValueError(f"gait_batch tol = {tol!r} must be a number in (0, {ACCEPT_TOL:g}]")
    if not (isinstance(max_iter, int) and 1 <= max_iter <= 10_000):
        raise ValueError(f"gait_batch max_iter = {max_iter!r} must be an integer from 1 to 10000")
    full, reduced, PAR, c, shares = _prepare(model, X0, params, compiled)
    n, P = len(full), 2 * len(shares)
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
        _gaits(full, free, shares, c.feet, c.law_T, c.cheb, c.chebd, c.breaks, PAR,
               model.stance_gravity, c.rule, c.alternate, rtol, atol, time_cap, tol, max_iter, X_out, status,
               RES, JAC, NP, LEGS, SIDES, ITERS)
    else:
        xn, y_lo = np.empty(3), np.empty(6)
        for e in range(n):
            status[e], RES[e], ITERS[e], NP[e] = newton(
                full[e], free, shares, c.feet, c.law_T, c.cheb, c.chebd, c.breaks, PAR[e],
                model.stance_gravity, c.rule, c.alternate, rtol, atol, time_cap, tol, max_iter, X_out[e],
                xn, y_lo, JAC[e], LEGS[e], SIDES[e])[:4]
            if status[e] != OK:
                X_out[e] = np.nan
    sl = slice(1, 3) if reduced else slice(0, 3)
    JAC = JAC[:, :, sl, sl]
    JAC[np.arange(P)[None, :] >= NP[:, None]] = np.nan
    return BatchResult(X_out[:, sl], None, status, JAC, NP, residual=RES, iterations=ITERS)


class Solver:
    """Gait solves of one model by the compiled Newton, at per-call parameters, with no
    per-call checks: for loops that checked their model and parameter values once (atlas
    rows, the boundaries between their points, ``find_gait``). States are full (v, δ1, δ2)."""

    def __init__(self, model: Model, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
                 time_cap: float = DEFAULT_TIME_CAP):
        self.model = model
        self.c = compile_model(model)
        self.shares = self.c.shares
        self.reduced = model.conservative
        self.free = np.arange(1 if self.reduced else 0, 3)
        self.par = self.c.par
        self.rtol, self.atol, self.time_cap = rtol, atol, time_cap
        P = 2 * len(model.legs)
        self.P = P
        self._x = np.empty(3)
        self._xn = np.empty(3)
        self._y_lo = np.empty(6)
        self._jac = np.empty((P, 3, 3))
        self._legs = np.empty(P, dtype=np.int64)
        self._sides = np.empty(P, dtype=np.int64)

    def params(self, **values) -> np.ndarray:
        """The kernel's parameter vector with some Model fields changed."""
        par = self.par.copy()
        for name, v in values.items():
            par[PARAMS.index(name)] = v
        return par

    def run(self, x0, par=None, free=None):
        """The compiled Newton from x0 over ``free`` (default: every coordinate the model's
        map has); its result tuple (see ``newton``), the buffers holding the stride at x."""
        c = self.c
        return newton(
            x0, self.free if free is None else free, self.shares, c.feet, c.law_T, c.cheb,
            c.chebd, c.breaks, self.par if par is None else par, self.model.stance_gravity,
            c.rule, c.alternate, self.rtol, self.atol, self.time_cap, NEWTON_TOL, MAX_ITER, self._x,
            self._xn, self._y_lo, self._jac, self._legs, self._sides)

    def solve(self, x0, par=None):
        """(status, x (3,), residual, pieces: list of (leg, side, J (3, 3)))."""
        code, norm, _, npc = self.run(np.asarray(x0, dtype=float), par)[:4]
        if code != OK:
            return code, None, norm, []
        pieces = [(int(self._legs[i]), int(self._sides[i]), self._jac[i].copy())
                  for i in range(npc)]
        return code, self._x.copy(), norm, pieces
