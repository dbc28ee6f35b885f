"""The largest step a gait survives: up and down, located on the outcome of whole runs.

A step of height s (conventions: uneven ground) puts every touchdown after the first on
ground s above the reference: the first stride lands with h = s, every later one with h = 0
on the new level. The hopper *recovers* when every one of ``strides`` strides works and the
last changes the touchdown state by at most ``tolerance``: it runs steadily again. For a
passive hopper that is a gait of the same family at the new level's speed, not the old gait
itself (a step changes its energy); the speed it settles at is reported.

The edge is found as a skeptic would: the outcome is first sampled on a grid from 0 outward
(every sample's run batched, stride by stride), then bisected between the last recovering
sample and the first failing one. Success beyond a failure is reported, not hidden: the
edge is that of the interval of recoveries that holds s = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .branch import Branch
from ..maps.batch import BATCH_REASONS
from ..maps.batch import strides as stride_batch
from ..maps.gait import Gait, check_gait
from ..maps.stride import StrideMap
from ..kernels.status import StrideFailure
from ..util.checks import is_number
from ..util.results import Result

NOT_STEADY = "not_steady"  # every stride worked, but the last still moved the state
SAMPLES = 48  # grid samples per direction before the bisection
RESOLUTION = 1e-6  # L0: the bisection's last bracket
MAX_DOWN = 1.0  # L0: the deepest step down tried by default
STRIDES = 200  # strides after a step, by default
TOLERANCE = 1e-6  # the last stride's change that counts as steady, by default


@dataclass(frozen=True, repr=False)
class StepLimit(Result):
    """The largest step of one direction a gait recovers from (``largest_step``).

    Attributes
    ----------
    direction : str
        ``"up"`` or ``"down"``.
    height : float
        The largest step recovered from, in L0 (positive for both directions), to within
        ``resolution``; ``range_end`` where no step in the range failed.
    reason : str
        Why a step just beyond ``height`` fails: a stride's failure reason
        (``BATCH_REASONS``, e.g. ``"no_touchdown"``), ``"not_steady"`` (no steady running
        within ``strides``), or ``""`` where nothing in the range failed.
    failed_stride : int
        The stride (1 = onto the step) that fails just beyond the edge; −1 when none fails.
    settled_speed : float
        The touchdown speed (v0) the hopper settles at after a step of ``height``.
    range_end : float
        The largest step tried (the flight's apex for a step up).
    recovers_beyond : bool
        True if some grid sample beyond the first failure recovers again: the recoveries
        are then not one interval.
    """

    HEADLINE = ('direction', 'height', 'reason')

    direction: str
    height: float
    reason: str
    failed_stride: int
    settled_speed: float
    range_end: float
    recovers_beyond: bool


@dataclass(frozen=True, repr=False)
class StepLimits(Result):
    """The largest steps up and down a gait recovers from (``largest_step``).

    Attributes
    ----------
    gait : Gait
        The gait stepped.
    up, down : StepLimit
        Each direction's limit.
    strides : int
        Strides simulated after each step.
    tolerance : float
        The last stride's largest change (max norm over (v, δ1, δ2)) that counts as steady.
    """

    HEADLINE = ('up', 'down', 'strides')

    gait: Gait
    up: StepLimit
    down: StepLimit
    strides: int
    tolerance: float


FULL_MAP_TOL = 1e-9  # |P(x) − x| of the full map at a gait: periodic with its speed too


def full_state(gait: Gait) -> np.ndarray:
    """The gait's touchdown state (v, δ1, δ2), checked to be a fixed point of the full map.

    A reduced gait (every touchdown at v = 1, eq. 9) of a hopper whose stance has no
    gravity keeps its speed only where its stance is mirror-symmetric. Off the sagittal
    plane (an askew gait, β1 ≠ 0, unequal legs) lift-off is higher or lower than touchdown,
    its speed drifts stride by stride on level ground, and no step or roughness can be
    recovered from: that is refused (``GaitNotFound``) rather than reported as a fall."""
    from ..maps.gait import GaitNotFound

    x = np.asarray(gait.x, dtype=float)
    x = np.concatenate([[1.0], x]) if x.size == 2 else x.copy()
    try:
        drift = float(np.max(np.abs(StrideMap(gait.model)(x) - x)))
    except StrideFailure as e:
        drift, why = math.inf, e.reason
    else:
        why = ""
    if not drift <= FULL_MAP_TOL:
        raise GaitNotFound(
            f"the {gait.branch or ''} gait of {gait.model.name} (δ2 = {gait.delta2:.6g}) is a "
            "gait of the reduced map, every touchdown at speed 1, but not of the full map: "
            + (f"its full stride fails ({why})" if why else
               f"its state moves by {drift:.2g} per stride on level ground")
            + " (its stance has no gravity and is not mirror-symmetric), so steps and rough "
            "ground have no steady running to return to; give it gravity in stance, or a "
            "sagittal gait of a mirror-symmetric hopper", drift)
    return x


def check_options(strides, tolerance, max_down, samples, resolution) -> None:
    """``largest_step``'s options, each in its range (ValueError naming the first that is
    not)."""
    for name, value, low, high in (("strides", strides, 2, 100_000),
                                   ("samples", samples, 2, 10_000)):
        if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool)
                and low <= value <= high):
            raise ValueError(f"largest_step {name} = {value!r} must be a whole number from "
                             f"{low} to {high}")
    ranges: tuple[tuple[str, Any, float, float, bool], ...] = (
        ("tolerance", tolerance, 0.0, 1.0, False), ("max_down", max_down, 0.0, 100.0, False),
        ("resolution", resolution, 1e-12, 1.0, True))
    for label, number, bottom, top, closed in ranges:
        if not (is_number(number) and math.isfinite(number) and number <= top
                and (bottom <= number if closed else bottom < number)):
            raise ValueError(f"largest_step {label} = {number!r} must be a number in "
                             f"{'[' if closed else '('}{bottom:g}, {top:g}]")


def _runs(model, x0: np.ndarray, steps: np.ndarray, strides: int, tolerance: float):
    """Every step's run from the gait state x0, batched stride by stride: (reason, failing
    stride, last state) per step; reason "" where the hopper recovered."""
    n = steps.size
    x = np.repeat(x0[None, :], n, axis=0)
    reason = np.full(n, "", dtype=object)
    stride = np.full(n, -1)
    alive = np.ones(n, bool)
    change = np.zeros(n)
    for k in range(1, strides + 1):
        idx = np.nonzero(alive)[0]
        if idx.size == 0:
            break
        h = steps[idx] if k == 1 else 0.0
        r = stride_batch(model, x[idx], h=h)
        bad = idx[~r.ok]
        reason[bad] = [BATCH_REASONS[int(s)] for s in r.status[~r.ok]]
        stride[bad], alive[bad] = k, False
        good = idx[r.ok]
        assert r.x_next is not None  # a stride batch's
        change[good] = np.max(np.abs(r.x_next[r.ok] - x[good]), axis=1)
        x[good] = r.x_next[r.ok]
        out = good[~((x[good, 0] <= 1e3) & (np.abs(x[good, 2]) < np.pi / 2))]
        reason[out], stride[out], alive[out] = "nonfinite", k, False
    steady = alive & (change <= tolerance)
    reason[alive & ~steady] = NOT_STEADY
    stride[alive & ~steady] = strides
    return reason, stride, x


def _limit(gait, direction, x0, end, strides, tolerance, samples, resolution) -> StepLimit:
    sign = 1.0 if direction == "up" else -1.0
    grid = np.linspace(0.0, end, samples + 1)[1:]
    reason, stride, last = _runs(gait.model, x0, sign * grid, strides, tolerance)
    failed = np.nonzero(reason != "")[0]
    if failed.size == 0:
        return StepLimit(direction, float(end), "", -1, float(last[-1, 0]), float(end), False)
    first = int(failed[0])
    lo = float(grid[first - 1]) if first > 0 else 0.0
    hi = float(grid[first])
    why, where = str(reason[first]), int(stride[first])
    speed = float(last[first - 1, 0]) if first > 0 else float(x0[0])
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:  # the bracket is one rounding step wide
            break
        r, k, x = _runs(gait.model, x0, np.array([sign * mid]), strides, tolerance)
        if r[0]:
            hi, why, where = mid, str(r[0]), int(k[0])
        else:
            lo, speed = mid, float(x[0, 0])
    beyond = bool(np.any(reason[first:] == ""))
    return StepLimit(direction, lo, why, where, speed, float(end), beyond)


def largest_step(gait: Gait, *, strides: int = STRIDES, tolerance: float = TOLERANCE,
                 max_down: float = MAX_DOWN, samples: int = SAMPLES,
                 resolution: float = RESOLUTION) -> StepLimits:
    """The largest single step up and down the gait recovers from (steady running again
    within ``strides`` strides, no stride failing).

    A step of height s puts the first touchdown and every later one on ground s above the
    reference (conventions: uneven ground). A step up can be no higher than the flight's
    apex above touchdown height, so that bounds its range; a step down is tried to
    ``max_down``.

    Parameters
    ----------
    gait : Gait
        A gait (from ``find_gait``); a step is taken from its touchdown state.
    strides : int
        Strides simulated after the step, 2 to 100000.
    tolerance : float
        The last stride's largest change of (v, δ1, δ2) (max norm; v0 and rad) that counts
        as steady running; finite, > 0.
    max_down : float
        The deepest step down tried, in L0 (finite, > 0).
    samples : int
        Grid samples per direction before the bisection, 2 to 10000.
    resolution : float
        The bisection's last bracket, in L0 (finite, > 0).

    Returns
    -------
    StepLimits
        ``up`` and ``down``, each with its height, the failure just beyond it and the speed
        the hopper settles at.

    Raises
    ------
    ValueError
        If ``gait`` is not a Gait, is not stable (it recovers from no step), or an option is
        out of range.
    GaitNotFound
        If the gait is one of the reduced map only (``full_state``).

    Examples
    --------
    >>> import hopperlab as hl
    >>> g = hl.find_gait(hl.preset("kangaroo", k=10), branch="lower")
    >>> s = hl.largest_step(g)
    >>> s.up.reason, round(s.up.height, 4)
    ('no_touchdown', 0.0376)
    """
    check_gait(gait)
    check_options(strides, tolerance, max_down, samples, resolution)
    if not gait.stable:
        raise ValueError(f"the gait is unstable (spectral radius {gait.spectral_radius:.6g}): "
                         "it recovers from no step")
    x0 = full_state(gait)
    z, uz = gait.stride.liftoff_state[2], gait.stride.liftoff_state[5]
    g = gait.model.g
    apex = (z + uz * uz / (2.0 * g) - math.sin(gait.model.beta2)) if g > 0 else float(max_down)
    up = _limit(gait, "up", x0, max(float(apex), resolution), int(strides), tolerance,
                int(samples), resolution)
    down = _limit(gait, "down", x0, float(max_down), int(strides), tolerance, int(samples),
                  resolution)
    return StepLimits(gait, up, down, int(strides), float(tolerance))


@dataclass(frozen=True, repr=False)
class BranchSteps(Result):
    """The largest steps along a branch (``largest_steps``): one row per branch row taken.

    Attributes
    ----------
    branch : Branch
        The branch.
    param : str
        Its parameter.
    p : ndarray of shape (n,)
        The parameter at each row taken.
    rows : int ndarray of shape (n,)
        Those rows' indices in the branch.
    up, down : ndarray of shape (n,)
        The largest step up and down recovered from, in L0; NaN where the gait is unstable.
    reason_up, reason_down : ndarray of shape (n,)
        The failure just beyond each edge (``StepLimit.reason``); ``"unstable"`` where the
        gait recovers from no step.
    """

    HEADLINE = ('param', 'p', 'up', 'down')

    branch: Branch
    param: str
    p: np.ndarray
    rows: np.ndarray
    up: np.ndarray
    down: np.ndarray
    reason_up: np.ndarray
    reason_down: np.ndarray


def largest_steps(branch: Branch, *, every: int = 1, family=None, progress=None,
                  **options) -> BranchSteps:
    """``largest_step`` at every ``every``-th row of ``branch``: the gait of each row (Newton
    from the row's fixed point, on that row's hopper) and its largest steps up and down.

    Parameters
    ----------
    branch : Branch
        A branch (``follow``).
    every : int
        Take every this many rows (1 to 10000), the last row always.
    family : Family or str, optional
        The hopper as a function of the branch's parameter; by default ``family`` of the
        branch's hopper, which knows k, g, β1, β2, κ_h and the placement gain (give the
        preset's name for its shape parameters, such as the kangaroo's D).
    progress : callable, optional
        Called with a line of text, the rows done and the rows to do.
    **options
        Passed to ``largest_step`` (``strides``, ``tolerance``, ``max_down``, ...).

    Returns
    -------
    BranchSteps
        Per row taken: the parameter, both limits (NaN where unstable) and their reasons.

    Raises
    ------
    ValueError
        If ``branch`` is not a Branch, ``every`` is out of range, or an option is.
    """
    from ..hoppers.family import family as family_of
    from ..maps.gait import find_gait

    if not isinstance(branch, Branch):
        raise ValueError(f"branch = {branch!r} must be a Branch (from follow)")
    if not (isinstance(every, (int, np.integer)) and not isinstance(every, bool)
            and 1 <= every <= 10_000):
        raise ValueError(f"every = {every!r} must be a whole number from 1 to 10000")
    check_options(**{"strides": STRIDES, "tolerance": TOLERANCE, "max_down": MAX_DOWN,
                     "samples": SAMPLES, "resolution": RESOLUTION, **options})
    fam = family_of(branch.model if family is None else family)
    rows = np.unique(np.append(np.arange(0, len(branch), int(every)), len(branch) - 1))
    up, down = np.full(rows.size, np.nan), np.full(rows.size, np.nan)
    why_up = np.full(rows.size, "unstable", dtype=object)
    why_down = why_up.copy()
    for j, i in enumerate(rows):
        if progress is not None:
            progress(f"largest steps along {branch.param}", j + 1, rows.size)
        x = branch.x[i]
        model = fam.model_on(x, **{branch.param: float(branch.p[i])})
        gait = find_gait(model, guess=x)
        if not gait.stable:
            continue
        limits = largest_step(gait, **options)
        up[j], down[j] = limits.up.height, limits.down.height
        why_up[j], why_down[j] = limits.up.reason, limits.down.reason
    return BranchSteps(branch, branch.param, branch.p[rows].copy(), rows, up, down, why_up,
                       why_down)
