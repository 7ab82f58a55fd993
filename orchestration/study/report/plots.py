"""The studies' figures of ``triwheel report`` (PNG files): held-out statistics, baselines seed by seed,
the ablations' trajectories, adaptation, sensitivities. Each function writes one file and returns its
path; lengths are drawn in cm where the errors are a few cm, in m where they are metres."""

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..log_ticks import readable_log_axis  # noqa: E402
from ..section_v.figures import save  # noqa: E402
from ..section_v.metrics import fresh  # noqa: E402
from ..section_v.scenario import ROLES  # noqa: E402
from . import plan as report_plan  # noqa: E402
from .analysis import errors_of  # noqa: E402

#: One colour per kinematic law, everywhere.
LAW_COLOURS = {"fuzzy": "tab:blue", "proportional": "tab:orange", "kanayama": "tab:green"}


def _finite(values):
    return np.array([np.nan if v is None or not math.isfinite(v) else v for v in values], dtype=float)


def whole_decades(ax) -> None:
    """A log y-axis from the decade below its data to the decade above, its ticks labelled as plain
    numbers (``log_ticks``): every log panel shows at least two labelled decades."""
    lo, hi = ax.dataLim.y0, ax.dataLim.y1
    if lo > 0 and math.isfinite(lo) and math.isfinite(hi):
        ax.set_ylim(10.0 ** math.floor(math.log10(lo)), 10.0 ** math.ceil(math.log10(hi) + 1e-12))
    readable_log_axis(ax)


def heldout(numbers, path):
    """The held-out seeds: the position error's percentile bands over time (fuzzy), and each law's RMS
    distribution (empirical CDF)."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.5))
    b = numbers["bands"]
    if b.get("runs"):
        t = np.arange(len(b["p50"])) * b["time_step_s"]
        ax.fill_between(t, b["p5"], b["p95"], color=LAW_COLOURS["fuzzy"], alpha=0.25, label="5 - 95 %")
        ax.semilogy(t, b["p50"], color=LAW_COLOURS["fuzzy"], lw=1.5, label="median")
        readable_log_axis(ax)
        ax.legend(fontsize=8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("|position error| [m]")
    ax.grid(True, which="both", alpha=0.3)
    h = numbers["heldout"]
    ax.set_title(f"Fuzzy compensator, {b.get('runs', 0)} held-out seeds {h['first_seed']}-{h['last_seed']}",
                 fontsize=9)
    per = numbers["heldout_per_seed"]
    for law in report_plan.LAWS:
        v = np.sort(_finite(per[f"{law}_cm"]))
        ax2.step(v, np.arange(1, v.size + 1) / v.size, where="post", color=LAW_COLOURS[law], label=law)
    ax2.set_xlabel("position RMS over the second half [cm]")
    ax2.set_ylabel("share of seeds at or below")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=8)
    ax2.set_title("Each law on the same held-out seeds (noise 10 cm / 5 deg)", fontsize=9)
    return save(fig, path)


def baselines(numbers, path):
    """Seed by seed: each baseline's second-half RMS against the fuzzy compensator's on the same seed."""
    per = numbers["heldout_per_seed"]
    fuzzy = _finite(per["fuzzy_cm"])
    fig, ax = plt.subplots(figsize=(6.0, 5.5))
    top = np.nanmax([np.nanmax(fuzzy)] + [np.nanmax(_finite(per[f"{law}_cm"])) for law in report_plan.LAWS[1:]])
    for law in report_plan.LAWS[1:]:
        b = numbers["baselines"][law]
        ax.plot(fuzzy, _finite(per[f"{law}_cm"]), "o", ms=3, alpha=0.6, color=LAW_COLOURS[law],
                label=f"{law}: lower on {b['wins']} of {b['paired_rms']['n']} seeds")
    ax.plot([0, top * 1.05], [0, top * 1.05], "k--", lw=0.8, label="equal")
    ax.set_xlim(0, top * 1.05)
    ax.set_ylim(0, top * 1.05)
    ax.set_aspect("equal")
    ax.set_xlabel("fuzzy compensator: position RMS, 2nd half [cm]")
    ax.set_ylabel("baseline: position RMS, 2nd half [cm]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("Baselines against the fuzzy compensator, seed by seed (below the line: baseline better)",
                 fontsize=9)
    return save(fig, path)


def _path(ax, s, colour, label, width=1.6):
    ax.plot(s[ROLES["x"]], s[ROLES["y"]], color=colour, lw=width, label=label)


def _desired(ax, s, label="desired (B-spline)"):
    rows = fresh(s, ROLES)
    ax.plot(s[ROLES["x_d"]][rows], s[ROLES["y_d"]][rows], "k-", lw=1.2, label=label)


def ablation_trajectory(series, variant, numbers, path):
    """An ablation's clean trajectory against the paper's controller's, and both heading errors over time."""
    s, paper = series.get(f"ablation/{variant}/clean"), series.get("heldout/fuzzy/clean")
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12.0, 5.2), gridspec_kw={"width_ratios": [1.1, 1.0]})
    if s is not None and paper is not None:
        _desired(ax, paper)
        _path(ax, paper, LAW_COLOURS["fuzzy"], "robot, paper's controller", 3.0)
        _path(ax, s, "tab:red", f"robot, {variant}")
        ax.plot(paper[ROLES["x"]][0], paper[ROLES["y"]][0], "s", color="k", label="robot start")
        for data, colour, label in ((paper, LAW_COLOURS["fuzzy"], "paper's controller"), (s, "tab:red", variant)):
            err = errors_of(data)
            if err is not None:
                ax2.plot(err["time"], np.degrees(err["theta"]), color=colour, lw=1.2, label=label)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    clean = numbers["ablation"][variant]["clean"] or {}
    ax.set_title(f"{variant}, no noise: second-half RMS "
                 f"{100 * (clean.get('position_error_rms_second_half_m') or math.nan):.3g} cm", fontsize=9)
    ax2.axhline(0.0, color="k", lw=0.6)
    ax2.set_ylim(-30, 30)
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("heading error theta_d - theta [deg] (clipped to +-30)")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=8)
    ax2.set_title("Heading error, no noise", fontsize=9)
    return save(fig, path)


