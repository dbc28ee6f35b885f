"""Running on rough ground: strides to a fall, by Monte Carlo and by the mean first-passage
time of the stochastic stride map (Byl and Tedrake, "Metastable walking machines", 2009).

The ground of every touchdown lies H_i above the reference, each H_i drawn anew from a
normal (standard deviation σ) or uniform (half-width σ·√3, the same variance) distribution
(conventions: uneven ground); the stride from touchdown i lands with h = H_{i+1} − H_i.

**Monte Carlo** (``rough_ground_runs``) runs the stride map itself, every run batched stride
by stride, from the gait on the reference ground, and counts the strides completed before
the first that fails.

**The mean first-passage time** (``mean_first_passage``) is computed on a mesh. Between two
stances, at the apex of the flight, the state of a sagittal gait is its height Z above the
reference and its forward speed u. The next ground H' is drawn afresh, so apex to apex is a
Markov chain in (Z, u) alone. Its transitions are evaluated at the nodes of a grid in (Z, u),
with H' integrated over bins of exact probability and the next apex shared among the four
nodes around it (bilinear weights). A flight that cannot come down to H' + sin β2 fails with
the exact probability of such an H'. A stance that fails, or an apex outside the grid, is
absorbed. The expected strides from the gait follow from one sparse solve; the chain's
largest eigenvalue λ below one gives Byl and Tedrake's MFPT ≈ 1/(1 − λ). The mesh is refined
(nodes and bins doubled) and the last change is the discretisation error reported.

The two axes are spaced by their own scales: the apex height by about σ on the coarsest mesh,
the speed by as much less as a stride changes it less. The 200 Monte Carlo runs that set the
mesh's extent also measure how far a stride moves each (the spread of the per-stride
changes), and the speed's spacing is the height's times their ratio: the kangaroo's speed
moves about a quarter as far as its height. With both axes spaced alike, the speed was
under-resolved, and the answer at σ = 0.008 stayed 8 % above Monte Carlo's however far the
height was refined.

The apex state assumes that each flight rises after lift-off, as every stride near a running
gait does. A lift-off moving downwards has no apex: the chain then takes the vertex of its
flight's parabola, which lies before the lift-off, so such a state may land on ground a
little higher than it could reach. Monte Carlo, which runs the stride map, has no such
approximation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..maps.batch import strides as stride_batch
from ..maps.gait import Gait, check_gait
from ..util.checks import is_number
from ..util.results import Result
from .steps import full_state

DISTRIBUTIONS = ("normal", "uniform")
TAIL = 6.0  # a normal H is integrated over ±TAIL σ; beyond, its mass goes to the last bins
PROBE = -2.0  # L0: a level far below, which every flight comes down to (its apex read back)
MAX_RUNS = 1_000_000
MAX_SIGMA = 1.0  # L0: rougher ground than a leg length is not ground a runner meets
PILOT_RUNS = 200  # Monte Carlo runs that set the mesh's extent
PILOT_STRIDES = 20_000  # the most strides of a pilot run
MAX_SPEED_NODES = 8  # at most this many times the height's nodes along the speed
# the ratio of the last two changes of a settled refinement: about 1/4 where the bilinear
# mesh's error shrinks with the square of its spacing; far less, and the coarser meshes were
# not yet in that regime (their first change says little); more, and it shrinks too slowly
SETTLED = (0.1, 0.5)
ESCAPE_LIMIT = 0.01  # a chain leaving its mesh more often than this has no answer there
MAX_TRANSITIONS = 2 * 10**8  # strides of the finest mesh (nodes along Z · along u · bins)


@dataclass(frozen=True, repr=False)
class Runs(Result):
    """Strides to a fall on rough ground, by Monte Carlo (``rough_ground_runs``).

    Attributes
    ----------
    gait : Gait
        The gait each run starts from, on the reference ground.
    sigma : float
        The ground heights' standard deviation, in L0.
    distribution : str
        ``"normal"`` or ``"uniform"``.
    strides : int ndarray of shape (runs,)
        Strides each run completed before its first failing one (``max_strides`` where it
        did not fall).
    reasons : ndarray of shape (runs,)
        The failing stride's reason (``BATCH_REASONS``), ``""`` for a run that did not fall.
    seed : int
        The random generator's seed (numpy's default generator).
    max_strides : int
        The most strides a run was given.
    """

    HEADLINE = ('mean', 'half_width', 'censored')

    gait: Gait
    sigma: float
    distribution: str
    strides: np.ndarray
    reasons: np.ndarray
    seed: int
    max_strides: int

    @property
    def censored(self) -> int:
        """Runs that did not fall within ``max_strides`` (the mean then underestimates)."""
        return int(np.sum(self.reasons == ""))

    @property
    def mean(self) -> float:
        """The mean strides to a fall."""
        return float(np.mean(self.strides))

    @property
    def half_width(self) -> float:
        """Half the width of the mean's 95 % confidence interval (1.96 standard errors)."""
        return float(1.96 * np.std(self.strides, ddof=1) / math.sqrt(self.strides.size))


