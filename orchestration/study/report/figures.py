"""The Section V figures of ``triwheel report`` (PNG files): Fig. 5-7 as reconstructed, the controller's
internals, the robustness limits. Each function writes one file and returns its path; the studies'
figures are in ``plots``."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...components.fuzzy import FuzzyEngine  # noqa: E402
from ...components.robot import RobotParameters  # noqa: E402
from ..log_ticks import readable_log_axis  # noqa: E402
from ..section_v.figures import ERROR_LABELS, finish_trajectory, save  # noqa: E402
from ..section_v.metrics import fresh  # noqa: E402
from ..section_v.scenario import COMPENSATOR, CONTROLLER, ROLES  # noqa: E402
from .analysis import errors_of  # noqa: E402

DPI = 110
#: Grid of the fuzzy surface: points over d_e and over the line-of-sight angle.
SURFACE_POINTS = (41, 49)


def _save(fig, path):
    return save(fig, path)


def _display(var):
    """(scale to the file's unit, unit text) of a rule-base variable (angles are stored in rad)."""
    return (np.degrees(1.0), "deg") if var.name in ("los", "theta_e") else (1.0, "m" if var.name == "d_e" else "1")


def memberships(rb, path):
    """Fig. 5: the membership functions of every input and output of the rule base."""
    variables = [rb.column, rb.row, rb.block, *rb.outputs]
    fig, axes = plt.subplots(len(variables), 1, figsize=(7.0, 2.0 * len(variables)))
    for ax, var in zip(axes, variables, strict=True):
        scale, unit = _display(var)
        grid = np.linspace(var.lo, var.hi, 1201)
        for label, curve in zip(var.labels, var.curves(grid), strict=True):
            ax.plot(grid * scale, curve, lw=1.4, label=label)
            peak = grid[np.argmax(curve)] * scale
            ax.text(peak, 1.04, label, ha="center", fontsize=7)
        ax.set_ylim(-0.02, 1.15)
        ax.set_xlim(var.lo * scale, var.hi * scale)
        ax.set_ylabel("membership")
        ax.set_xlabel(f"{var.name} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(f"Fig. 5 as reconstructed: membership functions ({Path(rb.source).name})", fontsize=10)
    return _save(fig, path)


def peak_of(var, label):
    """The value where ``label`` peaks: the middle of the set where its membership is largest."""
    grid = np.linspace(var.lo, var.hi, 3601)
    curve = var.curves(grid)[var.labels.index(label)]
    top = grid[curve >= curve.max() - 1e-12]
    return float(0.5 * (top[0] + top[-1]))


def surface(rb, path):
    """Normalised Delta v and Delta omega over (d_e, line of sight) at each heading-error label's peak."""
    engine = FuzzyEngine(rb)
    d = np.linspace(rb.column.lo, rb.column.hi, SURFACE_POINTS[0])
    los = np.linspace(rb.row.lo, rb.row.hi, SURFACE_POINTS[1])
    blocks = [(label, peak_of(rb.block, label)) for label in rb.block.labels]
    fig, axes = plt.subplots(len(rb.outputs), len(blocks), figsize=(3.6 * len(blocks), 3.2 * len(rb.outputs)),
                             squeeze=False)
    values = {}
    for j, (label, th) in enumerate(blocks):
        out = np.array([[engine.infer(th, a, r) for r in d] for a in los])      # (los, d_e, outputs)
        values[label] = out
        for i, var in enumerate(rb.outputs):
            ax = axes[i, j]
            im = ax.pcolormesh(d, np.degrees(los), out[:, :, i], cmap="RdBu_r", vmin=var.lo, vmax=var.hi,
                               shading="auto")
            ax.set_title(f"{var.name}, theta_e = {label} ({np.degrees(th):.0f} deg)", fontsize=9)
            ax.set_xlabel("d_e [m]")
            ax.set_ylabel("line of sight [deg]")
            fig.colorbar(im, ax=ax)
    return _save(fig, path), values


def trajectory(clean, noisy, noisy_title, waypoints, path):
    """Fig. 6 with the clean and the noisy run overlaid (and what the noisy compensator measured)."""
    rows = fresh(clean, ROLES)
    fig, ax = plt.subplots(figsize=(7.0, 6.5))
    ax.plot(clean[ROLES["x_d"]][rows], clean[ROLES["y_d"]][rows], "k-", lw=1.5, label="desired (B-spline)")
    ax.plot(clean[ROLES["x"]], clean[ROLES["y"]], color="tab:blue", lw=4, alpha=0.45, label="robot, no noise")
    if noisy is not None:
        ax.plot(noisy[ROLES["x"]], noisy[ROLES["y"]], color="tab:orange", lw=1.5, label=f"robot, {noisy_title}")
        nf = fresh(noisy, ROLES)
        ax.plot(noisy[f"{COMPENSATOR}.x_m"][nf], noisy[f"{COMPENSATOR}.y_m"][nf], ".", ms=1.5, color="tab:orange",
                alpha=0.4, label="measured (noisy run)")
    finish_trajectory(ax, waypoints, (clean[ROLES["x"]][0], clean[ROLES["y"]][0]),
                      f"Fig. 6: B-spline tracking, no noise and {noisy_title}")
    return _save(fig, path)


def errors(clean, noisy, noisy_title, path):
    """Fig. 7: signed errors (eq. 35), clean and noisy overlaid."""
    ec, en = errors_of(clean), errors_of(noisy)
    if ec is None:
        raise ValueError("Fig. 7: the clean run recorded no tracking errors")
    fig, axes = plt.subplots(4, 1, figsize=(7.5, 8.5), sharex=True)
    rows = (("x", 1.0), ("y", 1.0), ("theta", 180 / np.pi), ("phi", 180 / np.pi))
    for ax, (key, scale) in zip(axes, rows, strict=True):
        if en is not None:
            ax.plot(en["time"], en[key] * scale, lw=1.0, color="tab:orange", label=noisy_title)
        ax.plot(ec["time"], ec[key] * scale, lw=1.4, color="tab:blue", label="no noise")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(ERROR_LABELS[key])
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"Fig. 7: tracking errors, desired - actual (eq. 35): no noise and {noisy_title}", fontsize=10)
    return _save(fig, path)


def log_errors(clean, noisy, noisy_title, path):
    """|error| of position, heading and steering on log scales: 'asymptotically to zero' is visible."""
    ec, en = errors_of(clean), errors_of(noisy)
    if ec is None:
        raise ValueError("Fig. 7: the clean run recorded no tracking errors")
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.0), sharex=True)
    rows = (("position", 1.0, "|position error| [m]"), ("theta", 180 / np.pi, "|theta_d - theta| [deg]"),
            ("phi", 180 / np.pi, "|phi_d - phi| [deg]"))
    for ax, (key, scale, label) in zip(axes, rows, strict=True):
        if en is not None:
            ax.semilogy(en["time"], np.maximum(np.abs(en[key]) * scale, 1e-9), lw=1.0, color="tab:orange",
                        label=noisy_title)
        ax.semilogy(ec["time"], np.maximum(np.abs(ec[key]) * scale, 1e-9), lw=1.4, color="tab:blue", label="no noise")
        ax.set_ylabel(label)
        readable_log_axis(ax)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"Fig. 7, log scale: no noise and {noisy_title}", fontsize=10)
    return _save(fig, path)


