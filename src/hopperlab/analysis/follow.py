"""``follow``: a branch of gaits in one parameter, from the gait on a named branch, through its
folds; or the branch of period-2 or askew gaits switched onto at its flip or out-of-plane +1.
"""

from __future__ import annotations

import math

from ..hoppers.family import family
from ..maps.gait import find_gait
from ..maps.stride import DEFAULT_ATOL, DEFAULT_RTOL
from ..util.checks import flag, is_number
from ..util.progress import Progress
from .branch import Branch
from .continuation import Problem, analyse, builder, retracing_stability, stability_of, trace
from .switch import switch


def follow(model, param: str, p_from: float, p_to: float, *, branch: str = "lower",
           start: float | None = None, fixed: dict | None = None, rtol: float = DEFAULT_RTOL,
           atol: float = DEFAULT_ATOL, max_points: int = 400, period: int = 1,
           askew: bool = False, progress: Progress | None = None) -> Branch:
    """The branch of gaits through the gait on ``branch`` at ``start`` (default ``p_from``),
    continued in ``param`` both ways while it stays in [p_from, p_to], through folds.

    With ``period=2``: the branch of period-2 gaits created at that branch's flip nearest
    ``start`` (in-plane, or out-of-plane: weaving), instead; with ``askew=True``: the branch of
    askew gaits (δ1 ≠ 0) created at its out-of-plane +1 nearest ``start`` (``analysis.switch``).

    ``model`` is a preset name, a model file, a ``Model`` or a Family; ``param`` any of
    its design parameters (the Model's fields, a preset's shape parameters such as the
    kangaroo's D, a model file's declared parameters). A
    parameter that breaks mirror symmetry (β1, or any parameter of an asymmetric hopper)
    frees δ1; otherwise the branch stays on the sagittal plane exactly. Every row's full
    residual is at most ``ROW_RESIDUAL`` (1e-10); ``Branch.stops`` says why each end is where
    it is; ``Branch.half`` labels the rows by their side of the folds, counted from the start
    gait's side, so the labels do not depend on the direction of continuation.

    The roach (by name) is evaluated along the 3D-SLIP branch it is built from (paper
    §III-C): each point's roach retraces that point's 3D-SLIP gait.

    Parameters
    ----------
    model : str or Model or Family
        A preset's name, a model file (``*.toml``), a Model or a Family.
    param : str
        The design parameter continued (``family(model).parameters``).
    p_from : float
        One end of the range, in the parameter's units (``Family.describe``).
    p_to : float
        The other end.
    branch : str
        ``"lower"`` or ``"upper"``: the start gait's branch (``find_gait``).
    start : float, optional
        The parameter's value at the start gait, in the range; default ``p_from``.
    fixed : dict, optional
        Values of other parameters (and flags) held along the branch.
    rtol : float
        Relative tolerance of the stance integrator; default 1e-12.
    atol : float
        Absolute tolerance of the stance integrator; default 1e-12.
    max_points : int
        Most rows (≥ 2), shared between the two directions when ``start`` is inside the
        range.
    period : int
        1, or 2 for the branch of period-2 gaits born at a flip.
    askew : bool
        The branch of askew gaits born at an out-of-plane +1.
    progress : callable, optional
        Called with a line of text as the continuation advances.

    Returns
    -------
    Branch
        The rows, their pieces' eigenvalues and the special points.

    Raises
    ------
    ValueError
        If a parameter, range, start or option is invalid, the branch cannot be continued
        from the start, or there is no flip / out-of-plane +1 to switch at.
    GaitNotFound
        If there is no gait on ``branch`` at ``start``.

    Examples
    --------
    >>> import hopperlab as hl
    >>> br = hl.follow("slip3d", "k", 5, 20, branch="lower")
    >>> [(sp.kind, sp.block, round(sp.p, 4)) for sp in br.special]
    [('flip', 'in-plane', 7.2179), ('fold', 'in-plane', 13.1868)]
    >>> br.x.shape[1], br.eigenvalues.shape[1:], br.stops
    (2, (1, 2), ('range',))
    """

    if not isinstance(param, str):
        raise ValueError(f"follow param = {param!r} must be a parameter's name")
    if fixed is not None and not isinstance(fixed, dict):
        raise ValueError(f"follow fixed = {fixed!r} must be a dict of parameter values")
    fixed = dict(fixed or {})
    if param in fixed:
        raise ValueError(f"follow: {param} is the parameter continued, so it cannot also be "
                         f"fixed (fixed[{param!r}] = {fixed[param]!r})")
    for label, value in (("p_from", p_from), ("p_to", p_to)) + ((("start", start),) if start is not None else ()):
        if not (is_number(value) and math.isfinite(value)):
            raise ValueError(f"follow {label} = {value!r} must be a finite number")
    p_min, p_max = sorted((float(p_from), float(p_to)))
    if not p_min < p_max:
        raise ValueError(f"follow: p_from and p_to must differ, got {p_from!r} and {p_to!r}")
    start = float(p_from if start is None else start)
    if not p_min <= start <= p_max:
        raise ValueError(f"follow: start {start!r} lies outside [{p_min!r}, {p_max!r}]")
    if not (isinstance(max_points, int) and max_points >= 2):
        raise ValueError(f"follow: max_points = {max_points!r} must be an integer ≥ 2")
    if period not in (1, 2) or isinstance(period, bool):
        raise ValueError(f"follow: period = {period!r} must be 1 or 2")
    askew = flag("follow", "askew", askew)
    if period == 2 and askew:
        raise ValueError("follow: give period=2 (gaits from a flip) or askew=True (gaits from "
                         "an out-of-plane +1), not both")
    build = builder(model, (param,), fixed)
    fam = family(model)
    if (period == 2 or askew) and fam.retraces:
        raise ValueError(f"follow: {fam.name} is rebuilt around {fam.retraces}'s gait at each "
                         f"{param}, so it has no {'period-2' if period == 2 else 'askew'} "
                         "gaits to switch onto")
    for end in (p_min, p_max):  # both ends are valid hoppers (the Model's own checks)
        fam.check(param, end)
        build(end)
    name = fam.name
    model0 = build(start)
    if model0.design_delta2 is not None:
        gait = find_gait(model0, rtol=rtol, atol=atol)
        start_half = branch
    else:
        gait = find_gait(model0, branch=branch, rtol=rtol, atol=atol)
        assert gait.branch is not None  # find_gait(branch=...) returns a gait on that branch
        start_half = gait.branch
    d = gait.x.size
    span = p_max - p_min
    nudge = build(min(p_max, start + 1e-3 * span) if start < p_max else start - 1e-3 * span)
    symmetric = model0.mirror_symmetric and nudge.mirror_symmetric and gait.delta1 == 0.0
    free = ((d - 1,) if d == 2 else (0, d - 1)) if symmetric else tuple(range(d))
    problem = Problem(build, gait.x.copy(), free, p_min, span, rtol, atol)
    stability = (retracing_stability(problem, fam, param, fixed, rtol, atol) if fam.retraces
                 else stability_of(problem))
    s0 = (start - p_min) / span
    up = 1 if p_to >= p_from else -1
    budget = max_points if s0 in (0.0, 1.0) else max_points // 2
    if s0 in (0.0, 1.0):  # from an end of the range: into it
        up = 1 if s0 == 0.0 else -1
    points, rows, why = trace(problem, s0, gait.x, direction=up, stability=stability,
                              max_points=budget, progress=progress)
    stops: tuple[str, ...] = (why,)
    start_row = 0
    if 0.0 < s0 < 1.0:
        back, back_rows, why_back = trace(problem, s0, gait.x, direction=-up,
                                          stability=stability, max_points=budget,
                                          progress=progress)
        start_row = len(back) - 1
        points = back[:0:-1] + points
        rows = back_rows[:0:-1] + rows
        stops = (why_back, why)
    if len(points) < 2:
        raise ValueError(f"follow: the branch of {name} in {param} could not be continued from "
                         f"{start:g}: {'; '.join(stops)}")
    first = fam.model_on(problem.embed(points[0][:-1]), **fixed,
                         **{param: problem.p_of(points[0][-1])})  # the hopper at the first row
    parent = analyse(first, param, problem, points, rows, stability, start=start_row,
                     start_half=start_half, stops=stops, progress=progress)
    if period == 1 and not askew:
        if first.scale is not None:  # a physical hopper: each row's stride in SI units too
            from dataclasses import replace

            from .branch import branch_measures

            parent = replace(parent, measures=branch_measures(fam, fixed, param, parent.p,
                                                              parent.x))
        return parent
    kind = "flip" if period == 2 else "+1"
    where = [sp for sp in parent.special if sp.kind == kind
             and (period == 2 or sp.block == "out-of-plane")]
    if not where:
        listed = ", ".join(f"{sp.kind} ({sp.block}) at {sp.p:.6g}" for sp in parent.special)
        raise ValueError(f"follow: no {'flip' if period == 2 else 'out-of-plane +1'} on the "
                         f"{branch} branch of {name} in {param} from {p_min:g} to {p_max:g} to "
                         f"switch at (its special points: {listed or 'none'})")
    sp = min(where, key=lambda s: abs(s.p - start))
    assert parent.half is not None  # analyse sets it
    return switch(problem, sp, param=param, max_points=max_points, progress=progress,
                  half=str(parent.half[sp.after_row]))
