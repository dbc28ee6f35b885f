"""A branch of gaits as data: its points and special points, as a table, a labelled array and
a CSV file.

The CSV has one row per point, special points as rows of their own. Header comments name
the model (and hold it whole, as its model file's text in JSON: ``# model_toml:``), the
parameter and the pieces; columns: ``point`` (``regular`` or the special
point's kind), ``block``, ``pieces``, ``after_row``, ``segment``, ``half`` (the row's side of
the folds), the parameter, ``v``, ``delta1``, ``delta2``, ``rho``, ``stable``, the crossing
eigenvalue of special points, the full fixed-point residual max |P(x) − x| of every row, and
each piece's eigenvalues (``pc{j}_ev{i}``), in-plane eigenvalues (``pc{j}_in{i}``) and
out-of-plane eigenvalue (``pc{j}_out``) as _re/_im. Values are written with 17 significant
digits so that reading returns the same numbers.
"""

from __future__ import annotations

import csv
import io
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from ..model.model import Model
from ..model.toml import model_from_text, model_toml
from ..util.results import Result, to_json
from ..util.extras import needs


@dataclass(frozen=True, repr=False)
class SpecialPoint(Result):
    """A fold or an eigenvalue crossing of the unit circle located on a branch.

    Located by Newton on the augmented system {F(x, p) = 0, ψ(x, p) = 0}, ψ the test
    function of its kind: det(B − I) (fold, +1), det(B + I) (flip), det(B ⊙ B − I) (torus).

    Attributes
    ----------
    kind : str
        ``"fold"``, ``"+1"``, ``"flip"``, ``"torus"``, or ``"piece"`` (where a smooth piece
        ends).
    block : str
        ``"in-plane"``, ``"out-of-plane"`` or ``"mixed"`` (the map does not decouple).
    pieces : tuple of (int, int)
        The pieces (leg, side) it belongs to (empty for a fold of the branch itself).
    p : float
        The parameter's value there, in its units (``Family.describe``).
    x : ndarray of shape (d,)
        The gait there, (δ1, δ2) or (v, δ1, δ2): v in v0, angles in rad.
    eigenvalue : complex
        The crossing eigenvalue (NaN for a piece's end).
    after_row : int
        Located between rows ``after_row`` and ``after_row + 1`` of the branch.
    residual : float
        max |P(x) − x| over every coordinate.
    """

    HEADLINE = ('kind', 'block', 'p', 'x', 'eigenvalue')

    kind: str  # "fold", "+1", "flip", "torus", or "piece" (where a smooth piece ends)
    block: str  # "in-plane", "out-of-plane" or "mixed"
    pieces: tuple[tuple[int, ...], ...]  # the pieces (leg, side) it belongs to
    p: float
    x: np.ndarray
    eigenvalue: complex  # the crossing eigenvalue
    after_row: int  # located between rows after_row and after_row + 1
    residual: float


