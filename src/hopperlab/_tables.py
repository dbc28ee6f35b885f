"""Results as the tables and labelled arrays users already work with: a branch as a pandas
DataFrame or an xarray Dataset, a simulation as an xarray Dataset, a branch as Parquet.

pandas comes with xarray (a dependency); pyarrow, for Parquet, is the optional extra
``hopperlab[data]``: without it, asking for Parquet is one clear error.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np


def branch_dataframe(branch):
    """One row per point, in arclength order, with the CSV's columns (``_branch_csv``): the
    special points as rows of their own (``point`` = fold, flip, +1, torus, piece) after the
    row they follow; eigenvalues as ``_re`` / ``_im`` columns; ``stable``, ``segment`` and
    ``after_row`` as nullable boolean / integer columns (missing on the rows that have none)."""
    import pandas as pd

    from ._branch_csv import branch_csv

    df = pd.read_csv(io.StringIO(branch_csv(branch)), comment="#")
    regular = df["point"] == "regular"
    order = np.where(regular, np.cumsum(regular) - 1,
                     pd.to_numeric(df["after_row"], errors="coerce") + 0.5)
    df = df.iloc[np.argsort(order, kind="stable")].reset_index(drop=True)
    # flags and counts as pandas' nullable types: a special point's row has none of its own
    df = df.astype({"stable": "boolean", "segment": "Int64", "after_row": "Int64"})
    df.attrs.update(model=branch.model, param=branch.param, stops=list(branch.stops),
                    period=branch.period, origin=branch.origin)
    return df


def branch_dataset(branch):
    """The branch as an xarray Dataset: dimension ``point`` (the parameter as its coordinate),
    ``piece`` (labels ``leg:side``), ``mode``; the special points along ``special``."""
    import xarray as xr

    from ._branch_csv import _key_text

    keys = [_key_text([k]) for k in branch.keys]
    d = branch.x.shape[1]
    names = ["v", "delta1", "delta2"][3 - d:]
    data = {name: ("point", branch.x[:, i]) for i, name in enumerate(names)}
    data.update(
        half=("point", np.asarray(branch.half, dtype=str)),
        segment=("point", branch.segment),
        residual=("point", branch.residual),
        spectral_radius=("point", branch.rho),
        stable=("point", branch.stable),
        eigenvalues=(("point", "piece", "mode"), branch.eigenvalues),
        in_plane=(("point", "piece", "in_plane_mode"), branch.in_plane),
        out_of_plane=(("point", "piece"), branch.out_of_plane),
        special_kind=("special", [sp.kind for sp in branch.special]),
        special_block=("special", [sp.block for sp in branch.special]),
        special_p=("special", [sp.p for sp in branch.special]),
        special_delta2=("special", [float(sp.x[-1]) for sp in branch.special]),
        special_eigenvalue=("special", [complex(sp.eigenvalue) for sp in branch.special]),
    )
    if branch.orbit is not None:
        data["orbit"] = (("point", "touchdown", "coordinate"), branch.orbit)
    ds = xr.Dataset(data, coords={branch.param: ("point", branch.p), "piece": keys})
    ds.attrs.update(model=branch.model, param=branch.param, stops="; ".join(branch.stops),
                    period=branch.period, origin=branch.origin)
    return ds


def simulation_dataset(sim):
    """The simulation as an xarray Dataset: ``time`` a dimension (position, velocity, stance,
    stride), ``leg`` one for the forces and the feet, ``xyz`` the axes."""
    import xarray as xr

    n_legs = sim.leg_forces.shape[1]
    ds = xr.Dataset(
        {"position": (("time", "xyz"), sim.position),
         "velocity": (("time", "xyz"), sim.velocity),
         "stance": ("time", sim.stance),
         "stride": ("time", sim.stride),
         "leg_forces": (("time", "leg", "xyz"), sim.leg_forces),
         "feet": (("stride_index", "leg", "xyz"), sim.feet),
         "touchdowns": (("touchdown", "state"), sim.touchdowns)},
        coords={"time": sim.t, "xyz": ["x", "y", "z"], "leg": np.arange(n_legs),
                "state": ["v", "delta1", "delta2"][3 - sim.touchdowns.shape[1]:]})
    ds["position"].attrs.update(long_name="position of the mass", units="L0")
    ds["leg_forces"].attrs.update(long_name="each leg's force on the mass", units="m v^2/L0")
    ds["time"].attrs.update(long_name="time", units="L0/v")
    ds.attrs.update(model=sim.model.name,
                    failure="" if sim.failure is None else f"{sim.failure[0]} at stride "
                    f"{sim.failure[1]}: {sim.failure[2]}")
    return ds


def write_branch(branch, path: Path) -> str:
    """The branch into ``path`` by its suffix: ``.parquet`` (needs pyarrow) or CSV; whole or
    not at all. Returns the format written."""
    from ._atomic import atomic_path, write_atomic
    from ._branch_csv import branch_csv

    if Path(path).suffix.lower() != ".parquet":
        write_atomic(path, branch_csv(branch))
        return "csv"
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise ValueError(f"{path}: writing Parquet needs pyarrow (pip install 'hopperlab[data]'); "
                         "or give a .csv file") from None
    df = branch_dataframe(branch)
    with atomic_path(path) as tmp:
        df.to_parquet(tmp, index=False)
    return "parquet"
