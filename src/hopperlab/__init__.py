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
    boundary(model, kind, along, across, (A, B))
                                                a curve of folds, flips, +1 or torus points
                                                in two parameters, codim-2 points marked
    atlas(model, axes, branches=...)            stability over a grid of design parameters
                                                (xarray Dataset; Zarr store, Dask cluster)
    family(model, **fixed)                      a hopper's design parameters, by name
    simulate(model, x0, strides)                the hybrid trajectory, forces and events
    perturbation_response(gait, delta), basin(gait, d1, d2)
    load_model(path), model_toml(model)         hoppers as TOML files
"""

import importlib as _importlib

# where each public name lives: imported on first use (PEP 562), so that ``import hopperlab``
# costs a tenth of a second and numba, scipy, xarray and Dask load only when a part needs them
_WHERE = {
    "atlas": "_atlas_run", "open_atlas": "_atlas_run",
    "BATCH_REASONS": "_batch", "BatchResult": "_batch",
    "gait_batch": ("_batch", "gaits"), "stride_batch": ("_batch", "strides"),
    "Boundary": "_boundary", "CurvePoint": "_boundary", "boundary": "_boundary",
    "Branch": "_continuation", "SpecialPoint": "_continuation", "follow": "_continuation",
    "explore": "_explore",
    "Family": "_family", "family": "_family",
    "Gait": "_gait", "GaitNotFound": "_gait", "PieceStability": "_gait", "find_gait": "_gait",
    "find_gaits": "_gait",
    "Leg": "_model", "Model": "_model", "Passive": "_model", "Prescribed": "_model",
    "PRESETS": "_presets", "preset": "_presets",
    "Basin": "_perturb", "Response": "_perturb", "basin": "_perturb",
    "perturbation_response": "_perturb",
    "Simulation": "_simulate", "simulate": "_simulate",
    "Piece": "_stride", "Stride": "_stride", "StrideFailure": "_stride", "StrideMap": "_stride",
    "ModelFileError": "_toml", "load_model": "_toml", "model_toml": "_toml",
}

__all__ = sorted(_WHERE)


def __getattr__(name):
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'hopperlab' has no attribute {name!r}")
    module, attr = where if isinstance(where, tuple) else (where, name)
    value = getattr(_importlib.import_module(f"{__name__}.{module}"), attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE))
