"""How a periodic gait answers a perturbation: stride by stride, and over a grid (a basin)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..maps.batch import strides as stride_batch
from ..maps.gait import Gait, check_gait
from ..maps.simulate import Simulation, simulate
from ..util.results import Result

ROUNDOFF = 1e-9  # distances at or below this fraction of the start distance are round-off


@dataclass(frozen=True, repr=False)
class Response(Result):
    """How a gait answers one perturbation, stride by stride (``perturbation_response``).

    Attributes
    ----------
    gait : Gait
        The gait perturbed.
    simulation : Simulation
        The simulated strides from the perturbed state.
    distance : ndarray of shape (S + 1,)
        |x_n − x*| (max norm; rad, and v0 for v) at each touchdown reached, from n = 0.
    contraction : float
        The measured distance ratio per stride (NaN: not measurable), see
        ``measured_contraction``; to compare with ``spectral_radius``.
    """

    HEADLINE = ('contraction', 'distance')

    gait: Gait
    simulation: Simulation
    distance: np.ndarray  # |x_n − x*| (max norm) at each touchdown reached, from n = 0
    contraction: float  # measured distance ratio per stride (NaN: not measurable), see below

    @property
    def spectral_radius(self) -> float:
        """The gait's spectral radius, the contraction the eigenvalues predict."""
        return self.gait.spectral_radius


def measured_contraction(distance, tail: int = 10) -> float:
    """The distance ratio per stride, (d_b / d_a)^(1/(b − a)), measured only where the
    distance is well above round-off.

    A stride counts while its distance to the gait exceeds ``ROUNDOFF`` (1e-9) times the
    start distance d_0: a perturbation that has shrunk below that is a few rounding errors of
    the fixed point and of the stride map, and their ratio says nothing about the gait. The
    window is the last ``tail`` strides (or fewer) of the leading run of strides that count,
    b its last stride and a = max(0, b − tail). NaN ("not measurable") when d_0 is zero or not
    finite (no perturbation) or the window holds less than one stride."""
    if not (isinstance(tail, (int, np.integer)) and tail >= 1):
        raise ValueError(f"tail = {tail!r} must be a whole number ≥ 1")
    d = np.asarray(distance, dtype=float)
    if d.size < 2 or not (np.isfinite(d[0]) and d[0] > 0.0):
        return float("nan")
    counts = np.isfinite(d) & (d > ROUNDOFF * d[0])
    below = np.nonzero(~counts)[0]
    b = int(below[0]) - 1 if below.size else d.size - 1
    a = max(0, b - int(tail))
    if b - a < 1:
        return float("nan")
    return float((d[b] / d[a]) ** (1.0 / (b - a)))


def perturbation_response(gait: Gait, delta, strides: int = 20, *, tail: int = 10) -> Response:
    """Simulate ``strides`` strides from the gait's fixed point plus ``delta`` and measure the
    contraction per stride over the last ``tail`` (≥ 1) strides at which the distance to the
    gait is still above round-off (more than 1e-9 times the start distance); NaN when it
    cannot be measured (no perturbation, or the distance is round-off already after the
    first stride). See ``measured_contraction``.

    ``delta`` is in the gait's coordinates, or (v, δ1, δ2) for a reduced gait, which then runs
    the full physics from (1, δ1*, δ2*) + delta.

    Parameters
    ----------
    gait : Gait
        The gait (from ``find_gait`` or ``find_gaits``).
    delta : array_like of shape (d,) or (3,)
        The perturbation: in the gait's coordinates (d = 2: (δ1, δ2); d = 3:
        (v, δ1, δ2)), or (v, δ1, δ2) for a reduced gait; finite, |δ1|, |δ2| ≤ 1.5 rad and
        |v| ≤ 10 v0.
    strides : int
        Strides to simulate.
    tail : int
        The most strides (≥ 1) the contraction is measured over.

    Returns
    -------
    Response
        The simulation, the distance to the gait at each touchdown and the measured
        contraction per stride.

    Raises
    ------
    ValueError
        If ``gait`` is not a Gait, ``delta`` is out of range or of the wrong length, or
        ``tail`` is not a whole number ≥ 1.

    Examples
    --------
    >>> import hopperlab as hl
    >>> gait = hl.find_gait(hl.preset("rhex", k=10), branch="lower")
    >>> r = hl.perturbation_response(gait, [0.01, 0.0], strides=20)
    >>> round(r.contraction, 4), round(r.spectral_radius, 4)
    (0.3667, 0.3667)
    """
    check_gait(gait)
    if not (isinstance(tail, (int, np.integer)) and tail >= 1):
        raise ValueError(f"tail = {tail!r} must be a whole number ≥ 1")
    delta = np.asarray(delta, dtype=float)
    if delta.ndim != 1 or not np.all(np.isfinite(delta)) or np.any(np.abs(delta[-2:]) > 1.5) \
            or (delta.size == 3 and abs(delta[0]) > 10.0):
        raise ValueError(f"perturbation {delta.tolist()} must be finite, with |δ1|, |δ2| ≤ 1.5 "
                         "and |v| ≤ 10")
    if delta.shape == gait.x.shape:
        x_star = gait.x
    elif delta.shape == (3,):
        x_star = np.array([1.0, *gait.x])
    else:
        raise ValueError(f"perturbation must have {gait.x.size} or 3 components, got {delta.shape}")
    sim = simulate(gait.model, x_star + delta, strides)
    d = np.max(np.abs(sim.touchdowns - x_star), axis=1)
    return Response(gait, sim, d, measured_contraction(d, tail))