def ablation_others(series, numbers, path):
    """The line of sight removed from Delta v and Delta omega, and the compensator off (no noise)."""
    fig, axes = plt.subplots(1, 2, figsize=(12.0, 5.2))
    paper = series.get("heldout/fuzzy/clean")
    for ax, variant in zip(axes, ("no line of sight at all", "compensator off"), strict=True):
        s = series.get(f"ablation/{variant}/clean")
        if s is not None and paper is not None:
            _desired(ax, paper)
            _path(ax, s, "tab:red", f"robot, {variant}")
            ax.plot(s[ROLES["x"]][0], s[ROLES["y"]][0], "s", color="k", label="robot start")
        clean = numbers["ablation"][variant]["clean"] or {}
        ax.set_title(f"{variant}, no noise: second-half RMS "
                     f"{clean.get('position_error_rms_second_half_m') or math.nan:.3g} m", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    return save(fig, path)


def adaptation(ad, path):
    """Clean second-half RMS per plant condition: adaptive and frozen, at the paper's and the reduced gain."""
    cells = ad["cells"]
    plants = list(report_plan.PLANTS)
    fig, ax = plt.subplots(figsize=(9.0, 4.6))
    styles = {("paper", "adaptive"): ("o-", "tab:blue"), ("paper", "frozen"): ("o--", "tab:cyan"),
              (report_plan.REDUCED_GAIN, "adaptive"): ("s-", "tab:red"),
              (report_plan.REDUCED_GAIN, "frozen"): ("s--", "tab:orange")}
    x = np.arange(len(plants))
    for (gain, est), (style, colour) in styles.items():
        y = [(cells[f"{p} / {gain}"][est]["clean"] or {}).get("position_error_rms_second_half_m") for p in plants]
        ax.semilogy(x, 100 * _finite(y), style, color=colour, label=f"{gain}, {est}")
    whole_decades(ax)
    ax.set_xticks(x, plants)
    ax.set_ylabel("position RMS, 2nd half [cm], no noise")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Adaptation against a frozen estimate Theta_hat(0): plant conditions unknown to the controller",
                 fontsize=9)
    return save(fig, path)


def _median_band(ax, xs, rows, colour, label):
    med = [100 * (r["noisy"] or {}).get("median", math.nan) for r in rows]
    lo = [100 * ((r["noisy"] or {}).get("median_ci95") or [math.nan, math.nan])[0] for r in rows]
    hi = [100 * ((r["noisy"] or {}).get("median_ci95") or [math.nan, math.nan])[1] for r in rows]
    ax.fill_between(xs, lo, hi, color=colour, alpha=0.2, label=f"{label}: 95 % interval of the median")
    ax.plot(xs, med, "o-", color=colour, label=f"{label}: median")
    ax.plot(xs, [100 * (r["noisy"] or {}).get("p95", math.nan) for r in rows], "^:", color=colour,
            label=f"{label}: 95th percentile")


