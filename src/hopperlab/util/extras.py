"""The optional parts of hopperlab and the extra that installs each (docs: getting started,
installing). The core finds gaits, follows branches, simulates and designs with numpy, scipy,
numba, tomli-w, tqdm, pint, filelock and psutil; atlases, figures, the explorer and Parquet
need more. A part whose package is missing says, in one line, which extra to install."""

from __future__ import annotations

import functools
from typing import Callable, ParamSpec, TypeVar

# the optional packages, by the extra that installs them (pyproject.toml)
EXTRAS = {"dask": "atlas", "distributed": "atlas", "zarr": "atlas", "xarray": "atlas",
          "pandas": "atlas", "h5netcdf": "atlas", "h5py": "atlas", "matplotlib": "plot",
          "pyarrow": "data"}


def missing_extra(error: BaseException) -> str | None:
    """The one line naming the extra to install for ``error`` (a ModuleNotFoundError of an
    optional package), or None for any other error."""
    if not isinstance(error, ModuleNotFoundError):
        return None
    root = (error.name or "").split(".")[0]
    extra = EXTRAS.get(root)
    if extra is None:
        return None
    return (f"this part of hopperlab needs {root}, which the '{extra}' extra installs: "
            f"pip install 'hopperlab[{extra}]'")


P = ParamSpec("P")
R = TypeVar("R")


def needs(function: Callable[P, R]) -> Callable[P, R]:
    """``function`` with a missing optional package reported as one ImportError line that
    names the extra to install."""
    @functools.wraps(function)
    def wrapped(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return function(*args, **kwargs)
        except ModuleNotFoundError as e:
            line = missing_extra(e)
            if line is None:
                raise
            raise ImportError(line) from None

    return wrapped


def check_installed(*extras: str) -> None:
    """Raise ImportError (one line naming the extra) unless every package of ``extras`` can
    be imported: what a command checks before it compiles anything."""
    import importlib.util

    for extra in extras:
        for module, which in EXTRAS.items():
            if which == extra and importlib.util.find_spec(module) is None:
                raise ImportError(f"this part of hopperlab needs {module}, which the '{extra}' "
                                  f"extra installs: pip install 'hopperlab[{extra}]'")


def installed(extra: str) -> bool:
    """Whether every package of ``extra`` can be imported."""
    try:
        check_installed(extra)
    except ImportError:
        return False
    return True
