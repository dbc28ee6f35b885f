"""Robustness over an atlas: at every stable gait of the grid, the largest steps up and down
(``analysis.steps.largest_step``) and the strides to a fall on rough ground by Monte Carlo
(``analysis.rough.rough_ground_runs``) at each σ, as variables of the atlas. They are
computed in the atlas's own blocks, in this process or on a Dask cluster, into the same Zarr
store, and a rerun resumes them as it resumes the rest.

Each cell's Monte Carlo runs have their own seed, ``cell_seed(seed, point, branch, k)``
(numpy's ``SeedSequence`` of the four, the grid point's flat index in the axes' C order, the
branch's and σ's positions), so a cell's runs are the same whichever block, worker or order
computes them, and ``rough_ground_runs(gait, sigma, runs=runs, seed=cell_seed(...))``
repeats them exactly.

A cell without a stable gait has no value (``robust_status`` says why): an unstable gait
has no steps to recover from and falls on level ground too. So has a gait that is a fixed
point of the reduced map but not of the full one (its speed drifts: ``full_state``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np

from ..analysis.rough import DISTRIBUTIONS, MAX_RUNS, MAX_SIGMA
from ..util.checks import is_number

POINTS_PER_BLOCK = 100  # about as long a block as the atlas's own 2000 points
# robust_status: why a cell has (or has not) its robustness values
COMPUTED, NOT_STABLE, SPEED_DRIFTS = 0, 1, 2
STATUS = {COMPUTED: "computed", NOT_STABLE: "no_stable_gait", SPEED_DRIFTS: "speed_drifts"}


@dataclass(frozen=True)
class Robustness:
    """What an atlas computes at each stable gait besides its stability.

    Attributes
    ----------
    steps : bool
        The largest step up and down (``largest_step`` with its defaults).
    sigmas : tuple of float
        Ground roughnesses σ (L0) for Monte Carlo strides to a fall; none for no runs.
    runs : int
        Monte Carlo runs per cell and σ (2 to 1000000).
    seed : int
        The atlas's seed (≥ 0); each cell's own follows from it (``cell_seed``).
    distribution : str
        ``"normal"`` or ``"uniform"``.
    max_strides : int
        The most strides of a run (1 to 10000000; a run still going is censored).
    """

    steps: bool = False
    sigmas: tuple[float, ...] = ()
    runs: int = 200
    seed: int = 0
    distribution: str = "normal"
    max_strides: int = 10_000

    def __post_init__(self):
        s = tuple(self.sigmas)
        if not all(is_number(v) and math.isfinite(v) and 0 < v <= MAX_SIGMA for v in s):
            raise ValueError(f"rough sigmas = {self.sigmas!r}: each a ground roughness in "
                             f"(0, {MAX_SIGMA:g}] (L0)")
        if len(set(s)) != len(s):
            raise ValueError(f"rough sigmas = {self.sigmas!r}: give each σ once")
        object.__setattr__(self, "sigmas", tuple(float(v) for v in s))
        for name, low, high in (("runs", 2, MAX_RUNS), ("seed", 0, 2**63 - 1),
                                ("max_strides", 1, 10_000_000)):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                    and low <= v <= high):
                raise ValueError(f"rough {name} = {v!r} must be a whole number from {low} to "
                                 f"{high}")
            object.__setattr__(self, name, int(v))
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(f"rough distribution = {self.distribution!r} must be one of "
                             f"{', '.join(DISTRIBUTIONS)}")
        if not isinstance(self.steps, bool):
            raise ValueError(f"steps = {self.steps!r} must be True or False")

    @property
    def wanted(self) -> bool:
        return self.steps or bool(self.sigmas)

    def to_spec(self) -> dict:
        return {**asdict(self), "sigmas": list(self.sigmas)}


def from_spec(s: dict | None) -> Robustness | None:
    return None if s is None else Robustness(**{**s, "sigmas": tuple(s["sigmas"])})


def cell_seed(seed: int, point: int, branch: int, k: int) -> int:
    """The seed of one cell's Monte Carlo runs: the atlas's ``seed``, the grid point's flat
    index ``point``, the branch's position and σ's position ``k`` (module docstring)."""
    return int(np.random.SeedSequence([seed, point, branch, k]).generate_state(1, np.uint64)[0])


def layout(grid) -> dict[str, Any]:
    """The robustness variables of ``grid`` (an ``atlases.grid.Grid``, which imports this
    module): name -> (dims after the grid's, dtype, fill, attrs)."""
    rb = grid.robust  # None unless something is wanted (make_grid)
    if rb is None:
        return {}
    out: dict[str, Any] = {"robust_status": (("branch",), "i1", -1, {
        "long_name": "why the robustness variables have a value here (or not)",
        "flag_values": np.array([-1] + list(STATUS), dtype=np.int8),
        "flag_meanings": " ".join(["not_computed"] + list(STATUS.values()))})}
    if rb.steps:
        from ..analysis.steps import MAX_DOWN

        out["step_up"] = (("branch",), "f8", np.nan, {
            "long_name": "largest step up the gait recovers from (largest_step; at most the "
                         "flight's apex above touchdown height)", "units": "L0"})
        out["step_down"] = (("branch",), "f8", np.nan, {
            "long_name": f"largest step down the gait recovers from (largest_step; "
                         f"{MAX_DOWN:g}, the deepest tried, where none fails)", "units": "L0"})
    if rb.sigmas:
        runs = f"{rb.runs} Monte Carlo runs of at most {rb.max_strides} strides"
        out["strides_to_fall"] = (("branch", "sigma"), "f8", np.nan, {
            "long_name": f"mean strides completed before a fall on rough ground ({runs})",
            "units": "1"})
        out["strides_to_fall_half_width"] = (("branch", "sigma"), "f8", np.nan, {
            "long_name": "half-width of the mean's 95 % confidence interval", "units": "1"})
        out["strides_censored"] = (("branch", "sigma"), "i4", -1, {
            "long_name": "runs still running after max_strides (then the mean is a lower "
                         "bound); -1 where the cell has no runs"})
    return out


def sizes(grid) -> dict[str, int]:
    rb = grid.robust
    return {"sigma": len(rb.sigmas)} if rb is not None and rb.sigmas else {}


def arrays(grid, rows: Sequence[int], a: dict) -> dict[str, np.ndarray]:
    """The robustness arrays of a block's ``rows``, from the block's atlas arrays ``a``
    (its gaits and their stability): (rows, N0, branch) and (rows, N0, branch, sigma)."""
    from ..analysis.rough import rough_ground_runs
    from ..analysis.steps import largest_step
    from ..maps.gait import GaitNotFound, find_gait

    rb = grid.robust
    if rb is None:
        return {}
    R, N, B = a["status"].shape
    S = len(rb.sigmas)
    out = {"robust_status": np.full((R, N, B), NOT_STABLE, dtype=np.int8)}
    if rb.steps:
        out["step_up"], out["step_down"] = np.full((R, N, B), np.nan), np.full((R, N, B), np.nan)
    if S:
        out["strides_to_fall"] = np.full((R, N, B, S), np.nan)
        out["strides_to_fall_half_width"] = np.full((R, N, B, S), np.nan)
        out["strides_censored"] = np.full((R, N, B, S), -1, dtype=np.int32)
    name0, ps = grid.axes[0]
    for i, row in enumerate(rows):
        values = grid.row_values(row)
        rest = np.unravel_index(row, grid.shape[1:]) if len(grid.shape) > 1 else ()
        for j in range(N):
            for ib in range(B):
                if not a["stable"][i, j, ib]:
                    continue
                x = a["x"][i, j, ib]
                model = grid.family.model_on(x, **values, **{name0: ps[j]})
                gait = find_gait(model, guess=x, rtol=grid.rtol, atol=grid.atol)
                if not gait.stable:  # a radius this close to 1 has no steps or runs either
                    continue
                try:
                    if rb.steps:
                        lim = largest_step(gait)
                        out["step_up"][i, j, ib] = lim.up.height
                        out["step_down"][i, j, ib] = lim.down.height
                    point = int(np.ravel_multi_index((j,) + tuple(rest), grid.shape))
                    for k, sigma in enumerate(rb.sigmas):
                        r = rough_ground_runs(gait, sigma, runs=rb.runs,
                                              max_strides=rb.max_strides,
                                              seed=cell_seed(rb.seed, point, ib, k),
                                              distribution=rb.distribution)
                        out["strides_to_fall"][i, j, ib, k] = r.mean
                        out["strides_to_fall_half_width"][i, j, ib, k] = r.half_width
                        out["strides_censored"][i, j, ib, k] = r.censored
                except GaitNotFound:  # a fixed point of the reduced map whose speed drifts
                    out["robust_status"][i, j, ib] = SPEED_DRIFTS
                    continue
                out["robust_status"][i, j, ib] = COMPUTED
    return out
