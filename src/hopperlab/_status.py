"""How a stride or a gait solve ends: one enumeration for the compiled kernels, the stride
map, the batches and every report.

A failed stride is a result with a reason, not an exception from deep inside: the kernels
return one of these codes, :class:`~hopperlab.StrideFailure` carries its short name, and batch
results hold the codes per element.
"""

OK = 0
GROUND = 1  # the mass reached the ground during stance
TIME_CAP = 2  # no leg unloaded before the stance time cap
NO_LOAD = 3  # a leg is extending or longer than its rest length at touchdown: never loads
STEP_UNDERFLOW = 4  # the integrator's step size fell below rounding
NONFINITE = 5  # the state became non-finite
NO_TOUCHDOWN = 6  # the flight never comes back down to touchdown height
REVERSAL = 7  # a touchdown or liftoff velocity points backwards (conventions: forward strides)
GRAZING = 8  # liftoff tangent to the rest-length surface: the map has no derivative there
NEWTON = 9  # a gait solve that did not converge

REASONS = {
    OK: "ok", GROUND: "ground", TIME_CAP: "time_cap", NO_LOAD: "no_load",
    STEP_UNDERFLOW: "step_underflow", NONFINITE: "nonfinite", NO_TOUCHDOWN: "no_touchdown",
    REVERSAL: "reversal", GRAZING: "grazing", NEWTON: "newton",
}

CODES = {name: code for code, name in REASONS.items()}  # a reason's short name to its code

MESSAGES = {
    GROUND: "the mass reached the ground during stance",
    TIME_CAP: "no leg unloaded before the stance time cap",
    NO_LOAD: "a leg is extending at touchdown, or longer than its rest length, and never loads",
    STEP_UNDERFLOW: "the stance integrator's step size fell below rounding",
    NONFINITE: "the state became non-finite",
    NO_TOUCHDOWN: "the flight never comes back down to touchdown height",
    REVERSAL: "the body moves backwards (a bounce back along the leg), not a forward stride",
    GRAZING: "the leg reaches its rest length without extending (grazing liftoff): "
             "the stride map has no derivative here",
    NEWTON: "Newton's method did not converge",
}
