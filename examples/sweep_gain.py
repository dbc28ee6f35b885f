"""Lateral foot placement (docs/conventions.md): which gains stabilise 3D-SLIP at k = 10?

    python examples/sweep_gain.py [OUTDIR]
"""

import sys
from pathlib import Path

import numpy as np

import hopperlab as hl
from hopperlab.analysis.summary import stable_intervals
from hopperlab.plots.pictures import gain

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples")
out.mkdir(parents=True, exist_ok=True)
for branch in ("lower", "upper"):
    b = hl.follow("slip3d", "placement_gain", 0.0, 25.0, branch=branch, fixed={"k": 10.0})
    stable = stable_intervals(b, "lower")  # no fold: one half
    crossings = ", ".join(f"{sp.kind} {sp.block} at {sp.p:.8f}" for sp in b.special)
    print(f"{branch}: stable for gains {stable or 'nowhere'} ({crossings}); "
          f"in-plane eigenvalue {np.ptp(b.in_plane[:, 0, 0].real):.1e}-constant at "
          f"{b.in_plane[0, 0, 0].real:.6f}")
    gain(b, out / f"gain_{branch}.png", stable)
