"""Viability: the states from which some choice of touchdown angles, stride after stride,
avoids a fall for ever (Aubin; Heim and Spröwitz, "Beyond basins of attraction", IEEE T-RO
2019, whose code is vibly).

On a grid of states and a grid of actions, every (state, action) pair's stride is evaluated
once: its next state, or a fall. The viability kernel is then the fixed point of
K_{n+1} = {s ∈ K_n : some action a takes s into K_n}, computed on the grid as vibly computes
it. A next state inside the grid lies in the cell between its grid neighbours, and it counts
as inside K only if every corner of that cell is (a conservative rule: a cell half in K is
out). A next state below an axis's first value is outside; one above the apex state's last
value is judged by that last value alone (vibly's rule), one beyond the heading's last value
is outside. A next state exactly on a grid value belongs to the cell above it
(``numpy.digitize``, as in vibly), so one that lands on a grid value only to the last bit (a
one-legged hopper leaning along its heading keeps it) is judged by its rounding.

A passive hopper with gravity in stance keeps its energy e, so at the apex of a flight its
state is the share of that energy which is height, s = g y / e, and, in three dimensions, the
heading ψ of its horizontal velocity (ψ = δ1 of the touchdown that follows: a flight keeps
its heading). The actions are the leg's angle of attack α from the vertical, β2 = π/2 − α,
and in three dimensions its lean β1, both chosen anew at every apex for the touchdown that
follows.

``apex_viability`` without ``headings`` is the planar case of vibly's SLIP: a one-legged
hopper in the sagittal plane, its state s alone. With ``headings`` it is the kernel over
(s, ψ) of any passive hopper with gravity in stance, its legs fixed in the frame of the
ground as the stride map places them; a one-legged hopper's kernel does not depend on ψ
when every lean is offered, so ``headings`` serves the hoppers with several legs.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..kernels.status import StrideFailure
from ..kernels.stride import MAX_SPEED
from ..maps.stride import StrideMap
from ..model.model import Model
from ..util.checks import is_number, numbers_array
from ..util.results import Result
from .rough import PROBE  # a level far below, which every flight comes down to


def default_grids(spatial: bool) -> dict[str, np.ndarray]:
    """The command line's grids (``apex_viability``'s keywords): in the plane vibly's own
    states (180, s from 0.1 by 0.005) with 140 angles of attack from 0.5° to 70°; in three
    dimensions 60 states from 0.1 by 0.015, 31 headings over ±15°, 36 angles of attack from
    0.5° to 70° and 5 leans over ±6° (334 800 pairs)."""
    if not spatial:
        return {"states": np.linspace(0.1, 1.0, 181)[:-1],
                "actions": np.radians(np.linspace(0.5, 70.0, 140))}
    return {"states": np.linspace(0.1, 1.0, 61)[:-1],
            "actions": np.radians(np.linspace(0.5, 70.0, 36)),
            "headings": np.radians(np.linspace(-15.0, 15.0, 31)),
            "leans": np.radians(np.linspace(-6.0, 6.0, 5))}


@dataclass(frozen=True, repr=False)
class Viability(Result):
    """A viability kernel on a grid of states and actions (``apex_viability``).

    Every pair array has the state grid's dimensions, then one for the actions: (n, m) in
    the plane, (n, q, m·r) in three dimensions, the actions there ordered α-major (action
    j·r + l is α_j with lean β1_l).

    Attributes
    ----------
    states : ndarray of shape (n,)
        The apex state grid: s = g y / e, the share of the energy e that is height.
    actions : ndarray of shape (m,)
        The angles of attack α from the vertical, rad (β2 = π/2 − α).
    next_state : ndarray
        Each pair's next apex state s′ (NaN where it falls).
    falls : ndarray
        True where the pair's stride falls.
    reasons : ndarray
        Each fall's reason (``BATCH_REASONS``, or ``"no_apex"``: lifting off downwards,
        ``"infeasible"``: the foot below the ground at the apex, ``"unsupported"``: an angle
        of attack α ≤ 0, whose β2 = π/2 − α the model does not take), ``""`` elsewhere.
    viable_pairs : ndarray
        The viable (state, action) pairs: those whose next state lies in the kernel.
    viable : ndarray of shape (n,) or (n, q)
        The viability kernel on the state grid.
    iterations : int
        Passes of K_{n+1} = {s ∈ K_n : some a takes s into K_n} until it stopped changing.
    model : Model
        The hopper (its own β1 and β2 are not used: the actions replace them).
    energy : float
        The energy per unit mass e, v0².
    headings : ndarray of shape (q,) or None
        In three dimensions, the heading grid ψ (rad; δ1 of the next touchdown).
    leans : ndarray of shape (r,) or None
        In three dimensions, the leans β1 offered (rad).
    next_heading : ndarray or None
        In three dimensions, each pair's next heading ψ′ (NaN where it falls).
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
    model: Model
    energy: float
    headings: np.ndarray | None = None
    leans: np.ndarray | None = None
    next_heading: np.ndarray | None = None

    @property
    def measure(self) -> float:
        """The share of the state grid that is viable."""
        return float(np.mean(self.viable))

    @property
    def action_measure(self) -> np.ndarray:
        """Per state, the share of the actions that keep it viable (vibly's S_M with its
        mean projection): 0 outside the kernel."""
        return np.mean(self.viable_pairs, axis=-1)

    def apex_state(self, x) -> float:
        """s = g y / e of the flight that ends at the full touchdown state x = (v, δ1, δ2)
        at the model's own touchdown height sin β2 (a gait's touchdown)."""
        g = self.model.g
        return g * (math.sin(self.model.beta2) + (x[0] * math.sin(x[2])) ** 2 / (2 * g)) \
            / self.energy

    def touchdown_angle(self, states=None) -> np.ndarray:
        """δ2 at the model's own touchdown height sin β2 of the flights from apex states
        ``states`` (default the grid's): NaN for an apex below that height."""
        s = self.states if states is None else np.asarray(states, dtype=float)
        g, y = self.model.g, s * self.energy / self.model.g
        fall = y - math.sin(self.model.beta2)
        with np.errstate(invalid="ignore"):
            return np.where(fall >= 0.0, np.arctan2(np.sqrt(2.0 * g * np.abs(fall)),
                                                    np.sqrt(2.0 * (self.energy - g * y))),
                            np.nan)

    @property
    def pairs(self) -> list[tuple[float, float | None]]:
        """The actions as (α, β1) pairs, in the order of the pair arrays' last axis (β1 the
        model's where no leans were offered: None)."""
        leans = self.leans if self.leans is not None else [None]
        return [(float(a), None if b is None else float(b))
                for a, b in itertools.product(self.actions, leans)]


