"""The command line: ``hopperlab gait`` and ``hopperlab paper``."""

from __future__ import annotations

import argparse
import csv
import io
import logging
import math
import re
import sys
import time
from pathlib import Path

import numpy as np

from ..analysis.design import NoFeasibleDesign
from ..hoppers.catalogue import CATALOGUE
from ..hoppers.accept import build_model, preset_gaits
from ..hoppers.presets import PRESETS
from ..io.report import gait_record, gait_table, gait_text
from ..maps.measures import stride_record
from ..kernels.status import StrideFailure
from ..maps.gait import BRANCHES, GaitNotFound
from ..util.atomic import output_file, write_atomic
from ..util.results import to_json

MAX_STRIDES = 10_000  # with 40 path samples per phase: within the library's sample limit
PERTURB_LIMITS = {"v": 10.0, "delta1": 1.5, "delta2": 1.5}
ALTERNATE = ("each stance on the mirror image of the last one's feet (alternating tripods): "
             "the stride is the half-stride M o P")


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


ANGLES = ("beta1", "beta2", "delta2")
MODEL_HELP = (f"a preset ({', '.join(PRESETS)}), a catalogue hopper ({', '.join(CATALOGUE)}) "
              "or a model file FILE.toml")


def _angle(text: str) -> float:
    """An angle: a number in rad, or with its unit ("72deg", "72 deg", "1.2rad")."""
    try:
        return _finite_float(text)
    except argparse.ArgumentTypeError:
        pass
    from ..model.units import si

    try:
        return si(text, "angle", "the angle")
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{text!r} is not an angle: give rad, or a unit such "
                                         "as 72deg") from e


def _value(name: str, text: str) -> float:
    """A design parameter's value on the command line: an angle may carry its unit."""
    return _angle(text) if name in ANGLES else _finite_float(text)


def _setting(name: str, text: str) -> float | str:
    """The value of ``--set NAME=VALUE``: a design parameter's (``_value``), or the liftoff
    rule's name."""
    if name != "liftoff":
        return _value(name, text)
    from ..model.model import LIFTOFF_RULES

    if text.strip() not in LIFTOFF_RULES:
        raise argparse.ArgumentTypeError(f"{text!r} is not a liftoff rule: give one of "
                                         f"{', '.join(LIFTOFF_RULES)}")
    return text.strip()


def _model_params(args) -> dict:
    if not args.model.lower().endswith(".toml") and args.model not in PRESETS:
        raise UsageError(f"unknown model {args.model!r}: give {MODEL_HELP}")
    if args.k is None and not args.model.lower().endswith(".toml"):
        raise UsageError(f"--k is required for the preset {args.model!r} (a model file carries its own k)")
    params = dict(k=args.k, g=args.g, beta1=args.beta1, beta2=args.beta2,
                  stance_gravity=args.stance_gravity, placement_gain=args.placement_gain,
                  alternate=args.alternate, kappa_h=args.kappa_h)
    for item in args.set or ():  # any other design parameter, as branch and atlas take them
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"--set {item!r}: give NAME=VALUE")
        if name in params and params[name] not in (None, False) or name in ("stance_gravity",
                                                                         "alternate"):
            raise UsageError(f"--set {item}: {name} has its own option, or is set twice")
        try:
            params[name] = _setting(name, text)
        except argparse.ArgumentTypeError as e:
            raise UsageError(f"--set {item}: {e}") from None
    return params


def _one_gait(args):
    return preset_gaits(args.model, args.branch, delta2=args.delta2, **_model_params(args))[0]


def _writable(option: str, text: str, directory: bool) -> None:
    """Refuse an output that cannot be written, before any work: ``-`` (not standard
    output), or a place where no file or folder can be made (probed with a temporary
    folder in the nearest existing parent, removed at once)."""
    import tempfile

    if text == "-":
        raise UsageError(f"{option} -: outputs are files, never standard output: give a "
                         + ("directory" if directory else "file name"))
    path = Path(text)
    if directory and path.exists() and not path.is_dir():
        raise UsageError(f"{option} {text}: it exists and is not a directory")
    base = path if directory else (path if text.endswith(("/", "\\")) else path.parent)
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise UsageError(f"{option} {text}: {base} is not a directory")
    try:
        tempfile.TemporaryDirectory(dir=base, prefix=".hopperlab-probe-").cleanup()
    except OSError as e:
        raise UsageError(f"{option} {text}: cannot write in {base} ({e.strerror or e}): give "
                         "a writable location") from None


# the extras each command needs (util.extras), checked before anything compiles
NEEDS = {"atlas": ("atlas",), "explore": ("atlas",), "export": ("atlas",),
         "paper": ("atlas", "plot")}


def _check(args) -> None:
    """What the command line says that can be checked without compiled code, checked before
    the kernels compile (a first run compiles for about a minute)."""
    from ..util.extras import check_installed

    needs = NEEDS.get(args.command, ())
    if args.command == "simulate" and (args.plot or args.animate):
        needs = ("plot",)
    check_installed(*needs)
    for option, attr, directory in (("--out", "out", args.command in ("atlas", "paper", "design")),
                                    ("--plot", "plot", args.command != "robustness"),
                                    ("--animate", "animate", False)):
        text = getattr(args, attr, None)
        if text is not None and not text.strip():
            raise UsageError(f"{option} {text!r}: give a "
                             + ("directory" if directory else "file name") + ", not nothing")
        if text:
            _writable(option, text, directory)
    if args.command == "robustness":
        if not (args.step or args.rough is not None or args.viability):
            raise UsageError("give --step (the largest step up and down), --rough SIGMA "
                             "(strides to a fall on rough ground) or --viability")
        if args.viability and (args.step or args.rough is not None):
            raise UsageError("--viability goes alone: give --step or --rough in another run")
        for sigma in args.rough or ():
            if not 0 < sigma <= 1:
                raise UsageError(f"--rough {sigma:g}: must be a ground roughness in (0, 1] (L0)")
        if not 1 <= args.max_strides <= 10_000_000:
            raise UsageError(f"--max-strides {args.max_strides}: must be a whole number from 1 "
                             "to 10000000")
        if args.along is not None and (not args.step or args.rough is not None):
            raise UsageError("--along takes --step alone: the largest steps along a branch")
        if args.every != 1 and args.along is None:
            raise UsageError("--every goes with --along NAME=FROM:TO")
        if args.plot and args.along is None and not args.viability and args.rough is None:
            raise UsageError("--plot goes with --along NAME=FROM:TO, --viability or --rough")
        if args.seed < 0:
            raise UsageError(f"--seed {args.seed}: must be a whole number >= 0")
        if args.plot and (not args.plot.lower().endswith(".png") or Path(args.plot).is_dir()):
            raise UsageError(f"--plot {args.plot}: give a file name ending in .png")
        if not 1 <= args.every <= 10_000:
            raise UsageError(f"--every {args.every}: must be a whole number from 1 to 10000")
        if not 2 <= args.runs <= 1_000_000:
            raise UsageError(f"--runs {args.runs}: must be a whole number from 2 to 1000000")
        if not 2 <= args.strides <= 100_000:
            raise UsageError(f"--strides {args.strides}: must be a whole number from 2 to 100000")
        for option, value in (("--tolerance", args.tolerance), ("--max-down", args.max_down)):
            if not value > 0:
                raise UsageError(f"{option} {value:g}: must be a number > 0")
    if args.command == "explore":
        from ..plots.explore import check

        try:
            check(args.dir)
        except ImportError as e:
            raise UsageError(str(e)) from None
        if not 0 <= args.paths <= 20:
            raise UsageError(f"--paths {args.paths}: must be from 0 to 20")
        if args.serve and args.out is not None:
            raise UsageError("--out writes a page to a file, --serve serves it: give one")
        if args.port is not None and not args.serve:
            raise UsageError("--port is for --serve")
        if args.port is not None and not 0 <= args.port <= 65535:
            raise UsageError(f"--port {args.port}: give 0 (any free port) to 65535")
        if args.out is not None and Path(args.out).is_dir():  # a directory: the default name
            args.out = str(Path(args.out) / "explore.html")
        if args.out is not None and Path(args.out).suffix.lower() not in (".html", ".htm"):
            raise UsageError(f"--out {args.out!r}: the page is HTML: give FILE.html")
        _explore_at(args.at)
    if args.command in ("gait", "simulate"):
        if args.branch is not None and args.delta2 is not None:
            raise UsageError("give --branch or --delta2, not both")
        # the model's values (the roach's are its 3D-SLIP target's)
        build_model("slip3d" if args.model == "roach" else args.model, **_model_params(args))
    if args.command == "simulate":
        if args.branch == "all":
            raise UsageError("--branch all lists gaits; simulate follows one: lower or upper")
        if not 1 <= args.strides <= MAX_STRIDES:
            raise UsageError(f"--strides {args.strides}: must be from 1 to {MAX_STRIDES}")
        if args.plot is not None and not args.plot:
            raise UsageError("--plot is empty: give a directory")
        if args.animate is not None and output_file(args.animate, "animation.gif").suffix != ".gif":
            raise UsageError(f"--animate {args.animate!r}: the animation is a GIF: give FILE.gif "
                             "or a directory")
        _perturb_values(args.perturb)
    if args.command == "branch":
        if args.period == 2 and args.askew:
            raise UsageError("give --period 2 (gaits from a flip) or --askew (gaits from an "
                             "out-of-plane +1), not both")
        if args.out is not None and output_file(args.out, "branch.csv").suffix == ".parquet":
            try:
                import pyarrow  # noqa: F401
            except ImportError:
                raise UsageError(f"--out {args.out}: writing Parquet needs pyarrow (pip install "
                                 "'hopperlab[data]'); or give a .csv file") from None
        fam = _family(args, ignore=(args.param,))
        if args.param not in fam.parameters:
            raise UsageError(f"--param {args.param}: {fam.name} has no such parameter; its "
                             f"parameters are {', '.join(fam.parameters)}")
        given = getattr(args, args.param, None)
        if given is not None or any(item.partition("=")[0].strip() == args.param
                                    for item in args.set or ()):
            raise UsageError(f"{args.param} is the parameter continued (--param {args.param}): "
                             "give its range with --from and --to, and --start for where to "
                             "begin, not a value of its own")
        _valid(fam, args.param, args.p_from, "--from")  # both ends are valid hoppers
        _valid(fam, args.param, args.p_to, "--to")
    if args.command == "boundary":
        if args.out is not None:
            output_file(args.out, "boundary.csv")
        fam = _family(args, ignore=(args.along,))
        for label, name in (("--along", args.along), ("--across", args.across)):
            if name not in fam.parameters:
                raise UsageError(f"{label} {name}: {fam.name} has no such parameter; its "
                                 f"parameters are {', '.join(fam.parameters)}")
        if args.along == args.across:
            raise UsageError(f"--along and --across are both {args.along}: give two parameters")
        if not args.p_from < args.p_to:
            raise UsageError(f"--from {args.p_from:g} --to {args.p_to:g}: need A < B")
        _valid(fam, args.across, args.p_from, "--from")
        _valid(fam, args.across, args.p_to, "--to")
        for option in ("--search", "--within"):
            values = _range(getattr(args, option[2:]), option)
            for v in values or ():
                _valid(fam, args.along, v, option)
        if not 4 <= args.max_points <= 100_000:
            raise UsageError(f"--max-points {args.max_points}: must be from 4 to 100000")
    if args.command == "atlas":
        if not args.out:
            raise UsageError("--out is empty: give a directory")
        if args.workers is not None and args.scheduler is not None:
            raise UsageError("give --workers or --scheduler, not both")
        if args.workers is not None and not 0 <= args.workers <= 1024:
            raise UsageError(f"--workers {args.workers}: must be from 0 (this process) to 1024")
        if args.rows_per_block is not None and args.rows_per_block < 1:
            raise UsageError(f"--rows-per-block {args.rows_per_block}: must be at least 1")
        if args.workers is None and args.scheduler is None:
            import os

            args.workers = os.cpu_count() or 1
        _atlas_grid(args)
    if args.command == "paper" and not 2 <= args.atlas_points <= 400:
        raise UsageError(f"--atlas-points {args.atlas_points}: must be from 2 to 400")
    if args.command == "paper" and not args.out:
        raise UsageError("--out is empty: give a directory")
    if args.command == "paper":
        if args.workers is not None and not 0 <= args.workers <= 1024:
            raise UsageError(f"--workers {args.workers}: must be from 0 (this process) to 1024")
        if args.workers is None:  # one per core; a single core runs the parts here
            import os

            cores = os.cpu_count() or 1
            args.workers = cores if cores > 1 else 0


