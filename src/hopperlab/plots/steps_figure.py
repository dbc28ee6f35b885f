"""The picture of the largest steps along a branch: the band of single steps, up (above
zero) and down (below), that each stable gait recovers from, against the branch's
parameter."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .pictures import save  # the one atomic writer of figures


def steps_figure(steps, path) -> Path:
    """Write ``steps`` (``analysis.steps.BranchSteps``) to ``path`` (PNG)."""
    from .style import house

    with house():
        return _steps_figure(steps, path)


def _steps_figure(steps, path) -> Path:
    import matplotlib.pyplot as plt

    from .atlas_figure import SYMBOLS
    from .style import ONE_COLUMN

    fig, ax = plt.subplots(figsize=(1.3 * ONE_COLUMN, ONE_COLUMN), layout="constrained")
    p, up, down = steps.p, steps.up, steps.down
    # in the branch's own order (it turns at folds): each run of stable rows drawn alone
    stable = np.isfinite(up)
    runs = np.split(np.arange(p.size), np.nonzero(np.diff(stable.astype(int)))[0] + 1)
    first = True
    for run in runs:
        if not stable[run[0]]:
            continue
        ax.fill_between(p[run], -down[run], up[run], color="C0", alpha=0.2, linewidth=0,
                        label="recovered" if first else None)
        ax.plot(p[run], up[run], "-", color="C0", label="largest step up" if first else None)
        ax.plot(p[run], -down[run], "-", color="C1",
                label="largest step down" if first else None)
        first = False
    deep = stable & (steps.reason_down == "")  # nothing down to the range's end failed
    if deep.any():
        ax.plot(p[deep], -down[deep], "v", color="C1", markersize=3,
                label="no fall down to the deepest step tried")
    ax.axhline(0.0, color="0.5", linewidth=0.6)
    ax.set_xlabel(SYMBOLS.get(steps.param, steps.param))
    ax.set_ylabel(r"step height $s$ ($L_0$)")
    if not first:
        ax.legend(frameon=False, fontsize="small")
    return save(fig, Path(path))
