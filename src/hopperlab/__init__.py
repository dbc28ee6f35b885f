"""hopperlab: periodic gaits and stability of three-dimensional point-mass hoppers.

The public surface, all in one place::

    preset(name, **overrides) -> Model          the paper's hoppers as data
    Model, Leg, Passive, Prescribed             build your own
    StrideMap(model)                            touchdown → touchdown, with exact Jacobians
    find_gait(model, branch=..., delta2=...)    periodic gaits and their eigenvalues
"""

from ._gait import Gait, GaitNotFound, PieceStability, find_gait
from ._model import Leg, Model, Passive, Prescribed
from ._presets import PRESETS, preset
from ._stride import Piece, Stride, StrideFailure, StrideMap

__all__ = [
    "Gait", "GaitNotFound", "Leg", "Model", "PRESETS", "Passive", "Piece", "PieceStability",
    "Prescribed", "Stride", "StrideFailure", "StrideMap", "find_gait", "preset",
]