@dataclass(frozen=True, repr=False)
class FirstPassage(Result):
    """The mean first-passage time on rough ground, from the mesh (``mean_first_passage``).

    Attributes
    ----------
    gait : Gait
        The gait the expected strides start from.
    sigma : float
        The ground heights' standard deviation, in L0.
    distribution : str
        ``"normal"`` or ``"uniform"``.
    strides : float
        Expected strides completed before a fall, starting from the gait on the reference
        ground, on the finest mesh.
    error : float
        The discretisation error: |strides| of the finest mesh less that of the one before,
        where the refinements have settled (``settled``); else that change and the one
        before it, added.
    mfpt : float
        Byl and Tedrake's MFPT, 1/(1 − λ), from the chain's largest eigenvalue λ below 1:
        the mean from the chain's quasi-stationary state over the whole mesh, so it depends
        on the mesh's extent (``bounds``), and it may be shorter or longer than ``strides``
        from the gait (longer from an unstable gait, which falls before it settles there).
    eigenvalue : float
        That λ.
    levels : tuple of (int, int, int, float)
        Each mesh (nodes along Z, nodes along u, bins of H, expected strides), coarsest
        first.
    escaped : float
        The probability, from the gait, that the finest mesh's chain ends by an apex outside
        the mesh rather than by a fall (such an end counts as a fall, so ``strides`` is then
        low; above 0.01, ``mean_first_passage`` refuses to answer).
    bounds : tuple of float
        The mesh: (Z_min, Z_max, u_min, u_max), apex height above the reference (L0) and
        forward speed (v0).
    """

    HEADLINE = ('strides', 'error', 'mfpt', 'settled')

    gait: Gait
    sigma: float
    distribution: str
    strides: float
    error: float
    mfpt: float
    eigenvalue: float
    levels: tuple
    escaped: float
    bounds: tuple

    @property
    def settled(self) -> bool:
        """The last two refinements changed the answer the same way, the last by a tenth to
        a half as much (about a quarter where the bilinear mesh's error shrinks with the
        square of its spacing): the changes then shrink as a series whose tail the last
        change bounds. (Never with two meshes alone: one change shows no trend.)"""
        return _settled([level[-1] for level in self.levels])


def _settled(e) -> bool:
    """``FirstPassage.settled`` of the answers ``e`` of successive meshes."""
    if len(e) < 3:
        return False
    a, b = e[-2] - e[-3], e[-1] - e[-2]
    if a == 0.0:
        return b == 0.0
    return a * b >= 0 and SETTLED[0] * abs(a) <= abs(b) <= SETTLED[1] * abs(a)


def _check(gait, sigma, distribution) -> None:
    check_gait(gait)
    if not (is_number(sigma) and math.isfinite(sigma) and 0 < sigma <= MAX_SIGMA):
        raise ValueError(f"sigma = {sigma!r} must be a ground roughness in (0, {MAX_SIGMA:g}] "
                         "(L0)")
    if distribution not in DISTRIBUTIONS:
        raise ValueError(f"distribution = {distribution!r} must be one of {DISTRIBUTIONS}")


def _draw(rng, distribution: str, sigma: float, n: int) -> np.ndarray:
    if distribution == "normal":
        return rng.normal(0.0, sigma, n)
    a = sigma * math.sqrt(3.0)
    return rng.uniform(-a, a, n)


