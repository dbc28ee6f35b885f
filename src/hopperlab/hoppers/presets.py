"""The paper's four hoppers (paper §III, docs/hoppers.md), as functions returning a Model."""

from __future__ import annotations

import functools
import math


from ..model.model import Leg, Model

PRESET_DEFAULTS = dict(k=10.0, g=0.4, beta1=0.0, beta2=2.0 * math.pi / 5.0, stance_gravity=False)


def slip3d(**params) -> Model:
    """One leg, foot at the virtual foot, stiffness k."""
    return Model(legs=(Leg(),), name="slip3d", **{**PRESET_DEFAULTS, **params})


def _shape(owner: str, name: str, value, low: float, high: float, what: str) -> float:
    """A shape parameter of a preset, checked: a finite number in [low, high]."""
    from ..util.checks import is_number

    if not is_number(value):
        raise ValueError(f"{owner} {name} = {value!r} is not a number: it must be {what} in "
                         f"[{low:g}, {high:g}]")
    if not (math.isfinite(value) and low <= value <= high):
        raise ValueError(f"{owner} {name} = {value!r} must be {what} in [{low:g}, {high:g}]")
    return float(value)


def kangaroo(D: float = 0.35, share1: float = 0.575, share2: float = 0.575, **params) -> Model:
    """Two splayed legs, feet (±D, 0, 0) (D: the paper's b), stiffness shares 0.575 k each,
    1.15 k in all (paper §III-B)."""
    D = _shape("kangaroo", "D", D, 0.0, 10.0, "a foot offset (leg lengths)")
    legs = (Leg((D, 0.0, 0.0), share1), Leg((-D, 0.0, 0.0), share2))
    return Model(legs=legs, name="kangaroo", **{**PRESET_DEFAULTS, **params})


def rhex(kappa_h: float = 10.0, share1: float = 1 / 3, share2: float = 1 / 3,
         share3: float = 1 / 3, **params) -> Model:
    """Three aligned legs at the virtual foot, stiffness k/3 each, lateral hip spring κ_h."""
    legs = tuple(Leg((0.0, 0.0, 0.0), s) for s in (share1, share2, share3))
    return Model(legs=legs, kappa_h=kappa_h, name="rhex", **{**PRESET_DEFAULTS, **params})


ROACH_AZIMUTHS = (2 * math.pi / 3, 0.0, -2 * math.pi / 3)  # the paper's tripod (§III-C)


def roach(branch: str = "upper", target_delta2: float | None = None, foot_radius: float = 1.0,
          azimuth1: float = ROACH_AZIMUTHS[0], azimuth2: float = ROACH_AZIMUTHS[1],
          azimuth3: float = ROACH_AZIMUTHS[2], share1: float = 1 / 3, share2: float = 1 / 3,
          share3: float = 1 / 3, **params) -> Model:
    """Three legs in a tripod whose rest lengths l_i(t) retrace the sagittal 3D-SLIP gait of
    the same k, g, β on ``branch`` (paper §III-C; the paper uses the upper one), or the one
    nearest ``target_delta2`` when given. Foot i stands at ``foot_radius`` · z_m ·
    (cos azimuth_i, sin azimuth_i, 0) (z_m: the target's midstance height; azimuths in rad
    from the lateral axis, the paper's 120°, 0°, −120° by default) with share_i of k."""
    from ..maps.gait import GaitNotFound, find_gait, fixed_point
    from ..maps.stride import StrideMap
    from .roach import tripod_legs

    # the target: the same hopper on one leg (a sagittal gait, the same with alternating feet)
    slip = slip3d(**{k: v for k, v in params.items() if k != "alternate"})
    try:
        if target_delta2 is None:
            x = find_gait(slip, branch=branch).x
        else:
            x = fixed_point(slip, target_delta2)
    except GaitNotFound as e:
        raise GaitNotFound(f"roach: no 3D-SLIP gait to retrace: {e}", e.residual) from None
    radius = _shape("roach", "foot_radius", foot_radius, 1e-3, 10.0,
                    "a factor on the midstance height")
    azimuths = tuple(_shape("roach", f"azimuth{i + 1}", a, -2 * math.pi, 2 * math.pi,
                            "an angle (rad)") for i, a in enumerate((azimuth1, azimuth2, azimuth3)))
    legs = tripod_legs(StrideMap(slip), x, radius, azimuths,
                       (share1, share2, share3))
    return Model(legs=legs, name="roach", design_delta2=float(x[-1]),
                 **{**PRESET_DEFAULTS, **params})