def _gait(args) -> int:
    gaits = preset_gaits(args.model, args.branch, delta2=args.delta2, **_model_params(args))
    if args.json:
        records = [gait_record(g) for g in gaits]
        print(to_json(records if args.branch == "all" else records[0]))
    elif args.branch == "all":
        print(gait_table(gaits))
    else:
        print(gait_text(gaits[0]))
    return 0


def _robustness(args) -> int:
    """The gait's robustness beyond small perturbations: the largest step up and down,
    strides to a fall on rough ground."""
    from ..analysis.rough import mean_first_passage, rough_ground_runs
    from ..analysis.steps import largest_step
    from ..io.report import rough_record, rough_text, step_record, step_text

    if args.along is not None:
        return _steps_along(args)
    if args.viability:
        return _viability(args)
    gaits = preset_gaits(args.model, args.branch, delta2=args.delta2, **_model_params(args))
    stable = [g for g in gaits if g.stable]
    if not stable:
        g = gaits[0]
        print(f"hopperlab robustness: the {g.branch or ''} gait of {g.model.name} is unstable "
              f"(spectral radius {g.spectral_radius:.6g}): it recovers from no perturbation",
              file=sys.stderr)
        return 1
    progress = _Progress("robustness", args.quiet)
    records, texts = [], []
    figure: dict = {}  # --rough's strides to a fall against σ, per gait
    for i, g in enumerate(stable):
        record, text = gait_record(g), [f"{g.model.name} {g.branch or '-'}  delta2 = "
                                        f"{g.delta2:.6f}  rho = {g.spectral_radius:.6f} (stable)"]
        if args.step:
            progress(f"largest step, {g.branch or 'gait'}", i + 1, len(stable))
            limits = largest_step(g, strides=args.strides, tolerance=args.tolerance,
                                  max_down=args.max_down)
            record["step"], text = step_record(limits), text + step_text(limits)
        if args.rough is not None:
            record["rough"], pairs = [], []
            for sigma in args.rough:
                mesh, why = None, None
                if g.model.mirror_symmetric and abs(g.delta1) <= 1e-9:
                    try:
                        mesh = mean_first_passage(
                            g, sigma, distribution=args.distribution,
                            progress=lambda m: progress(f"{g.branch}: {m}"))
                    except ValueError as e:  # no answer on the mesh: the runs still have one
                        why = str(e).removeprefix("mean_first_passage: ")
                runs = rough_ground_runs(g, sigma, runs=args.runs, seed=args.seed,
                                         distribution=args.distribution,
                                         max_strides=args.max_strides, progress=progress)
                record["rough"].append(rough_record(mesh, runs, why))
                text += rough_text(mesh, runs, why)
                pairs.append((mesh, runs))
            figure[f"{g.model.name} ({g.branch or 'gait'})"] = pairs
        records.append(record)
        texts.append("\n".join(text))
    if args.plot:
        from ..plots.rough_figure import rough_figure

        rough_figure(figure, Path(args.plot))
    progress.done(f"the robustness of {_count(len(records), 'gait')}")
    if args.json:
        print(to_json(records if args.branch == "all" else records[0]))
    else:
        skipped = [g for g in gaits if not g.stable]
        print("\n".join(texts)
              + "".join(f"\n{g.model.name} {g.branch or '-'}  delta2 = {g.delta2:.6f}  "
                        f"rho = {g.spectral_radius:.6f}: unstable, recovers from no perturbation"
                        for g in skipped))
    return 0


def _along(text: str):
    """NAME=FROM:TO, the branch --along follows."""
    name, sep, rest = text.partition("=")
    ends = rest.split(":")
    if not (sep and name.strip() and len(ends) == 2):
        raise UsageError(f"--along {text!r}: give NAME=FROM:TO, e.g. k=6:14")
    try:
        lo, hi = (_value(name.strip(), e) for e in ends)
    except argparse.ArgumentTypeError as e:
        raise UsageError(f"--along {text}: {e}") from None
    if not lo < hi:
        raise UsageError(f"--along {text}: FROM must be below TO")
    return name.strip(), lo, hi


def _steps_along(args) -> int:
    """The largest steps at the rows of a branch, as a table (or JSON), and its picture."""
    from ..analysis.follow import follow
    from ..analysis.steps import largest_steps

    name, lo, hi = _along(args.along)
    if args.branch == "all":
        raise UsageError("--along follows one branch: give --branch lower or upper")
    fam = _family(args, exclude=(name,))
    progress = _Progress("robustness", args.quiet or args.json)
    br = follow(fam, name, lo, hi, branch=args.branch or "lower", progress=progress)
    st = largest_steps(br, every=args.every, family=fam, progress=progress,
                       strides=args.strides, tolerance=args.tolerance, max_down=args.max_down)
    if not np.isfinite(st.up).any():
        progress.done(f"the largest steps at {_count(len(st.p), 'row')} of the branch in {name}")
        print(f"hopperlab robustness: no gait of the branch in {name} from {lo:g} to {hi:g} is "
              "stable: none recovers from a step", file=sys.stderr)
        return 1
    if args.plot:
        from ..plots.steps_figure import steps_figure

        steps_figure(st, Path(args.plot))
    progress.done(f"the largest steps at {_count(len(st.p), 'row')} of the branch in {name}")
    halves = br.half[st.rows] if br.half is not None else np.full(st.rows.size, "")
    rows = [{name: float(p), "half": str(h), "up": None if not np.isfinite(u) else float(u),
             "reason_up": ru or None, "down": None if not np.isfinite(d) else float(d),
             "reason_down": rd or None}
            for p, h, u, d, ru, rd in zip(st.p, halves, st.up, st.down, st.reason_up,
                                          st.reason_down)]
    if args.json:
        print(to_json({"model": fam.name, "param": name, "strides": args.strides,
                       "tolerance": args.tolerance, "max_down": args.max_down, "rows": rows}))
        return 0
    print(f"{name:>10} {'half':<6} {'step up':>10} {'beyond':<14} {'step down':>10} beyond")
    for r in rows:
        if r["up"] is None:
            print(f"{r[name]:>10.6f} {r['half']:<6} {'unstable':>10}")
            continue
        why_up = r["reason_up"] or "(the apex)"  # nothing below the flight's apex failed
        why_down = r["reason_down"] or f"(none to {args.max_down:g})"  # nor to the deepest
        print(f"{r[name]:>10.6f} {r['half']:<6} {r['up']:>10.6f} {why_up:<14} "
              f"{r['down']:>10.6f} {why_down}")
    return 0


