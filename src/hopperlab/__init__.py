"""hopperlab: periodic gaits and stability of three-dimensional point-mass hoppers.

The public surface, all in one place::

    preset(name, **overrides) -> Model          the paper's hoppers as data
    Model, Leg, Passive, Prescribed             build your own
    StrideMap(model)                            touchdown → touchdown, with exact Jacobians
    find_gait(model, branch=..., delta2=...)    periodic gaits and their eigenvalues
    stride_batch(model, X, params=...)          many strides in one parallel compiled call
    gait_batch(model, X0, params=...)           many gait solves likewise
"""

from ._batch import BATCH_REASONS, BatchResult
from ._batch import gaits as gait_batch
from ._batch import strides as stride_batch
from ._gait import Gait, GaitNotFound, PieceStability, find_gait
from ._model import Leg, Model, Passive, Prescribed
from ._presets import PRESETS, preset
from ._stride import Piece, Stride, StrideFailure, StrideMap

__all__ = [
    "BATCH_REASONS", "BatchResult", "gait_batch", "stride_batch",
    "Gait", "GaitNotFound", "Leg", "Model", "PRESETS", "Passive", "Piece", "PieceStability",
    "Prescribed", "Stride", "StrideFailure", "StrideMap", "find_gait", "preset",
]