@dataclass(frozen=True, eq=False, repr=False)
class Branch(Result):
    """A branch of gaits as data: one row per point, in arclength order.

    Shapes: n rows, d state coordinates, P smooth-piece columns (``keys``), m = d
    eigenvalues per piece (of P ∘ P for a branch of period 2).

    Attributes
    ----------
    model : Model
        The hopper at the branch's first row (its parameter at ``p[0]``).
    param : str
        The parameter continued.
    p : ndarray of shape (n,)
        The parameter's value at each row, in its units (``Family.describe``).
    x : ndarray of shape (n, d)
        Fixed points, (δ1, δ2) or (v, δ1, δ2): v in v0, angles in rad.
    segment : int ndarray of shape (n,)
        How many folds lie before the row.
    keys : tuple of (int, int)
        Piece keys (leg, side), one per piece column.
    eigenvalues : complex ndarray of shape (n, P, m)
        Each piece's eigenvalues (NaN where that piece does not exist).
    in_plane : complex ndarray of shape (n, P, m - 1)
        Each piece's in-plane eigenvalues, NaN where mixed.
    out_of_plane : complex ndarray of shape (n, P)
        Each piece's out-of-plane (δ1) eigenvalue, NaN where mixed.
    special : tuple of SpecialPoint
        The folds, crossings and piece ends located on the branch.
    half : ndarray of shape (n,) or None
        ``"lower"`` / ``"upper"``: the row's side of the folds, counted from the start
        gait's side.
    residual : ndarray of shape (n,) or None
        max |P^period(x) − x| over every coordinate.
    stops : tuple of str
        Why each end of the branch is where it is (``"range"``: at a bound of the range).
    period : int
        1, or 2: gaits of period 2 are fixed points of P ∘ P (``analysis.switch``).
    orbit : ndarray of shape (n, period, d) or None
        Every touchdown of the gait, x first.
    origin : str
        Where a branch switched onto from another one began.
    measures : dict or None
        For a hopper with a physical scale: each row's stride in SI units, by column name
        with its unit (``period_s``, ``forward_speed_m_per_s``, ``peak_force_N_leg0``, the
        parameter itself such as ``stiffness_N_per_m``; ``branch_measures``), each an array
        of shape (n,); None otherwise.
    """

    HEADLINE = ('model', 'param', 'p', 'special', 'stops')

    model: Model  # the hopper at the first row
    param: str
    p: np.ndarray  # (n,)
    x: np.ndarray  # (n, d) fixed points, (δ1, δ2) or (v, δ1, δ2)
    segment: np.ndarray  # (n,) int: how many folds lie before the row
    keys: tuple[tuple[int, ...], ...]  # piece keys (leg, side), one per piece column
    eigenvalues: np.ndarray  # (n, P, m) complex, each piece's eigenvalues
    in_plane: np.ndarray  # (n, P, m−1) complex, NaN where mixed
    out_of_plane: np.ndarray  # (n, P) complex, NaN where mixed
    special: tuple[SpecialPoint, ...] = field(default=())
    half: np.ndarray | None = None  # (n,) "lower" / "upper": the row's side of the folds
    residual: np.ndarray | None = None  # (n,) max |P^period(x) − x| over every coordinate
    stops: tuple[str, ...] = ()  # why each end of the branch is where it is
    period: int = 1  # gaits of period 2 are fixed points of P ∘ P (``analysis.switch``)
    orbit: np.ndarray | None = None  # (n, period, d) every touchdown of the gait, x first
    origin: str = ""  # where a branch switched onto from another one began
    measures: dict | None = None  # SI columns of a hopper with a physical scale

    def __post_init__(self):  # a result: its arrays are read-only
        for a in (self.p, self.x, self.segment, self.eigenvalues, self.in_plane,
                  self.out_of_plane, self.half, self.residual, self.orbit):
            if isinstance(a, np.ndarray):
                a.flags.writeable = False

    @property
    def piece_radius(self) -> np.ndarray:
        """(n, P) spectral radius of each piece; NaN where that piece does not exist.

        Returns
        -------
        ndarray of shape (n, P)
            max |λ| of each piece at each row.
        """
        a = np.abs(self.eigenvalues)
        return np.where(np.all(np.isnan(a), axis=2), np.nan,
                        np.max(np.where(np.isnan(a), -np.inf, a), axis=2))

    @property
    def spectral_radius(self) -> np.ndarray:
        """Spectral radius of the least stable piece that exists, per row (the name every
        result uses; ``rho`` is the same array).

        Returns
        -------
        ndarray of shape (n,)
            max |λ| over the row's pieces.
        """
        r = self.piece_radius
        return np.max(np.where(np.isnan(r), -np.inf, r), axis=1)

    @property
    def rho(self) -> np.ndarray:
        """``spectral_radius``, by its short name (the CSV's column)."""
        return self.spectral_radius

    @property
    def stable(self) -> np.ndarray:
        """``rho < 1``, shape (n,) bool: every piece of the row inside the unit circle."""
        return self.spectral_radius < 1.0

    def __len__(self):
        return self.p.size

    def to_dataframe(self):
        """pandas DataFrame: one row per point, special points as rows of their own
        (``branch_dataframe``).

        Returns
        -------
        pandas.DataFrame
            The branch as a table.
        """
        return branch_dataframe(self)

    def to_xarray(self):
        """xarray Dataset over ``point``, ``piece`` and ``mode`` (``branch_dataset``).

        Returns
        -------
        xarray.Dataset
            The branch's arrays, the parameter a coordinate along ``point``.
        """
        return branch_dataset(self)