def internals(clean, path, title):
    """Theta_hat against the true Theta, the sliding variable s and the torques tau."""
    true = RobotParameters().Theta
    names = ("eta_a^2 I_1", "I_2", "I_3", "I_m")
    fig, axes = plt.subplots(4, 2, figsize=(10.0, 9.0), sharex=True)
    t = clean["time"]
    for i, (col, name) in enumerate(zip(ROLES["theta_hat"], names, strict=True)):
        ax = axes[i, 0]
        ax.plot(t, clean[col], lw=1.3, label=f"Theta_hat{i + 1}")
        ax.axhline(true[i], color="k", ls="--", lw=1.0, label=f"true {name} = {true[i]:.4g}")
        ax.set_ylabel(f"Theta{i + 1} [kg m^2]")
        ax.legend(fontsize=7)
        ax.grid(True, alpha=0.3)
    for i, (col, label) in enumerate(((f"{CONTROLLER}.s1", "s1 [rad/s]"), (f"{CONTROLLER}.s2", "s2 [rad/s]"),
                                      (ROLES["tau"][0], "tau1 [N m]"), (ROLES["tau"][1], "tau2 [N m]"))):
        ax = axes[i, 1]
        ax.plot(t, clean[col], lw=1.0)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.suptitle(f"Controller internals ({title}): Theta_hat vs the true Theta, s (eq. 37), tau (eq. 40)", fontsize=10)
    return _save(fig, path)


def stability(st, path):
    """The stability grid (mass factor x K_s2) and the single-loop estimate of its boundary."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for c in st["cells"]:
        ax.plot(c["mass_factor"], c["K_s2"], "o" if c["stable"] else "x", ms=9,
                color="tab:green" if c["stable"] else "tab:red")
    ks = np.linspace(min(st["K_s2"]) * 0.8, max(st["K_s2"]) * 1.1, 50)
    I_m = RobotParameters().I_m
    ax.plot(0.01 * ks / (2 * I_m), ks, "k--", lw=1, label="estimate: I_m = T K_s2 / 2 (T = 10 ms)")
    ax.plot([], [], "o", color="tab:green", label="stable (tracks)")
    ax.plot([], [], "x", color="tab:red", label="unstable (fails or off the path)")
    ax.set_xlabel("plant mass factor")
    ax.set_ylabel("steering gain K_s2 [N.m.s]")
    ax.set_yscale("log")
    ax.set_yticks(st["K_s2"], [f"{k:g}" for k in st["K_s2"]])
    ax.minorticks_off()
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Stability: controller at 100 Hz, no noise", fontsize=10)
    return _save(fig, path)


def radius(rows, path):
    """Final error and second-half RMS against the wheel-radius mismatch (no noise)."""
    fig, ax = plt.subplots(figsize=(6.5, 4.3))
    pct = [r["mismatch_percent"] for r in rows]
    ax.semilogy(pct, [r["position_error_final_m"] or np.nan for r in rows], "o-", label="final")
    ax.semilogy(pct, [r["position_error_rms_second_half_m"] or np.nan for r in rows], "s--", label="RMS, 2nd half")
    readable_log_axis(ax)
    ax.set_xlabel("plant wheel radius - nominal [%]")
    ax.set_ylabel("position error [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Wheel-radius mismatch: the controller and the compensator keep a = {RobotParameters().a:g} m "
                 "(no noise)", fontsize=9)
    return _save(fig, path)
