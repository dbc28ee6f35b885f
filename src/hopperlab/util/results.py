"""What every result object offers: a short ``repr`` (its kind and a few headline values, not
its arrays) and ``to_dict()``, the result as JSON-ready data (numbers, strings, lists and
dicts; a complex number as ``[re, im]``, NaN as None, a Model as its fields). Tabular
results add ``to_dataframe()`` or ``to_xarray()`` of their own."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, cast

import numpy as np

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


def plain(value):
    """``value`` as JSON-ready data."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        if hasattr(value, "to_dict"):
            return value.to_dict()
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()] if value.ndim else plain(value.item())
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (complex, np.complexfloating)):
        return [plain(value.real), plain(value.imag)]
    if isinstance(value, (float, np.floating)):
        return None if math.isnan(value) else float(value) if math.isfinite(value) else str(value)
    if value is None or isinstance(value, str):
        return value
    return repr(value)


class Result:
    """Mixin for the result dataclasses (declared with ``repr=False``): ``HEADLINE`` names the
    fields or properties the ``repr`` shows."""

    HEADLINE: tuple[str, ...] = ()

    def __repr__(self) -> str:
        parts = []
        for name in self.HEADLINE:
            v = getattr(self, name)
            if isinstance(v, np.ndarray) and v.size > 4:
                text = f"<{v.dtype.name} array {tuple(v.shape)}>"
            elif isinstance(v, np.ndarray):
                text = np.array2string(v, precision=6, separator=", ").replace("\n", "")
            elif isinstance(v, float):
                text = f"{v:.6g}"
            elif hasattr(v, "name") and not isinstance(v, str):
                text = repr(v.name)
            else:
                text = repr(v)
            parts.append(f"{name}={text}")
        return f"{type(self).__name__}({', '.join(parts)})"

    def to_dict(self) -> dict:
        """The result as JSON-ready data (see ``util.results``)."""
        return {f.name: plain(getattr(self, f.name))  # the mixin's classes are dataclasses
                for f in dataclasses.fields(cast("DataclassInstance", self))}


def _strict(value):
    """``value`` as strict JSON data: a non-finite number is null, and in a table (dict) the
    entry ``NAME_nonfinite`` beside it says which it was ("nan", "inf" or "-inf")."""
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out[str(k)] = _strict(v)
            if _nonfinite(v):
                out[f"{k}_nonfinite"] = _which(v)
        return out
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    if isinstance(value, np.ndarray):
        return _strict(value.tolist())
    if _nonfinite(value):
        return None
    if isinstance(value, (complex, np.complexfloating)):
        return [_strict(float(value.real)), _strict(float(value.imag))]
    if isinstance(value, (float, np.floating)):
        return float(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _strict(plain(value))
    return plain(value)


def _nonfinite(value) -> bool:
    return isinstance(value, (float, np.floating)) and not math.isfinite(value)


def _which(value) -> str:
    return "nan" if math.isnan(value) else "inf" if value > 0 else "-inf"


def to_json(value, **kwargs) -> str:
    """``value`` as strict JSON text (RFC 8259: no NaN or Infinity tokens): non-finite numbers
    become null with ``NAME_nonfinite`` beside them, numpy scalars and arrays plain numbers
    and lists, complex numbers [re, im]. ``kwargs`` go to ``json.dumps`` (``indent``)."""
    import json

    return json.dumps(_strict(value), allow_nan=False, **kwargs)