def kernel(next_state, falls: np.ndarray, grid, *, bounded_above=None):
    """The viability kernel on a grid of states: (viable pairs, viable states, passes), from
    each (state, action) pair's next state and fall (the module's rule).

    ``grid`` is one state axis (then ``next_state`` has the shape of ``falls``, (n, m)) or a
    tuple of axes (then ``next_state`` is a tuple of as many arrays, each of the shape of
    ``falls``: the axes' sizes, then the actions). ``bounded_above``: per axis, whether a
    next state beyond its last value is outside (True) or judged by the last value alone
    (False, vibly's rule: the default for a single axis and for the first of several; the
    others default to True)."""
    grids = tuple(np.asarray(g, dtype=float) for g in (grid if isinstance(grid, tuple)
                                                        else (grid,)))
    nexts = tuple(np.asarray(x, dtype=float) for x in (
        next_state if isinstance(next_state, tuple) else (next_state,)))
    falls = np.asarray(falls, dtype=bool)
    if bounded_above is None:
        bounded_above = (False,) + (True,) * (len(grids) - 1)
    shape = tuple(g.size for g in grids)
    if len(nexts) != len(grids) or any(x.shape != falls.shape for x in nexts) \
            or falls.shape[:-1] != shape:
        raise ValueError(f"kernel: the next states {[x.shape for x in nexts]} and falls "
                         f"{falls.shape} must each be the state grid's shape {shape} and one "
                         "axis of actions")
    pairs = ~falls
    ends = []  # per axis: the cell's lower and upper grid index
    for g, x, bounded in zip(grids, nexts, bounded_above):
        b = np.digitize(np.where(falls, -np.inf, x), g)  # g[b−1] ≤ x < g[b]
        pairs = pairs & (b > 0)  # below the grid: outside
        if bounded:
            pairs = pairs & ~(np.where(falls, -np.inf, x) > g[-1])
        ends.append((np.clip(b - 1, 0, g.size - 1), np.clip(b, 0, g.size - 1)))
    corners = [np.ravel_multi_index(c, shape) for c in itertools.product(*ends)]
    viable = pairs.any(axis=-1)
    passes = 0
    while True:
        passes += 1
        flat = viable.ravel()
        for c in corners:
            pairs = pairs & flat[c]
        now = pairs.any(axis=-1)
        if np.array_equal(now, viable):
            return pairs, viable, passes
        viable = now


