"""Each smooth piece's eigenvalues and unit-circle test functions, for one Jacobian or a
stack of them (``J`` of shape (..., d, d), d = 2 or 3).

Where the sagittal subspace δ1 = 0 is invariant (row δ1 vanishes off the diagonal, a
mirror-symmetric hopper on a sagittal gait), the eigenvalues split into the in-plane block's
and the out-of-plane one (paper §III-A, eq. 20). The test functions ψ vanish where an
eigenvalue crosses the unit circle (used by continuation and atlases alike):

- ``+1``: det(B − I), an eigenvalue +1 (a fold when B is the in-plane block);
- ``flip``: det(B + I), an eigenvalue −1;
- ``torus``: det(B ⊙ B − I), λ_i λ_j = 1 (bialternate product: a complex pair on the circle);
- on the out-of-plane eigenvalue a: a − 1 and a + 1.
"""

from __future__ import annotations

import numpy as np

DECOUPLED_TOL = 1e-8  # |J[δ1, j≠δ1]| ≤ this × max(1, max |J|): the blocks decouple


def decoupled(J: np.ndarray, i_delta1: int) -> np.ndarray | bool:
    """(...,) bool: row δ1 of J vanishes off the diagonal."""
    if J.ndim == 2:  # one matrix: the same test on Python floats, without numpy's overhead
        rows = J.tolist()
        scale = max(1.0, max(abs(v) for r in rows for v in r))
        return all(abs(v) <= DECOUPLED_TOL * scale for j, v in enumerate(rows[i_delta1])
                   if j != i_delta1)
    others = [j for j in range(J.shape[-1]) if j != i_delta1]
    scale = np.maximum(1.0, np.max(np.abs(J), axis=(-2, -1)))
    return np.max(np.abs(J[..., i_delta1, others]), axis=-1) <= DECOUPLED_TOL * scale


def by_modulus(w: np.ndarray) -> np.ndarray:
    """Eigenvalues along the last axis, largest modulus first (stable order)."""
    order = np.argsort(-np.abs(w), axis=-1, kind="stable")
    return np.take_along_axis(w, order, axis=-1)


def spectrum(J: np.ndarray, i_delta1: int):
    """(eigenvalues (..., d), in-plane (..., d−1), out-of-plane (...,), decoupled (...,)):
    every eigenvalue by modulus, and the split ones (NaN where the blocks do not decouple)."""
    J = np.asarray(J, dtype=float)
    w = by_modulus(np.linalg.eigvals(J).astype(complex))
    dec = np.asarray(decoupled(J, i_delta1))  # one matrix: a 0-d array, as a stack's entry
    others = [j for j in range(J.shape[-1]) if j != i_delta1]
    block = J[..., others, :][..., :, others]
    inp = by_modulus(np.linalg.eigvals(block).astype(complex))
    out = J[..., i_delta1, i_delta1].astype(complex)
    nan = complex(np.nan, np.nan)
    return w, np.where(dec[..., None], inp, nan), np.where(dec, out, nan), dec


def bialternate_minus_identity(B: np.ndarray) -> np.ndarray:
    """B ⊙ B − I for square B (..., m, m): its determinant vanishes when λ_i λ_j = 1."""
    m = B.shape[-1]
    pairs = [(p, q) for p in range(1, m) for q in range(p)]
    p, q = (np.array([a[i] for a in pairs]) for i in (0, 1))
    Bpr = B[..., p[:, None], p[None, :]]
    Bqs = B[..., q[:, None], q[None, :]]
    Bps = B[..., p[:, None], q[None, :]]
    Bqr = B[..., q[:, None], p[None, :]]
    return Bpr * Bqs - Bps * Bqr - np.eye(len(pairs))


def test_functions(J: np.ndarray, i_delta1: int, split: bool) -> dict[str, np.ndarray]:
    """ψ for each kind of crossing, on the decoupled blocks when ``split`` (a bool for the
    whole stack), else on the whole (mixed) Jacobian."""
    J = np.asarray(J, dtype=float)
    out = {}
    if split:
        others = [j for j in range(J.shape[-1]) if j != i_delta1]
        blocks = {"in-plane": J[..., others, :][..., :, others]}
        a = J[..., i_delta1, i_delta1]
        out["+1 out-of-plane"] = a - 1.0
        out["flip out-of-plane"] = a + 1.0
    else:
        blocks = {"mixed": J}
    for name, B in blocks.items():
        eye = np.eye(B.shape[-1])
        out[f"+1 {name}"] = np.linalg.det(B - eye)
        out[f"flip {name}"] = np.linalg.det(B + eye)
        if B.shape[-1] >= 2:
            out[f"torus {name}"] = np.linalg.det(bialternate_minus_identity(B))
    return out
