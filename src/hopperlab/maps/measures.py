"""What a gait looks like to someone who measures a runner: its stride's period, stance and
flight, duty factor, speeds, stride length, apex height and the legs' forces, in SI units
where the hopper has a physical scale (conventions: physical units), else in model units.

Every value comes from the gait's own stride: the times and the liftoff state from the
stride map, the flight in closed form (eq. 3), the forces (eq. 2) from the stance's dense
output at ``FORCE_SAMPLES`` times, their peak refined by a parabola through the three samples
around it and their mean by Simpson's rule, so both are exact to about 1e-9.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..util.results import Result

FORCE_SAMPLES = 801  # stance samples for the forces' peak and mean (odd: Simpson's rule)

# each measure's kind (model.units.Scale.factor) and its SI and model units
MEASURES = {
    "period": ("time", "s", "L0/v0"),
    "stance_time": ("time", "s", "L0/v0"),
    "flight_time": ("time", "s", "L0/v0"),
    "duty_factor": ("1", "1", "1"),
    "touchdown_speed": ("speed", "m/s", "v0"),
    "forward_speed": ("speed", "m/s", "v0"),
    "stride_length": ("length", "m", "L0"),
    "apex_height": ("length", "m", "L0"),
    "peak_force": ("force", "N", "m v0^2/L0"),
    "mean_force": ("force", "N", "m v0^2/L0"),
    "body_weight": ("force", "N", "m v0^2/L0"),
}


@dataclass(frozen=True, repr=False)
class Measures(Result):
    """A gait's stride as measured on a runner (see the module's notes).

    ``units`` is ``"SI"`` for a hopper with a physical scale (``Model.scale``), else
    ``"model"`` (L0, v0, L0/v0, m v0²/L0); ``unit(name)`` names each field's unit. A stride
    runs from one touchdown to the next: for an alternating hopper (``Model.alternate``) that
    is one step, and a leg's cycle is two of them.

    Attributes
    ----------
    units : str
        ``"SI"`` or ``"model"``.
    period, stance_time, flight_time : float
        The stride's duration, its stance and its flight.
    duty_factor : float
        The fraction of a leg's cycle it spends on the ground: stance over period (over two
        periods for an alternating hopper).
    touchdown_speed, forward_speed : float
        The speed at touchdown, and the mean horizontal speed over the stride (the
        horizontal distance the mass travels over the period).
    stride_length : float
        That horizontal distance.
    apex_height : float
        The mass's highest point in flight, above the ground.
    peak_force, mean_force : tuple of float
        Each leg's largest force and its mean over the stance (magnitudes).
    body_weight : float
        m g, for forces in body weights.
    spectral_radius : float
        The gait's largest eigenvalue modulus over every piece (dimensionless).
    """

    HEADLINE = ("units", "period", "duty_factor", "forward_speed", "peak_force")

    units: str
    period: float
    stance_time: float
    flight_time: float
    duty_factor: float
    touchdown_speed: float
    forward_speed: float
    stride_length: float
    apex_height: float
    peak_force: tuple[float, ...]
    mean_force: tuple[float, ...]
    body_weight: float
    spectral_radius: float

    @staticmethod
    def unit(name: str, units: str = "SI") -> str:
        """The unit of field ``name`` in ``units`` ("SI" or "model")."""
        if name == "spectral_radius":
            return "1"
        kind, si, model = MEASURES[name]
        return si if units == "SI" else model


def measures(gait, si: bool | None = None) -> Measures:
    """The measures of ``gait`` (a ``Gait``): in SI units if ``si`` (default: where its model
    has a physical scale), else in model units.

    Raises
    ------
    ValueError
        If SI units are asked for a model without a scale.
    """
    from ..model.units import require_scale
    from .simulate import stance_forces

    model = gait.model
    if si is None:
        si = model.scale is not None
    scale = require_scale(model) if si else None
    s = gait.stride
    x = np.array([1.0, *gait.x]) if gait.x.size == 2 else np.asarray(gait.x, dtype=float)
    period = s.stance_time + s.flight_time
    r_td = np.array(model.placed_touchdown_position(x))
    r_lo, u_lo = s.liftoff_state[:3], s.liftoff_state[3:]
    tf = s.flight_time
    r_next = r_lo + u_lo * tf - np.array([0.0, 0.0, 0.5 * model.g * tf * tf])  # eq. 3
    travel = float(np.hypot(*(r_next - r_td)[:2]))
    rise = max(float(u_lo[2]), 0.0)
    apex = float(r_lo[2]) + (rise * rise / (2.0 * model.g) if model.g > 0.0 else 0.0)
    ts = np.linspace(0.0, s.stance_time, FORCE_SAMPLES)
    from .stride import StrideMap

    y = StrideMap(model).stance_trajectory(gait.x, ts)
    magnitude = np.linalg.norm(stance_forces(model, x, ts, y), axis=2)  # (M, N)
    peak = tuple(_peak(ts, magnitude[:, i]) for i in range(magnitude.shape[1]))
    from scipy.integrate import simpson

    mean = tuple(float(simpson(magnitude[:, i], x=ts)) / s.stance_time
                 for i in range(magnitude.shape[1]))
    values = dict(period=period, stance_time=s.stance_time, flight_time=tf,
                  duty_factor=s.stance_time / (period * (2.0 if model.alternate else 1.0)),
                  touchdown_speed=float(x[0]), forward_speed=travel / period,
                  stride_length=travel, apex_height=apex, peak_force=peak, mean_force=mean,
                  body_weight=model.g)
    if scale is not None:
        values = {name: tuple(v * scale.factor(MEASURES[name][0]) for v in value)
                  if isinstance(value, tuple) else value * scale.factor(MEASURES[name][0])
                  for name, value in values.items()}
    return Measures("SI" if si else "model", **values, spectral_radius=gait.spectral_radius)


def _peak(t: np.ndarray, f: np.ndarray) -> float:
    """The largest value of the samples ``f(t)`` (uniform ``t``), refined by the parabola
    through the largest sample and its neighbours (exact to O(h⁴) for a smooth peak)."""
    i = int(np.argmax(f))
    if i == 0 or i == len(f) - 1:
        return float(f[i])
    a, b, c = f[i - 1], f[i], f[i + 1]
    curvature = a - 2.0 * b + c
    if curvature >= 0.0:  # a kink or a flat top: the sample itself
        return float(b)
    return float(b - 0.125 * (a - c) ** 2 / curvature)


def stride_record(m: Measures) -> dict:
    """The measures as a JSON object: each value with its unit beside it."""
    out: dict = {"units": m.units}
    for name in MEASURES:
        value = getattr(m, name)
        out[name] = list(value) if isinstance(value, tuple) else (
            None if isinstance(value, float) and not math.isfinite(value) else value)
        out[f"{name}_unit"] = m.unit(name, m.units)
    return out