PRESETS = {"slip3d": slip3d, "kangaroo": kangaroo, "rhex": rhex, "roach": roach}
"""The paper's four hoppers by name (paper §III, docs/hoppers.md): each a function of its parameters
returning a Model; ``preset`` calls them, with its checks on the parameters' names."""


def preset(name: str, **overrides) -> Model:
    """The preset ``name`` (slip3d, kangaroo, rhex, roach) with fields overridden, e.g.
    ``preset("kangaroo", k=12, D=0.3)``.

    Every preset defaults to the paper's k = 10, g = 0.4, β1 = 0, β2 = 2π/5 and no gravity
    in stance (paper §III, docs/hoppers.md):

    - ``slip3d``: one leg, foot at the virtual foot, stiffness k.
    - ``kangaroo``: two splayed legs, feet (±D, 0, 0), D = 0.35 L0 (the paper's b), stiffness
      shares 0.575 k each, 1.15 k in all (paper §III-B).
    - ``rhex``: three aligned legs at the virtual foot, stiffness k/3 each, lateral hip
      spring κ_h = 10.
    - ``roach``: three legs in a tripod whose rest lengths l_i(t) retrace the sagittal
      3D-SLIP gait of the same k, g, β on ``branch`` (default the upper one, as the paper),
      or the one nearest ``target_delta2`` (rad) when given; foot i at ``foot_radius`` · z_m ·
      (cos azimuth_i, sin azimuth_i, 0), z_m the target's midstance height (in L0), azimuths
      in rad from the lateral axis (default 120°, 0°, −120°).

    Parameters
    ----------
    name : str
        ``"slip3d"``, ``"kangaroo"``, ``"rhex"`` or ``"roach"``.
    **overrides
        Any scalar field of ``Model`` (``k``, ``g``, ``beta1``, ``beta2``, ``kappa_h``,
        ``placement_gain``, ``stance_gravity``, ``liftoff``, ``alternate``) and the preset's
        own parameters: the kangaroo's ``D`` (L0, in [0, 10]), ``share1``, ``share2``;
        RHex's ``share1`` to ``share3``; the roach's ``branch``, ``target_delta2``,
        ``foot_radius`` (a factor on z_m, in [0.001, 10]), ``azimuth1`` to ``azimuth3``
        (rad) and ``share1`` to ``share3``. A share is the leg's part of k.

    Returns
    -------
    Model
        The hopper.

    Raises
    ------
    ValueError
        If ``name`` is not a preset, a parameter is not one it takes, or a value is out of
        range.
    GaitNotFound
        For the roach, if the 3D-SLIP gait it retraces does not exist.

    Examples
    --------
    >>> import hopperlab as hl
    >>> m = hl.preset("kangaroo", k=12, D=0.3)
    >>> m.name, m.k, [leg.foot for leg in m.legs]
    ('kangaroo', 12.0, [(0.3, 0.0, 0.0), (-0.3, 0.0, 0.0)])
    >>> sorted(hl.PRESETS)
    ['kangaroo', 'rhex', 'roach', 'slip3d']
    """
    try:
        build = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown model {name!r}: presets are {', '.join(PRESETS)}") from None
    allowed = preset_parameters(name)
    unknown = sorted(set(overrides) - set(allowed))
    if unknown:
        raise ValueError(f"preset {name!r} has no parameter {unknown[0]!r}: it takes "
                         f"{', '.join(allowed)}")
    return build(**overrides)


@functools.cache
def preset_parameters(name: str) -> tuple[str, ...]:
    """The keyword arguments preset ``name`` accepts: its own (the kangaroo's D, the roach's
    branch, ...) and the Model's scalar fields."""
    import inspect
    from dataclasses import fields

    own = [p for p in inspect.signature(PRESETS[name]).parameters if p != "params"]
    model = [f.name for f in fields(Model) if f.name not in ("legs", "name", "design_delta2", "scale")]
    return tuple(dict.fromkeys(own + model))
