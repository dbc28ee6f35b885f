import numpy as np
import pytest

import hopperlab as hl
from hopperlab._appendix import sagittal_fixed_points


@pytest.fixture(scope="session")
def slip_fixed_points():
    """The analytic sagittal fixed points (lower, upper) of 3D-SLIP at k = 10."""
    return sagittal_fixed_points(10.0)


@pytest.fixture(scope="session")
def models():
    """The four presets at k = 10, the paper's settings (the roach on the upper branch)."""
    return {name: hl.preset(name) for name in hl.PRESETS}


@pytest.fixture(scope="session")
def gaits(models):
    out = {}
    for name in ("slip3d", "kangaroo", "rhex"):
        for b in ("lower", "upper"):
            out[name, b] = hl.find_gait(models[name], branch=b)
    out["roach", "upper"] = hl.find_gait(models["roach"])
    out["roach", "lower"] = hl.find_gait(hl.preset("roach", branch="lower"))
    return out


def central_difference(f, x, h):
    x = np.asarray(x, dtype=float)
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.array(cols).T
