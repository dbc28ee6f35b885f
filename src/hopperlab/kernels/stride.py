"""The compiled stride, touchdown to touchdown (eqs. 8, 9), and the arrays it reads.

``stride_kernel`` is P = flight ∘ stance ∘ touchdown for one state, with the Jacobian of every
smooth piece (the closed-form derivative of flight times the stance's sensitivity, corrected
by the saltation term at the liftoff surface); ``compile_model`` turns a ``Model`` into what
it reads (``CompiledModel``: the model's record, ``kernels.record``, and its parameters).
The Python stride map around it is ``maps.stride``.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from ..model.model import Model, Passive
from ..util.checks import is_number
from . import stance as st
from .flight import flight, flight_parameters, touchdown_parameters, touchdown_state
from .jit import njit
from .record import ModelRecord, make_record
from .status import GRAZING, NO_TOUCHDOWN, NONFINITE, OK, REVERSAL

DEFAULT_RTOL = 1e-12
DEFAULT_ATOL = 1e-12
DEFAULT_TIME_CAP = 50.0
MAX_SPEED = 1e3  # touchdown speeds above this, in units of the model's own, are not strides
MAX_TOL = 1e-3  # looser integration tolerances give strides that are not worth a fixed point
SIMULTANEOUS = st.SIMULTANEOUS
HALF_PI = math.pi / 2
NPAR = st.NPAR  # the design parameters of ``par``, which the stance's sensitivities carry
GROUND = NPAR  # par[GROUND]: the next touchdown's ground height h above the stance's


def check_tolerances(owner: str, rtol, atol, time_cap) -> None:
    """The integration tolerances every route accepts: 1e-15 ≤ rtol ≤ 1e-3, 0 < atol ≤ 1e-3,
    a finite time cap > 0."""
    for name, value, low in (("rtol", rtol, 1e-15), ("atol", atol, 0.0)):
        if not (is_number(value) and math.isfinite(value)
                and low <= value <= MAX_TOL and value > 0):
            raise ValueError(f"{owner}.{name} = {value!r} must be a number in "
                             f"[{low:g}, {MAX_TOL:g}]" + (" (and > 0)" if low == 0 else ""))
    if not (is_number(time_cap) and math.isfinite(time_cap)
            and time_cap > 0):
        raise ValueError(f"{owner}.time_cap = {time_cap!r} must be a finite number > 0")


@dataclass(frozen=True)
class CompiledModel:
    """What the compiled kernels read of a model: its record and its parameter vector."""

    record: ModelRecord  # feet, shares, laws, liftoff rule ... (kernels.record)
    par: np.ndarray  # (k, g, beta1, beta2, kappa_h, placement_gain, h = 0): a batch's defaults
    legs: int

    def __reduce__(self):  # a record is a pointer: another process makes its own
        raise TypeError("a CompiledModel is not pickled: pickle its Model, and compile_model "
                        "it where it is used")


_COMPILED: dict[int, tuple[Model, CompiledModel]] = {}  # by id, with the model kept alive
_COMPILED_MAX = 64
# records by what they hold (legs, liftoff rule, alternation, stance gravity): the hoppers of
# an atlas row or a branch differ only in their parameter vectors and share one record
_RECORDS: dict[tuple, ModelRecord] = {}
_RECORDS_MAX = 256
_COMPILED_LOCK = threading.Lock()  # a Dask worker runs tasks in several threads


def compile_model(model: Model) -> CompiledModel:
    """The kernels' arrays for ``model``, made once per model object (a batch call or a
    solver reuses them; the arrays are never written), its record once per set of legs and
    rules."""
    hit = _COMPILED.get(id(model))
    if hit is not None and hit[0] is model:
        return hit[1]
    key = (model.legs, model.liftoff, model.alternate, model.stance_gravity)
    record = _RECORDS.get(key)
    if record is None:
        record = _record(model)
    c = CompiledModel(record, np.array([model.k, model.g, model.beta1, model.beta2,
                                        model.kappa_h, model.placement_gain, 0.0], dtype=float),
                      len(model.legs))
    with _COMPILED_LOCK:
        while len(_COMPILED) >= _COMPILED_MAX:
            _COMPILED.pop(next(iter(_COMPILED)))
        _COMPILED[id(model)] = (model, c)
        while len(_RECORDS) >= _RECORDS_MAX:
            _RECORDS.pop(next(iter(_RECORDS)))
        _RECORDS[key] = record
    return c


def _record(model: Model) -> ModelRecord:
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
    return make_record(
        feet=[leg.foot for leg in model.legs], shares=[leg.stiffness for leg in model.legs],
        law_T=law_T, cheb=cheb, chebd=chebd, breaks=np.unique(law_T[law_T > 0]),
        rule=st.RULE_FIRST if model.liftoff == "first" else st.RULE_EACH,
        alternate=model.alternate, stance_gravity=model.stance_gravity)


@njit(cache=True)
def stride_kernel(x, want_jac, m, par, rtol, atol, t_cap, t_eval, y_eval, x_next, y_lo, jac,
                  piece_leg, piece_side):
    """One stride of the model ``m`` (a ``kernels.record.ModelRecord``) at the parameters
    ``par`` = (k, g, beta1, beta2, kappa_h, placement_gain, h) from x = (v, δ1, δ2), the next
    touchdown on ground a height h above the stance's (h = par[GROUND]). Returns
    (status, stance time, flight time, leg that ended stance, number of Jacobian pieces,
    number of t_eval outputs filled).

    Piece p is leg ``piece_leg[p]`` ending stance, on ``piece_side[p]`` (−1 before, +1 after)
    of a prescribed law's end time when liftoff coincides with it (0 otherwise).

    ``jac`` is (pieces, 3, 3): each piece's ∂P/∂x; or (pieces, 3, 10): ∂P/∂x, then ∂P/∂p for
    the six design parameters of ``par``, from the variational equations of the parameters
    too, then ∂P/∂h (the stance does not depend on h: flight's own derivative alone)."""
    feet, law_T, cheb, chebd, breaks = m.feet, m.law_T, m.cheb, m.chebd, m.breaks
    g, beta1, beta2, gain, h = par[1], par[2], par[3], par[5], par[GROUND]
    n = feet.shape[0]
    ncol = jac.shape[2] if want_jac else 3  # 3 (the state) or 10 (and the parameters, h)
    y0 = np.zeros(6)
    dy0 = np.zeros((6, ncol))
    b1 = touchdown_state(x, beta1, beta2, gain, y0, dy0)
    if ncol > 3:
        touchdown_parameters(x, beta1, beta2, gain, dy0)
    if not np.isfinite(b1):  # a placement law that sends the foot nowhere
        return NONFINITE, 0.0, -1.0, -1, 0, 0
    if y0[4] <= 0.0:  # touching down while moving backwards (conventions: forward strides)
        return REVERSAL, 0.0, -1.0, -1, 0, 0
    rest = np.zeros(n)
    # ∂l_i/∂x of passive rest lengths (through the foot placement); a prescribed law depends
    # on time alone, so its row stays zero
    dl = np.zeros((n, ncol))
    for i in range(n):
        q0, q1, q2 = y0[0] - feet[i, 0], y0[1] - feet[i, 1], y0[2] - feet[i, 2]
        rest[i] = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
        if law_T[i] < 0.0:
            for j in range(ncol):
                dl[i, j] = (q0 * dy0[0, j] + q1 * dy0[1, j] + q2 * dy0[2, j]) / rest[i]
    sens = np.empty((6, ncol))
    f_lo = np.empty(6)
    roots = np.empty(n)
    active = np.empty(n, dtype=np.bool_)
    status, t_lo, leg, _, n_eval = st.integrate_stance(
        y0, dy0, dl, want_jac, rest, m, par, rtol, atol, t_cap, t_eval, y_eval, y_lo, sens, f_lo,
        roots, active)
    if ncol > 3:  # the h column: the stance (its touchdown relative to the foot) is h's alone
        sens[:, 3 + NPAR] = 0.0
    if status != OK:
        return status, t_lo, -1.0, leg, 0, n_eval
    if y_lo[4] <= 0.0:  # lifting off backwards: a bounce back, not a stride (conventions: forward strides)
        return REVERSAL, t_lo, -1.0, leg, 0, n_eval
    dfl = np.zeros((3, 6))
    t_f = flight(y_lo, g, beta2, h, x_next, dfl)
    if t_f < 0.0:
        return NO_TOUCHDOWN, t_lo, -1.0, leg, 0, n_eval
    dxp = np.zeros((3, NPAR + 1))
    if ncol > 3:
        flight_parameters(y_lo, g, beta2, h, dxp[:, :NPAR])
        for a in range(3):
            dxp[a, NPAR] = -dfl[a, 2]  # ∂x_next/∂h: the landing sees z − h (kernels.flight)
    if m.alternate:  # the next stance on the feet's mirror image: δ1 → −δ1 (M ∘ P)
        x_next[1] = -x_next[1]
        for c in range(6):
            dfl[1, c] = -dfl[1, c]
        for c in range(NPAR + 1):
            dxp[1, c] = -dxp[1, c]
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
    grad = np.empty(ncol)
    dyx = np.empty((6, ncol))
    for j in range(n):
        if not active[j]:
            continue
        # legs at their rest length and extending at liftoff lift "at once" with it
        q = y_lo[:3] - feet[j]
        qn = q / np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2)
        h_j = st.event_value(j, t_lo, y_lo, rest, feet, law_T, cheb)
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
            for b in range(ncol):
                dh = qn[0] * sens[0, b] + qn[1] * sens[1, b] + qn[2] * sens[2, b] - dl[j, b]
                grad[b] = -dh / hdot
            # ∂y_lo/∂x = Φ ∂y0/∂x + f ∂t_lo/∂x; J = Dflight · ∂y_lo/∂x (by hand: too small for
            # BLAS); the parameters' columns add flight's own ∂x_next/∂p
            for a in range(6):
                for b in range(ncol):
                    dyx[a, b] = sens[a, b] + f_lo[a] * grad[b]
            big = 0.0
            for a in range(3):
                for b in range(ncol):
                    acc = 0.0
                    for c in range(6):
                        acc += dfl[a, c] * dyx[c, b]
                    if b >= 3:
                        acc += dxp[a, b - 3]
                    jac[n_pieces, a, b] = acc
                    big = max(big, abs(acc))
            # legs on one liftoff surface (same foot and law) give one piece
            same = False
            for p in range(n_pieces):
                diff = 0.0
                for a in range(3):
                    for b in range(ncol):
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


NO_TIMES = np.empty(0)
NO_STATES = np.empty((0, 6))
