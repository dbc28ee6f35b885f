"""An atlas as an xarray Dataset, and as a Zarr store filled block by block.

A *block* is a run of rows along the second axis (one value of every later axis) and is one
chunk of every variable, so blocks never share a chunk and can be written by any process at
any time. The store ``DIR/atlas.zarr`` is made whole, metadata and coordinates, before any
block runs, beside ``DIR/.blocks/grid.json`` (what the store holds: model, grid, tolerances,
block size, version), and ``DIR/.blocks/<n>`` after block n's data are written.
A rerun skips the blocks marked done and recomputes the rest; a store made for another grid
is an error and is left untouched. A new store is made in a temporary directory and moved into
place by renames (``prepare``), so that runs making one store at once never delete each
other's work.

A block's writer also records, in ``DIR/.blocks/<n>.sum``, the size of every chunk file it
wrote (or that there is none: zarr writes no chunk that holds only the fill value) and the
SHA-256 of the block's values as read back from the store. Before a rerun skips a block it
checks that record against the files (cheap: their presence and sizes), and with ``verify``
reads every value back against the digest; a block that fails is computed again. The chunks
are compressed by zstd with its own checksums, so a damaged chunk fails to decode instead of
reading as other numbers.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from ..analysis.boundary import word
from ..kernels.status import NOT_COMPUTED  # a point whose block has not been written yet
from ..util.atomic import OutputError, lock, write_atomic
from . import robust
from .grid import BLOCKS, KINDS, NO_GAIT, SLOTS, STATUS, Grid, block_arrays, make_grid

# zarr before 3.1.1 warns each time it opens the branch names' string array (workers print it)
warnings.filterwarnings("ignore", "The codec `vlen-utf8` is currently not part", UserWarning)

TARGET_POINTS_PER_BLOCK = 2000  # about 4–10 s of work per block (docs/performance.md, "The block size")
# blocks for each worker, where the grid has the rows: Dask hands out blocks as workers free
# up, so the last ones to finish leave the other workers idle for at most one block
BLOCKS_PER_WORKER = 8


def spec(grid: Grid) -> dict:
    """The grid as plain data: what a worker rebuilds it from, and what a store must match."""
    from importlib.metadata import version

    fam = grid.family
    return {"format": 1, "hopperlab": version("hopperlab"), "model_kind": fam.kind,
            "model": fam.source, "fixed": dict(fam.fixed),
            "axes": [[n, list(v)] for n, v in grid.axes], "branches": list(grid.branches),
            "rtol": grid.rtol, "atol": grid.atol, "boundaries": grid.boundaries,
            **({"robust": grid.robust.to_spec()} if grid.robust is not None else {})}


def grid_of(s: dict) -> Grid:
    from ..hoppers.family import family, family_from_text

    base = family_from_text(s["model"]) if s["model_kind"] == "toml" else family(s["model"])
    return make_grid(base, dict((n, v) for n, v in s["axes"]), s["branches"], rtol=s["rtol"],
                     atol=s["atol"], fixed=s["fixed"] or None, boundaries=s["boundaries"],
                     robust=robust.from_spec(s.get("robust")))


@dataclass(frozen=True)
class Block:
    index: int
    rows: tuple[int, ...]
    region: tuple  # index into the axes after the first: a slice on the second, ints after


def block_rows(grid: Grid, workers: int = 1) -> int:
    """Rows per block along the second axis: about TARGET_POINTS_PER_BLOCK points, fewer
    where that leaves under BLOCKS_PER_WORKER blocks for each of several ``workers``."""
    if len(grid.shape) < 2:
        return 1
    target = TARGET_POINTS_PER_BLOCK if grid.robust is None else robust.POINTS_PER_BLOCK
    rows = int(max(1, min(grid.shape[1], math.ceil(target / grid.shape[0]))))
    later = math.prod(grid.shape[2:])  # a block's rows share their later coordinates
    while workers > 1 and rows > 1 and \
            later * math.ceil(grid.shape[1] / rows) < BLOCKS_PER_WORKER * workers:
        rows -= 1
    return rows


def clamp_rows(grid: Grid, rows_per_block: int) -> int:
    """A block holds at most every row along the second axis."""
    return int(min(rows_per_block, grid.shape[1] if len(grid.shape) > 1 else 1))


def blocks(grid: Grid, rows_per_block: int) -> list[Block]:
    shape = grid.shape[1:]
    if not shape:
        return [Block(0, (0,), ())]
    out: list[Block] = []
    later = list(np.ndindex(*shape[1:])) if len(shape) > 1 else [()]
    for rest in later:
        for a in range(0, shape[0], rows_per_block):
            b = min(a + rows_per_block, shape[0])
            rows = tuple(int(np.ravel_multi_index((i,) + rest, shape)) for i in range(a, b))
            out.append(Block(len(out), rows, (slice(a, b),) + tuple(rest)))
    return out


# ---- the dataset --------------------------------------------------------------------------

def _layout(grid: Grid) -> dict:
    """name -> (dims after the grid's, dtype, fill, attrs); point variables carry every axis,
    boundary variables every axis but the first."""
    d = grid.dim
    pt = ("branch",)
    flags = {"flag_values": np.array([NOT_COMPUTED] + list(STATUS), dtype=np.int8),
             "flag_meanings": " ".join(["not_computed"] + list(STATUS.values()))}
    out = {
        "delta2": (pt, "f8", np.nan, {"long_name": "touchdown angle delta2 of the gait", "units": "rad"}),
        "delta1": (pt, "f8", np.nan, {"long_name": "heading delta1 of the gait", "units": "rad"}),
        "spectral_radius": (pt, "f8", np.nan, {"long_name": "largest |eigenvalue| over the smooth pieces", "units": "1"}),
        "stable": (pt, "bool", False, {"long_name": "every eigenvalue of every piece inside the unit circle"}),
        "status": (pt, "i1", NOT_COMPUTED, {"long_name": "outcome", **flags}),
        "residual": (pt, "f8", np.nan, {"long_name": "max |P(x) - x| over the state", "units": "rad"}),
        "n_pieces": (pt, "i1", 0, {"long_name": "smooth pieces of the stride map at the gait"}),
        "piece_leg": (pt + ("piece",), "i1", -1, {"long_name": "leg whose liftoff ends the piece's stance (-1: none)"}),
        "piece_side": (pt + ("piece",), "i1", -1, {"long_name": "side of the piece (-1: none)"}),
        "eigenvalues": (pt + ("piece", "mode"), "c16", complex(np.nan, np.nan), {"long_name": "eigenvalues of each piece, largest modulus first"}),
        "in_plane": (pt + ("piece", "in_plane_mode"), "c16", complex(np.nan, np.nan), {"long_name": "eigenvalues of the in-plane block (NaN where it does not decouple)"}),
        "out_of_plane": (pt + ("piece",), "c16", complex(np.nan, np.nan), {"long_name": "out-of-plane (delta1) eigenvalue (NaN where it does not decouple)"}),
    }
    if d == 3:
        out["v"] = (pt, "f8", np.nan, {"long_name": "touchdown speed of the gait", "units": "1"})
    bnd = ("branch", "slot")
    name0, _ = grid.axes[0]
    out.update({
        "boundary_kind": (bnd, "i1", -1, {"long_name": "kind of boundary point on the row (-1: empty slot)",
                                          "flag_values": np.arange(-1, len(KINDS), dtype=np.int8),
                                          "flag_meanings": " ".join(("empty",) + tuple(word(k) for k in KINDS))}),
        "boundary_block": (bnd, "i1", -1, {"long_name": "eigenvalue block of the boundary point",
                                           "flag_values": np.arange(-1, len(BLOCKS), dtype=np.int8),
                                           "flag_meanings": " ".join(("empty",) + BLOCKS)}),
        "boundary_p": (bnd, "f8", np.nan, {"long_name": f"{name0} at the boundary point (exact, not on the grid)",
                                           "units": grid.family.describe(name0)[1]}),
        "boundary_delta2": (bnd, "f8", np.nan, {"long_name": "delta2 of the gait at the boundary point", "units": "rad"}),
        "boundary_leg": (bnd, "i1", -1, {"long_name": "piece's leg (-1: the branch itself)"}),
        "boundary_side": (bnd, "i1", -1, {"long_name": "piece's side (-1: the branch itself)"}),
        "boundary_eigenvalue": (bnd, "c16", complex(np.nan, np.nan), {"long_name": "the eigenvalue on the unit circle"}),
        "boundary_count": (("branch",), "i2", 0, {"long_name": f"boundary points found on the row (at most {SLOTS} kept)"}),
    })
    out.update(robust.layout(grid))
    return out


def _point_vars(a: dict, grid: Grid) -> dict:
    """The stored variables from a block's arrays (rows, N0, branch, ...)."""
    x = a["x"]
    out = {"delta2": x[..., -1], "delta1": x[..., -2]}
    if grid.dim == 3:
        out["v"] = x[..., 0]
    for name in ("spectral_radius", "stable", "status", "residual", "n_pieces", "piece_leg",
                 "piece_side", "eigenvalues", "in_plane", "out_of_plane", "boundary_kind",
                 "boundary_block", "boundary_p", "boundary_delta2", "boundary_leg",
                 "boundary_side", "boundary_eigenvalue", "boundary_count", *robust.layout(grid)):
        out[name] = a[name]
    return out


def _to_grid_order(arr: np.ndarray, lead: tuple[int, ...], point: bool) -> np.ndarray:
    """(rows, N0, ...) or (rows, ...) to (N0, *lead, ...) or (*lead, ...)."""
    if point:
        arr = arr.reshape(lead + arr.shape[1:])
        return np.moveaxis(arr, len(lead), 0)
    return arr.reshape(lead + arr.shape[1:])


def _coords(grid: Grid) -> dict:
    import xarray as xr

    from ..model.units import physical_axis

    coords = {}
    for name, values in grid.axes:
        long_name, units = grid.family.describe(name)
        coords[name] = xr.Variable(name, np.array(values), {"long_name": long_name, "units": units})
        si = physical_axis(grid.base, name)  # a hopper with a physical scale: SI beside it
        if si is not None:
            coords[si[0]] = xr.Variable(name, np.array(values) * si[3],
                                        {"long_name": si[2], "units": si[1]})
    coords["branch"] = xr.Variable("branch", np.array(grid.branches, dtype=object), {
        "long_name": "branch of gaits: lower / upper as the gait discovery labels them at the "
                     "start of each row, then followed by continuation"})
    coords["piece"] = xr.Variable("piece", np.arange(2 * grid.n_legs), {
        "long_name": "smooth piece of the stride map at the gait (see piece_leg, piece_side)"})
    coords["mode"] = xr.Variable("mode", np.arange(grid.dim), {
        "long_name": "eigenvalue of a piece, by decreasing modulus"})
    coords["in_plane_mode"] = xr.Variable("in_plane_mode", np.arange(grid.dim - 1), {
        "long_name": "eigenvalue of a piece's in-plane block, by decreasing modulus"})
    coords["slot"] = xr.Variable("slot", np.arange(SLOTS), {
        "long_name": "boundary point of a row, in order of the first axis"})
    if grid.robust is not None and grid.robust.sigmas:
        coords["sigma"] = xr.Variable("sigma", np.array(grid.robust.sigmas), {
            "long_name": "standard deviation of the ground heights (rough ground)",
            "units": "L0"})
    return coords


def _attrs(grid: Grid) -> dict:
    s = spec(grid)
    return {"Conventions": "CF-1.10", "title": f"stability atlas of {grid.family.name}",
            "model_toml": _model_toml(grid),
            "model_kind": s["model_kind"], "model_source": s["model"],
            "hopperlab_version": s["hopperlab"], "rtol": grid.rtol, "atol": grid.atol,
            "newton_tol": 1e-12, "rows_along": grid.axes[0][0], "boundaries": grid.boundaries,
            "branch_rule": "lower/upper as the gait discovery labels them at the start of each "
                           "row, then followed by continuation; labelled again by the "
                           "discovery where the followed gait ends",
            "hopperlab_grid": json.dumps(s),
            **({f"rough_{k}": v for k, v in grid.robust.to_spec().items()
                if k in ("runs", "seed", "distribution", "max_strides")}
               if grid.robust is not None and grid.robust.sigmas else {})}


def _model_toml(grid: Grid) -> str:
    from ..model.toml import model_toml

    fam = grid.family
    return fam.source if fam.kind == "toml" else model_toml(fam.model())


def dataset(grid: Grid, arrays: dict | None = None, *, lazy_chunks: int | None = None):
    """The atlas Dataset from all rows' arrays, or (``lazy_chunks``) an empty lazy template
    and each variable's store chunks (blocks of that many rows)."""
    import xarray as xr

    lead = grid.shape[1:]
    layout = _layout(grid)
    data_vars, encodings = {}, {}
    names = list(grid.names)
    # arrays are given whenever lazy_chunks is not (atlases.run; the lazy template has none)
    values = _point_vars(cast(dict, arrays), grid) if lazy_chunks is None else None
    for name, (tail, dtype, fill, attrs) in layout.items():
        point = not name.startswith("boundary_")
        dims = tuple((names if point else names[1:]) + list(tail))
        if lazy_chunks is None:
            assert values is not None  # made above when lazy_chunks is None
            arr = _to_grid_order(values[name], lead, point)
        else:
            import dask.array as da

            shape = tuple(grid.shape if point else grid.shape[1:]) + tuple(
                {"branch": len(grid.branches), "piece": 2 * grid.n_legs, "mode": grid.dim,
                 "in_plane_mode": grid.dim - 1, "slot": SLOTS, **robust.sizes(grid)}[t]
                for t in tail)
            lead_chunks = (lazy_chunks,) + (1,) * (len(lead) - 1) if lead else ()
            chunks = ((grid.shape[0],) if point else ()) + lead_chunks + shape[len(dims) - len(tail):]
            # one dask chunk per variable (the store's chunks are its encoding): a graph of a
            # task per block would not fit in memory for the largest grids
            arr = da.full(shape, fill, dtype=dtype, chunks=-1)
            encodings[name] = tuple(int(c) for c in chunks)
        data_vars[name] = xr.Variable(dims, arr, attrs)
    ds = xr.Dataset(data_vars, coords=_coords(grid), attrs=_attrs(grid))
    return ds if lazy_chunks is None else (ds, encodings)


# ---- the store ----------------------------------------------------------------------------

class StoreMismatch(ValueError):
    """An existing store made for another model, grid or tolerance."""


WORDS = {"axes": "grid", "fixed": "set of fixed parameters", "model": "model",
         "model_kind": "model", "branches": "set of branches", "rtol": "tolerance",
         "atol": "tolerance", "boundaries": "--boundaries", "rows_per_block": "block size",
         "hopperlab": "hopperlab version", "format": "store format",
         "robust": "robustness (--step, --rough, --runs, --seed, --distribution, "
                   "--max-strides)"}


def stored_rows_per_block(out: Path) -> int | None:
    """The block size an existing store under ``out`` was made with (None if there is none)."""
    try:
        return int(_read_meta(out / ".blocks" / "grid.json")["rows_per_block"])
    except (OSError, KeyError, TypeError, ValueError):
        return None


def _read_meta(meta: Path) -> dict:
    try:
        have = json.loads(meta.read_text())
    except (OSError, ValueError):
        have = None
    if not isinstance(have, dict):
        raise StoreMismatch(f"{meta} is damaged (not the description of an atlas): remove "
                            f"{meta.parent.parent} to start again (it is left as it is)")
    return have


CLAIM_WAIT = 30.0  # s a run waits for the store of the run that claimed the directory first
STALE_TEMPORARY = 86400.0  # s after which a creation's temporary directory is abandoned


def prepare(out: Path, grid: Grid, rows_per_block: int) -> set[int]:
    """Make (or check) the store under ``out``; the indices of the blocks already done.

    A new store is made whole in a temporary directory of this run's own
    (``out/.atlas-<random>.tmp``: no other run ever touches it), then moved into place by
    two renames: ``.blocks`` (holding ``grid.json``) first, which claims the directory (a
    rename onto a directory that is not empty fails, on every OS and on shared storage), then
    ``atlas.zarr``. Runs started together, on one machine or several: one claims, the others
    find its store and join it; no run deletes what another made. The directory's lock
    (filelock) also orders the runs of one machine, so that they do not make a store each
    only to drop all but one."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(e.filename or out, e.strerror or str(e)) from None
    with lock(out):
        return _prepare(out, grid, rows_per_block)


def _prepare(out: Path, grid: Grid, rows_per_block: int) -> set[int]:
    store, marks = out / "atlas.zarr", out / ".blocks"
    want = {**spec(grid), "rows_per_block": rows_per_block}
    meta = marks / "grid.json"
    _remove_abandoned(out)
    if not (store.exists() or marks.exists()) and _create(out, grid, rows_per_block, want):
        return set()
    if marks.is_dir() and not meta.exists():
        raise StoreMismatch(f"{marks} holds no grid.json (a store left unfinished by an "
                            f"earlier version): remove {store.name} and {marks.name} in {out} "
                            "to start again (they are left as they are)")
    if meta.exists():
        have = _read_meta(meta)
        if have != want:
            keys = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
            diff = sorted({WORDS.get(k, k) for k in keys})
            if "robust" in keys:  # say which setting: the store's against the one asked
                old, new = have.get("robust") or {}, want.get("robust") or {}
                what = ", ".join(f"{n} {old.get(n)!r} there, {new.get(n)!r} asked"
                                 for n in sorted(set(old) | set(new))
                                 if old.get(n) != new.get(n))
                diff = [d if not d.startswith("robustness") else f"robustness ({what})"
                        for d in diff]
            raise StoreMismatch(
                f"{store} holds an atlas made with another {' and another '.join(diff)}: give "
                "another --out, or remove it to start again (it is left as it is)")
        if not _appears(store / "zarr.json"):
            raise StoreMismatch(f"{store} is missing but {marks} describes it (another run "
                                f"claimed {out} and has not made its store in {CLAIM_WAIT:g} "
                                f"s): if no run is making it, remove {marks} to start again")
        return {int(p.name) for p in marks.iterdir() if p.name.isdigit()}
    raise StoreMismatch(f"{out} already holds {store.name if store.exists() else marks.name}"
                        " that this run did not make: give another --out (it is left as "
                        "it is)")


def _appears(path: Path) -> bool:
    """Whether ``path`` exists, or appears within CLAIM_WAIT seconds (the store of a run
    that has just claimed the directory arrives by one rename)."""
    import time

    deadline = time.monotonic() + CLAIM_WAIT
    while not path.exists():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def _create(out: Path, grid: Grid, rows_per_block: int, want: dict) -> bool:
    """Make the store in a temporary directory and move it into place; False when another
    run claimed ``out`` first (its store is then the one to use)."""
    import os
    import secrets

    tmp = out / f".atlas-{secrets.token_hex(8)}.tmp"
    try:
        tmp.mkdir()
        (tmp / ".blocks").mkdir()
        ds, chunks = dataset(grid, lazy_chunks=rows_per_block)
        from zarr.codecs import ZstdCodec

        encoding = {name: {"fill_value": _layout(grid)[name][2], "chunks": chunks[name],
                           "compressors": [ZstdCodec(level=0, checksum=True)]}
                    for name in ds.data_vars}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds.to_zarr(tmp / "atlas.zarr", mode="w-", compute=False, zarr_format=3,
                       consolidated=True, encoding=encoding)
        write_atomic(tmp / ".blocks" / "grid.json", json.dumps(want, indent=1))
        try:
            os.rename(tmp / ".blocks", out / ".blocks")  # the claim
        except OSError:
            if (out / ".blocks").exists():
                return False  # another run claimed first
            raise
        os.rename(tmp / "atlas.zarr", out / "atlas.zarr")
        return True
    except OSError as e:
        raise OutputError(e.filename or out, e.strerror or str(e)) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _remove_abandoned(out: Path) -> None:
    """Remove the temporary directories of creations that ended a day ago or more (a run
    killed while making its store; a live creation takes seconds)."""
    import time

    for d in out.glob(".atlas-*.tmp"):
        try:
            if time.time() - d.stat().st_mtime > STALE_TEMPORARY:
                shutil.rmtree(d, ignore_errors=True)
        except OSError:
            continue


def _regions(grid: Grid, block: Block):
    """(name, region in the stored array) of every variable's part in ``block``."""
    for name in _layout(grid):
        point = not name.startswith("boundary_")
        yield name, ((slice(None),) if point else ()) + tuple(
            r if isinstance(r, slice) else slice(r, r + 1) for r in block.region)


def write_block(out: Path, grid: Grid, block: Block, arrays: dict) -> None:
    """Block ``block``'s values into the store (its own chunks only), then its record."""
    import zarr

    g = zarr.open_group(str(out / "atlas.zarr"), mode="r+")
    lead = (block.region[0].stop - block.region[0].start,) + (1,) * (len(block.region) - 1) \
        if block.region else ()
    values = _point_vars(arrays, grid)
    for name, region in _regions(grid, block):
        g[name][region] = _to_grid_order(values[name], lead, not name.startswith("boundary_"))
    write_atomic(_record_path(out, block), json.dumps(_record(out, grid, block, g)))


def _record_path(out: Path, block: Block) -> Path:
    return out / ".blocks" / f"{block.index}.sum"


def _chunk_paths(out: Path, grid: Grid, block: Block, g) -> dict[str, Path]:
    """Each variable's one chunk file of ``block``, by its path inside the store."""
    paths = {}
    for name, region in _regions(grid, block):
        arr = g[name]
        coords = [(r.start or 0) // c for r, c in zip(region, arr.chunks)]
        coords += [0] * (arr.ndim - len(coords))
        key = f"{name}/{arr.metadata.encode_chunk_key(tuple(coords))}"
        paths[key] = out / "atlas.zarr" / key
    return paths


def _digest(grid: Grid, block: Block, g) -> str:
    h = hashlib.sha256()
    for name, region in _regions(grid, block):
        h.update(name.encode() + b"\0" + np.ascontiguousarray(g[name][region]).tobytes())
    return h.hexdigest()


def _record(out: Path, grid: Grid, block: Block, g) -> dict:
    sizes = {key: (p.stat().st_size if p.exists() else None)
             for key, p in _chunk_paths(out, grid, block, g).items()}
    return {"chunks": sizes, "sha256": _digest(grid, block, g)}


def mark_done(out: Path, block: Block) -> None:
    write_atomic(out / ".blocks" / str(block.index), "")


def sound(out: Path, grid: Grid, rows_per_block: int, done: set[int], *,
          verify: bool = False) -> set[int]:
    """The blocks of ``done`` whose record matches the store: every chunk file present with
    its recorded size (absent where none was written) and, with ``verify``, the values read
    back hashing to the recorded digest. The marks of the others are removed."""
    import zarr

    if not done:
        return set()
    g = zarr.open_group(str(out / "atlas.zarr"), mode="r")
    kept = set()
    for block in blocks(grid, rows_per_block):
        if block.index not in done:
            continue
        try:
            rec = json.loads(_record_path(out, block).read_text())
            paths = _chunk_paths(out, grid, block, g)
            ok = set(rec["chunks"]) == set(paths) and all(
                (p.stat().st_size if p.exists() else None) == rec["chunks"][key]
                for key, p in paths.items())
            if ok and verify:
                ok = _digest(grid, block, g) == rec["sha256"]
        except Exception:  # noqa: BLE001 - a record or chunk that cannot be read: not sound
            ok = False
        if ok:
            kept.add(block.index)
        else:
            (out / ".blocks" / str(block.index)).unlink(missing_ok=True)
    return kept


def compute_block(s: dict, out: str | None, index: int, rows_per_block: int):
    """One task: rebuild the grid from its spec, fill the block's rows, write them (when
    ``out``), and return the block's index and its counts (or its arrays when not writing)."""
    grid = grid_of(s)
    block = blocks(grid, rows_per_block)[index]
    arrays = block_arrays(grid, block.rows)
    if out is None:
        return index, arrays
    write_block(Path(out), grid, block, arrays)
    return index, counts(arrays["status"], arrays["stable"])


def counts(status: np.ndarray, stable: np.ndarray) -> dict[str, int]:
    ok = status == 0
    return {"stable": int(np.sum(ok & stable)), "unstable": int(np.sum(ok & ~stable)),
            "no_gait": int(np.sum(status == NO_GAIT)),
            "failed": int(np.sum((status != 0) & (status != NO_GAIT) & (status != NOT_COMPUTED)))}
