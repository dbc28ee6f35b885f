"""hopperlab: periodic gaits and stability of three-dimensional point-mass hoppers.

The public surface, all in one place::

    preset(name, **overrides) -> Model          the paper's hoppers as data
    Model, Leg, Passive, Prescribed             build your own
    StrideMap(model)                            touchdown → touchdown, with exact Jacobians
    find_gait(model, branch=..., delta2=...)    periodic gaits and their eigenvalues
    find_gaits(model, askew=False)              every gait the adaptive scan finds, labelled
    stride_batch(model, X, params=...)          many strides in one parallel compiled call
    gait_batch(model, X0, params=...)           many gait solves likewise
    follow(model, param, p_from, p_to)          a branch of gaits by continuation
    atlas(model, axes, branches=...)            stability over a grid of design parameters
                                                (xarray Dataset; Zarr store, Dask cluster)
    family(model, **fixed)                      a hopper's design parameters, by name
    simulate(model, x0, strides)                the hybrid trajectory, forces and events
    perturbation_response(gait, delta), basin(gait, d1, d2)
    load_model(path), model_toml(model)         hoppers as TOML files
"""

from ._cache import install as _install_kernel_cache

_install_kernel_cache()  # before any kernel is decorated: see _cache.py

from ._atlas_run import atlas, open_atlas  # noqa: E402
from ._batch import BATCH_REASONS, BatchResult  # noqa: E402
from ._batch import gaits as gait_batch  # noqa: E402
from ._batch import strides as stride_batch  # noqa: E402
from ._continuation import Branch, SpecialPoint, follow  # noqa: E402
from ._family import Family, family  # noqa: E402
from ._gait import Gait, GaitNotFound, PieceStability, find_gait, find_gaits  # noqa: E402
from ._model import Leg, Model, Passive, Prescribed  # noqa: E402
from ._presets import PRESETS, preset  # noqa: E402
from ._perturb import Basin, Response, basin, perturbation_response  # noqa: E402
from ._simulate import Simulation, simulate  # noqa: E402
from ._stride import Piece, Stride, StrideFailure, StrideMap  # noqa: E402
from ._toml import ModelFileError, load_model, model_toml  # noqa: E402

__all__ = [
    "atlas", "open_atlas", "Family", "family",
    "BATCH_REASONS", "BatchResult", "gait_batch", "stride_batch",
    "Branch", "SpecialPoint", "follow", "Basin", "Response", "basin", "perturbation_response",
    "Simulation", "simulate", "ModelFileError", "load_model", "model_toml",
    "Gait", "GaitNotFound", "Leg", "Model", "PRESETS", "Passive", "Piece", "PieceStability",
    "Prescribed", "Stride", "StrideFailure", "StrideMap", "find_gait", "find_gaits", "preset",
]