def rough_ground_runs(gait: Gait, sigma: float, *, runs: int = 2000,
                      max_strides: int = 10_000, seed: int = 0,
                      distribution: str = "normal", progress=None) -> Runs:
    """Strides to a fall on rough ground, by Monte Carlo: ``runs`` runs from the gait, each
    touchdown's ground drawn anew, every run batched stride by stride.

    Parameters
    ----------
    gait : Gait
        The gait to start from (on the reference ground).
    sigma : float
        The ground heights' standard deviation, in L0 (finite, > 0).
    runs : int
        How many runs, 2 to 1000000.
    max_strides : int
        The most strides per run, 1 to 10000000 (a run still going then is censored).
    seed : int
        Seed of numpy's default generator (the same seed, the same runs).
    distribution : str
        ``"normal"`` (standard deviation ``sigma``) or ``"uniform"`` (on ±σ√3).
    progress : callable, optional
        Called with a line of text, the strides done and ``max_strides``, every 100
        strides.

    Returns
    -------
    Runs
        Each run's strides and failure reason; ``mean`` and ``half_width`` (95 %).

    Raises
    ------
    ValueError
        If an argument is out of range.
    """
    _check(gait, sigma, distribution)
    for name, value, low, high in (("runs", runs, 2, MAX_RUNS),
                                   ("max_strides", max_strides, 1, 10_000_000)):
        if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool)
                and low <= value <= high):
            raise ValueError(f"rough_ground_runs {name} = {value!r} must be a whole number "
                             f"from {low} to {high}")
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        raise ValueError(f"seed = {seed!r} must be a whole number ≥ 0")
    from ..maps.batch import BATCH_REASONS

    n = int(runs)
    done = np.zeros(n, dtype=int)
    reasons = np.full(n, "", dtype=object)
    walk = _walk(gait, sigma, distribution, np.random.default_rng(int(seed)), n,
                 int(max_strides))
    for k, alive, fell, status, _, _ in walk:
        reasons[fell] = [BATCH_REASONS[int(c)] if c else "nonfinite" for c in status]
        done[alive] += 1
        if progress is not None and (k + 1) % 100 == 0:
            progress(f"Monte Carlo: {alive.size} of {n} runs still running", k + 1,
                     int(max_strides))
    return Runs(gait, float(sigma), distribution, done, reasons, int(seed), int(max_strides))


def _walk(gait: Gait, sigma: float, distribution: str, rng, n: int, strides: int):
    """``n`` runs from the gait on rough ground, batched stride by stride: after each
    stride k, yields (k, the runs still running, those that fell at it, their statuses (0
    where the next state left the map's domain), every run's touchdown state, every run's
    ground H); a run that fell keeps its last state."""
    x = np.repeat(full_state(gait)[None, :], n, axis=0)
    ground = np.zeros(n)  # H of each run's current touchdown
    alive = np.arange(n)
    for k in range(strides):
        if alive.size == 0:
            return
        nxt = _draw(rng, distribution, sigma, alive.size)
        r = stride_batch(gait.model, x[alive], h=nxt - ground[alive])
        assert r.x_next is not None  # a stride batch's
        ok = r.ok & (r.x_next[:, 0] <= 1e3) & (np.abs(r.x_next[:, 2]) < np.pi / 2)
        fell, status = alive[~ok], r.status[~ok]
        alive = alive[ok]
        x[alive], ground[alive] = r.x_next[ok], nxt[ok]
        yield k, alive, fell, status, x, ground


def _apex(model, X: np.ndarray, base) -> tuple[np.ndarray, np.ndarray]:
    """(Z, u) of the flights that end at the full touchdown states X (n, 3): the apex
    height, ``base`` (that touchdown's height above the reference) plus the height the
    flight fell, and the forward speed."""
    wz = X[:, 0] * np.sin(X[:, 2])
    return base + wz * wz / (2.0 * model.g), X[:, 0] * np.cos(X[:, 2])


def _corners(Zg: np.ndarray, ug: np.ndarray, Z: np.ndarray, u: np.ndarray):
    """Bilinear sharing of the points (Z, u) among the grid's nodes: whether each lies on
    the grid, and for those that do the four nodes' flat indices and weights, (4, m)."""
    fz = (Z - Zg[0]) / (Zg[1] - Zg[0])
    fu = (u - ug[0]) / (ug[1] - ug[0])
    inside = (fz >= 0) & (fz <= Zg.size - 1) & (fu >= 0) & (fu <= ug.size - 1)
    fz, fu = fz[inside], fu[inside]
    iz = np.minimum(fz.astype(int), Zg.size - 2)
    iu = np.minimum(fu.astype(int), ug.size - 2)
    tz, tu = fz - iz, fu - iu
    nodes = np.array([(iz + dz) * ug.size + (iu + du) for dz, du in ((0, 0), (1, 0), (0, 1),
                                                                     (1, 1))])
    weights = np.array([(1 - tz) * (1 - tu), tz * (1 - tu), (1 - tz) * tu, tz * tu])
    return inside, nodes, weights


