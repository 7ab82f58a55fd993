"""The tracking figures of a Section V run: errors, second-half RMS, settle time (summary.json).

One definition serves every command (run, compare, sweep, report): the errors are desired minus
actual (eq. 35) at the compensator's sample instants, where the desired posture is fresh; the
"second half" is the sample instants t >= t_start + (t_end - t_start) / 2.
"""

import numpy as np

#: Position error below which the robot counts as settled on the path [m].
SETTLE_THRESHOLD_M = 0.2
#: Two times closer than this are one instant [s]: a recorded row at the compensator's sample time.
SAMPLE_TIME_TOLERANCE = 1e-9


def wrap(angle):
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def fresh(data, roles: dict):
    """Mask of the rows recorded at the compensator's sample instants (``time`` equals its t_c):
    the desired posture is computed by the 10 Hz compensator and held, so comparing it with the
    plant between samples would mix instants."""
    return np.abs(data["time"] - data[roles["t_sample"]]) <= SAMPLE_TIME_TOLERANCE


def tracking_errors(data, roles: dict) -> dict:
    """Errors desired minus actual, the sign of eq. (35) (x_rd - x_r, y_rd - y_r, theta_d - theta,
    phi_d - phi), at the rows where the desired values are fresh (:func:`fresh`)."""
    rows = fresh(data, roles)
    col = {k: np.asarray(data[roles[k]])[rows] for k in ("x", "y", "theta", "phi", "x_d", "y_d", "theta_d",
                                                            "phi_d")}
    return {"time": np.asarray(data["time"])[rows], "x": col["x_d"] - col["x"], "y": col["y_d"] - col["y"],  # (35)
            "position": np.hypot(col["x_d"] - col["x"], col["y_d"] - col["y"]),
            "theta": wrap(col["theta_d"] - col["theta"]), "phi": wrap(col["phi_d"] - col["phi"])}


def second_half(t, t_start: float, t_end: float):
    """Mask of the times in the second half of the run [t_start + (t_end - t_start) / 2, t_end]."""
    return np.asarray(t) >= t_start + 0.5 * (t_end - t_start)


def rms(values) -> float | None:
    """Root mean square; None for no value, or when a value or the mean square is not finite (a diverged run)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0 or not np.isfinite(values).all():
        return None
    with np.errstate(over="ignore"):
        mean_square = np.mean(np.square(values))
    return float(np.sqrt(mean_square)) if np.isfinite(mean_square) else None


def settle_time(t, position_error, threshold=SETTLE_THRESHOLD_M):
    """First time after which the position error stays below ``threshold``; None if it never does
    (a non-finite error counts as above it)."""
    err = np.where(np.isfinite(position_error), position_error, np.inf)
    above = np.nonzero(err >= threshold)[0]
    if len(above) == 0:
        return float(t[0])
    if above[-1] == len(t) - 1:
        return None
    return round(float(t[above[-1] + 1]), 9)     # a tick time: k * h, shown without float noise


def position_figures(t, position_error, t_start: float, t_end: float) -> dict:
    """Final and second-half RMS position error and the settle time of a series sampled at the
    compensator's instants (the keys of summary.json)."""
    t, err = np.asarray(t), np.asarray(position_error)
    half = second_half(t, t_start, t_end)
    return {"position_error_final_m": float(err[-1]) if len(err) and np.isfinite(err[-1]) else None,
            "position_error_rms_second_half_m": rms(err[half]),
            "position_error_max_second_half_m": float(err[half].max()) if half.any() and np.isfinite(err[half]).all()
            else None,
            "settle_time_s": settle_time(t, err)}


def summarize(data, roles: dict, t_start: float, t_end: float) -> dict:
    """Tracking figures of a run (RMS over the second half); {} if it recorded no robot."""
    needed = [roles[k] for k in ("x", "y", "theta", "phi", "x_d", "y_d", "theta_d", "phi_d", "t_sample")]
    if not all(c in data for c in needed + list(roles["theta_hat"]) + list(roles["tau"])):
        return {}
    err = tracking_errors(data, roles)
    if len(err["time"]) == 0:
        return {}
    half = second_half(err["time"], t_start, t_end)
    deg = np.degrees
    return {
        **position_figures(err["time"], err["position"], t_start, t_end),
        "heading_error_final_deg": float(deg(err["theta"][-1])),
        "heading_error_rms_second_half_deg": rms(deg(err["theta"][half])),
        "steering_error_final_deg": float(deg(err["phi"][-1])),
        "steering_error_rms_second_half_deg": rms(deg(err["phi"][half])),
        "theta_hat_final": [float(data[c][-1]) for c in roles["theta_hat"]],
        "tau_peak_Nm": [float(np.abs(data[c]).max()) for c in roles["tau"]],
    }
