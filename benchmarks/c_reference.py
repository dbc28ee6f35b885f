"""The hand-written C stride of 3D-SLIP (slip3d.c), built with the system C compiler and called
through ctypes: the compiled limit hopperlab's kernel is measured against.

``build(directory)`` writes tableau.h (DOP853's coefficients from scipy, to the last bit) and
compiles libslip3d.so with ``cc -O3 -march=native``; it returns None, with the reason, where
there is no C compiler. ``CStride.strides(X, tol, jacobian)`` runs a batch in one C call.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FLAGS = ["-O3", "-march=native", "-shared", "-fPIC"]


def _tableau() -> str:
    from scipy.integrate._ivp import dop853_coefficients as d

    def arr(a):
        if a.ndim == 1:
            return "{" + ", ".join(repr(float(v)) for v in a) + "}"
        return "{" + ",\n    ".join(arr(r) for r in a) + "}"

    return (f"#define NS {d.N_STAGES}\n#define NSE {d.N_STAGES_EXTENDED}\n"
            f"static const double A[{d.A.shape[0]}][{d.A.shape[1]}] = {arr(d.A)};\n"
            f"static const double C[{d.C.size}] = {arr(d.C)};\n"
            f"static const double E3[{d.E3.size}] = {arr(d.E3)};\n"
            f"static const double E5[{d.E5.size}] = {arr(d.E5)};\n"
            f"static const double D[{d.D.shape[0]}][{d.D.shape[1]}] = {arr(d.D)};\n")


def build(directory: Path) -> tuple[CStride | None, str]:
    """(the C stride, the compiler's name and flags) or (None, why not)."""
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        return None, "no C compiler (cc, gcc or clang) on PATH: the C reference is skipped"
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "tableau.h").write_text(_tableau())
    lib = directory / "libslip3d.so"
    cmd = [cc, *FLAGS, f"-I{directory}", str(HERE / "slip3d.c"), "-o", str(lib), "-lm"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        return None, f"the C reference did not compile ({' '.join(cmd)}): {done.stderr.strip()}"
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    return CStride(lib), f"{version.splitlines()[0] if version else cc} {' '.join(FLAGS[:2])}"


class CStride:
    def __init__(self, lib: Path):
        self._lib = ctypes.CDLL(str(lib))
        dp = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        ip = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")
        d = ctypes.c_double
        self._lib.strides.argtypes = [ctypes.c_int, dp, d, d, d, d, ctypes.c_int, d, d, dp, dp, ip]
        self._lib.strides.restype = None

    def strides(self, X, *, k, g, beta2, tol, jacobian=False, g_stance=0.0):
        """(x_next (n, 3), J (n, 3, 3), steps (n,)) from full states X (n, 3); steps −1 where
        the stride fails."""
        X = np.ascontiguousarray(X, dtype=float)
        n = len(X)
        x_next, J, steps = np.empty((n, 3)), np.full((n, 3, 3), np.nan), np.empty(n, np.int32)
        self._lib.strides(n, X, k, g, g_stance, beta2, int(jacobian), tol, tol, x_next, J, steps)
        return x_next, J, steps