def _bins(distribution: str, sigma: float, k: int):
    """Bin edges of H and each bin's probability (exact), the tails in the end bins."""
    from scipy.special import ndtr

    if distribution == "normal":
        edges = np.linspace(-TAIL * sigma, TAIL * sigma, k + 1)
        cdf = ndtr(edges / sigma)
        cdf[0], cdf[-1] = 0.0, 1.0
    else:
        a = sigma * math.sqrt(3.0)
        edges = np.linspace(-a, a, k + 1)
        cdf = np.linspace(0.0, 1.0, k + 1)
    return edges, cdf


def _cdf(distribution: str, sigma: float, h: np.ndarray) -> np.ndarray:
    from scipy.special import ndtr

    if distribution == "normal":
        return ndtr(h / sigma)
    a = sigma * math.sqrt(3.0)
    return np.clip((h + a) / (2 * a), 0.0, 1.0)


def _apex_after(model, Z, u, H):
    """Land from the apex (Z, u) on ground H, stance, fly to the next apex: (Z', u', ok,
    stance_failed), vectorised; Z above the reference."""
    s = math.sin(model.beta2)
    d = Z - H - s  # fall height to touchdown
    w = np.sqrt(np.maximum(2.0 * model.g * d, 0.0))
    v = np.hypot(u, w)
    X = np.column_stack([v, np.zeros_like(v), np.arctan2(w, u)])
    r = stride_batch(model, X, h=PROBE)  # every flight comes down to PROBE + sin β2
    assert r.x_next is not None  # a stride batch's
    return (*_apex(model, r.x_next, H + PROBE + s), r.ok)


def _chain(model, Zg, ug, distribution, sigma, k):
    """The sparse transient block Q of the apex chain on the grid nodes, and the absorption
    probabilities per node: stance failure, escape from the grid."""
    from scipy import sparse

    ZZ, UU = np.meshgrid(Zg, ug, indexing="ij")
    Z0, U0 = ZZ.ravel(), UU.ravel()
    n = Z0.size
    edges, cdf = _bins(distribution, sigma, k)
    top = Z0 - math.sin(model.beta2)  # ground above this: the flight cannot land
    lo, hi = edges[:-1][None, :], edges[1:][None, :]
    cut = np.minimum(hi, top[:, None])
    upper = np.where(cut >= hi, cdf[1:][None, :], _cdf(distribution, sigma, cut))
    mass = np.where(cut > lo, upper - cdf[:-1][None, :], 0.0)  # the tails in the end bins
    Hmid = 0.5 * (lo + np.maximum(cut, lo))
    rows, cols = np.nonzero(mass > 0.0)
    p = mass[rows, cols]
    Zn, un, ok = _apex_after(model, Z0[rows], U0[rows], Hmid[rows, cols])
    stance = np.bincount(rows[~ok], p[~ok], minlength=n)
    rows, p = rows[ok], p[ok]
    inside, nodes, weights = _corners(Zg, ug, Zn[ok], un[ok])
    escape = np.bincount(rows[~inside], p[~inside], minlength=n)
    rows, p = rows[inside], p[inside]
    Q = sparse.csr_matrix(((p * weights).ravel(), (np.tile(rows, 4), nodes.ravel())),
                          shape=(n, n))
    return Q, stance, escape


def _expected(Q, stance, escape, start_w):
    """(Expected strides, probability that the fall is an escape from the mesh) from the
    start (bilinear weights over nodes): E[S] = E[C] + P(the fall is in a stance), C the
    successful apex-to-apex steps (module docstring)."""
    from scipy.sparse import identity
    from scipy.sparse.linalg import splu

    A = splu((identity(Q.shape[0], format="csc") - Q.tocsc()))
    steps = A.solve(np.asarray(Q.sum(axis=1)).ravel())
    in_stance = A.solve(stance)
    return float(start_w @ (steps + in_stance)), float(start_w @ A.solve(escape))