def sensitivity_t_f(sens, t_f_paper, path):
    """Noisy second-half RMS against t_f, the time the planner gives the path; the baselines at the longest."""
    rows = sens["t_f"]
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    values = sorted(((t_f_paper if k == "paper" else float(k.split()[0])), v) for k, v in rows.items())
    _median_band(ax, [t for t, _ in values], [v for _, v in values], LAW_COLOURS["fuzzy"], "fuzzy")
    for key, v in sens.get("t_f, baselines", {}).items():
        law, t_f = key.split(", ")
        ax.plot([float(t_f.split()[0])], [100 * ((v["noisy"] or {}).get("median") or math.nan)], "D",
                color=LAW_COLOURS[law], label=f"{law}: median")
    ax.set_yscale("log")
    whole_decades(ax)
    ax.set_xticks([t for t, _ in values], [f"{t:g}" for t, _ in values])
    ax.set_xlabel("t_f, the planner's time for the path [s] (not in the paper; 'paper' setting: the default)")
    ax.set_ylabel("position RMS, 2nd half [cm], noise on")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Sensitivity to t_f: {(values[0][1]['noisy'] or {}).get('n', 0)} held-out seeds per value",
                 fontsize=9)
    return save(fig, path)


def _rate_hz(label):
    return float(label.split()[0])


def sensitivity_rates(sens, path):
    """Clean and noisy RMS against the controller's and the compensator's rates; diverged runs marked."""
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 4.5))
    paper_hz = {"controller rate": 100.0, "compensator rate": 10.0}
    for ax, name in zip(axes, ("controller rate", "compensator rate"), strict=True):
        rows = sorted(((paper_hz[name] if k == "paper" else _rate_hz(k)), v) for k, v in sens[name].items())
        xs = [x for x, _ in rows]
        clean = [(v["clean"] or {}).get("position_error_rms_second_half_m") for _, v in rows]
        med = [(v["noisy"] or {}).get("median") for _, v in rows]
        ax.semilogy(xs, 100 * _finite(clean), "o-", color="tab:blue", label="no noise")
        ax.semilogy(xs, 100 * _finite(med), "s--", color="tab:orange", label="noise: median")
        failed = [x for (x, v) in rows if (v["clean"] or {}).get("status") != "ok"]
        if failed:
            ax.plot(failed, [1.0] * len(failed), "x", color="tab:red", ms=10, mew=2,
                    transform=ax.get_xaxis_transform(), clip_on=False, label="diverged")
        ax.set_xscale("log")
        ax.set_xticks(xs, [f"{x:g}" for x in xs])
        ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
        whole_decades(ax)
        ax.axvline(paper_hz[name], color="k", lw=0.6, ls=":")
        ax.set_xlabel(f"{name} [Hz] (dotted: the paper's)")
        ax.set_ylabel("position RMS, 2nd half [cm]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    return save(fig, path)


def sensitivity_torque(rows, path):
    """Clean and noisy RMS against the torque limit, and the share of controller samples clipped."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11.5, 4.5))
    items = sorted((float(k.split()[0]), v) for k, v in rows.items() if k != "paper")
    xs = [x for x, _ in items]
    clean = [(v["clean"] or {}).get("position_error_rms_second_half_m") for _, v in items]
    med = [(v["noisy"] or {}).get("median") for _, v in items]
    paper = rows["paper"]
    ax.semilogy(xs, 100 * _finite(clean), "o-", color="tab:blue", label="no noise")
    ax.semilogy(xs, 100 * _finite(med), "s--", color="tab:orange", label="noise: median")
    ax.axhline(100 * ((paper["clean"] or {}).get("position_error_rms_second_half_m") or math.nan), color="tab:blue",
               lw=0.8, ls=":", label="no limit, no noise")
    ax.axhline(100 * ((paper["noisy"] or {}).get("median") or math.nan), color="tab:orange", lw=0.8, ls=":",
               label="no limit, noise: median")
    whole_decades(ax)
    ax.set_xscale("log")
    ax.set_xticks(xs, [f"{x:g}" for x in xs])
    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.set_xlabel("torque limit |tau1|, |tau2| <= [N.m]")
    ax.set_ylabel("position RMS, 2nd half [cm]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    share = [100 * (v.get("tau_clipped_share") or {}).get("median", math.nan) for _, v in items]
    ax2.plot(xs, share, "o-", color="tab:red")
    ax2.set_xscale("log")
    ax2.set_xticks(xs, [f"{x:g}" for x in xs])
    ax2.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax2.set_xlabel("torque limit [N.m]")
    ax2.set_ylabel("controller samples clipped [%] (median over noisy runs)")
    ax2.grid(True, alpha=0.3)
    return save(fig, path)