def _viability(args) -> int:
    """The viability kernel around the command's gait, at its energy, with the touchdown
    angles chosen anew each stride: over the apex state s for a one-legged hopper (in the
    plane), over (s, ψ) with leans as well for a hopper with several legs."""
    import math

    from ..analysis.steps import full_state
    from ..analysis.viability import apex_viability, check_keeps_energy, default_grids

    if args.branch == "all":
        raise UsageError("--viability marks one gait: give --branch lower or upper (the "
                         "kernel is the same for every gait of the same energy)")
    gait = preset_gaits(args.model, args.branch, delta2=args.delta2, **_model_params(args))[0]
    m = gait.model
    spatial = len(m.legs) > 1
    try:
        check_keeps_energy(m, spatial)
    except ValueError as e:
        raise UsageError(f"--viability: {e} (--stance-gravity, --set liftoff=each, "
                         "--kappa-h 0)") from None
    x = full_state(gait)  # (v, δ1, δ2): a stride that keeps the energy keeps the speed
    energy = 0.5 * x[0] ** 2 + m.g * math.sin(m.beta2)  # at the gait's touchdown
    grids = default_grids(spatial)
    progress = _Progress("robustness", args.quiet or args.json)
    v = apex_viability(m, energy, **grids, progress=progress)
    s_gait = v.apex_state(x)
    alpha = math.pi / 2 - m.beta2
    if args.plot:
        from ..plots.viability_figure import viability_figure

        viability_figure(v, Path(args.plot), gait=(x[1], x[2]) if spatial else (s_gait, alpha))
    progress.done(f"the viability kernel of {v.falls.size} (state, action) pairs")
    i = int(np.argmin(np.abs(v.states - s_gait)))  # the grid state nearest the gait's
    column = v.viable
    if spatial:  # the kernel along s at the heading nearest the gait's
        column = v.viable[:, int(np.argmin(np.abs(grids["headings"] - x[1])))]
    inside = bool(column[i])
    record = {"model": m.name, "energy": energy, "measure": v.measure,
              "viable_states": int(v.viable.sum()), "states": int(v.viable.size),
              "actions": int(v.falls.shape[-1]), "iterations": v.iterations,
              "viable_range": ([float(v.states[column].min()), float(v.states[column].max())]
                               if column.any() else None),
              "gait": {"s": s_gait, "angle_of_attack": alpha, "in_kernel": inside}}
    if spatial:
        record["gait"].update(delta1=float(x[1]), delta2=float(x[2]))
        for name in ("headings", "leans"):  # first, last, how many
            record[name] = [float(grids[name][0]), float(grids[name][-1]), grids[name].size]
    if args.json:
        print(to_json(record))
        return 0
    rng = record["viable_range"]
    def span(name: str) -> str:
        return f"{math.degrees(grids[name][0]):g}-{math.degrees(grids[name][-1]):g} deg"

    offered = f"angle of attack {span('actions')}" + (f" and lean {span('leans')}"
                                                     if spatial else "")
    where = "states" if not spatial else f"(s, heading) states, headings {span('headings')}"
    print(f"{m.name} {gait.branch or '-'}  energy e = {energy:.6f}  (apex state s = g y / e, "
          f"{offered} chosen anew each stride)\n"
          f"  viable: {record['viable_states']} of {v.viable.size} {where} ({v.measure:.1%})"
          + (f", s in [{rng[0]:.3f}, {rng[1]:.3f}]" if rng else "")
          + (" at the gait's heading" if spatial and rng else "")
          + f"; {v.iterations} pass{'' if v.iterations == 1 else 'es'}\n"
          f"  the gait: s = {s_gait:.4f} at alpha = "
          f"{math.degrees(alpha):.1f} deg, {'inside' if inside else 'outside'} the kernel")
    return 0


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


class _Progress:
    """A long command's progress on stderr: a tqdm bar naming the current step while stderr
    is a terminal, nothing while it runs otherwise; then one summary line (``done``), unless
    ``--quiet``."""

    open_bars: list = []  # closed before an error line is printed

    def __init__(self, command: str, quiet: bool = False, total: int | None = None):
        self.command, self.quiet, self.t0 = command, quiet, time.perf_counter()
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            # the steps' own messages carry their counts ([5/9], 20 points, paths 2/50)
            self.bar = tqdm(total=total, file=sys.stderr, leave=False,
                            desc=f"{command}: starting", bar_format="{desc} [{elapsed}]")
            _Progress.open_bars.append(self.bar)

    @classmethod
    def clear(cls) -> None:
        """Clear the bars from the terminal before another line is written (each redraws
        at its next step)."""
        for bar in cls.open_bars:
            bar.clear()

    @classmethod
    def close_all(cls) -> None:
        while cls.open_bars:
            cls.open_bars.pop().close()

    def __call__(self, message: str, done: int | None = None, total: int | None = None) -> None:
        msg = message if done is None or total is None else f"{message} [{done}/{total}]"
        if self.bar is not None:
            self.bar.set_description_str(f"{self.command}: {' '.join(msg.split())[:70]}",
                                         refresh=False)
            self.bar.update(1)
            if self.bar.n == 1:  # the first step is always drawn; later ones as tqdm paces them
                self.bar.refresh()

    def done(self, summary: str) -> None:
        if self.bar is not None:
            self.bar.close()
            _Progress.open_bars.remove(self.bar)
        if not self.quiet:
            print(f"hopperlab {self.command}: {summary} in {time.perf_counter() - self.t0:.1f} s",
                  file=sys.stderr, flush=True)


def _fixed(args, exclude=(), ignore=()) -> dict:
    """The design parameters the command line sets: --k, --g, ... and every --set NAME=VALUE;
    one of ``exclude`` is an error, ``ignore``d ones are left out (a branch's parameter)."""
    fixed = {key: val for key, val in (("k", args.k), ("g", args.g), ("beta1", args.beta1),
                                       ("beta2", args.beta2),
                                       ("kappa_h", getattr(args, "kappa_h", None)),
                                       ("placement_gain", args.placement_gain))
             if val is not None}
    for item in args.set or ():
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise UsageError(f"--set {item!r}: give NAME=VALUE")
        if name.strip() in fixed:
            raise UsageError(f"--set {item}: {name.strip()} is set twice")
        try:
            fixed[name.strip()] = _setting(name.strip(), text)
        except argparse.ArgumentTypeError as e:
            raise UsageError(f"--set {item}: {e}") from None
    clash = sorted(set(fixed) & set(exclude))
    if clash:
        raise UsageError(f"{clash[0]} is varied, so it cannot also be set to one value")
    return {k: v for k, v in fixed.items() if k not in ignore}


def _family(args, exclude=(), ignore=()):
    """The model's family with the command line's fixed values checked and set."""
    from ..hoppers.family import family

    if not args.model.lower().endswith(".toml") and args.model not in PRESETS:
        raise UsageError(f"unknown model {args.model!r}: give {MODEL_HELP}")
    fam = family(args.model)
    fixed = _fixed(args, exclude, ignore)
    for name, value in fixed.items():
        fam.check(name, value)
    if args.stance_gravity:
        fixed["stance_gravity"] = True
    if args.alternate:
        fixed["alternate"] = True
    return family(fam, **fixed)


def _branch(args) -> int:
    from ..analysis.branch import branch_csv
    from ..analysis.follow import follow

    fam = _family(args)
    name = fam.name
    out = None if args.out is None else output_file(args.out, f"branch_{name}_{args.param}.csv")
    progress = _Progress("branch", args.quiet or args.json)
    branch = follow(fam, args.param, args.p_from, args.p_to, branch=args.branch or "lower",
                    start=args.start, period=args.period, askew=args.askew, progress=progress)
    if out is not None:
        from ..io.tables import write_branch

        write_branch(branch, out)
    progress.done(f"{_count(len(branch), 'point')}, "
                  f"{_count(len(branch.special), 'special point')}")  # once written
    if args.json:
        from ..analysis.summary import hopper_summary
        print(to_json(hopper_summary(branch)))
    else:
        if out is None:
            print(branch_csv(branch), end="")
        else:
            print(f"{_count(len(branch), 'point')}, "
                  f"{_count(len(branch.special), 'special point')} -> {out}"
                  + ("" if out.suffix.lower() == ".parquet" else " (and its metadata beside it)"))
            if branch.origin:
                print(f"  {branch.origin}")
            for end in branch.stops:
                print(f"  end: {' '.join(end.split())}")
            for sp in branch.special:
                lam = ("unbounded (a piece ends)" if np.isnan(sp.eigenvalue) else
                       f"{sp.eigenvalue.real:+.6f}{sp.eigenvalue.imag:+.6f}i")
                print(f"  {sp.kind:<5} {sp.block:<13} {args.param} = {sp.p:.10f}  "
                      f"delta2 = {sp.x[-1]:.6f}  lambda = {lam}")
    return 0