def _start(Zg, ug, Z, u):
    """The gait's apex (Z, u) as bilinear weights over the grid's nodes."""
    _, nodes, weights = _corners(Zg, ug, np.array([Z]), np.array([u]))
    w = np.zeros(Zg.size * ug.size)
    np.add.at(w, nodes[:, 0], weights[:, 0])
    return w


def mean_first_passage(gait: Gait, sigma: float, *, distribution: str = "normal",
                       nodes: int | None = None, bins: int = 32, levels: int = 3,
                       bounds: tuple | None = None, progress=None) -> FirstPassage:
    """Expected strides to a fall on rough ground, from the apex-to-apex Markov chain on a
    mesh, refined ``levels`` times (module docstring).

    Parameters
    ----------
    gait : Gait
        A sagittal gait of a mirror-symmetric hopper (the chain's state is the apex height
        and forward speed).
    sigma : float
        The ground heights' standard deviation, in L0 (finite, > 0).
    distribution : str
        ``"normal"`` or ``"uniform"`` (on ±σ√3).
    nodes : int, optional
        Grid nodes along the apex height Z on the coarsest mesh (4 to 512); each level
        doubles them. By default one per σ of the height's range (16 to 64). The nodes along
        the speed follow from the two axes' per-stride spreads (module docstring; at most
        eight times as many, and 1024).
    bins : int
        Bins of the ground height on the coarsest mesh (4 to 4096); each level doubles them.
    levels : int
        Meshes, 2 to 6: the last change is the error. The finest may take at most 2e8
        strides (nodes along Z · nodes along u · bins).
    bounds : tuple of 4 floats, optional
        (Z_min, Z_max, u_min, u_max) of the mesh; by default the range that 200 Monte Carlo
        runs visit until they fall (at most 20000 strides), widened by half on each side.
        ``FirstPassage.escaped`` says how often the chain leaves it: a passive hopper with
        gravity-free stance does not keep its energy, so its speed wanders over long runs,
        and a mesh it leaves makes ``strides`` a lower bound.
    progress : callable, optional
        Called with a line of text before each mesh.

    Returns
    -------
    FirstPassage
        Expected strides, their discretisation error, Byl and Tedrake's MFPT.

    Raises
    ------
    ValueError
        If the gait is not a sagittal gait of a mirror-symmetric hopper, an argument is out
        of range, the finest mesh would be too large, or the chain leaves the mesh before it
        falls with a probability above 0.01 (then the mesh has no answer).
    """
    _check(gait, sigma, distribution)
    m = gait.model
    if not (m.mirror_symmetric and abs(gait.delta1) <= 1e-9):
        raise ValueError(f"mean_first_passage needs a sagittal gait of a mirror-symmetric "
                         f"hopper (its apex state is height and forward speed); {m.name}'s "
                         "is not: use rough_ground_runs (Monte Carlo)")
    for name, value, low, high in (("nodes", 16 if nodes is None else nodes, 4, 512),
                                   ("bins", bins, 4, 4096), ("levels", levels, 2, 6)):
        if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool)
                and low <= value <= high):
            raise ValueError(f"mean_first_passage {name} = {value!r} must be a whole number "
                             f"from {low} to {high}")
    s = math.sin(m.beta2)
    Z0, u0 = (float(c[0]) for c in _apex(m, full_state(gait)[None, :], s))  # the gait's apex
    ratio = None  # the speed's spacing over the height's
    given = bounds is not None
    if bounds is None:
        bounds, ratio = _pilot(gait, sigma, distribution, s)
    else:
        try:
            bounds = tuple(float(b) for b in bounds)
        except (TypeError, ValueError):
            raise ValueError(f"bounds = {bounds!r} must be 4 numbers") from None
        if not (len(bounds) == 4 and all(map(math.isfinite, bounds))
                and bounds[0] < Z0 < bounds[1] and 0 < bounds[2] < u0 < bounds[3]):
            raise ValueError(f"bounds = {bounds!r} must be (Z_min, Z_max, u_min, u_max) "
                             f"around the gait's apex ({Z0:.6g}, {u0:.6g}), with u_min > 0 "
                             "(forward speeds)")
    from scipy.sparse.linalg import eigs

    if nodes is None:  # a coarsest spacing of about σ in the apex height
        nodes = int(np.clip(round((bounds[1] - bounds[0]) / sigma), 16, 64))
    if ratio is None:  # bounds given: the pilot's spreads of a stride's changes
        ratio = _pilot(gait, sigma, distribution, s)[1]
    spacing = (bounds[1] - bounds[0]) / (int(nodes) - 1) * ratio
    nodes_u = int(np.clip(round((bounds[3] - bounds[2]) / spacing) + 1, 4,
                          min(MAX_SPEED_NODES * int(nodes), 1024)))
    last = int(levels) - 1
    finest = (int(nodes) << last) * (nodes_u << last) * (int(bins) << last)
    if finest > MAX_TRANSITIONS:
        raise ValueError(f"mean_first_passage: the finest mesh would take {finest:.3g} "
                         f"strides ({int(nodes) << last} × {nodes_u << last} nodes, "
                         f"{int(bins) << last} bins), more than {MAX_TRANSITIONS:.0e}: give "
                         "fewer levels, nodes or bins")
    found = []
    for level in range(int(levels)):
        n, nu, k = int(nodes) << level, nodes_u << level, int(bins) << level
        if progress is not None:
            progress(f"mesh {level + 1}/{levels}: {n} × {nu} nodes, {k} bins")
        Zg = np.linspace(bounds[0], bounds[1], n)
        ug = np.linspace(bounds[2], bounds[3], nu)
        Q, stance, escape = _chain(m, Zg, ug, distribution, float(sigma), k)
        found.append((n, nu, k, *_expected(Q, stance, escape, _start(Zg, ug, Z0, u0)), Q))
    *_, escaped, Q = found[-1]
    if escaped > ESCAPE_LIMIT:
        raise ValueError(f"mean_first_passage: the chain leaves its mesh {bounds} before it "
                         f"falls with probability {escaped:.3g} (at most {ESCAPE_LIMIT:g}), so "
                         "the mesh has no answer: "
                         + ("widen the bounds given" if given else
                            "Monte Carlo (rough_ground_runs) has one"))
    lam = float(np.max(eigs(Q, k=1, which="LM", return_eigenvectors=False).real))
    levels_out = tuple((n, nu, k, e) for n, nu, k, e, _, _ in found)
    e = [level[3] for level in levels_out]
    error = abs(e[-1] - e[-2])
    if not _settled(e) and len(e) >= 3:  # no trend to trust: the two last changes
        error += abs(e[-2] - e[-3])
    return FirstPassage(gait, float(sigma), distribution, e[-1], error,
                        1.0 / (1.0 - lam) if lam < 1.0 else math.inf, lam, levels_out,
                        escaped, tuple(bounds))


