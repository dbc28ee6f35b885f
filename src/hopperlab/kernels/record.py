"""The compiled-model record: what every kernel reads of a model, in one argument.

A model reaches the kernels as one ``ModelRecord`` (a numba structref: a pointer, so that
passing it costs no more than passing one array) and a parameter vector ``par`` = (k, g,
beta1, beta2, kappa_h, placement_gain), which a batch sets per element. A new model field
is added here, in ``FIELDS`` and ``make_record``, and read where it is used.

The fields:

    feet (N, 3)     each foot's position (eq. 1), in L0
    shares (N,)     each leg's share of k (leg i's stiffness is k · shares[i])
    law_T (N,)      −1 for a passive leg, else the duration of its prescribed rest length
    cheb (N, M)     each prescribed law's Chebyshev coefficients on [0, law_T[i]]
    chebd (N, M)    their derivative's
    breaks (B,)     the distinct law durations (where a stride's map has two sides)
    rule            kernels.stance.RULE_FIRST or RULE_EACH (how stance ends)
    alternate       the next stance on the feet's mirror image (M ∘ P)
    stance_gravity  gravity acts in stance (the classic SLIP) or not (the paper's eq. 2)

Kernels read the fields once, at their top, into locals: a field read inside a loop would
update the reference count of its array at every read.
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.experimental import structref

from .jit import njit


@structref.register
class ModelRecordType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class ModelRecord(structref.StructRefProxy):
    """A model's compiled record (see the module's docstring); made by ``make_record``."""


FIELDS = (
    ("feet", types.float64[:, ::1]),
    ("shares", types.float64[::1]),
    ("law_T", types.float64[::1]),
    ("cheb", types.float64[:, ::1]),
    ("chebd", types.float64[:, ::1]),
    ("breaks", types.float64[::1]),
    ("rule", types.int64),
    ("alternate", types.boolean),
    ("stance_gravity", types.boolean),
)
RECORD_TYPE = ModelRecordType(list(FIELDS))
structref.define_boxing(ModelRecordType, ModelRecord)


@njit(cache=True)
def new_record(feet, shares, law_T, cheb, chebd, breaks, rule, alternate, stance_gravity):
    m = structref.new(RECORD_TYPE)
    m.feet = feet
    m.shares = shares
    m.law_T = law_T
    m.cheb = cheb
    m.chebd = chebd
    m.breaks = breaks
    m.rule = rule
    m.alternate = alternate
    m.stance_gravity = stance_gravity
    return m


def make_record(feet, shares, law_T, cheb, chebd, breaks, rule: int, alternate: bool,
                stance_gravity: bool) -> ModelRecord:
    """The record of these arrays (copied, C-ordered float64, so that every model has the one
    record type and no kernel is compiled twice)."""

    def arr(a):
        return np.array(a, dtype=np.float64, order="C", copy=True)

    return new_record(arr(feet), arr(shares), arr(law_T), arr(cheb), arr(chebd), arr(breaks),
                int(rule), bool(alternate), bool(stance_gravity))
