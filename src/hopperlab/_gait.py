"""Periodic gaits: fixed points of the stride map and their stability (paper §III)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ._model import Model
from ._stride import Stride, StrideFailure, StrideMap

BRANCHES = ("lower", "upper")
NEWTON_TOL = 1e-12
DECOUPLED_TOL = 1e-8


class GaitNotFound(ValueError):
    """No fixed point where one was asked for; ``residual`` is the last |P(x) − x|."""

    def __init__(self, message: str, residual: float = float("nan")):
        super().__init__(message)
        self.residual = residual


@dataclass(frozen=True)
class PieceStability:
    """Eigen-decomposition of one smooth piece of the stride map at a fixed point."""

    leg: int
    side: int
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray  # columns
    spectral_radius: float
    in_plane: np.ndarray | None  # eigenvalues of the sagittal block, where it decouples
    out_of_plane: complex | None  # the δ1 eigenvalue, where it decouples

    @classmethod
    def of(cls, leg, side, jacobian, i_delta1):
        w, vec = np.linalg.eig(jacobian)
        order = np.argsort(-np.abs(w), kind="stable")
        w, vec = w[order], vec[:, order]
        others = [j for j in range(jacobian.shape[0]) if j != i_delta1]
        scale = max(1.0, float(np.max(np.abs(jacobian))))
        in_plane = out_of_plane = None
        # the sagittal subspace δ1 = 0 is invariant: row δ1 vanishes off the diagonal
        if max(abs(jacobian[i_delta1, j]) for j in others) <= DECOUPLED_TOL * scale:
            block = jacobian[np.ix_(others, others)]
            in_plane = block[0] if block.shape == (1, 1) else np.linalg.eigvals(block)
            in_plane = in_plane[np.argsort(-np.abs(in_plane), kind="stable")]
            out_of_plane = complex(jacobian[i_delta1, i_delta1])
        return cls(leg, side, jacobian, w, vec, float(np.max(np.abs(w))), in_plane, out_of_plane)


@dataclass(frozen=True)
class Gait:
    """A periodic gait: fixed point x* = P(x*) of the stride map and its stability."""

    model: Model
    x: np.ndarray  # (δ1, δ2) for conservative models, else (v, δ1, δ2)
    stride: Stride
    pieces: tuple[PieceStability, ...]
    residual: float
    branch: str | None = None

    @property
    def v(self) -> float:
        return 1.0 if self.x.size == 2 else float(self.x[0])

    @property
    def delta1(self) -> float:
        return float(self.x[-2])

    @property
    def delta2(self) -> float:
        return float(self.x[-1])

    @property
    def worst(self) -> PieceStability:
        return max(self.pieces, key=lambda p: p.spectral_radius)

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the least stable piece (of the only piece where the map is smooth)."""
        return self.worst.eigenvalues

    @property
    def eigenvectors(self) -> np.ndarray:
        return self.worst.eigenvectors

    @property
    def in_plane(self):
        return self.worst.in_plane

    @property
    def out_of_plane(self):
        return self.worst.out_of_plane

    @property
    def spectral_radius(self) -> float:
        return max(p.spectral_radius for p in self.pieces)

    @property
    def stable(self) -> bool:
        """True only if every smooth piece has all eigenvalues inside the unit circle."""
        return all(p.spectral_radius < 1.0 for p in self.pieces)

    @property
    def smooth(self) -> bool:
        return len(self.pieces) == 1


def _sagittal(d2: float, dim: int) -> np.ndarray:
    return np.array([0.0, d2]) if dim == 2 else np.array([1.0, 0.0, d2])


def sagittal_roots(P: StrideMap, n_scan: int = 200) -> tuple[list[float], float]:
    """All δ2 in (0, β2) where the sagittal stride returns δ2 (δ1 = 0, v = 1), ascending,
    and the smallest |δ2' − δ2| seen on the scan."""
    beta2 = P.model.beta2

    def residual(d2):
        return float(P(np.array([0.0, d2]))[1] - d2)

    grid = np.linspace(0.0, beta2, n_scan + 2)[1:-1]
    values = []
    failures = []
    for d2 in grid:
        try:
            values.append(residual(d2))
        except StrideFailure as e:
            values.append(np.nan)
            failures.append(e.reason)
    roots = []
    for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
        if np.isfinite(fa) and np.isfinite(fb) and fa * fb < 0.0:
            try:
                roots.append(brentq(residual, a, b, xtol=1e-14, rtol=1e-15))
            except (StrideFailure, ValueError):
                pass
    finite = [abs(v) for v in values if np.isfinite(v)]
    if not finite:
        common = max(set(failures), key=failures.count) if failures else "unknown"
        raise GaitNotFound(f"no sagittal gait of {P.model.name} at k = {P.model.k:g}: every stride "
                           f"with δ2 in (0, β2) fails (mostly: {common})")
    return roots, min(finite)


