"""The public functions that take a hopper accept it in every form: a ``Model``, a preset's
name, a model file's path or a ``Family``. One helper, ``as_model``, turns each into a Model
(through ``family``, as ``follow``, ``boundary`` and ``atlas`` do) before the stride map's own
function runs; those below this layer take a Model alone."""

from __future__ import annotations

import functools
import os
from typing import Callable, Concatenate, ParamSpec, TypeVar, Union

import numpy as np

from ..maps import batch, gait
from ..maps import simulate as simulation
from ..model.model import Model
from ..util.checks import short
from .family import Family, family
from .presets import PRESETS, preset


def as_model(spec) -> Model:
    """``spec`` as a Model: a Model as it is, a Family at its defaults, a preset's name or a
    model file's path (``*.toml``) as its hopper.

    Raises
    ------
    ValueError
        If ``spec`` is none of these (one line: what was given, what is allowed).
    ModelFileError
        If the model file is malformed.
    """
    if isinstance(spec, Model):
        return spec
    if isinstance(spec, Family):
        return spec.model()
    if isinstance(spec, (str, os.PathLike)):
        return family(os.fspath(spec)).model()
    from .catalogue import CATALOGUE

    raise ValueError(f"model = {short(spec)} must be a Model, a preset name "
                     f"({', '.join(PRESETS)}), a catalogue hopper ({', '.join(CATALOGUE)}), "
                     "a model file (.toml) or a Family")


Hopper = Union[Model, Family, str, "os.PathLike[str]"]  # what as_model takes
P = ParamSpec("P")
R = TypeVar("R")


def _accepting(function: Callable[Concatenate[Model, P], R]) -> Callable[Concatenate[Hopper, P], R]:
    @functools.wraps(function)
    def accepting(model: Hopper, *args: P.args, **kwargs: P.kwargs) -> R:
        return function(as_model(model), *args, **kwargs)

    return accepting


find_gait = _accepting(gait.find_gait)
find_gaits = _accepting(gait.find_gaits)
simulate = _accepting(simulation.simulate)
stride_batch = _accepting(batch.strides)
gait_batch = _accepting(batch.gaits)


def build_model(name: str, *, k=None, g=None, beta1=None, beta2=None, stance_gravity=False,
                branch=None, placement_gain=None, alternate=False, kappa_h=None,
                **others) -> Model:
    """A preset by name, or a model file (*.toml), with command-line overrides; ``branch``
    picks the roach's target gait; ``others`` are the hopper's other design parameters (a
    preset's shape parameters, a file's declared ``[parameters]``)."""
    overrides = {key: val for key, val in (("k", k), ("g", g), ("beta1", beta1), ("beta2", beta2),
                                           ("placement_gain", placement_gain),
                                           ("kappa_h", kappa_h)) if val is not None}
    overrides.update(others)
    if stance_gravity:
        overrides["stance_gravity"] = True
    if alternate:
        overrides["alternate"] = True
    if name.lower().endswith(".toml"):
        return family(name).model(**overrides) if overrides else family(name).model()
    if name not in PRESETS:
        raise ValueError(f"unknown model {name!r}: give a preset ({', '.join(PRESETS)}) or a "
                         "model file ending in .toml")
    if name == "roach" and branch is not None:
        overrides["branch"] = branch
    return preset(name, **overrides)


def preset_gaits(name: str, branch: str | None = None, *, delta2: float | None = None,
                 **params) -> list:
    """The gaits of ``name`` (a preset or a model file) that a request names: the one on
    ``branch`` ("lower", "upper"), every one (``"all"``: sagittal, then askew), the one Newton
    reaches from ``delta2``, or by default the lower one. A model made around a gait (the
    roach: the 3D-SLIP gait of ``branch``, default upper) gives that gait, labelled by it."""
    from dataclasses import replace

    from ..maps.gait import find_gait, find_gaits

    model = build_model(name, branch=branch if branch in ("lower", "upper") else None, **params)
    if model.design_delta2 is not None:
        if branch is not None and not name == "roach":
            raise ValueError(f"{name} is built around its design gait (δ2 = "
                             f"{model.design_delta2:.6g}): lower / upper / all do not apply to "
                             "it; its design gait is the default, and a delta2 starts Newton "
                             "elsewhere")
        gait = find_gait(model) if delta2 is None else find_gait(model, delta2=delta2)
        if name == "roach" and gait.branch == "design":  # the 3D-SLIP gait it retraces
            gait = replace(gait, branch=branch if branch in ("lower", "upper") else "upper")
        return [gait]
    if delta2 is not None:  # named after the gait it is among those the search finds
        gait = find_gait(model, delta2=delta2)
        same = [g for g in find_gaits(model, askew=True)
                if np.max(np.abs(g.x - gait.x)) <= 1e-8]
        return [replace(gait, branch=same[0].branch) if same else gait]
    if branch == "all":
        gaits = list(find_gaits(model, askew=True))
        if not gaits:
            find_gait(model, branch="lower")  # raises with what was searched
        return gaits
    return [find_gait(model, branch=branch)]


def preset_gait(name: str, branch: str = "lower", **params):
    """The sagittal gait of ``name`` (a preset or a model file) on ``branch``."""
    return preset_gaits(name, branch, **params)[0]
