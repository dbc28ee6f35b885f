"""Reproduce the paper's Figure 4 (eigenvalues versus k for the four hoppers) into a folder.

    python examples/reproduce_figure4.py [OUTDIR] [K_FROM K_TO]
"""

import sys
from pathlib import Path

import hopperlab as hl
from hopperlab.plots.figures import figure4

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples")
k_from, k_to = (float(v) for v in sys.argv[2:4]) if len(sys.argv) > 3 else (5.0, 14.0)
out.mkdir(parents=True, exist_ok=True)
branches = {name: hl.follow(name, "k", k_from, k_to) for name in hl.PRESETS}
for name, b in branches.items():
    kinds = ", ".join(f"{sp.kind} at k = {sp.p:.6f}" for sp in b.special if sp.block != "mixed")
    print(f"{name:<9} {len(b):>4} points   {kinds}")
print("wrote", *figure4(branches, out))