# the columns of every branch file; a physical hopper's SI columns follow them, each name
# ending in its unit
BASE_COLUMNS = ("point", "block", "pieces", "after_row", "segment", "half", "v", "delta1",
                "delta2", "rho", "stable", "crossing_re", "crossing_im", "residual")
_UNIT_TOKEN = {"s": "s", "m": "m", "m/s": "m_per_s", "N": "N", "1": ""}
_AXIS_TOKEN = {"N m-1": "N_per_m", "m s-2": "m_per_s2", "degree": "deg", "rad s m-1": "rad_s_per_m"}


def branch_measures(fam, fixed: dict, param: str, p, x) -> dict:
    """Each row's stride in SI units (``Gait.measures``) for a family whose hopper has a
    physical scale: the row's hopper at its parameter, its gait by Newton from the row's
    fixed point, and the parameter in SI units where it has them."""
    from ..maps.gait import find_gait
    from ..model.units import physical_axis

    cols: dict[str, list] = {}
    for pi, xi in zip(p, x):
        model = fam.model_on(xi, **fixed, **{param: float(pi)})
        m = find_gait(model, guess=xi).measures(si=True)
        axis = physical_axis(model, param)
        if axis is None:
            row = {}
        else:  # the coordinate's name with its unit's token, once (beta2_deg, stiffness_N_per_m)
            token = _AXIS_TOKEN[axis[1]]
            stem = axis[0].removesuffix("_si").removesuffix(f"_{token}")
            row = {f"{stem}_{token}": float(pi) * axis[3]}
        for name in ("period", "stance_time", "flight_time", "duty_factor", "touchdown_speed",
                     "forward_speed", "stride_length", "apex_height"):
            token = _UNIT_TOKEN[m.unit(name)]
            row[f"{name}_{token}" if token else name] = getattr(m, name)
        for i, (peak, mean) in enumerate(zip(m.peak_force, m.mean_force)):
            row[f"peak_force_N_leg{i}"] = peak
            row[f"mean_force_N_leg{i}"] = mean
        for k, v in row.items():
            cols.setdefault(k, []).append(v)
    return {k: np.array(v) for k, v in cols.items()}


def key_text(keys) -> str:
    """Piece keys as text: ``leg:side`` (a period-2 gait's: ``leg:side:leg:side``, one pair
    per stride), separated by ``;``."""
    return ";".join(":".join(str(v) for v in key) for key in keys)


def _keys(text: str) -> tuple[tuple[int, ...], ...]:
    return tuple(tuple(int(v) for v in item.split(":")) for item in text.split(";") if item)


def _num(x) -> str:
    return "" if x is None or (isinstance(x, float) and np.isnan(x)) else repr(float(x))


def _pair(z) -> list[str]:
    """A complex value as (re, im); both empty where it is not defined (NaN in either)."""
    z = complex(z)
    if np.isnan(z.real) or np.isnan(z.imag):
        return ["", ""]
    return [repr(z.real), repr(z.imag)]


def branch_metadata(branch: Branch) -> dict:
    """What a branch file's table does not say: the hopper (its name and its whole model file),
    the parameter, the pieces' keys, the period, its origin and why each end is where it is.
    ``write_branch_csv`` puts it in a JSON file beside the CSV (``metadata_path``)."""
    return {"format": "hopperlab branch", "model": branch.model.name,
            "model_toml": model_toml(branch.model), "param": branch.param,
            "pieces": key_text(branch.keys), "period": branch.period,
            "origin": branch.origin, "stops": [" ".join(e.split()) for e in branch.stops]}


