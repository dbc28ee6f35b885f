"""A hopper from physical values: mass, leg length, stiffness, speed, gravity, angles, feet
(conventions: physical units)."""

from __future__ import annotations

from ..model.model import Model
from ..model.units import physical_fields, with_physical
from .accept import as_model
from .family import Family, family


def physical_model(hopper="slip3d", *, mass, leg_length, touchdown_speed=None,
                   forward_speed=None, branch: str | None = None, stiffness=None,
                   leg_stiffness=None, gravity=None, beta1=None, beta2=None,
                   hip_stiffness=None, placement_gain=None, feet=None,
                   stance_gravity: bool = True, **fields) -> Model:
    """``hopper`` (a preset's name, a model file, a Model or a Family: its shape) built from
    physical values, with its :class:`Scale` so that its results come back in SI units too.

    Every value is a ``pint`` quantity or a string with its unit (``"8200 N/m"``,
    ``"68 deg"``); a bare number is an error naming the unit expected. The model's fields
    follow from k̃ = k L0²/(m v0²), g̃ = g L0/v0², κ̃_h = κ_h L0²/(m v0²), G̃ = G v0, feet
    in L0. What is not given keeps the hopper's own value in model units (angles, the hip
    spring, the gain, the feet), except gravity, which defaults to standard gravity.

    Parameters
    ----------
    hopper : str, Model or Family
        The shape: legs, feet in L0, stiffness shares, rest-length laws, flags. A preset
        that retraces another hopper's gait (the roach) is rebuilt at the new k̃, g̃ and β.
    mass, leg_length, touchdown_speed
        m (mass), L0 (the leg's rest length at touchdown) and v0 (the speed at touchdown of
        the gait at v = 1): the scale.
    forward_speed
        Instead of ``touchdown_speed``: the mean forward speed of the gait on ``branch``
        (``Gait.measures().forward_speed``). The touchdown speed that gives it is found by
        the secant method on the gait's own speed, to 1e-12 relative.
    branch : str, optional
        With ``forward_speed``: the gait's branch (``find_gait``'s default when None).
    stiffness, leg_stiffness
        Exactly one: the total leg stiffness (the sum of the legs', N/m), shared among the
        legs as the hopper shares k; or one stiffness per leg.
    gravity
        Default 9.80665 m/s².
    beta1, beta2
        The touchdown leg angles (eq. 6), e.g. ``"68 deg"``; β2 is measured from the
        ground, so the angle of attack from the vertical is 90° − β2.
    hip_stiffness
        The lateral hip spring κ_h (eq. 13), in N/m.
    placement_gain
        The lateral foot-placement gain, in rad per m/s of lateral speed.
    feet
        One (x, y) or (x, y, z) per leg, each a length: the feet's offsets from the virtual
        foot (x lateral, y forward).
    stance_gravity : bool
        Gravity in stance too (default True: a real hopper; the paper's figures leave it
        out).
    **fields
        Other fields of the Model (``liftoff``, ``alternate``, ``name``).

    Returns
    -------
    Model
        The hopper, with ``scale`` set.

    Raises
    ------
    ValueError
        One line: which value, why, what is allowed.

    Examples
    --------
    >>> import hopperlab as hl
    >>> robot = hl.physical_model("slip3d", mass="7 kg", leg_length="0.17 m",
    ...                           stiffness="2 kN/m", touchdown_speed="1.5 m/s", beta2="68 deg")
    >>> round(robot.k, 6), round(robot.g, 6), robot.scale
    (3.669841, 0.740947, Scale(mass=7.0, length=0.17, speed=1.5))
    """
    allowed = ("liftoff", "alternate", "name", "design_delta2")
    unknown = sorted(set(fields) - set(allowed))
    if unknown:
        from ..model.units import PHYSICAL_KEYS

        given_twice = [k for k in unknown if k in ("k", "g", "beta1", "beta2", "kappa_h",
                                                   "placement_gain", "scale", "legs")]
        if given_twice:
            raise ValueError(f"physical_model: {given_twice[0]} is a model-unit field, which "
                             "the physical values set; give its physical value instead")
        raise ValueError(f"physical_model: unknown argument(s) {', '.join(unknown)}; the "
                         f"physical values are {', '.join(PHYSICAL_KEYS)}, and the other "
                         f"fields {', '.join(allowed)}")
    if branch is not None and forward_speed is None:
        raise ValueError("physical_model: branch picks the gait whose forward speed is given: "
                         "give forward_speed with it")
    if (touchdown_speed is None) == (forward_speed is None):
        raise ValueError("physical_model: give the speed once: touchdown_speed, or "
                         "forward_speed (the gait's mean forward speed)")
    if forward_speed is not None:
        return _at_forward_speed(hopper, forward_speed, branch, dict(
            mass=mass, leg_length=leg_length, stiffness=stiffness,
            leg_stiffness=leg_stiffness, gravity=gravity, beta1=beta1, beta2=beta2,
            hip_stiffness=hip_stiffness, placement_gain=placement_gain, feet=feet,
            stance_gravity=stance_gravity, **fields))
    values = dict(mass=mass, leg_length=leg_length, touchdown_speed=touchdown_speed,
                  stiffness=stiffness, leg_stiffness=leg_stiffness, gravity=gravity,
                  beta1=beta1, beta2=beta2, hip_stiffness=hip_stiffness,
                  placement_gain=placement_gain, feet=feet)
    values = {k: v for k, v in values.items() if v is not None}
    base = as_model(hopper)
    fam = None if isinstance(hopper, Model) else hopper if isinstance(hopper, Family) else family(hopper)
    if fam is not None and fam.retraces:
        if "feet" in values or "leg_stiffness" in values:
            raise ValueError(f"physical_model: {fam.name} places its feet and shares its "
                             "stiffness around the gait it retraces; give the total stiffness "
                             "and no feet")
        _, model_fields, _, _ = physical_fields(values, tuple(l.stiffness for l in base.legs),
                                                "physical_model")
        base = fam.model(**model_fields, **({"stance_gravity": stance_gravity}))
    base = base.with_(stance_gravity=stance_gravity, **fields)
    return with_physical(base, values, "physical_model")