def _range(values, option):
    """An option's LO HI, checked: LO < HI."""
    if values is not None and not values[0] < values[1]:
        raise UsageError(f"{option} {values[0]:g} {values[1]:g}: need LO < HI")
    return None if values is None else tuple(values)


def _valid(fam, name, value, option) -> None:
    """``fam.check`` with the option named in its message."""
    try:
        fam.check(name, value)
    except ValueError as e:
        raise UsageError(f"{option} {value:g}: {' '.join(str(e).split())}") from None


def _boundary(args) -> int:
    from ..analysis.boundary import boundary, boundary_csv, word

    fam = _family(args, ignore=(args.along,))  # --k with --along k: where the search centres
    start = {} if getattr(args, args.along, None) is None else {args.along: getattr(args, args.along)}
    name = fam.name
    out = None if args.out is None else output_file(
        args.out, f"boundary_{name}_{word(args.kind)}_{args.along}_{args.across}.csv")
    progress = _Progress("boundary", args.quiet or args.json)
    bd = boundary(fam, args.kind, args.along, args.across, (args.p_from, args.p_to),
                  branch=args.branch or "lower", piece=args.piece,
                  search=_range(args.search, "--search"), fixed=start, at=args.at or (),
                  within=_range(args.within, "--within"), max_points=args.max_points,
                  progress=progress)
    text = boundary_csv(bd)
    if out is not None:
        from ..analysis.boundary import write_boundary_csv

        write_boundary_csv(bd, out)
    progress.done(f"{_count(len(bd), 'point')}, {_count(len(bd.special), 'special point')}")
    if args.json:
        print(to_json({
            "model": bd.model.name, "kind": bd.kind, "block": bd.block, "piece": list(bd.piece),
            "along": bd.along, "across": bd.across, "points": len(bd),
            "ends": [dict(zip((bd.along, bd.across), map(float, bd.p[i]))) for i in (0, -1)],
            "stops": list(bd.stops), "max_test": float(np.max(np.abs(bd.test))),
            "max_residual": float(np.max(bd.residual)),
            "special": [{"kind": c.kind, bd.along: c.p[0], bd.across: c.p[1], "note": c.note}
                        for c in bd.special],
            "out": None if out is None else str(out)}))
    elif out is None:
        print(text, end="")
    else:
        print(f"{len(bd)} points of the {bd.kind} ({bd.block}) curve of {name}, piece "
              f"{bd.piece[0]}:{bd.piece[1]} -> {out} (and its metadata beside it)")
        for i, end in zip((0, -1), bd.stops if len(bd.stops) == 2 else ("", bd.stops[0])):
            print(f"  end: {bd.along} = {bd.p[i, 0]:.10f}, {bd.across} = {bd.p[i, 1]:.10f}"
                  + ("" if end in ("", "range") else f" ({' '.join(end.split())})"))
        for c in bd.special:
            print(f"  {c.kind:<14} {bd.along} = {c.p[0]:.10f}, {bd.across} = {c.p[1]:.10f}"
                  + (f"  ({c.note})" if c.note and c.kind not in ("edge", "stop") else ""))
    return 0


def _perturbation(items, gait) -> np.ndarray:
    """--perturb name=value (v, delta1, delta2) as a change of the touchdown state."""
    d = _perturb_values(items)
    if not gait.v + d["v"] > 0.0:
        raise UsageError(f"--perturb v={d['v']:g}: the gait's touchdown speed {gait.v:g} "
                         f"perturbed by {d['v']:g} is {gait.v + d['v']:g}: it must stay above 0")
    if gait.x.size == 2 and d["v"] == 0.0:
        return np.array([d["delta1"], d["delta2"]])
    return np.array([d["v"], d["delta1"], d["delta2"]])


def _perturb_values(items) -> dict:
    names = ("v", "delta1", "delta2")
    d = dict.fromkeys(names, 0.0)
    seen = set()
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or key not in names:
            raise UsageError(f"--perturb {item!r}: use NAME=VALUE with NAME one of {', '.join(names)}")
        if key in seen:
            raise UsageError(f"--perturb {item!r}: {key} is perturbed twice; give each of "
                             f"{', '.join(names)} at most once")
        seen.add(key)
        try:
            d[key] = _finite_float(value)
        except argparse.ArgumentTypeError as e:
            raise UsageError(f"--perturb {item!r}: {e}") from None
        limit = PERTURB_LIMITS[key]
        if not abs(d[key]) <= limit:
            raise UsageError(f"--perturb {item!r}: |{key}| must be at most {limit:g}")
    return d


def _plots(where: Path, gait, resp, basin, progress) -> None:
    """The pictures and basin data of ``simulate --plot``, published as one set."""
    from ..plots import pictures as pic
    from ..util.atomic import Staging

    sim, d = resp.simulation, resp.distance
    b = basin(gait, np.linspace(-0.3, 0.3, 25), np.linspace(-0.15, 0.15, 25), max_strides=80,
              tolerance=1e-4, progress=progress)
    progress("pictures")
    with Staging(where) as st:
        if len(sim.feet):
            pic.trajectory(sim, st / "trajectory.png")
            pic.forces(sim, st / "forces.png")
        pic.eigenvalues([(f"{gait.model.name} {gait.branch or ''}", gait)], st / "eigenvalues.png")
        if len(d) > 1:
            pic.response(resp, st / "response.png")
        pic.basin(b, st / "basin.png")
        rows = io.StringIO()
        w = csv.writer(rows, lineterminator="\n")
        w.writerow(["delta1", "delta2", "strides", "reason"])
        w.writerows([repr(float(a)), repr(float(c)), int(n), r] for a, c, n, r in zip(
            np.broadcast_to(b.d1, b.strides.shape).ravel(),
            np.broadcast_to(b.d2[:, None], b.strides.shape).ravel(),
            b.strides.ravel(), b.reasons.ravel()))
        write_atomic(st / "basin.csv", rows.getvalue())
        write_atomic(st / "manifest.json", to_json({
            "model": gait.model.name, "k": gait.model.k, "branch": gait.branch,
            "gait": gait.x.tolist(), "strides": len(d) - 1, "files": st.files()},
            indent=2) + "\n")
        st.publish(manifest="manifest.json")


def _simulate(args) -> int:
    from ..analysis.perturb import basin, perturbation_response

    animation = None if args.animate is None else output_file(args.animate, "animation.gif")
    gait = _one_gait(args)
    resp = perturbation_response(gait, _perturbation(args.perturb, gait), args.strides)
    sim, d = resp.simulation, resp.distance
    contraction = None if np.isnan(resp.contraction) else resp.contraction
    if args.plot or animation is not None:
        from ..plots import pictures as pic

        progress = _Progress("simulate", args.quiet or args.json)
        if args.plot:
            _plots(Path(args.plot), gait, resp, basin, progress)
        written = [f"pictures and basin written to {args.plot}"] if args.plot else []
        if animation is not None and len(sim.feet):
            progress("animation")
            pic.animate(sim, animation)
            written.append(f"animation written to {animation}")
        elif animation is not None:
            written.append(f"no animation ({animation} not written): the first stride fails "
                           f"({sim.failure[2] if sim.failure else 'no stance'})")
        progress.done(", ".join(written))
    full = sim.touchdowns if sim.touchdowns.shape[1] == 3 else \
        np.column_stack([np.ones(len(sim.touchdowns)), sim.touchdowns])
    failure = None if sim.failure is None else {"reason": sim.failure[0], "stride": sim.failure[1],
                                                "message": sim.failure[2]}
    if args.json:
        print(to_json({
            "model": gait.model.name, "k": gait.model.k, "branch": gait.branch,
            "placement_gain": gait.model.placement_gain,
            "touchdowns": [{"v": float(v), "delta1": float(a), "delta2": float(b)} for v, a, b in full],
            "failure": failure, "spectral_radius": gait.spectral_radius,
            "contraction": contraction, "measures": stride_record(gait.measures())}))
    else:
        print(gait_text(gait))
        print(f"\n{'stride':>6} {'v':>14} {'delta1':>14} {'delta2':>14} {'|x - x*|':>10}")
        for n, ((v, a, b), dn) in enumerate(zip(full, d)):
            print(f"{n:>6} {v:14.10g} {a:+14.10g} {b:14.10g} {dn:10.3e}")
        if failure:
            print(f"failed at stride {failure['stride']}: {failure['message']}")
        if contraction is not None:
            print(f"measured contraction per stride {contraction:.6f} "
                  f"(spectral radius {gait.spectral_radius:.6f})")
        elif len(d) < 2:
            print("measured contraction per stride: not measurable (no stride completed)")
        else:
            print("measured contraction per stride: not measurable (the distance to the gait "
                  f"is at round-off; spectral radius {gait.spectral_radius:.6f})")
    return 0