def metadata_path(path) -> Path:
    """The JSON file beside a CSV that holds what its table does not: ``NAME.meta.json``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.meta.json")


def write_branch_csv(branch: Branch, path) -> list[Path]:
    """The branch as ``path`` (CSV, a header and one row per point: a plain
    ``pandas.read_csv(path)`` reads it) and its metadata beside it (``metadata_path``), each
    whole or not at all; ``read_branch_csv`` reads both back."""
    from ..util.atomic import write_atomic

    meta = write_atomic(metadata_path(path), to_json(branch_metadata(branch), indent=2) + "\n")
    return [meta, write_atomic(path, branch_csv(branch))]


def branch_csv(branch: Branch) -> str:
    """The branch as CSV text: a header, then one row per point and one per special point
    (``branch_metadata`` holds the rest)."""
    P, m = branch.eigenvalues.shape[1:]
    later = range(2, branch.period + 1)  # a period-2 gait's second touchdown
    cols = [*BASE_COLUMNS[:6], branch.param, *BASE_COLUMNS[6:]]
    cols += [f"{c}_{q}" for q in later for c in ("v", "delta1", "delta2")]
    for j in range(P):
        cols += [f"pc{j}_ev{i}_{c}" for i in range(m) for c in ("re", "im")]
        cols += [f"pc{j}_in{i}_{c}" for i in range(m - 1) for c in ("re", "im")]
        cols += [f"pc{j}_out_{c}" for c in ("re", "im")]
    extra = list(branch.measures or {})
    cols += extra
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    full = branch.x.shape[1] == 3
    for i in range(len(branch)):
        # analyse and read_branch_csv, which make every Branch, give it half and residual
        assert branch.half is not None and branch.residual is not None
        x = branch.x[i]
        row = ["regular", "", "", "", int(branch.segment[i]), str(branch.half[i]),
               _num(branch.p[i]), _num(x[0] if full else 1.0), _num(x[-2]), _num(x[-1]),
               _num(branch.spectral_radius[i]), int(bool(branch.stable[i])), "", "",
               _num(branch.residual[i])]
        for q in later:
            assert branch.orbit is not None  # a Branch of period > 1 has its orbit
            y = branch.orbit[i, q - 1]
            row += [_num(y[0] if full else 1.0), _num(y[-2]), _num(y[-1])]
        for j in range(P):
            for z in branch.eigenvalues[i, j]:
                row += _pair(z)
            for z in branch.in_plane[i, j]:
                row += _pair(z)
            z = branch.out_of_plane[i, j]
            row += _pair(z)
        row += [_num(cast(dict, branch.measures)[c][i]) for c in extra]  # extra: measures' keys
        w.writerow(row)
    for sp in branch.special:
        x = sp.x
        row = [sp.kind, sp.block, key_text(sp.pieces), sp.after_row, "", "", _num(sp.p),
               _num(x[0] if full else 1.0), _num(x[-2]), _num(x[-1]), "", "",
               *_pair(sp.eigenvalue), _num(sp.residual)]
        w.writerow(row + [""] * (len(cols) - len(row)))
    return buf.getvalue()


def read_branch_csv(path) -> Branch:
    """The Branch written by :func:`write_branch_csv`: the CSV and its metadata beside it (a
    file whose metadata lead it as ``# key: value`` lines, as hopperlab wrote before, reads
    too)."""
    text = Path(path).read_text()
    meta = {}
    stops = []
    lines = text.splitlines()
    if lines and lines[0].startswith("#"):
        while lines and lines[0].startswith("#"):
            key, _, value = lines.pop(0)[1:].partition(":")
            if key.strip() == "stop":
                stops.append(value.strip())
            else:
                meta[key.strip()] = value.strip()
        if "model_toml" in meta:
            meta["model_toml"] = json.loads(meta["model_toml"])
    else:
        side = metadata_path(path)
        try:
            meta = json.loads(side.read_text())
        except (OSError, ValueError):
            raise ValueError(f"{path}: not a branch file: its metadata {side.name} is missing "
                             "or unreadable (the hopper is unknown)") from None
        stops = list(meta.get("stops", []))
    rows = list(csv.DictReader(lines))
    keys = _keys(str(meta.get("pieces", "")))
    period = int(meta.get("period", 1))
    param = meta["param"]
    regular = [r for r in rows if r["point"] == "regular"]
    special = [r for r in rows if r["point"] != "regular"]
    cols = rows[0].keys() if rows else []
    m = sum(1 for c in cols if c.startswith("pc0_ev") and c.endswith("_re"))
    full = m == 3

    def f(r, c):
        return float(r[c]) if r[c] != "" else np.nan

    def cplx(r, c):
        return complex(f(r, c + "_re"), f(r, c + "_im"))

    def xs(r):
        return np.array([f(r, "v"), f(r, "delta1"), f(r, "delta2")] if full
                        else [f(r, "delta1"), f(r, "delta2")])

    n, P = len(regular), len(keys)
    ev = np.array([[[cplx(r, f"pc{j}_ev{i}") for i in range(m)] for j in range(P)] for r in regular],
                  dtype=complex).reshape(n, P, m)
    inp = np.array([[[cplx(r, f"pc{j}_in{i}") for i in range(m - 1)] for j in range(P)]
                    for r in regular], dtype=complex).reshape(n, P, m - 1)
    out = np.array([[cplx(r, f"pc{j}_out") for j in range(P)] for r in regular],
                   dtype=complex).reshape(n, P)
    sps = tuple(SpecialPoint(r["point"], r["block"], _keys(r["pieces"]), f(r, param), xs(r),
                             cplx(r, "crossing"), int(r["after_row"]), f(r, "residual"))
                for r in special)
    def orbit(r):
        x = [xs(r)]
        for q in range(2, period + 1):
            x.append(np.array([f(r, f"v_{q}"), f(r, f"delta1_{q}"), f(r, f"delta2_{q}")] if full
                              else [f(r, f"delta1_{q}"), f(r, f"delta2_{q}")]))
        return x

    if "model_toml" not in meta:
        raise ValueError(f"{path}: not a branch file (its metadata have no model_toml: the "
                         "hopper is unknown)")
    model = model_from_text(meta["model_toml"], str(path))
    extra = [c for c in cols if c not in BASE_COLUMNS and c != param
             and not re.match(r"pc\d+_|(v|delta1|delta2)_\d+$", c)]
    measures = {c: np.array([f(r, c) for r in regular]) for c in extra} or None
    return Branch(model, param, np.array([f(r, param) for r in regular]),
                  np.array([xs(r) for r in regular]).reshape(n, m),
                  np.array([int(r["segment"]) for r in regular], dtype=int), keys, ev, inp, out, sps,
                  np.array([r["half"] for r in regular]),
                  np.array([f(r, "residual") for r in regular]), tuple(stops), period,
                  np.array([orbit(r) for r in regular]).reshape(n, period, m) if period > 1
                  else None, meta.get("origin", ""), measures)


@needs
def branch_dataframe(branch):
    """One row per point, in arclength order, with the CSV's columns (``branch_csv``): the
    special points as rows of their own (``point`` = fold, flip, +1, torus, piece) after the
    row they follow; eigenvalues as ``_re`` / ``_im`` columns; ``stable``, ``segment`` and
    ``after_row`` as nullable boolean / integer columns (missing on the rows that have none)."""
    import pandas as pd

    # round_trip: pandas before 3.1 reads one 17-digit float in ten slightly off otherwise
    df = pd.read_csv(io.StringIO(branch_csv(branch)), float_precision="round_trip")
    regular = df["point"] == "regular"
    order = np.where(regular, np.cumsum(regular) - 1,
                     pd.to_numeric(df["after_row"], errors="coerce") + 0.5)
    df = df.iloc[np.argsort(order, kind="stable")].reset_index(drop=True)
    # flags and counts as pandas' nullable types: a special point's row has none of its own
    df = df.astype({"stable": "boolean", "segment": "Int64", "after_row": "Int64"})
    df.attrs.update(model=branch.model.name, param=branch.param, stops=list(branch.stops),
                    period=branch.period, origin=branch.origin)
    return df


@needs
def branch_dataset(branch):
    """The branch as an xarray Dataset: dimension ``point`` (the parameter as its coordinate),
    ``piece`` (labels ``leg:side``), ``mode``; the special points along ``special``."""
    import xarray as xr

    keys = [key_text([k]) for k in branch.keys]
    d = branch.x.shape[1]
    names = ["v", "delta1", "delta2"][3 - d:]
    data = {name: ("point", branch.x[:, i]) for i, name in enumerate(names)}
    data.update(
        half=("point", np.asarray(branch.half, dtype=str)),
        segment=("point", branch.segment),
        residual=("point", branch.residual),
        spectral_radius=("point", branch.spectral_radius),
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
    for name, values in (branch.measures or {}).items():
        data[name] = ("point", values)
    ds = xr.Dataset(data, coords={branch.param: ("point", branch.p), "piece": keys})
    ds.attrs.update(model=branch.model.name, param=branch.param, stops="; ".join(branch.stops),
                    period=branch.period, origin=branch.origin)
    return ds
