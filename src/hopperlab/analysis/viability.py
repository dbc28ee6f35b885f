"""Viability: the states from which some choice of touchdown angle, stride after stride,
avoids a fall for ever (Aubin; Heim and Spröwitz, "Beyond basins of attraction", IEEE T-RO
2019, whose code is vibly).

On a grid of states and a grid of actions, every (state, action) pair's stride is evaluated
once: its next state, or a fall. The viability kernel is then the fixed point of
K_{n+1} = {s ∈ K_n : some action a takes s into K_n}, computed on the grid as vibly computes
it. A next state inside the grid lies in the bin between its grid neighbours, and it counts
as inside K only if every one of those neighbours is (a conservative rule: a bin half in K is
out). A next state below the grid's first value is outside; one above its last value is
judged by the last grid value alone.

``apex_viability`` is the planar case of vibly's SLIP: a passive hopper with gravity in
stance keeps its energy, so its state at the apex of a flight is one number, the share of
that energy which is height, s = g y / e. The action is the leg's angle of attack α from the
vertical, β2 = π/2 − α, chosen anew each stride.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kernels.status import StrideFailure
from ..kernels.stride import MAX_SPEED
from ..maps.stride import StrideMap
from ..model.model import Model
from ..util.checks import is_number, numbers_array
from ..util.results import Result

PROBE = -2.0  # L0: the flight is followed down to this level, past its apex (read back)


@dataclass(frozen=True, repr=False)
class Viability(Result):
    """A viability kernel on a grid of states and actions (``apex_viability``).

    Attributes
    ----------
    states : ndarray of shape (n,)
        The state grid: s = g y / e, the share of the energy e that is height at the apex.
    actions : ndarray of shape (m,)
        The action grid: the angle of attack α from the vertical, rad (β2 = π/2 − α).
    next_state : ndarray of shape (n, m)
        Each pair's next apex state s′ (NaN where it falls).
    falls : ndarray of shape (n, m)
        True where the pair's stride falls.
    reasons : ndarray of shape (n, m)
        Each fall's reason (``BATCH_REASONS``, or ``"no_apex"``: lifting off downwards,
        ``"infeasible"``: the foot below the ground at the apex, ``"unsupported"``: an angle
        of attack α ≤ 0, whose β2 = π/2 − α the model does not take), ``""`` elsewhere.
    viable_pairs : ndarray of shape (n, m)
        The viable (state, action) pairs: those whose next state lies in the kernel.
    viable : ndarray of shape (n,)
        The viability kernel on the state grid.
    iterations : int
        Passes of K_{n+1} = {s ∈ K_n : some a takes s into K_n} until it stopped changing.
    """

    HEADLINE = ('measure', 'iterations')

    states: np.ndarray
    actions: np.ndarray
    next_state: np.ndarray
    falls: np.ndarray
    reasons: np.ndarray
    viable_pairs: np.ndarray
    viable: np.ndarray
    iterations: int

    @property
    def measure(self) -> float:
        """The share of the state grid that is viable."""
        return float(np.mean(self.viable))

    @property
    def action_measure(self) -> np.ndarray:
        """Per state, the share of the actions that keep it viable (vibly's S_M with its
        mean projection): 0 outside the kernel."""
        return np.mean(self.viable_pairs, axis=1)


def kernel(next_state: np.ndarray, falls: np.ndarray, grid: np.ndarray):
    """The viability kernel of a one-dimensional state grid: (viable pairs, viable states,
    passes), from each (state, action) pair's next state and fall (the module's rule)."""
    grid = np.asarray(grid, dtype=float)
    n = grid.size
    bins = np.digitize(np.where(falls, -np.inf, next_state), grid)  # grid[b−1] ≤ s′ < grid[b]
    pairs = ~falls & (bins > 0)  # below the grid: outside
    lo = np.clip(bins - 1, 0, n - 1)
    hi = np.clip(bins, 0, n - 1)  # above the grid: the last value alone
    viable = pairs.any(axis=1)
    passes = 0
    while True:
        passes += 1
        pairs = pairs & viable[lo] & viable[hi]
        now = pairs.any(axis=1)
        if np.array_equal(now, viable):
            return pairs, viable, passes
        viable = now


def apex_viability(model: Model, energy: float, states, actions) -> Viability:
    """The viability kernel of a planar passive hopper with gravity in stance, over its apex
    state s = g y / e and its angle of attack α (the module docstring).

    Parameters
    ----------
    model : Model
        A one-legged passive hopper with gravity in stance (``preset("slip3d",
        stance_gravity=True, k=..., g=...)``); its β2 is replaced by each action's.
    energy : float
        The energy per unit mass e = v²/2 + g y, in the model's units (v0², with lengths
        in L0 and heights above the ground).
    states : array_like of shape (n,)
        The apex states s in (0, 1), ascending.
    actions : array_like of shape (m,)
        Angles of attack α from the vertical, rad, in (−π/2, π/2). Those ≤ 0 put the foot
        behind the mass, outside the model's β2 ∈ (0, π/2): every state falls there
        (``"unsupported"``).

    Returns
    -------
    Viability
        Every pair's next state and fall, the viable pairs and the kernel.

    Raises
    ------
    ValueError
        If the model is not a one-legged passive hopper with gravity in stance, or an
        argument is out of range.
    """
    if not (isinstance(model, Model) and len(model.legs) == 1 and model.conservative
            and model.stance_gravity and model.g > 0):
        raise ValueError("apex_viability needs a one-legged passive hopper with gravity in "
                         "stance and g > 0 (its apex height alone is its state)")
    top = 0.5 * MAX_SPEED ** 2  # the fastest touchdown the stride map takes
    if not (is_number(energy) and math.isfinite(energy) and 0 < energy <= top):
        raise ValueError(f"energy = {energy!r} must be an energy per mass in (0, {top:g}] "
                         "(v0²: touchdowns at most 1000 times the model's speed)")
    s, a = numbers_array(states), numbers_array(actions)
    if s is None or a is None:
        raise ValueError("states and actions must be 1-D grids of numbers (no bools or strings)")
    if not (s.ndim == 1 and s.size >= 2 and np.all(np.diff(s) > 0) and s[0] > 0 and s[-1] < 1):
        raise ValueError("states must be a 1-D ascending grid inside (0, 1)")
    if not (a.ndim == 1 and a.size >= 1 and np.all(np.abs(a) < math.pi / 2)):
        raise ValueError("actions must be a 1-D grid of angles of attack in (−π/2, π/2)")
    g = model.g
    nxt = np.full((s.size, a.size), np.nan)
    reasons = np.full((s.size, a.size), "", dtype=object)
    y = s * energy / g  # apex heights
    u = np.sqrt(2.0 * (energy - g * y))  # forward speeds there
    for j, alpha in enumerate(a):
        if not 0.0 < alpha < math.pi / 2:  # β2 outside (0, π/2): the foot not ahead
            reasons[:, j] = "unsupported"
            continue
        P = StrideMap(model.with_(beta2=math.pi / 2 - alpha))
        z_td = math.cos(alpha)
        for i in range(s.size):
            d = y[i] - z_td  # fall height to touchdown
            if d < 0.0:  # the foot below the ground at the apex
                reasons[i, j] = "infeasible"
                continue
            w = math.sqrt(2.0 * g * d)
            v = math.hypot(u[i], w)
            try:
                stride = P.evaluate(np.array([v, 0.0, math.atan2(w, u[i])]), h=PROBE)
            except StrideFailure as e:
                reasons[i, j] = e.reason
                continue
            z_lo, uy, uz = stride.liftoff_state[2], stride.liftoff_state[4], stride.liftoff_state[5]
            if uz < 0.0:  # lifting off downwards: no apex before the ground
                reasons[i, j] = "no_apex"
                continue
            if uy <= 0.0:
                reasons[i, j] = "reversal"
                continue
            nxt[i, j] = g * (z_lo + uz * uz / (2.0 * g)) / energy
    falls = reasons != ""
    pairs, viable, passes = kernel(nxt, falls, s)
    return Viability(s, a, nxt, falls, reasons, pairs, viable, passes)