def _at_forward_speed(hopper, forward_speed, branch, values) -> Model:
    """The hopper whose gait on ``branch`` runs at ``forward_speed``: the secant method on the
    touchdown speed v0, each step's gait found from scratch."""
    import numpy as np
    from scipy.optimize import root_scalar

    from ..maps.gait import GaitNotFound, find_gait
    from ..model.units import si

    target = si(forward_speed, "speed", "forward_speed")
    if not target > 0.0:
        raise ValueError(f"forward_speed = {forward_speed!r} must be > 0")

    def build(v0):
        return physical_model(hopper, touchdown_speed=f"{float(v0)!r} m/s", **values)

    last: dict[str, np.ndarray] = {}

    def miss(v0):  # the first gait from scratch on the branch, the next by Newton from it
        model = build(v0)
        gait = None
        if "x" in last:
            try:
                gait = find_gait(model, guess=last["x"])
            except GaitNotFound:
                gait = None
        if gait is None:
            gait = find_gait(model, **({"branch": branch} if branch else {}))
        last["x"] = gait.x
        return gait.measures().forward_speed / target - 1.0

    # a bracket first: the gait's forward speed over touchdown speeds from a fifth to five
    # times the target, on a geometric grid; then Brent's method within the first bracket
    grid = target * 2.0 ** (np.arange(-9, 10) / 4.0)
    misses: list[float] | np.ndarray
    misses = []
    for v0 in grid:
        try:
            misses.append(miss(v0))
        except (GaitNotFound, ValueError):
            misses.append(np.nan)
            last.pop("x", None)
    misses = np.array(misses)
    ok = np.isfinite(misses)
    pairs = [i for i in range(len(grid) - 1) if ok[i] and ok[i + 1]
             and np.sign(misses[i]) != np.sign(misses[i + 1])]
    if not pairs:
        raise GaitNotFound(f"no {branch or 'sagittal'} gait runs at a forward speed of "
                           f"{target:g} m/s for touchdown speeds from {grid[0]:.4g} to "
                           f"{grid[-1]:.4g} m/s (its forward speed there: "
                           + (f"{np.nanmin(misses * target + target):.4g} to "
                              f"{np.nanmax(misses * target + target):.4g} m/s)"
                              if ok.any() else "no gait at all)"))
    i = min(pairs, key=lambda j: abs(np.log(grid[j] / target)))
    last.pop("x", None)
    sol = root_scalar(miss, bracket=(grid[i], grid[i + 1]), method="brentq", xtol=1e-14,
                      rtol=1e-13, maxiter=100)
    return build(sol.root)
