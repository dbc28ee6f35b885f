"""hopperlab: periodic gaits and stability of three-dimensional point-mass hoppers.

The public surface, all in one place::

    preset(name, **overrides) -> Model          the paper's hoppers as data
    Model, Leg, Passive, Prescribed             build your own
    StrideMap(model)                            touchdown → touchdown, with exact Jacobians
    find_gait(model, branch=..., delta2=...)    periodic gaits and their eigenvalues
                                                (a hopper is a Model, a preset's name, a
                                                model file or a Family, everywhere)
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
    largest_step(gait)                          the largest step up and down it recovers from
    largest_steps(branch)                       the same along a branch
    mean_first_passage(gait, sigma)             strides to a fall on rough ground (a mesh),
    rough_ground_runs(gait, sigma)              and by Monte Carlo
    apex_viability(model, energy, s, alpha)     the viability kernel of a planar hopper
    load_model(path), model_toml(model)         hoppers as TOML files
    design(model, free={name: (lo, hi)})      the most stable design in a box (or the fastest
                                                at a margin), with exact sensitivities
    catalogue()                                 real animals and robots as model files, sourced
    physical_model(shape, mass=..., ...)        a hopper from physical values (pint or "8200 N/m");
                                                gait.measures(): its stride in SI units
    Status, StrideFailure                       how a stride, a solve or an atlas point ends
"""

import importlib as _importlib
from typing import TYPE_CHECKING as _TYPE_CHECKING
from importlib.metadata import PackageNotFoundError as _NotFound
from importlib.metadata import version as _version

try:
    __version__ = _version("hopperlab")  # the installed distribution's, from pyproject.toml
except _NotFound:  # run from a source tree that is not installed
    __version__ = "0+unknown"

# where each public name lives: imported on first use (PEP 562), so that ``import hopperlab``
# costs a tenth of a second and numba, scipy, xarray and Dask load only when a part needs them
_WHERE = {
    "atlas": "atlases.run", "open_atlas": "atlases.run",
    "BATCH_REASONS": "maps.batch", "BatchResult": "maps.batch",
    "gait_batch": "hoppers.accept", "stride_batch": "hoppers.accept",
    "Boundary": "analysis.boundary", "CurvePoint": "analysis.boundary",
    "boundary": "analysis.boundary",
    "Branch": "analysis.branch", "SpecialPoint": "analysis.branch", "follow": "analysis.follow",
    "explore": "plots.explore", "serve": "plots.serve",
    "Family": "hoppers.family", "family": "hoppers.family",
    "Gait": "maps.gait", "GaitNotFound": "maps.gait", "PieceStability": "maps.gait",
    "find_gait": "hoppers.accept", "find_gaits": "hoppers.accept",
    "Leg": "model.model", "Model": "model.model", "Passive": "model.model",
    "Prescribed": "model.model",
    "PRESETS": "hoppers.presets", "preset": "hoppers.presets",
    "Basin": "analysis.perturb", "Response": "analysis.perturb", "basin": "analysis.perturb",
    "perturbation_response": "analysis.perturb",
    "StepLimit": "analysis.steps", "StepLimits": "analysis.steps",
    "largest_step": "analysis.steps", "largest_steps": "analysis.steps",
    "BranchSteps": "analysis.steps",
    "FirstPassage": "analysis.rough", "Runs": "analysis.rough",
    "mean_first_passage": "analysis.rough", "rough_ground_runs": "analysis.rough",
    "Viability": "analysis.viability", "apex_viability": "analysis.viability",
    "Simulation": "maps.simulate", "simulate": "hoppers.accept",
    "Piece": "maps.stride", "Stride": "maps.stride", "StrideMap": "maps.stride",
    "Status": "kernels.status", "StrideFailure": "kernels.status",
    "Design": "analysis.design", "DesignError": "analysis.design",
    "NoFeasibleDesign": "analysis.design", "design": "analysis.design",
    "Sensitivity": "analysis.design", "sensitivity": "analysis.design",
    "catalogue": "hoppers.catalogue",
    "Measures": "maps.measures", "Scale": "model.units", "physical_model": "hoppers.physical",
    "ModelFileError": "model.toml", "load_model": "model.toml", "model_toml": "model.toml",
}

if _TYPE_CHECKING:  # the lazy names as type checkers see them, each re-exported (test_types)
    from .analysis.boundary import (
        Boundary as Boundary, boundary as boundary, CurvePoint as CurvePoint)
    from .analysis.branch import (
        Branch as Branch, SpecialPoint as SpecialPoint)
    from .analysis.design import (
        Design as Design, design as design, DesignError as DesignError,
        NoFeasibleDesign as NoFeasibleDesign, Sensitivity as Sensitivity,
        sensitivity as sensitivity)
    from .analysis.follow import (
        follow as follow)
    from .analysis.perturb import (
        Basin as Basin, basin as basin, perturbation_response as perturbation_response,
        Response as Response)
    from .analysis.rough import (
        FirstPassage as FirstPassage, mean_first_passage as mean_first_passage,
        rough_ground_runs as rough_ground_runs, Runs as Runs)
    from .analysis.viability import (
        apex_viability as apex_viability, Viability as Viability)
    from .analysis.steps import (
        BranchSteps as BranchSteps, largest_step as largest_step,
        largest_steps as largest_steps, StepLimit as StepLimit, StepLimits as StepLimits)
    from .atlases.run import (
        atlas as atlas, open_atlas as open_atlas)
    from .hoppers.accept import (
        find_gait as find_gait, find_gaits as find_gaits, gait_batch as gait_batch,
        simulate as simulate, stride_batch as stride_batch)
    from .hoppers.catalogue import (
        catalogue as catalogue)
    from .hoppers.family import (
        Family as Family, family as family)
    from .hoppers.physical import (
        physical_model as physical_model)
    from .hoppers.presets import (
        preset as preset, PRESETS as PRESETS)
    from .kernels.status import (
        Status as Status, StrideFailure as StrideFailure)
    from .maps.batch import (
        BATCH_REASONS as BATCH_REASONS, BatchResult as BatchResult)
    from .maps.gait import (
        Gait as Gait, GaitNotFound as GaitNotFound, PieceStability as PieceStability)
    from .maps.measures import (
        Measures as Measures)
    from .maps.simulate import (
        Simulation as Simulation)
    from .maps.stride import (
        Piece as Piece, Stride as Stride, StrideMap as StrideMap)
    from .model.model import (
        Leg as Leg, Model as Model, Passive as Passive, Prescribed as Prescribed)
    from .model.toml import (
        load_model as load_model, model_toml as model_toml, ModelFileError as ModelFileError)
    from .model.units import (
        Scale as Scale)
    from .plots.explore import (
        explore as explore)
    from .plots.serve import (
        serve as serve)

__all__ = sorted(_WHERE)


def __getattr__(name):
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'hopperlab' has no attribute {name!r}")
    module, attr = where if isinstance(where, tuple) else (where, name)
    try:
        value = getattr(_importlib.import_module(f"{__name__}.{module}"), attr)
    except ModuleNotFoundError as e:  # an optional part whose extra is not installed
        from .util.extras import missing_extra

        line = missing_extra(e)
        if line is None:
            raise
        raise ImportError(f"hopperlab.{name}: {line}") from None
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_WHERE))
