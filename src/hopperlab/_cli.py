"""The command line: ``hopperlab gait`` and ``hopperlab paper``."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from ._gait import BRANCHES, GaitNotFound, find_gait
from ._model import Model
from ._presets import PRESETS, preset
from ._report import gait_record, gait_table, gait_text
from ._stride import StrideFailure


class UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit status 2, no usage dump
        raise UsageError(message)


def _finite_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return x


def build_model(name: str, *, k=None, g=None, beta2=None, stance_gravity=False,
                branch="lower") -> Model:
    overrides = {key: val for key, val in (("k", k), ("g", g), ("beta2", beta2)) if val is not None}
    if stance_gravity:
        overrides["stance_gravity"] = True
    if name == "roach":
        overrides["branch"] = branch
    return preset(name, **overrides)


def write_atomic(path: Path, text: str) -> None:
    """Write all of ``text`` or nothing: a temporary file renamed into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def preset_gait(name: str, branch: str = "lower", **params):
    """The sagittal gait of preset ``name`` on ``branch`` (for the roach: the gait retracing
    the 3D-SLIP gait of that branch)."""
    model = build_model(name, branch=branch, **params)
    if name == "roach":
        return replace(find_gait(model), branch=branch)
    return find_gait(model, branch=branch)


def _gait(args) -> int:
    gait = preset_gait(args.model, args.branch, k=args.k, g=args.g, beta2=args.beta2,
                       stance_gravity=args.stance_gravity)
    if args.json:
        print(json.dumps(gait_record(gait)))
    else:
        print(gait_text(gait))
    return 0


def paper_gaits(k: float = 10.0, progress=None):
    """The sagittal gaits of the four presets on both branches at ``k``."""
    gaits = []
    for name in PRESETS:
        for branch in BRANCHES:
            if progress:
                progress(f"{name} {branch}")
            gaits.append(preset_gait(name, branch, k=k))
    return gaits


def _paper(args) -> int:
    out = Path(args.out)

    def progress(msg):
        print(f"  ... {msg}", file=sys.stderr, flush=True)

    gaits = paper_gaits(args.k, progress)
    print(gait_table(gaits))
    write_atomic(out / "gaits.json", json.dumps([gait_record(g) for g in gaits], indent=2) + "\n")
    print(f"wrote {out / 'gaits.json'}")
    return 0


def make_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="hopperlab", description="Gaits and stability of 3D point-mass hoppers.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    g = sub.add_parser("gait", help="a periodic gait and its eigenvalues")
    g.add_argument("model", choices=list(PRESETS), metavar="MODEL",
                   help=f"one of {', '.join(PRESETS)}")
    g.add_argument("--k", type=_finite_float, required=True, help="leg stiffness k (> 0)")
    g.add_argument("--branch", choices=BRANCHES, default="lower",
                   help="lower / upper: the smaller / larger delta2 (default lower)")
    g.add_argument("--g", type=_finite_float, help="gravity g (>= 0, default 0.4)")
    g.add_argument("--beta2", type=_finite_float, help="touchdown angle beta2 in rad (default 2pi/5)")
    g.add_argument("--stance-gravity", action="store_true", help="gravity during stance too")
    g.add_argument("--json", action="store_true", help="one JSON object on stdout")
    g.set_defaults(run=_gait)
    pp = sub.add_parser("paper", help="reproduce the paper's results")
    pp.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    pp.add_argument("--k", type=_finite_float, default=10.0, help=argparse.SUPPRESS)
    pp.set_defaults(run=_paper)
    return p


def main(argv=None) -> int:
    try:
        args = make_parser().parse_args(argv)
        return args.run(args)
    except UsageError as e:
        print(f"hopperlab: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, GaitNotFound, StrideFailure) as e:
        print(f"hopperlab: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hopperlab: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
