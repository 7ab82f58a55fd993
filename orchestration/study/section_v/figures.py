"""Figures like the paper's: Fig. 6 (trajectory) and Fig. 7 (tracking errors), as PNG files."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..log_ticks import readable_log_axis  # noqa: E402
from ..outputs import save_figure  # noqa: E402
from .metrics import fresh, tracking_errors  # noqa: E402

#: Axis labels of Fig. 7: desired minus actual, the sign of eq. (35).
ERROR_LABELS = {"x": "x_rd - x_r [m]", "y": "y_rd - y_r [m]", "theta": "theta_d - theta [deg]",
                "phi": "phi_d - phi [deg]"}
DPI = 120


def save(fig, path) -> Path:
    """Lay out, save (whole or not at all) and close a figure."""
    fig.tight_layout()
    save_figure(fig, path, dpi=DPI)
    plt.close(fig)
    return Path(path)


def noise_text(compensator_params: dict | None) -> str:
    """'noise 10 cm / 5 deg, seed 3' or 'no noise', from the compensator's parameter values."""
    p = compensator_params or {}
    if not p.get("noise"):
        return "no noise"
    return (f"noise {100 * p.get('sigma_position', 0.0):.3g} cm / {np.degrees(p.get('sigma_heading', 0.0)):.3g} deg, "
            f"seed {p.get('seed')}")


def trajectory_figure(data: dict, roles: dict, waypoints, path: Path, title: str = "") -> Path:
    """Fig. 6: desired spline, robot path, waypoints and start."""
    rows = fresh(data, roles)
    fig, ax = plt.subplots(figsize=(6.5, 6.0))
    ax.plot(data[roles["x_d"]][rows], data[roles["y_d"]][rows], "k-", lw=1.5, label="desired (B-spline)")
    ax.plot(data[roles["x"]], data[roles["y"]], color="tab:blue", lw=4, alpha=0.45, label="robot")
    finish_trajectory(ax, waypoints, (data[roles["x"]][0], data[roles["y"]][0]),
                      title or "Fig. 6: B-spline tracking trajectory")
    return save(fig, path)


def finish_trajectory(ax, waypoints, start, title: str) -> None:
    """What every Fig. 6 adds to its paths: the waypoints, the robot's start, equal axes, the title."""
    if waypoints:
        w = np.array(waypoints)
        ax.plot(w[:, 0], w[:, 1], "o", mfc="white", mec="k", label="waypoints")
    ax.plot(start[0], start[1], "s", color="tab:red", label="robot start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title, fontsize=10)


def error_figure(data: dict, roles: dict, path: Path, title: str = "") -> Path:
    """Fig. 7: errors of x_r, y_r, theta and phi against time, desired minus actual (eq. 35), and
    |position error| on a log scale (a linear axis cannot show the errors going to zero)."""
    err = tracking_errors(data, roles)
    fig, axes = plt.subplots(5, 1, figsize=(7.0, 9.5), sharex=True)
    rows = (("x", 1.0), ("y", 1.0), ("theta", 180 / np.pi), ("phi", 180 / np.pi))
    for ax, (key, scale) in zip(axes[:4], rows, strict=True):       # the fifth panel: |position error|
        ax.plot(err["time"], err[key] * scale, lw=1.2)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(ERROR_LABELS[key])
        ax.grid(True, alpha=0.3)
    axes[4].semilogy(err["time"], np.maximum(err["position"], 1e-6), lw=1.2, color="tab:red")
    readable_log_axis(axes[4])
    axes[4].set_ylabel("|position error| [m]")
    axes[4].grid(True, which="both", alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title or "Fig. 7: tracking errors of the system variables", fontsize=10)
    return save(fig, path)
