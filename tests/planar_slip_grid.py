"""The validation grid of sagittal gait discovery and the planar-SLIP route's answers on it.

Every point's answer (the reference's forward sagittal gaits, each (δ2*, in-plane eigenvalue),
ascending in δ2) is computed by ``planar_slip.sagittal_gaits`` (tests/planar_slip.py: numpy +
scipy's solve_ivp DOP853 at rtol = atol = 1e-13, sharing nothing with hopperlab) and kept in
``data/planar_slip_grid.json``, written by

    python tests/planar_slip_grid.py            # 7 min of CPU: 3 min 50 s on two cores

so that a test run compares hopperlab with every point in seconds instead of the 7 CPU-minutes the
reference needs. ``tests/test_discovery.py::test_the_grid_file_is_the_reference_route``
recomputes a sample of the points with the reference in every run and requires the file's
answers, so a file that drifts from its route fails.
"""

from __future__ import annotations

import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import planar_slip as ps

FILE = Path(__file__).parent / "data" / "planar_slip_grid.json"
B72 = 2.0 * math.pi / 5.0  # the paper's β2 = 72°

GRID_K = (2.0, 3.0, 5.0, 8.0, 12.0, 20.0, 30.0)
GRID_G = (0.2, 0.3, 0.4)
GRID_B = (55, 62, 68, 72, 75)  # degrees above the ground; 72 means exactly 2π/5
# k_t where the reference's gait count changes between GRID_K values, by bisection of the
# count in k to 1e-7 (planar_slip.sagittal_gaits): (stance_gravity, β2°, g) -> [k_t, ...].
# Gravity-free stance: the gaits do not depend on g (the folds are the same for every g); each
# k_t is a fold. Gravity in stance: of two k_t the first is where a lower gait enters through
# δ2 = 0 (1 → 2 gaits, the new one in a sliver below a no_touchdown band) and the second a fold
# (2 → 0); (True, 55, 0.2) has its δ2 = 0 entry below k = 2, and at (True, 55, 0.4) the count
# bisection stopped at the entry, the fold lying between it and k = 5.
GRID_TRANSITIONS = {
    (False, 55, None): [2.8210662], (False, 62, None): [4.7060321],
    (False, 68, None): [8.2557606], (False, 72, None): [13.1867929],
    (False, 75, None): [20.1387202],
    (True, 55, 0.2): [3.5275477], (True, 55, 0.3): [2.4742040, 3.8932016],
    (True, 55, 0.4): [3.2217781], (True, 62, 0.2): [2.5510435, 5.7047729],
    (True, 62, 0.3): [3.7433483, 6.2241740], (True, 62, 0.4): [4.8817558, 6.7595129],
    (True, 68, 0.2): [4.0434724, 9.7042091], (True, 68, 0.3): [5.9384156, 10.4602202],
    (True, 68, 0.4): [7.7518969, 11.2415600], (True, 72, 0.2): [5.9727090, 15.1540265],
    (True, 72, 0.3): [8.7756810, 16.1832086], (True, 72, 0.4): [11.4610498, 17.2488572],
    (True, 75, 0.2): [8.5420822, 22.7290752], (True, 75, 0.3): [12.5539026, 24.0866372],
    (True, 75, 0.4): [16.4005983, 25.4943622],
}


def beta_of(deg):
    return B72 if deg == 72 else math.radians(deg)


def _grid():
    pts = []
    for sg in (False, True):
        for b in GRID_B:
            for g in GRID_G:
                ks = list(GRID_K)
                for kt in GRID_TRANSITIONS.get((sg, b, None if not sg else g), []):
                    ks += [round(kt - 1e-3, 7), round(kt + 1e-3, 7)]
                for k in sorted(ks):
                    name = f"{'sg' if sg else 'free'}-b{b}-g{g}-k{k:.8g}"
                    pts.append((name, k, g, b, sg))
    return pts


GRID = _grid()  # (id, k, g, β2 in degrees, stance gravity)


def reference(point) -> dict:
    """The reference's answer at one grid point: its gaits and whether its scan gave up."""
    name, k, g, b, sg = point
    gaits, info = ps.sagittal_gaits(k, g, beta_of(b), sg)
    return {"gaits": [[float(d2), float(lam)] for d2, lam in gaits],
            "gave_up": [n for n in info.notes if "gave up" in n]}


def load() -> dict:
    """id → the reference's answer, as the file holds it."""
    return json.loads(FILE.read_text())["points"]


def main() -> None:
    with ProcessPoolExecutor() as pool:
        answers = dict(zip([p[0] for p in GRID], pool.map(reference, GRID, chunksize=4)))
    FILE.parent.mkdir(exist_ok=True)
    FILE.write_text(json.dumps({
        "route": "tests/planar_slip.py sagittal_gaits (scipy solve_ivp DOP853, rtol = atol = "
                 "1e-13); written by python tests/planar_slip_grid.py",
        "points": answers}, indent=1) + "\n")
    print(f"{len(answers)} points written to {FILE}", file=sys.stderr)


if __name__ == "__main__":
    main()