MAX_BASIN_CELLS = 250_000  # each cell is a batch of strides per stride of the run

@dataclass(frozen=True, repr=False)
class Basin(Result):
    """Strides to recover from each perturbation of a grid (``basin``).

    Attributes
    ----------
    gait : Gait
        The gait perturbed.
    d1 : ndarray of shape (n1,)
        Perturbations of δ1, in rad (the columns).
    d2 : ndarray of shape (n2,)
        Perturbations of δ2, in rad (the rows).
    strides : int ndarray of shape (n2, n1)
        Strides to recover; −1 failed; 0 never within ``max_strides``.
    reasons : ndarray of shape (n2, n1)
        Failure reason per cell (``''`` if none), object strings.
    tolerance : float
        The distance (max norm) that counts as recovered.
    max_strides : int
        The most strides simulated.
    """

    HEADLINE = ('d1', 'd2', 'tolerance')

    gait: Gait
    d1: np.ndarray  # perturbations of δ1 (columns)
    d2: np.ndarray  # perturbations of δ2 (rows)
    strides: np.ndarray  # (len(d2), len(d1)): strides to recover; −1 failed; 0 never within max
    reasons: np.ndarray  # failure reason per cell ('' if none)
    tolerance: float
    max_strides: int


def basin(gait: Gait, d1, d2, *, max_strides: int = 40, tolerance: float = 1e-6,
          progress=None) -> Basin:
    """For every perturbation (δ1, δ2) on the grid, the strides until the touchdown state is
    within ``tolerance`` of the gait (recovered), −1 if a stride fails first, 0 if neither
    happens within ``max_strides``. All cells advance together in one batch call per stride;
    ``progress(message)`` is called before each.

    Parameters
    ----------
    gait : Gait
        The gait (from ``find_gait`` or ``find_gaits``).
    d1 : array_like of shape (n1,)
        Perturbations of δ1, in rad.
    d2 : array_like of shape (n2,)
        Perturbations of δ2, in rad (n1 × n2 at most 250000 cells).
    max_strides : int
        The most strides, 1 to 10000.
    tolerance : float
        The distance to the gait (max norm over its coordinates) that counts as recovered.
    progress : callable, optional
        Called with a line of text before each stride's batch.

    Returns
    -------
    Basin
        ``strides``, shape (n2, n1), and the failure reasons.

    Raises
    ------
    ValueError
        If ``gait`` is not a Gait, a grid is not 1-D and finite or too large, or
        ``tolerance`` or ``max_strides`` is out of range.

    Examples
    --------
    >>> import numpy as np
    >>> import hopperlab as hl
    >>> gait = hl.find_gait(hl.preset("rhex", k=10), branch="lower")
    >>> b = hl.basin(gait, np.linspace(-0.2, 0.2, 5), np.linspace(-0.1, 0.1, 3))
    >>> b.strides
    array([[12, 11,  5, 11, 12],
           [13, 12,  1, 12, 13],
           [13, 12,  5, 12, 13]])
    """
    check_gait(gait)
    from ..maps.batch import BATCH_REASONS

    try:
        d1, d2 = np.asarray(d1, float), np.asarray(d2, float)
    except (TypeError, ValueError):
        raise ValueError("basin grids d1, d2 must be 1-D arrays of numbers") from None
    if d1.ndim != 1 or d2.ndim != 1 or not (np.all(np.isfinite(d1)) and np.all(np.isfinite(d2))):
        raise ValueError("basin grids d1, d2 must be 1-D arrays of finite numbers")
    if d1.size * d2.size > MAX_BASIN_CELLS:
        raise ValueError(f"basin grid of {d1.size} × {d2.size} cells is more than "
                         f"{MAX_BASIN_CELLS}: use coarser grids")
    if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"basin tolerance = {tolerance!r} must be a finite distance > 0")
    if not (isinstance(max_strides, (int, np.integer)) and 1 <= max_strides <= 10_000):
        raise ValueError(f"basin max_strides = {max_strides!r} must be a whole number from 1 "
                         "to 10000")
    D1, D2 = np.meshgrid(d1, d2)
    x = np.repeat(gait.x[None, :], D1.size, axis=0)
    x[:, -2] += D1.ravel()
    x[:, -1] += D2.ravel()
    out = np.zeros(D1.size, dtype=int)
    reasons = np.full(D1.size, "", dtype=object)
    alive = np.ones(D1.size, bool)
    for n in range(1, max_strides + 1):
        idx = np.nonzero(alive)[0]
        if idx.size == 0:
            break
        if progress is not None:
            progress(f"basin stride {n}/{max_strides}: {idx.size} of {D1.size} cells still going")
        valid = np.abs(x[idx, -1]) < np.pi / 2
        if gait.x.size == 3:
            valid &= x[idx, 0] > 0
        bad = idx[~valid]
        out[bad], alive[bad], reasons[bad] = -1, False, "state out of range"
        idx = idx[valid]
        if idx.size == 0:  # every cell still going left the map's domain
            break
        r = stride_batch(gait.model, x[idx])
        failed = idx[~r.ok]
        out[failed], alive[failed] = -1, False
        reasons[failed] = [BATCH_REASONS[int(s)] for s in r.status[~r.ok]]
        good = idx[r.ok]
        assert r.x_next is not None  # a stride batch always has its next states
        x[good] = r.x_next[r.ok]
        back = good[np.max(np.abs(x[good] - gait.x), axis=1) <= tolerance]
        out[back], alive[back] = n, False
    return Basin(gait, d1, d2, out.reshape(D1.shape), reasons.reshape(D1.shape), tolerance,
                 max_strides)