def _newton(P: StrideMap, x0: np.ndarray, max_iter: int = 40) -> tuple[np.ndarray, Stride, float]:
    """Newton on P(x) − x with the exact Jacobian, backtracking on failed or worse strides
    (the same iteration as the compiled batch Newton); the stride at the fixed point with
    every piece's Jacobian."""
    reduced = x0.size == 2
    sl = slice(1, 3) if reduced else slice(0, 3)
    eye = np.eye(x0.size)

    def step(x):
        full, _ = P._full_state(x)
        P._kernel(full, True)
        return P._buf.x_next[sl] - x, P._buf.jac[0][sl, sl] - eye

    try:
        res, A = step(x0)
    except StrideFailure as e:
        raise GaitNotFound(f"no gait near {x0.tolist()}: the first stride fails ({e})") from None
    x, norm = x0.copy(), float(np.max(np.abs(res)))
    for _ in range(max_iter):
        if norm <= NEWTON_TOL:
            break
        if not np.all(np.isfinite(A)):
            raise GaitNotFound(f"the stride map's Jacobian at {x.tolist()} is not finite "
                               f"(last residual {norm:.3g}): check the model's gains", norm)
        try:
            dx = np.linalg.solve(A, -res)
        except np.linalg.LinAlgError:
            raise GaitNotFound(f"Newton stopped at {x.tolist()}: P − I is singular "
                               f"(last residual {norm:.3g})", norm) from None
        lam = 1.0
        for _ in range(12):
            x_try = x + lam * dx
            try:
                res_try, A_try = step(x_try)
                n_try = float(np.max(np.abs(res_try)))
                if n_try < norm or n_try <= NEWTON_TOL:
                    break
            except (StrideFailure, ValueError):
                pass
            lam *= 0.5
        else:
            raise GaitNotFound(f"Newton diverged near {x.tolist()} (last residual {norm:.3g})", norm)
        x, res, A, norm = x_try, res_try, A_try, n_try
    if norm > 1e-9:
        raise GaitNotFound(f"Newton did not converge from {x0.tolist()} (last residual {norm:.3g})",
                           norm)
    return x, P.evaluate(x, jacobian=True), norm


def find_gait(model: Model, *, branch: str | None = None, delta2: float | None = None,
              guess=None, stride_map: StrideMap | None = None) -> Gait:
    """A periodic gait of ``model``.

    - ``branch="lower"`` / ``"upper"``: the sagittal gait (δ1 = 0, v = 1) with the smaller /
      larger δ2 of the sagittal fixed points;
    - ``delta2=...``: Newton from the sagittal state with that δ2;
    - ``guess=...``: Newton from a general state ((δ1, δ2) or (v, δ1, δ2));
    - none: the model's design gait (``design_delta2``) if it has one, else ``"lower"``.

    Conservative models use the reduced map on (δ1, δ2) (eq. 9), others the full map (eq. 8).
    """
    P = stride_map or StrideMap(model)
    dim = P.dim
    if sum(a is not None for a in (branch, delta2, guess)) > 1:
        raise ValueError("give at most one of branch, delta2 and guess")
    if branch is None and delta2 is None and guess is None:
        if model.design_delta2 is not None:
            delta2 = model.design_delta2
        else:
            branch = "lower"
    if guess is not None:
        x0 = np.asarray(guess, dtype=float)
        if x0.shape != (dim,):
            raise ValueError(f"guess must have {dim} components for this model, got {x0.shape}")
    elif delta2 is not None:
        x0 = _sagittal(float(delta2), dim)
    else:
        if branch not in BRANCHES:
            raise ValueError(f"branch = {branch!r} must be one of {BRANCHES}")
        roots, closest = sagittal_roots(P)
        if not roots:
            raise GaitNotFound(
                f"no sagittal gait of {model.name} at k = {model.k:g}, g = {model.g:g}, "
                f"beta2 = {model.beta2:g}: the stride never returns δ2 for δ2 in (0, β2) "
                f"(smallest residual |δ2' − δ2| = {closest:.3g}; above the fold, or every "
                "stride fails)", closest)
        x0 = _sagittal(roots[0] if branch == "lower" else roots[-1], dim)
    x, s, norm = _newton(P, x0)
    if not all(np.all(np.isfinite(p.jacobian)) for p in s.pieces):
        raise GaitNotFound(f"the stride map's Jacobian at the gait {x.tolist()} is not finite: "
                           "check the model's gains", norm)
    i_delta1 = dim - 2
    pieces = tuple(PieceStability.of(p.leg, p.side, p.jacobian, i_delta1) for p in s.pieces)
    return Gait(model=model, x=x, stride=s, pieces=pieces, residual=norm, branch=branch)
