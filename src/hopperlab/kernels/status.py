"""How a stride, a gait solve or an atlas point ends: one enumeration for the compiled kernels,
the stride map, the batches, the atlases and every report.

A failed stride is a result with a reason, not an exception from deep inside: the kernels
return one of these codes (as plain integers, which numba compiles as constants),
:class:`~hopperlab.StrideFailure` carries its short name, and batch and atlas results hold the
codes per element. ``Stop`` says why a compiled Newton stopped (the detail of ``NEWTON``).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Status(IntEnum):
    """The outcome of a stride, a gait solve or an atlas point; ``reason`` is its short name
    (the value of ``StrideFailure.reason`` and of ``BatchResult.reasons``), ``message`` one
    line saying what happened."""

    NOT_COMPUTED = -1  # an atlas point whose block has not been written yet
    OK = 0
    GROUND = 1  # the mass reached the ground during stance
    TIME_CAP = 2  # no leg unloaded before the stance time cap
    NO_LOAD = 3  # a leg is extending or longer than its rest length at touchdown: never loads
    STEP_UNDERFLOW = 4  # the integrator's step size fell below rounding
    NONFINITE = 5  # the state became non-finite
    NO_TOUCHDOWN = 6  # the flight never reaches touchdown height on its way down
    REVERSAL = 7  # a touchdown or liftoff velocity points backwards (conventions: forward strides)
    GRAZING = 8  # liftoff tangent to the rest-length surface: the map has no derivative there
    NEWTON = 9  # a gait solve that did not converge
    NO_GAIT = 10  # an atlas branch has no gait here (beyond its fold): a result, not a failure

    @property
    def reason(self) -> str:
        return self.name.lower()

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    Status.NOT_COMPUTED: "not computed yet",
    Status.OK: "ok",
    Status.GROUND: "the mass reached the ground during stance",
    Status.TIME_CAP: "no leg unloaded before the stance time cap",
    Status.NO_LOAD: "a leg is extending at touchdown, or longer than its rest length, and never loads",
    Status.STEP_UNDERFLOW: "the stance integrator's step size fell below rounding",
    Status.NONFINITE: "the state became non-finite",
    Status.NO_TOUCHDOWN: "the flight never reaches touchdown height on its way down",
    Status.REVERSAL: "the body moves backwards (a bounce back along the leg), not a forward stride",
    Status.GRAZING: "the leg reaches its rest length without extending (grazing liftoff): "
                    "the stride map has no derivative here",
    Status.NEWTON: "Newton's method did not converge",
    Status.NO_GAIT: "the branch has no gait here",
}


class Stop(IntEnum):
    """Why a compiled Newton stopped (``NONE``: it converged); ``OUTSIDE`` marks a trial state
    outside the map's domain (not evaluated)."""

    OUTSIDE = -1
    NONE = 0
    FIRST_FAILS = 1  # the first evaluation fails
    SINGULAR = 2  # the Jacobian is singular
    NO_DECREASE = 3  # no step reduces the residual
    MAX_ITERATIONS = 4  # no convergence within the iteration limit
    APEX = 5  # a graze at the apex of the flight, not a gait (kernels.newton)


# the codes as plain integers, for the kernels (numba reads module globals as constants)
(NOT_COMPUTED, OK, GROUND, TIME_CAP, NO_LOAD, STEP_UNDERFLOW, NONFINITE, NO_TOUCHDOWN, REVERSAL,
 GRAZING, NEWTON, NO_GAIT) = (int(s) for s in Status)
OUTSIDE = int(Stop.OUTSIDE)
FIRST_FAILS, SINGULAR, NO_DECREASE, MAX_ITERATIONS, APEX = (int(s) for s in Stop if s > 0)

# what a stride or a gait solve can end with (0 to 9), code → short reason and → message
REASONS = {int(s): s.reason for s in Status if OK <= s <= NEWTON}
MESSAGES = {int(s): s.message for s in Status if GROUND <= s <= NEWTON}
CODES = {s.reason: int(s) for s in Status}  # a short reason to its code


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
