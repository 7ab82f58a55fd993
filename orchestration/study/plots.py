"""Figures like the paper's: Fig. 6 (trajectory) and Fig. 7 (tracking errors)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .metrics import tracking_errors  # noqa: E402


def trajectory_figure(data: dict, roles: dict, waypoints, path: Path, title: str = "") -> None:
    """Fig. 6: desired spline, robot path, waypoints and start."""
    fresh = np.abs(data["time"] - data[roles["t_sample"]]) <= 1e-9
    fig, ax = plt.subplots(figsize=(6.5, 6.0))
    ax.plot(data[roles["x_d"]][fresh], data[roles["y_d"]][fresh], "k-", lw=1.5, label="desired (B-spline)")
    ax.plot(data[roles["x"]], data[roles["y"]], color="tab:blue", lw=4, alpha=0.45, label="robot")
    if waypoints:
        w = np.array(waypoints)
        ax.plot(w[:, 0], w[:, 1], "o", mfc="white", mec="k", label="waypoints")
    ax.plot(data[roles["x"]][0], data[roles["y"]][0], "s", color="tab:red", label="robot start")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "Fig. 6: B-spline tracking trajectory")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def error_figure(data: dict, roles: dict, path: Path, title: str = "") -> None:
    """Fig. 7: errors of x_r, y_r, theta and phi against time."""
    err = tracking_errors(data, roles)
    fig, axes = plt.subplots(4, 1, figsize=(7.0, 8.0), sharex=True)
    rows = (("x", "x_r error [m]", 1.0), ("y", "y_r error [m]", 1.0),
            ("theta", "theta error [deg]", 180 / np.pi), ("phi", "phi error [deg]", 180 / np.pi))
    for ax, (key, label, scale) in zip(axes, rows):
        ax.plot(err["time"], err[key] * scale, lw=1.2)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title or "Fig. 7: tracking errors of the system variables")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
