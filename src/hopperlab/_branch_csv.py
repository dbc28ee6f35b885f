"""A branch as CSV: one row per point, special points as rows of their own.

Header comments name the model, the parameter and the pieces; columns:
``point`` (``regular`` or the special point's kind), ``block``, ``pieces``, ``after_row``,
``segment``, ``half`` (the row's side of the folds), the parameter, ``v``, ``delta1``,
``delta2``, ``rho``, ``stable``, the crossing eigenvalue of special points, the full
fixed-point residual max |P(x) − x| of every row, and each piece's eigenvalues (``pc{j}_ev{i}``),
in-plane eigenvalues (``pc{j}_in{i}``) and out-of-plane eigenvalue (``pc{j}_out``) as _re/_im.
Values are written with 17 significant digits so that reading returns the same numbers.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ._continuation import Branch, SpecialPoint


def _key_text(keys) -> str:
    """Piece keys as text: ``leg:side`` (a period-2 gait's: ``leg:side:leg:side``, one pair
    per stride), separated by ``;``."""
    return ";".join(":".join(str(v) for v in key) for key in keys)


def _keys(text: str) -> tuple[tuple[int, int], ...]:
    return tuple(tuple(int(v) for v in item.split(":")) for item in text.split(";") if item)


def _num(x) -> str:
    return "" if x is None or (isinstance(x, float) and np.isnan(x)) else repr(float(x))


def _pair(z) -> list[str]:
    """A complex value as (re, im); both empty where it is not defined (NaN in either)."""
    z = complex(z)
    if np.isnan(z.real) or np.isnan(z.imag):
        return ["", ""]
    return [repr(z.real), repr(z.imag)]


def branch_csv(branch: Branch) -> str:
    P, m = branch.eigenvalues.shape[1:]
    later = range(2, branch.period + 1)  # a period-2 gait's second touchdown
    cols = ["point", "block", "pieces", "after_row", "segment", "half", branch.param, "v", "delta1", "delta2",
            "rho", "stable", "crossing_re", "crossing_im", "residual"]
    cols += [f"{c}_{q}" for q in later for c in ("v", "delta1", "delta2")]
    for j in range(P):
        cols += [f"pc{j}_ev{i}_{c}" for i in range(m) for c in ("re", "im")]
        cols += [f"pc{j}_in{i}_{c}" for i in range(m - 1) for c in ("re", "im")]
        cols += [f"pc{j}_out_{c}" for c in ("re", "im")]
    buf = io.StringIO()
    buf.write(f"# model: {branch.model}\n# param: {branch.param}\n# pieces: {_key_text(branch.keys)}\n")
    if branch.period > 1:
        buf.write(f"# period: {branch.period}\n")
    if branch.origin:
        buf.write(f"# origin: {branch.origin}\n")
    for end in branch.stops:
        buf.write(f"# stop: {' '.join(end.split())}\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    full = branch.x.shape[1] == 3
    for i in range(len(branch)):
        x = branch.x[i]
        row = ["regular", "", "", "", int(branch.segment[i]), str(branch.half[i]),
               _num(branch.p[i]), _num(x[0] if full else 1.0), _num(x[-2]), _num(x[-1]),
               _num(branch.rho[i]), int(bool(branch.stable[i])), "", "",
               _num(branch.residual[i])]
        for q in later:
            y = branch.orbit[i, q - 1]
            row += [_num(y[0] if full else 1.0), _num(y[-2]), _num(y[-1])]
        for j in range(P):
            for z in branch.eigenvalues[i, j]:
                row += _pair(z)
            for z in branch.in_plane[i, j]:
                row += _pair(z)
            z = branch.out_of_plane[i, j]
            row += _pair(z)
        w.writerow(row)
    for sp in branch.special:
        x = sp.x
        row = [sp.kind, sp.block, _key_text(sp.pieces), sp.after_row, "", "", _num(sp.p),
               _num(x[0] if full else 1.0), _num(x[-2]), _num(x[-1]), "", "",
               *_pair(sp.eigenvalue), _num(sp.residual)]
        w.writerow(row + [""] * (len(cols) - len(row)))
    return buf.getvalue()


def read_branch_csv(path) -> Branch:
    """The Branch written by :func:`branch_csv`."""
    text = Path(path).read_text()
    meta = {}
    stops = []
    lines = text.splitlines()
    while lines and lines[0].startswith("#"):
        key, _, value = lines.pop(0)[1:].partition(":")
        if key.strip() == "stop":
            stops.append(value.strip())
        else:
            meta[key.strip()] = value.strip()
    rows = list(csv.DictReader(lines))
    keys = _keys(meta.get("pieces", ""))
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

    return Branch(meta["model"], param, np.array([f(r, param) for r in regular]),
                  np.array([xs(r) for r in regular]).reshape(n, m),
                  np.array([int(r["segment"]) for r in regular], dtype=int), keys, ev, inp, out, sps,
                  np.array([r["half"] for r in regular]),
                  np.array([f(r, "residual") for r in regular]), tuple(stops), period,
                  np.array([orbit(r) for r in regular]).reshape(n, period, m) if period > 1
                  else None, meta.get("origin", ""))
