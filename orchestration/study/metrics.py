"""The summary of a Section V run: tracking errors, settle time, estimates (summary.json)."""

import numpy as np

#: Position error below which the robot counts as settled on the path [m] (issue text: 0.2 m).
SETTLE_THRESHOLD_M = 0.2
#: Tolerance for matching a row's time to the compensator's sample time [s].
SAMPLE_TIME_TOLERANCE = 1e-9


def wrap(angle):
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def tracking_errors(data: dict, roles: dict) -> dict:
    """Errors desired minus actual, the sign of eq. (35) (x_rd - x_r, y_rd - y_r, theta_d - theta,
    phi_d - phi), at the rows where the desired values are fresh (the compensator's sample instants).

    The desired posture is computed by the 10 Hz compensator and held; comparing it
    with the plant between samples would mix instants, so only rows whose time equals
    the compensator's sample time t_c are used.
    """
    t = data["time"]
    fresh = np.abs(t - data[roles["t_sample"]]) <= SAMPLE_TIME_TOLERANCE
    t = t[fresh]
    col = {k: data[roles[k]][fresh] for k in ("x", "y", "theta", "phi", "x_d", "y_d", "theta_d", "phi_d")}
    return {"time": t, "x": col["x_d"] - col["x"], "y": col["y_d"] - col["y"],           # (35)
            "position": np.hypot(col["x_d"] - col["x"], col["y_d"] - col["y"]),
            "theta": wrap(col["theta_d"] - col["theta"]), "phi": wrap(col["phi_d"] - col["phi"])}


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else None


def settle_time(t, position_error, threshold=SETTLE_THRESHOLD_M):
    """First time after which the position error stays below ``threshold``; None if it never does."""
    above = np.nonzero(position_error >= threshold)[0]
    if len(above) == 0:
        return float(t[0])
    if above[-1] == len(t) - 1:
        return None
    return round(float(t[above[-1] + 1]), 9)     # a tick time: k * h, shown without float noise


def summarize(data: dict, roles: dict, t_start: float, t_end: float) -> dict:
    """Tracking figures of a run (whole run unless said; RMS over the second half); {} if not a robot run."""
    needed = [roles[k] for k in ("x", "y", "theta", "phi", "x_d", "y_d", "theta_d", "phi_d", "t_sample")]
    if not all(c in data for c in needed + list(roles["theta_hat"]) + list(roles["tau"])):
        return {}
    err = tracking_errors(data, roles)
    if len(err["time"]) == 0:
        return {}
    half = err["time"] >= t_start + 0.5 * (t_end - t_start)
    deg = np.degrees
    return {
        "position_error_final_m": float(err["position"][-1]),
        "position_error_rms_m": _rms(err["position"][half]),
        "position_error_max_second_half_m": float(err["position"][half].max()) if half.any() else None,
        "heading_error_final_deg": float(deg(err["theta"][-1])),
        "heading_error_rms_deg": _rms(deg(err["theta"][half])),
        "steering_error_final_deg": float(deg(err["phi"][-1])),
        "steering_error_rms_deg": _rms(deg(err["phi"][half])),
        "settle_time_s": settle_time(err["time"], err["position"]),
        "theta_hat_final": [float(data[c][-1]) for c in roles["theta_hat"]],
        "tau_peak_Nm": [float(np.abs(data[c]).max()) for c in roles["tau"]],
    }