def check_keeps_energy(model: Model, spatial: bool = True) -> None:
    """Refuse, with one line, a hopper whose energy a stride does not keep, so that its apex
    state alone is not its state: it must have passive legs, gravity in stance and g > 0, no
    hip spring (its potential is cut off at liftoff), one leg or the ``each`` liftoff rule
    (eq. (5) cuts off the other legs' springs while loaded), and legs that stay where they
    are (not alternate); one leg alone in the plane (``spatial`` False)."""
    if not isinstance(model, Model):
        raise ValueError("apex_viability takes a Model")
    why = []
    if not (model.conservative and model.stance_gravity and model.g > 0):
        why.append("passive legs with gravity in stance and g > 0")
    if model.kappa_h != 0.0:
        why.append("no hip spring (kappa_h = 0)")
    if len(model.legs) > 1 and model.liftoff != "each":
        why.append("the 'each' liftoff rule for several legs")
    if model.alternate:
        why.append("legs that do not alternate")
    if not spatial and len(model.legs) != 1:
        why.append("one leg in the plane (give headings for a hopper with several legs)")
    if why:
        raise ValueError("apex_viability needs a hopper that keeps its energy over a stride, "
                         "so that its apex is its state: " + "; ".join(why))


def apex_viability(model: Model, energy: float, states, actions, *, headings=None,
                   leans=None, progress=None) -> Viability:
    """The viability kernel of a passive hopper with gravity in stance over its apex state
    (s = g y / e; with ``headings``, (s, ψ)) and its touchdown angles chosen anew at every
    apex (the module docstring).

    Parameters
    ----------
    model : Model
        A hopper that keeps its energy over a stride (``check_keeps_energy``: passive legs,
        gravity in stance, no hip spring, and for several legs the ``each`` liftoff rule),
        e.g. ``preset("slip3d", stance_gravity=True, k=..., g=...)`` or ``preset("kangaroo",
        stance_gravity=True, liftoff="each")``: one-legged without ``headings``, any legs
        with them. Its β2 (and, with ``leans``, its β1) is replaced by each action's.
    energy : float
        The energy per unit mass e = v²/2 + g y, in the model's units (v0², with lengths
        in L0 and heights above the ground).
    states : array_like of shape (n,)
        The apex states s in (0, 1), ascending.
    actions : array_like of shape (m,)
        Angles of attack α from the vertical, rad, in (−π/2, π/2). Those ≤ 0 put the foot
        behind the mass, outside the model's β2 ∈ (0, π/2): every state falls there
        (``"unsupported"``).
    headings : array_like of shape (q,), optional
        The heading grid ψ, rad, ascending in (−π/2, π/2): the kernel in three dimensions.
    leans : array_like of shape (r,), optional
        With ``headings``: the leans β1 offered at each touchdown, rad, in (−π/2, π/2)
        (default: the model's β1 alone).
    progress : callable, optional
        ``progress(message, done, total)`` after each angle of attack.

    Returns
    -------
    Viability
        Every pair's next state and fall, the viable pairs and the kernel.

    Raises
    ------
    ValueError
        If the model does not keep its energy over a stride (``check_keeps_energy``), or
        an argument is out of range.
    """
    spatial = headings is not None
    check_keeps_energy(model, spatial)
    if leans is not None and not spatial:
        raise ValueError("leans go with headings: the lean β1 turns the heading")
    top = 0.5 * MAX_SPEED ** 2  # the fastest touchdown the stride map takes
    if not (is_number(energy) and math.isfinite(energy) and 0 < energy <= top):
        raise ValueError(f"energy = {energy!r} must be an energy per mass in (0, {top:g}] "
                         "(v0²: touchdowns at most 1000 times the model's speed)")
    s, a = numbers_array(states), numbers_array(actions)
    psi = numbers_array(headings) if spatial else np.zeros(1)
    lean = numbers_array(leans) if leans is not None else np.array([model.beta1])
    if s is None or a is None or psi is None or lean is None:
        raise ValueError("states, actions, headings and leans must be 1-D grids of numbers "
                         "(no bools or strings)")
    if not (s.ndim == 1 and s.size >= 2 and np.all(np.diff(s) > 0) and s[0] > 0 and s[-1] < 1):
        raise ValueError("states must be a 1-D ascending grid inside (0, 1)")
    if not (a.ndim == 1 and a.size >= 1 and np.all(np.abs(a) < math.pi / 2)):
        raise ValueError("actions must be a 1-D grid of angles of attack in (−π/2, π/2)")
    if spatial and not (psi.ndim == 1 and psi.size >= 2 and np.all(np.diff(psi) > 0)
                        and np.all(np.abs(psi) < math.pi / 2)):
        raise ValueError("headings must be a 1-D ascending grid of angles in (−π/2, π/2)")
    if not (lean.ndim == 1 and lean.size >= 1 and np.all(np.abs(lean) < math.pi / 2)):
        raise ValueError("leans must be a 1-D grid of angles in (−π/2, π/2)")
    g = model.g
    shape = (s.size, psi.size, a.size * lean.size)
    nxt, turn = np.full(shape, np.nan), np.full(shape, np.nan)
    reasons = np.full(shape, "", dtype=object)
    y = s * energy / g  # apex heights
    u = np.sqrt(2.0 * (energy - g * y))  # horizontal speeds there
    for j, alpha in enumerate(a):
        if progress is not None:
            progress("viability: every (state, action) pair's stride", j, a.size)
        if not 0.0 < alpha < math.pi / 2:  # β2 outside (0, π/2): the foot not ahead
            reasons[:, :, j * lean.size:(j + 1) * lean.size] = "unsupported"
            continue
        z_td = math.cos(alpha)
        for l, b1 in enumerate(lean):
            P = StrideMap(model.with_(beta2=math.pi / 2 - alpha, beta1=float(b1)))
            col = j * lean.size + l
            for i in range(s.size):
                d = y[i] - z_td  # fall height to touchdown
                if d < 0.0:  # the foot below the ground at the apex
                    reasons[i, :, col] = "infeasible"
                    continue
                w = math.sqrt(2.0 * g * d)
                v, d2 = math.hypot(u[i], w), math.atan2(w, u[i])
                for q, heading in enumerate(psi):
                    try:
                        stride = P.evaluate(np.array([v, heading, d2]), h=PROBE)
                    except StrideFailure as e:
                        reasons[i, q, col] = e.reason
                        continue
                    z_lo, ux, uy, uz = stride.liftoff_state[2:6]
                    if uz < 0.0:  # lifting off downwards: no apex before the ground
                        reasons[i, q, col] = "no_apex"
                    elif uy <= 0.0:
                        reasons[i, q, col] = "reversal"
                    else:
                        nxt[i, q, col] = g * (z_lo + uz * uz / (2.0 * g)) / energy
                        turn[i, q, col] = math.atan2(-ux, uy)
    falls = reasons != ""
    if not spatial:  # the plane: the state s alone
        nxt, falls, reasons = nxt[:, 0], falls[:, 0], reasons[:, 0]
        pairs, viable, passes = kernel(nxt, falls, s)
        return Viability(s, a, nxt, falls, reasons, pairs, viable, passes, model, float(energy))
    pairs, viable, passes = kernel((nxt, turn), falls, (s, psi))
    return Viability(s, a, nxt, falls, reasons, pairs, viable, passes, model, float(energy),
                     headings=psi,
                     leans=lean, next_heading=turn)