def _pilot(gait, sigma, distribution, s):
    """The mesh's extent and its axes' spacing ratio, from Monte Carlo runs followed until
    they fall: the apex states they visit, widened by half each side, and the spread of a
    stride's change of the speed over that of the height (module docstring)."""
    m = gait.model
    z0, u0 = _apex(m, full_state(gait)[None, :], s)  # the gait's own apex
    Z, U = [z0], [u0]
    prev_z, prev_u = np.full(PILOT_RUNS, z0[0]), np.full(PILOT_RUNS, u0[0])
    dZ, dU = [], []
    walk = _walk(gait, sigma, distribution, np.random.default_rng(12345), PILOT_RUNS,
                 PILOT_STRIDES)
    for _, alive, _, _, x, ground in walk:
        z, u = _apex(m, x[alive], ground[alive] + s)
        Z.append(z)
        U.append(u)
        dZ.append(z - prev_z[alive])
        dU.append(u - prev_u[alive])
        prev_z[alive], prev_u[alive] = z, u
    z, u = np.concatenate(Z), np.concatenate(U)
    dz, du = max(np.ptp(z), 4 * sigma), max(np.ptp(u), 4 * sigma)
    spread_z = float(np.std(np.concatenate(dZ))) if dZ else sigma
    spread_u = float(np.std(np.concatenate(dU))) if dU else sigma
    ratio = float(np.clip(spread_u / spread_z, 0.25, 1.0)) if spread_z > 0 else 1.0
    # forward speeds only: a mesh reaching u ≤ 0 would hold states that are not strides
    return (float(z.min() - dz / 2), float(z.max() + dz / 2),
            float(max(u.min() - du / 2, 0.05 * u.min())), float(u.max() + du / 2)), ratio