def _axis(text: str):
    """NAME=START:STOP:N (N values, both ends included) or NAME=V1,V2,... or NAME=V."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not name or not spec.strip():
        raise UsageError(f"--axis {text!r}: give NAME=START:STOP:N or NAME=V1,V2,...")
    try:
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise UsageError(f"--axis {text}: START:STOP:N has three parts")
            a, b = _value(name, parts[0]), _value(name, parts[1])
            try:
                n = int(parts[2])
            except ValueError:
                raise UsageError(f"--axis {text}: N = {parts[2]!r} must be a whole number") from None
            if n < 1:
                raise UsageError(f"--axis {text}: N = {n} must be at least 1")
            if n > 1_000_000:
                raise UsageError(f"--axis {text}: N = {n} is more than 1000000 values")
            if n == 1 and a != b:
                raise UsageError(f"--axis {text}: one value cannot include both ends; give "
                                 f"{name}={parts[0]}")
            if n > 1 and a == b:
                raise UsageError(f"--axis {text}: START and STOP are equal: the values would repeat")
            values = list(np.linspace(a, b, n))
        else:
            values = [_value(name, v) for v in spec.split(",")]
    except argparse.ArgumentTypeError as e:
        raise UsageError(f"--axis {text}: {e}") from None
    return name, values


def _atlas_grid(args):
    from ..atlases.grid import make_grid

    axes = {}
    for item in args.axis:
        name, values = _axis(item)
        if name in axes:
            raise UsageError(f"--axis {name} is given twice")
        axes[name] = values
    fam = _family(args, exclude=tuple(axes))
    branches = tuple(b.strip() for b in args.branch.split(","))
    robust = None
    if args.step or args.rough:
        from ..atlases.robust import Robustness

        robust = Robustness(steps=args.step, sigmas=tuple(args.rough or ()), runs=args.runs,
                            seed=args.seed, distribution=args.distribution,
                            max_strides=args.max_strides)
    return make_grid(fam, axes, branches, boundaries=args.boundaries, robust=robust)


def _atlas(args) -> int:
    from ..atlases.run import atlas
    from ..atlases.store import counts
    from ..util.extras import installed

    grid = _atlas_grid(args)
    out = Path(args.out)
    t0 = time.perf_counter()
    ds = atlas(grid.family, dict(grid.axes), grid.branches, out=out, workers=args.workers or 0,
               scheduler=args.scheduler, rows_per_block=args.rows_per_block,
               boundaries=grid.boundaries, progress=not (args.json or args.quiet),
               verify=args.verify, worker_wait=args.worker_wait, robust=grid.robust)
    seconds = time.perf_counter() - t0
    status, stable = ds.status.values, ds.stable.values
    per = {}
    for i, b in enumerate(grid.branches):
        c: dict = counts(status[..., i], stable[..., i])
        c["stable_fraction"] = c["stable"] / max(1, status[..., i].size)
        per[b] = c
    total = counts(status, stable)
    n = grid.size * len(grid.branches)
    summary = {"model": grid.family.name, "axes": {k: list(v) for k, v in grid.axes},
               "branches": per, **total, "stable_fraction": total["stable"] / max(1, n),
               "points": grid.size, "gait_analyses": n, "seconds": round(seconds, 3),
               "points_computed": ds.attrs["points_computed"],
               "points_per_second": round(ds.attrs["points_computed"] / seconds, 1),
               "boundary_points": int(np.sum(ds.boundary_kind.values >= 0)),
               "blocks_total": ds.attrs["blocks_total"],
               "blocks_computed": ds.attrs["blocks_computed"],
               "blocks_damaged": ds.attrs["blocks_damaged"],
               "store": str(out / "atlas.zarr")}
    if grid.robust is not None:
        summary["robustness"] = _robust_summary(ds, grid)
    design = {k: v for k, v in grid.family.defaults.items()}
    drawn = installed("plot")  # the picture needs matplotlib; the atlas does not
    if drawn:
        from ..plots.atlas_figure import atlas_figure

        atlas_figure(ds, out, design)
    else:
        summary["picture"] = "not drawn: pip install 'hopperlab[plot]'"
    write_atomic(out / "summary.json", to_json(summary, indent=1) + "\n")
    if args.json:
        print(to_json(summary))
    else:
        for b, c in per.items():
            print(f"{b:>6}: {c['stable']} stable, {c['unstable']} unstable, {c['no_gait']} no "
                  f"gait, {c['failed']} failed (stable fraction {c['stable_fraction']:.3f})")
        for line in _robust_lines(summary.get("robustness", {})):
            print(line)
        nb = len(grid.branches)
        print(f"{grid.size} points x {nb} branch{'' if nb == 1 else 'es'} "
              f"({summary['points_computed']}"
              f" computed now"
              + (f", {summary['blocks_damaged']} damaged block(s) of the store recomputed"
                 if summary["blocks_damaged"] else "")
              + f") in {seconds:.1f} s ({summary['points_per_second']:.0f} points/s) "
              f"-> {out}/ (atlas.zarr, "
              + ("atlas.png, atlas.svg, " if drawn else "")
              + "summary.json)"
              + ("" if drawn else "; the picture needs matplotlib: pip install 'hopperlab[plot]'"))
    return 0


def _robust_summary(ds, grid) -> dict:
    """Per branch: the cells with robustness values, the range of each step, and per σ the
    range of the strides to a fall and the Monte Carlo strides run."""
    out: dict = {}
    for i, b in enumerate(grid.branches):
        done = ds.robust_status.values[..., i] == 0
        rec: dict = {"cells": int(done.sum())}
        for name in ("step_up", "step_down"):
            if name in ds:
                v = ds[name].values[..., i][done]
                rec[name] = [float(v.min()), float(v.max())] if v.size else None
        if "strides_to_fall" in ds:
            per = {}
            for k, sigma in enumerate(grid.robust.sigmas):
                m = ds.strides_to_fall.values[..., i, k][done]
                cens = ds.strides_censored.values[..., i, k][done]
                # every run completes its strides, then one more fails unless censored
                run = float(np.sum(m) * grid.robust.runs + np.sum(grid.robust.runs - cens))
                per[f"{sigma:g}"] = {"strides_to_fall": ([float(m.min()), float(m.max())]
                                                         if m.size else None),
                                     "censored_runs": int(cens.sum()), "strides_run": run}
            rec["rough"] = per
        out[b] = rec
    return out


def _robust_lines(summary: dict) -> list[str]:
    def span(lo: float, hi: float, unit: str = "") -> str:
        return f"{lo:.4g}{unit}" if lo == hi else f"{lo:.4g} to {hi:.4g}{unit}"

    lines = []
    for b, rec in summary.items():
        parts = [_count(rec["cells"], "cell")]
        for name in ("step_up", "step_down"):
            if rec.get(name):
                parts.append(f"{name} {span(rec[name][0], rec[name][1], ' L0')}")
        for sigma, r in rec.get("rough", {}).items():
            if r["strides_to_fall"]:
                low = (f" (at least: {r['censored_runs']} runs did not fall within "
                       "--max-strides)" if r["censored_runs"] else "")
                lo, hi = r["strides_to_fall"]
                parts.append(f"sigma {sigma}: {span(lo, hi)} strides to a "
                             f"fall{low}")
        lines.append(f"{b:>6}: robustness at the stable gaits: " + ", ".join(parts))
    return lines


def _explore_at(items) -> dict:
    at = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise UsageError(f"--at {item!r}: give NAME=VALUE (an axis after the atlas's first two)")
        if name.strip() in at:
            raise UsageError(f"--at {item!r}: {name.strip()} is given twice; give each axis "
                             "at most once")
        try:
            at[name.strip()] = _value(name.strip(), value)
        except argparse.ArgumentTypeError as e:
            raise UsageError(f"--at {item}: {e}") from None
    return at


def _explore(args) -> int:
    from ..plots.explore import explore

    if args.serve:
        from ..plots.serve import serve

        def ready(url):
            print(url, flush=True)
            if not args.quiet:
                print(f"hopperlab explore: serving {args.dir} at {url} (Ctrl-C stops)",
                      file=sys.stderr, flush=True)

        try:
            serve(args.dir, at=_explore_at(args.at), port=args.port or 0, ready=ready)
        except OSError as e:
            raise UsageError(f"--port {args.port}: cannot listen on 127.0.0.1:{args.port} "
                             f"({e.strerror or e}); give a free port, or 0 for any") from None
        if not args.quiet:
            print("hopperlab explore: stopped", file=sys.stderr, flush=True)
        return 0
    progress = _Progress("explore", args.quiet)
    page = explore(args.dir, args.out, at=_explore_at(args.at), paths=args.paths,
                   progress=progress)
    progress.done(f"{page} written")
    print(page)
    return 0


def _export(args) -> int:
    from ..atlases.export import SUFFIX, export
    from ..atlases.run import open_atlas

    where = Path(args.dir)
    if not (where / "atlas.zarr").is_dir():
        raise UsageError(f"{where}: no atlas here ({where / 'atlas.zarr'} is missing); make one "
                         f"with hopperlab atlas MODEL --axis ... --out {where}")
    out = Path(args.out) if args.out else where / f"atlas{SUFFIX[args.to]}"
    if out.suffix.lower() != SUFFIX[args.to]:
        raise UsageError(f"--out {str(out)!r}: a {args.to} file ends in {SUFFIX[args.to]}")
    files = export(open_atlas(where), args.to, out)
    if args.json:
        print(to_json({"format": args.to, "files": [str(f) for f in files]}))
    else:
        print("\n".join(str(f) for f in files))
    return 0


def _bounds(items) -> dict:
    """--free NAME=LOW:HIGH, each bound a number (model units) or a quantity ("62deg")."""
    out = {}
    for item in items:
        name, sep, box = item.partition("=")
        low, sep2, high = box.partition(":")
        if not (sep and sep2 and name.strip() and low.strip() and high.strip()) or (
                "=" in box or ":" in high):
            raise UsageError(f"--free {item!r}: give NAME=LOW:HIGH, e.g. k=5:14 or "
                             "beta2=62deg:82deg")
        if name.strip() in out:
            raise UsageError(f"--free {item}: {name.strip()} is free twice")

        def value(text):
            try:
                x = float(text)
            except ValueError:
                return text.strip()  # a quantity, read with its unit
            if not math.isfinite(x):
                raise UsageError(f"--free {item}: {text!r} is not a finite number")
            return x

        out[name.strip()] = (value(low), value(high))
    return out


def _limit(text, option):
    """A limit: a number (model units) or a quantity ("300 N")."""
    if text is None:
        return None
    try:
        x = float(text)
    except ValueError:
        return text
    if not math.isfinite(x):
        raise UsageError(f"{option} {text!r} is not a finite number")
    return x


def _design(args) -> int:
    from ..analysis.design import design, landscape
    from ..model.toml import model_toml

    free = _bounds(args.free)
    duty = None
    if args.duty_factor is not None:
        lo, sep, hi = args.duty_factor.partition(":")
        try:
            duty = (float(lo), float(hi))
        except ValueError:
            raise UsageError(f"--duty-factor {args.duty_factor!r}: give LOW:HIGH, e.g. 0.3:0.6") from None
    progress = _Progress("design", args.quiet or args.json)
    result = design(_hopper(args.model), free, objective=args.objective, branch=args.branch,
                    margin=args.margin, max_peak_force=_limit(args.max_peak_force,
                                                              "--max-peak-force"),
                    duty_factor=duty, min_speed=_limit(args.min_speed, "--min-speed"),
                    starts=args.starts, progress=progress)
    written = []
    if args.out:
        from ..util.atomic import Staging

        with Staging(Path(args.out)) as st:
            write_atomic(st / "design.toml", model_toml(result.model))
            rows = io.StringIO()
            names = list(result.values)
            w = csv.writer(rows, lineterminator="\n")
            keys = ["start", "iteration", *names, "spectral_radius", "objective", "violation"]
            w.writerow(keys)
            w.writerows([repr(r[k]) if isinstance(r[k], float) else r[k] for k in keys]
                        for r in result.path)
            write_atomic(st / "path.csv", rows.getvalue())
            from ..util.extras import installed

            if len(names) >= 2 and installed("plot"):
                from ..plots.design_figure import design_figure

                progress("the landscape around the optimum")
                design_figure(result, landscape(result, hopper=_hopper(args.model)),
                              st / "objective.png")
            write_atomic(st / "design.json", to_json(result.to_dict(), indent=2) + "\n")
            write_atomic(st / "manifest.json", to_json(
                {"model": result.model.name, "files": st.files()}, indent=2) + "\n")
            st.publish(manifest="manifest.json")
        written = [args.out]
    progress.done(f"{result.evaluations} gaits" + (f", written to {written[0]}," if written else ""))
    if args.json:
        print(to_json(result.to_dict()))
    else:
        print(design_text(result))
    return 0


def _hopper(spec: str):
    if not spec.lower().endswith(".toml") and spec not in PRESETS:
        raise UsageError(f"unknown model {spec!r}: give {MODEL_HELP}")
    return spec


def design_text(result) -> str:
    """The design as text: the optimum, its stability, what binds it and how it was found."""
    units = result.units

    def show(name, value):
        u = units[name]
        deg = f" ({math.degrees(value):.4f} deg)" if u == "rad" else ""
        return f"{name} = {value:.6g} {u}{deg}" if u != "1" else f"{name} = {value:.6g}"

    g = result.gait
    lines = [f"{result.model.name}: {result.objective.replace('_', ' ')} on the "
             f"{result.branch} branch",
             "  optimum       " + "   ".join(show(k, v) for k, v in result.values.items()),
             f"  spectral radius {result.spectral_radius:.6f}  margin {result.margin:+.6f}  "
             f"{'STABLE' if g.stable else 'unstable'}",
             "  eigenvalues   " + "  ".join(_fmt_z(z) for z in g.eigenvalues)]
    if result.objective == "speed":
        m = g.measures()
        lines.append(f"  forward speed {result.value:.6g} {m.unit('forward_speed', m.units)}")
    lines.append("  moved         " + "   ".join(
        f"{k} {v:+.6g}" for k, v in result.moved.items()) + "  (from the best grid cell)")
    lines.append("  active        " + ("; ".join(result.active) or "none (an interior optimum)"))
    lines.append("  d rho / d p   " + "   ".join(
        f"{k}: {v:+.4g} per {units[k] if units[k] != '1' else 'unit'}" if math.isfinite(v)
        else f"{k}: undefined (rho has a kink here: a tie)"
        for k, v in result.sensitivity.items()))
    lines.append(f"  search        {result.evaluations} gaits, {result.seconds:.1f} s: "
                 f"{result.message}")
    return "\n".join(lines)


def _fmt_z(z) -> str:
    z = complex(z)
    return f"{z.real:+.6f}" if abs(z.imag) < 1e-12 else f"{z.real:+.6f}{z.imag:+.6f}i"


def _paper(args) -> int:
    from .paper import run_paper

    if not args.out:
        raise UsageError("--out is empty: give a directory")
    out = Path(args.out)
    progress = _Progress("paper", args.quiet, total=9)
    summary = run_paper(out, progress=progress, atlas_points=args.atlas_points,
                        workers=args.workers)
    progress.done(f"figures, data and summary written to {out}/")
    print(summary["table"])
    print()
    for c in summary["conclusions"]:
        print(f"{c['status']:>18}: {c['claim']}")
    print(f"\nwrote {out}/ (fig3 to fig6 as PNG, SVG and PDF, branch and boundary CSVs, summary.md, summary.json) "
          f"in {summary['seconds']:.1f} s")
    return 0


def _version() -> str:
    from .. import __version__

    return __version__


def make_parser() -> argparse.ArgumentParser:
    from ..atlases.export import FORMATS

    p = _Parser(prog="hopperlab", description="Gaits and stability of 3D point-mass hoppers.")
    p.add_argument("--version", action="version", version=f"hopperlab {_version()}")
    # -v and -q before the command too (their own names: a command's defaults would hide them)
    p.add_argument("-q", "--quiet", dest="quiet_all", action="store_true",
                   help="errors and warnings only on stderr (as each command's -q)")
    p.add_argument("-v", "--verbose", dest="verbose_all", action="count", default=0,
                   help="the library's debug messages too (as each command's -v)")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    # what every command writes on stderr besides its result (main: the hopperlab logger)
    voice = _Parser(add_help=False)
    voice.add_argument("-q", "--quiet", action="store_true",
                       help="errors and warnings only on stderr: no progress bar, no summary "
                       "line, no notes")
    voice.add_argument("-v", "--verbose", action="count", default=0,
                       help="more on stderr: the library's debug messages (where kernels are "
                       "cached, each atlas block, each part of the paper)")

    def command(name, **kw):
        return sub.add_parser(name, parents=[voice], **kw)
    def model_options(q, k_required):
        q.add_argument("model", metavar="MODEL", help=MODEL_HELP)
        q.add_argument("--k", type=_finite_float, required=k_required, help="leg stiffness k (> 0)")
        q.add_argument("--branch", choices=BRANCHES + ("all",),
                       help="lower / upper: the smallest / largest delta2 of the sagittal gaits "
                       "(default lower); all: every gait found, askew ones too")
        q.add_argument("--delta2", type=_angle,
                       help="Newton from the sagittal touchdown state with this delta2 (rad, or "
                       "with a unit: 10deg)")
        q.add_argument("--g", type=_finite_float, help="gravity g (>= 0, default 0.4)")
        q.add_argument("--beta1", type=_angle,
                       help="lateral touchdown angle beta1 in rad or with a unit (default 0)")
        q.add_argument("--beta2", type=_angle,
                       help="touchdown angle beta2 in rad or with a unit: 72deg (default 2pi/5)")
        q.add_argument("--kappa-h", type=_finite_float, help="lateral hip stiffness kappa_h")
        q.add_argument("--set", action="append", metavar="NAME=VALUE",
                       help="any other design parameter, e.g. D=0.3 (repeatable)")
        q.add_argument("--stance-gravity", action="store_true", help="gravity during stance too")
        q.add_argument("--alternate", action="store_true", help=ALTERNATE)
        q.add_argument("--placement-gain", type=_finite_float,
                       help="lateral foot placement: beta1 = -G * v_x at touchdown (default 0)")
        q.add_argument("--json", action="store_true", help="one JSON object on stdout")

    def design_options(q, when):
        """The design parameters a command sets to one value each (branch, boundary, atlas)."""
        for flag, what in (("--k", "leg stiffness"), ("--g", "gravity"),
                           ("--beta2", "touchdown angle (rad, or with a unit: 72deg)"),
                           ("--beta1", "lateral touchdown angle (rad, or with a unit)"),
                           ("--kappa-h", "hip stiffness"),
                           ("--placement-gain", "lateral foot placement gain")):
            q.add_argument(flag, type=_angle if flag in ("--beta1", "--beta2") else _finite_float,
                           help=what + when)
        q.add_argument("--stance-gravity", action="store_true", help="gravity during stance too")
        q.add_argument("--alternate", action="store_true", help=ALTERNATE)
        q.add_argument("--set", action="append", metavar="NAME=VALUE",
                       help="any other design parameter, e.g. D=0.3 (repeatable)")

    g = command("gait", help="a periodic gait and its eigenvalues")
    model_options(g, k_required=False)
    g.set_defaults(run=_gait)
    rb = command("robustness", help="how far a stable gait can be pushed: the largest step "
                 "up and down it recovers from")
    model_options(rb, k_required=False)
    def rough_options(q, step: str, rough: str, runs: int):
        """--step and the rough-ground options, as robustness and atlas take them."""
        q.add_argument("--step", action="store_true", help=step)
        q.add_argument("--rough", type=_finite_float, metavar="SIGMA", action="append",
                       help=rough)
        q.add_argument("--distribution", choices=("normal", "uniform"), default="normal",
                       help="of the ground heights (uniform: on +-SIGMA*sqrt(3)); default normal")
        q.add_argument("--runs", type=int, default=runs,
                       help=f"Monte Carlo runs for --rough (2 to 1000000, default {runs})")
        q.add_argument("--seed", type=int, default=0,
                       help="the Monte Carlo runs' seed (default 0)")
        q.add_argument("--max-strides", type=int, default=10_000,
                       help="the most strides of a Monte Carlo run (1 to 10000000, default "
                       "10000; runs still going are reported as not fallen)")

    rough_options(rb, "the largest single step up and down after which it runs steadily "
                  "again (every later touchdown on the new level)",
                  "strides to a fall on ground whose every touchdown lies a random height "
                  "above the reference, with this standard deviation (L0): the mean "
                  "first-passage time from the mesh, checked by Monte Carlo (repeatable: one "
                  "result per SIGMA, and with --plot their picture)", 2000)
    rb.add_argument("--strides", type=int, default=200,
                    help="strides simulated after the step (2 to 100000, default 200)")
    rb.add_argument("--tolerance", type=_finite_float, default=1e-6,
                    help="the last stride's largest change that counts as steady (default 1e-6)")
    rb.add_argument("--max-down", type=_finite_float, default=1.0, metavar="L0",
                    help="the deepest step down tried, in leg lengths (default 1)")
    rb.add_argument("--viability", action="store_true",
                    help="the viability kernel over the apex state and the angle of attack "
                    "chosen anew each stride (a passive hopper with --stance-gravity; with "
                    "several legs over the apex height and heading, the lean chosen too)")
    rb.add_argument("--along", metavar="NAME=FROM:TO",
                    help="with --step: follow the branch in this parameter (k=6:14) and give "
                    "the largest steps at its rows")
    rb.add_argument("--every", type=int, default=1,
                    help="with --along: every this many rows of the branch (default 1)")
    rb.add_argument("--plot", metavar="FILE.png",
                    help="with --along: the picture of the largest steps along the branch; "
                    "with --viability: the kernel's; with --rough: strides to a fall against "
                    "SIGMA")
    rb.set_defaults(run=_robustness)
    sm = command("simulate", help="simulate strides from a perturbed gait, with pictures")
    model_options(sm, k_required=False)
    sm.add_argument("--perturb", action="append", metavar="NAME=VALUE",
                    help="change the touchdown state: v=, delta1=, delta2= (repeatable)")
    sm.add_argument("--strides", type=int, default=20, help="strides to simulate (default 20)")
    sm.add_argument("--plot", metavar="DIR", help="write trajectory, forces, eigenvalue and "
                    "response pictures here")
    sm.add_argument("--animate", metavar="FILE.gif", help="write an animation")
    sm.set_defaults(run=_simulate)
    b = command("branch", help="a branch of gaits by continuation in one parameter")
    b.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    b.add_argument("--param", required=True,
                   help="the parameter to vary: k, g, beta1, beta2, kappa_h, placement_gain, a "
                   "preset's shape parameter (D, share1, foot_radius, azimuth1, ...) or a model "
                   "file's declared parameter")
    b.add_argument("--from", dest="p_from", type=_finite_float, required=True)
    b.add_argument("--to", dest="p_to", type=_finite_float, required=True)
    b.add_argument("--start", type=_finite_float, help="where to start (default --from)")
    b.add_argument("--branch", choices=BRANCHES,
                   help="the gait to start from (default lower)")
    design_options(b, " when not the parameter")
    b.add_argument("--period", type=int, choices=(1, 2), default=1,
                   help="2: the period-2 gaits created at the branch's flip nearest --start "
                   "(weaving ones at an out-of-plane flip)")
    b.add_argument("--askew", action="store_true",
                   help="the askew gaits (delta1 != 0) created at the branch's out-of-plane +1 "
                   "nearest --start (a mirror-symmetric hopper's symmetry breaking)")
    b.add_argument("--out", help="write the branch here: FILE.csv, or FILE.parquet (needs "
                   "pyarrow)")
    b.add_argument("--json", action="store_true", help="one JSON summary object on stdout")
    b.set_defaults(run=_branch)
    bd = command("boundary", help="a curve of folds, flips, +1 or torus points in two "
                        "parameters")
    bd.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    bd.add_argument("--kind", required=True, choices=("fold", "flip", "+1", "plus1", "torus"),
                    help="fold, flip (any -1), +1 or plus1 (out-of-plane +1: symmetry breaking) or "
                    "torus (a complex pair on the unit circle)")
    bd.add_argument("--along", required=True, metavar="P1",
                    help="the parameter the first point is located along (k, beta2, D, ...)")
    bd.add_argument("--across", required=True, metavar="P2",
                    help="the parameter the curve is followed across")
    bd.add_argument("--from", dest="p_from", type=_finite_float, required=True,
                    help="P2's lower bound A")
    bd.add_argument("--to", dest="p_to", type=_finite_float, required=True,
                    help="P2's upper bound B")
    bd.add_argument("--branch", choices=BRANCHES, help="the gait's branch (default lower)")
    bd.add_argument("--piece", type=int, help="the smooth piece's index on the branch "
                    "(Branch.keys; default: the special point's own)")
    bd.add_argument("--search", nargs=2, type=_finite_float, metavar=("LO", "HI"),
                    help="where along P1 to look for the first point (default P1/4 to 4 P1)")
    bd.add_argument("--within", nargs=2, type=_finite_float, metavar=("LO", "HI"),
                    help="also stop the curve where P1 leaves [LO, HI] (its end located there)")
    bd.add_argument("--max-points", type=int, default=300,
                    help="points of the curve at most, both ways together (default 300)")
    bd.add_argument("--at", action="append", type=_finite_float, metavar="VALUE",
                    help="add a point located exactly at P2 = VALUE (repeatable)")
    design_options(bd, " (when it is P1: where the search centres)")
    bd.add_argument("--out", help="write the curve as CSV here")
    bd.add_argument("--json", action="store_true", help="one JSON summary object on stdout")
    bd.set_defaults(run=_boundary)
    a = command("atlas", help="stability over a grid of design parameters (Dask, Zarr)")
    a.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    a.add_argument("--axis", action="append", required=True, metavar="NAME=START:STOP:N",
                   help="an axis: N evenly spaced values, both ends included, or NAME=V1,V2,... "
                   "(repeatable; rows run along the first; angles in rad)")
    a.add_argument("--branch", default="lower,upper",
                   help="lower, upper or lower,upper (default both)")
    design_options(a, " when not an axis")
    a.add_argument("--out", required=True, metavar="DIR",
                   help="writes DIR/atlas.zarr, atlas.png, atlas.svg, summary.json; a rerun "
                   "resumes")
    a.add_argument("--workers", type=int, help="worker processes of a local Dask cluster "
                   "(default: one per core; 0: in this process)")
    a.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://host:8786")
    a.add_argument("--worker-wait", type=float, default=60.0, metavar="SECONDS",
                   help="how long the atlas waits while its Dask cluster has no worker before "
                        "it stops (the store keeps what is done; run again to resume); inf "
                        "waits for ever (default 60)")
    a.add_argument("--verify", action="store_true",
                   help="on a resumed store, read every value of the blocks marked done "
                        "against the checksum written with it (default: presence and sizes)")
    a.add_argument("--rows-per-block", type=int, help="rows per task and chunk (default: "
                   "about 2000 points per block)")
    a.add_argument("--boundaries", choices=("all", "stability", "none"), default="all",
                   help="exact boundary points per row: every fold, crossing and piece end "
                   "(all, default), only where stability or existence changes, or none")
    rough_options(a, "at each stable gait, the largest step up and down it recovers from "
                  "(variables step_up, step_down)",
                  "at each stable gait, Monte Carlo strides to a fall on ground of this "
                  "roughness (L0; repeatable: variables strides_to_fall ... over sigma)", 200)
    a.add_argument("--json", action="store_true", help="one JSON summary on stdout, no progress")
    a.set_defaults(run=_atlas)
    ex = command("explore", help="an atlas in the browser, served (--serve) or as one "
                        "self-contained HTML page: maps to hover, a slider per later axis, "
                        "each cell's eigenvalues and path to click")
    ex.add_argument("dir", metavar="DIR", help="an atlas directory (hopperlab atlas --out DIR)")
    ex.add_argument("--out", metavar="FILE.html", help="where to write the page (default "
                    "DIR/explore.html)")
    ex.add_argument("--serve", action="store_true", help="serve the page on 127.0.0.1 (its "
                    "address on stdout) until Ctrl-C: slices sent as the sliders move, every "
                    "clicked cell's path simulated then")
    ex.add_argument("--port", type=int, help="the port to serve on (default: any free one)")
    ex.add_argument("--at", action="append", metavar="NAME=VALUE",
                    help="the slice the page opens at: the value of an axis after the first "
                    "two, angles in rad or with a unit (72deg); default its first; repeatable")
    ex.add_argument("--paths", type=int, default=5, help="a page file's gait paths, simulated "
                    "now: N x N cells per branch, evenly spread (default 5; 0 to 20)")
    ex.set_defaults(run=_explore)
    xp = command("export", help="an atlas in a format other tools read: netCDF-4 (CF), "
                        "Parquet, CSV or MATLAB")
    xp.add_argument("dir", metavar="DIR", help="an atlas directory (hopperlab atlas --out DIR)")
    xp.add_argument("--to", required=True, choices=FORMATS,
                    help="netcdf: CF-1.10 netCDF-4 (complex values as _re/_im, flags as "
                    "integers); parquet, csv: one row per point and branch, with NAME.meta.json "
                    "beside; mat: MATLAB (scipy.io.savemat)")
    xp.add_argument("--out", metavar="FILE", help="where to write (default DIR/atlas.nc, "
                    ".parquet, .csv or .mat)")
    xp.add_argument("--json", action="store_true", help="one JSON object on stdout")
    xp.set_defaults(run=_export)

    ds = command("design", help="the most stable design in a box of design parameters "
                        "(or the fastest at a margin)")
    ds.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    ds.add_argument("--free", action="append", required=True, metavar="NAME=LOW:HIGH",
                    help="a free parameter and its box: k=5:14, beta2=62deg:82deg, or a "
                    "physical one of a physical model: stiffness=6kN/m:14kN/m (repeatable)")
    ds.add_argument("--objective", choices=("spectral_radius", "speed"),
                    default="spectral_radius", help="minimise the spectral radius (default), "
                    "or maximise the forward speed with rho <= 1 - margin")
    ds.add_argument("--branch", choices=("lower", "upper"),
                    help="the gait's branch (default: the one whose best grid cell is best)")
    ds.add_argument("--margin", type=_finite_float, default=0.0,
                    help="require rho <= 1 - MARGIN (0 <= MARGIN < 1)")
    ds.add_argument("--max-peak-force", metavar="F",
                    help="the largest leg force allowed: '300 N' (or model units)")
    ds.add_argument("--duty-factor", metavar="LOW:HIGH", help="the duty factor's range")
    ds.add_argument("--min-speed", metavar="V", help="the least forward speed: '1 m/s'")
    ds.add_argument("--starts", type=int, default=3,
                    help="local searches from the best grid cells (default 3)")
    ds.add_argument("--out", metavar="DIR", help="write design.toml (the optimum as a model "
                    "file), path.csv, objective.png and design.json here")
    ds.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ds.set_defaults(run=_design)

    pp = command("paper", help="reproduce the paper's Figures 3 and 4 and its conclusions")
    pp.add_argument("--out", default="out/paper", help="output folder (default out/paper)")
    pp.add_argument("--atlas-points", type=int, default=60,
                    help="fig5's resolution: points per axis of its (k, beta2) atlases (default 60)")
    pp.add_argument("--workers", type=int, default=None,
                    help="worker processes of a local Dask cluster that run the paper's parts "
                         "side by side (default: one per core; 0: this process alone)")
    pp.set_defaults(run=_paper)
    return p


_NEGATIVE = re.compile(r"-(inf|infinity|nan|\d+(\.\d*)?([eE][-+]?\d+)?|\.\d+([eE][-+]?\d+)?)$",
                       re.IGNORECASE)


def _joined(argv: list[str], parser: argparse.ArgumentParser) -> list[str]:
    """``--k -inf`` as ``--k=-inf``: a negative value after an option that takes one value is
    that value (argparse takes "-inf" or "-1e3" for an option), and is then checked like any
    other."""
    single = set()
    for sub in [parser] + [a for act in parser._actions
                           if isinstance(act, argparse._SubParsersAction)
                           for a in act.choices.values()]:
        single |= {opt for act in sub._actions if act.nargs is None and act.option_strings
                   for opt in act.option_strings}
    out: list[str] = []
    for tok in argv:
        if out and out[-1] in single and _NEGATIVE.match(tok):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


class _Voice(logging.Handler):
    """The hopperlab logger's lines on stderr, each as "hopperlab: message", with any
    progress bar cleared first; stderr is looked up at each line (a test's capture, a
    redirected stream)."""

    def emit(self, record):
        try:
            _Progress.clear()
            print(f"hopperlab: {record.getMessage()}", file=sys.stderr, flush=True)
        except Exception:  # noqa: BLE001 - logging must never break the command
            self.handleError(record)


def _logging(verbose: int, quiet: bool) -> None:
    """The CLI's stderr: INFO by default (the compile's progress, notes), WARNING with
    ``-q``, DEBUG with ``-v``."""
    log = logging.getLogger("hopperlab")
    log.handlers[:] = [h for h in log.handlers if not isinstance(h, _Voice)] + [_Voice()]
    for name, child in logging.root.manager.loggerDict.items():  # a dictConfig run in this
        if name.startswith("hopperlab.") and isinstance(child, logging.Logger):  # process
            child.disabled = False  # disables the loggers that exist: the CLI speaks anyway
    log.setLevel(logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO)
    log.propagate = False


def main(argv=None) -> int:
    try:
        np.seterr(all="ignore")  # overflow in a failing stride is its failure, not a warning
        parser = make_parser()
        args = parser.parse_args(_joined(sys.argv[1:] if argv is None else argv, parser))
        if getattr(args, "model", None) is not None:  # a catalogue hopper: its model file
            from ..hoppers.catalogue import resolve

            args.model = resolve(args.model)
        args.quiet, args.verbose = args.quiet or args.quiet_all, args.verbose + args.verbose_all
        if args.quiet and args.verbose:
            raise UsageError("-q (quiet) and -v (verbose) contradict each other: give one")
        _logging(args.verbose, args.quiet)
        _check(args)
        if args.command != "export":  # the one command that runs no kernel
            from ..maps.warmup import warm_up

            warm_up()
        return args.run(args)
    except UsageError as e:
        _Progress.close_all()
        print(f"hopperlab: error: {e}", file=sys.stderr)
        return 2
    except NoFeasibleDesign as e:  # a valid design question without an answer: status 1
        _Progress.close_all()
        print(f"hopperlab: no design: {' '.join(str(e).split())}", file=sys.stderr)
        return 1
    except GaitNotFound as e:  # a valid question without an answer: status 1, with why
        _Progress.close_all()
        print(f"hopperlab: no gait: {' '.join(str(e).split())}", file=sys.stderr)
        return 1
    except (ValueError, StrideFailure) as e:
        _Progress.close_all()
        print(f"hopperlab: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except RuntimeError as e:  # an atlas whose cluster lost every worker: status 3
        from ..atlases.run import ClusterLost

        if not isinstance(e, ClusterLost):
            raise
        _Progress.close_all()
        print(f"hopperlab: error: {e}", file=sys.stderr)
        return 3
    except BrokenPipeError:  # the reader (head, less) left: not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as e:  # any other file the command could not read or write
        _Progress.close_all()
        where = f"{e.filename}: " if e.filename else ""
        print(f"hopperlab: error: {where}{(e.strerror or str(e)).lower()}", file=sys.stderr)
        return 2
    except (ModuleNotFoundError, ImportError) as e:  # an optional part not installed
        from ..util.extras import missing_extra

        line = missing_extra(e) or (str(e) if isinstance(e, ImportError) and
                                    "pip install" in str(e) else None)
        if line is None:
            raise
        _Progress.close_all()
        print(f"hopperlab: error: {' '.join(line.split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hopperlab: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
