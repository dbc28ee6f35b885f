import os
import time

import numpy as np
import pytest

import hopperlab as hl
from hopperlab.kernels.appendix import sagittal_fixed_points


def pytest_configure(config):
    """Compile every kernel once, here, before pytest-xdist starts its workers: they load
    the cache instead of each compiling the same kernels at once (about 100 s each, cold).
    With several workers, each (and every process a test starts) runs its compiled and BLAS
    loops on one thread: N workers on N cores, instead of N × N threads that wait for each
    other (idle OpenMP threads spin)."""
    if hasattr(config, "workerinput"):  # a worker: the controller has compiled
        return
    workers = getattr(config.option, "numprocesses", None)
    if workers and workers != 1:
        for name in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                     "MKL_NUM_THREADS"):
            os.environ.setdefault(name, "1")
    from hopperlab.maps.warmup import compile_all

    t0 = time.perf_counter()
    compile_all()
    config._hopperlab_compile = time.perf_counter() - t0


def pytest_report_header(config):
    seconds = getattr(config, "_hopperlab_compile", None)
    return None if seconds is None else f"hopperlab kernels ready in {seconds:.1f} s"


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


def deflated_turning_quartic(k, s2):
    """The turning point ζ_b of Q(ζ) = ζ²(1 − k(1−ζ)²) − s2 (numpy's companion-matrix roots,
    Newton-polished) and Q/(ζ − ζ_b) by numpy's polydiv: for quadratures by scipy's quad with
    the weight (ζ − ζ_b)^(−1/2), sharing nothing with the package's Appendix code."""
    Q = np.array([-k, 2 * k, 1 - k, 0.0, -s2])
    zb = max(r.real for r in np.roots(Q) if abs(r.imag) < 1e-12 and r.real < 1)
    for _ in range(3):
        zb -= np.polyval(Q, zb) / np.polyval(np.polyder(Q), zb)
    return zb, np.polydiv(Q, [1.0, -zb])[0]


def central_difference(f, x, h):
    x = np.asarray(x, dtype=float)
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.array(cols).T


def appendix_fold_and_flip(k_lo=5.0, k_hi=14.0, beta2=2 * np.pi / 5, g=0.4):
    """3D-SLIP's fold (the two sagittal fixed points of the Appendix merge: Δψ = π − 2β2 and
    ∂Δψ/∂θ = 0) and the lower branch's flip (eq. 20's λ2 = −1)."""
    from scipy.optimize import brentq

    from hopperlab.kernels.appendix import eigenvalues_eq20, sweep_angle, sweep_angle_dtheta

    target = np.pi - 2 * beta2

    def turning(k):  # δ2 where ∂Δψ/∂θ (θ = β2 − δ2) vanishes
        return brentq(lambda d: sweep_angle_dtheta(beta2 - d, k), 0.05, beta2 - 0.05, xtol=1e-15)

    fold = brentq(lambda k: sweep_angle(beta2 - turning(k), k) - target, 10.0, k_hi, xtol=1e-13)

    def lower(k):
        return brentq(lambda d: sweep_angle(beta2 - d, k) - target, 1e-6, turning(k), xtol=1e-15)

    flip = brentq(lambda k: eigenvalues_eq20(lower(k), k, g=g, beta2=beta2)[1] + 1, k_lo, fold - 1,
                  xtol=1e-13)
    return fold, flip
