"""The corrected reference as a segment: what the compensator hands the controller (eqs. 33-34).

Contract
--------
signals  y_c1, y_c2          corrected privileged coordinates (34) at t_c [rad]
         u_c1, u_c2          corrected privileged velocities (33) at t_c [rad/s]
         u_c1_dot, u_c2_dot  their time derivatives at t_c [rad/s^2]
         t_c                 time the segment starts, the compensator's sample time [s]

Between two compensator samples the reference is the quadratic y_c(t) = y_c + (t - t_c) u_c +
(t - t_c)^2 / 2 u_c_dot with u_c(t) = u_c + (t - t_c) u_c_dot: the 100 Hz controller evaluates it
at its own instants (:func:`at`) and never differentiates the 10 Hz jumps.
"""

#: The segment's signals, in the order the compensator outputs and the controller inputs them.
NAMES = ("y_c1", "y_c2", "u_c1", "u_c2", "u_c1_dot", "u_c2_dot", "t_c")

#: Unit and meaning of each signal.
SIGNALS = {
    "y_c1": ("rad", "corrected spin-angle reference at t_c (eq. 34)"),
    "y_c2": ("rad", "corrected steering reference at t_c (eq. 34)"),
    "u_c1": ("rad/s", "corrected spin-rate reference at t_c (eq. 33)"),
    "u_c2": ("rad/s", "corrected steering-rate reference at t_c (eq. 33)"),
    "u_c1_dot": ("rad/s2", "time derivative of u_c1"), "u_c2_dot": ("rad/s2", "time derivative of u_c2"),
    "t_c": ("s", "time the reference segment starts (the compensator's sample time)"),
}


def at(dt: float, y: float, u: float, u_dot: float) -> tuple[float, float]:
    """(y_c, u_c) of one coordinate ``dt`` seconds into the segment (the increment summed first)."""
    return y + (dt * u + 0.5 * dt * dt * u_dot), u + dt * u_dot
