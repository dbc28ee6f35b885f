"""An independent route to a stride onto uneven ground: the stance by scipy's solve_ivp
(``hopperlab.reference``), then the ballistic flight integrated, not solved in closed form,
to the touchdown event z = h + sin β2 on the way down (conventions: uneven ground)."""

import numpy as np
from scipy.integrate import solve_ivp

from hopperlab.reference import stance_scipy


def stride_on(model, x, h, tol=1e-13):
    """x_next = (v, δ1, δ2) from the full state x onto ground h above the stance's, or None
    where the flight never comes down to touchdown height."""
    _, y_lo = stance_scipy(model, x)
    z_td = h + np.sin(model.beta2)

    def touch(t, y):
        return y[2] - z_td
    touch.terminal, touch.direction = True, -1.0
    sol = solve_ivp(lambda t, y: [y[3], y[4], y[5], 0.0, 0.0, -model.g], (0.0, 100.0), y_lo,
                    events=touch, rtol=tol, atol=tol, method="DOP853",
                    max_step=0.01)  # no step over the apex and both crossings at once
    if not sol.t_events[0].size:
        return None
    u = sol.y_events[0][0][3:]
    v = np.linalg.norm(u)
    x_next = np.array([v, np.arctan2(-u[0], u[1]), np.arcsin(-u[2] / v)])
    if model.alternate:
        x_next[1] = -x_next[1]
    return x_next
