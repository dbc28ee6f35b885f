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

CONTINUABLE = ("k", "g", "beta2", "beta1", "kappa_h", "D")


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


def paper_gaits(k: float = 10.0, progress=None) -> list:
    """The sagittal gaits of the four presets on both branches at ``k``."""
    gaits = []
    for name in PRESETS:
        for branch in BRANCHES:
            if progress:
                progress(f"{name} {branch}")
            gaits.append(preset_gait(name, branch, k=k))
    return gaits


def _progress(msg):
    print(f"  ... {msg}", file=sys.stderr, flush=True)


def _branch(args) -> int:
    from ._branch_csv import branch_csv
    from ._continuation import follow

    fixed = {key: val for key, val in (("k", args.k), ("g", args.g), ("beta2", args.beta2))
             if val is not None and key != args.param}
    if args.stance_gravity:
        fixed["stance_gravity"] = True
    branch = follow(args.model, args.param, args.p_from, args.p_to, branch=args.branch,
                    start=args.start, fixed=fixed, progress=None if args.json else _progress)
    text = branch_csv(branch)
    if args.out:
        write_atomic(Path(args.out), text)
    if args.json:
        from ._paper import hopper_summary
        print(json.dumps(hopper_summary(branch)))
    else:
        if not args.out:
            print(text, end="")
        else:
            print(f"{len(branch)} points, {len(branch.special)} special points -> {args.out}")
            for sp in branch.special:
                print(f"  {sp.kind:<5} {sp.block:<13} {args.param} = {sp.p:.10f}  "
                      f"delta2 = {sp.x[-1]:.6f}  lambda = {sp.eigenvalue.real:+.6f}"
                      f"{sp.eigenvalue.imag:+.6f}i")
    return 0


def _paper(args) -> int:
    from ._paper import run_paper

    run_paper(Path(args.out), progress=_progress)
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
    b = sub.add_parser("branch", help="a branch of gaits by continuation in one parameter")
    b.add_argument("model", choices=list(PRESETS), metavar="MODEL",
                   help=f"one of {', '.join(PRESETS)}")
    b.add_argument("--param", required=True, choices=CONTINUABLE,
                   help=f"the parameter to vary: {', '.join(CONTINUABLE)}")
    b.add_argument("--from", dest="p_from", type=_finite_float, required=True)
    b.add_argument("--to", dest="p_to", type=_finite_float, required=True)
    b.add_argument("--start", type=_finite_float, help="where to start (default --from)")
    b.add_argument("--branch", choices=BRANCHES, default="lower",
                   help="the gait to start from (default lower)")
    b.add_argument("--k", type=_finite_float, help="leg stiffness when not the parameter")
    b.add_argument("--g", type=_finite_float, help="gravity when not the parameter")
    b.add_argument("--beta2", type=_finite_float, help="touchdown angle when not the parameter")
    b.add_argument("--stance-gravity", action="store_true", help="gravity during stance too")
    b.add_argument("--out", help="write the branch as CSV here")
    b.add_argument("--json", action="store_true", help="one JSON summary object on stdout")
    b.set_defaults(run=_branch)
    pp = sub.add_parser("paper", help="reproduce the paper's Figures 3 and 4 and its conclusions")
    pp.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    pp.set_defaults(run=_paper)
    return p


def main(argv=None) -> int:
    try:
        args = make_parser().parse_args(argv)
        from ._warmup import warm_up

        warm_up(lambda msg: print(f"hopperlab: {msg}", file=sys.stderr, flush=True))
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
