"""The numbers of ``triwheel report``: per run, per ablation variant, Monte-Carlo, robustness.

Input: {run key: {"summary", "series"}} (``runs.execute_plan``) and the plan. Output:
plain dicts and lists of floats (``report.json``); the figures read the series separately.
"""

import math

import numpy as np

from ...components.robot import RobotParameters
from ..section_v.metrics import tracking_errors
from ..section_v.scenario import ROLES

#: A clean run whose second-half position RMS exceeds this is "far off the path" (unstable in the
#: stability grid): more than half the platform's length (1.75 m), a hundred times a tracking run's.
OFF_PATH_RMS_M = 1.0
#: Percentiles of the Monte-Carlo bands over time.
BAND_PERCENTILES = (5, 50, 95)

METRICS = ("position_error_rms_second_half_m", "position_error_final_m", "settle_time_s",
           "heading_error_rms_second_half_deg",
           "steering_error_rms_second_half_deg", "heading_error_final_deg", "steering_error_final_deg")


def run_metrics(summary: dict) -> dict:
    """What the report keeps of a run's summary."""
    out = {"status": summary.get("status", "failed"), "error": summary.get("error")}
    out.update({k: summary.get(k) for k in METRICS})
    out["theta_hat_final"] = summary.get("theta_hat_final")
    out["steps"] = summary.get("steps")
    out["t_reached_s"] = summary.get("t_reached_s")
    out["cpu_time_s"] = summary.get("cpu_time_s")
    return out


def ok(m) -> bool:
    return m["status"] == "ok" and isinstance(m.get("position_error_rms_second_half_m"), float)


def errors_of(series):
    """Tracking errors (eq. 35 sign) of a series, or None if it has none."""
    if not series or len(series.get("time", ())) == 0:
        return None
    err = tracking_errors(series, ROLES)
    return err if len(err["time"]) else None


def _median(values):
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.median(values)) if values else None


def _settle_median(values):
    """Median settle time with 'never settled' counted as infinitely late (None if the median never settles)."""
    if not values:
        return None
    m = float(np.median([math.inf if v is None else v for v in values]))
    return None if math.isinf(m) else m


def ablation(metrics: dict, plan) -> dict:
    """Per variant: the clean run's metrics and the noisy runs' medians."""
    out = {}
    names = list(dict.fromkeys(r.labels["variant"] for r in plan if r.group == "ablation"))
    for name in names:
        runs = [r for r in plan if r.group == "ablation" and r.labels["variant"] == name]
        clean = [metrics[r.key] for r in runs if not r.labels["noise"]]
        noisy = [metrics[r.key] for r in runs if r.labels["noise"]]
        good = [m for m in noisy if ok(m)]
        out[name] = {
            "clean": clean[0] if clean else None,
            "noisy_seeds": [r.labels["seed"] for r in runs if r.labels["noise"]],
            "noisy_failed": len(noisy) - len(good),
            "noisy_median_rms_m": _median([m["position_error_rms_second_half_m"] for m in good]),
            "noisy_median_final_m": _median([m["position_error_final_m"] for m in good]),
            "noisy_median_settle_s": _settle_median([m["settle_time_s"] for m in good]),
            "noisy_rms_m": [m["position_error_rms_second_half_m"] for m in good],
        }
    return out


def _stats(values):
    a = np.asarray(values, float)
    if a.size == 0:
        return None
    return {"n": int(a.size), "median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "max": float(a.max()), "min": float(a.min()), "mean": float(a.mean())}


def montecarlo(metrics: dict, series: dict, plan) -> dict:
    """Statistics over the Monte-Carlo runs and percentile bands of the position error over time."""
    runs = [r for r in plan if r.group == "montecarlo"]
    good = [r for r in runs if ok(metrics[r.key])]
    rms = [metrics[r.key]["position_error_rms_second_half_m"] for r in good]
    worst = max(good, key=lambda r: metrics[r.key]["position_error_rms_second_half_m"]) if good else None
    out = {"runs": len(runs), "failed": len(runs) - len(good),
           "failed_runs": [{"seed": r.labels["seed"], "mass_factor": r.labels["mass_factor"],
                            "error": metrics[r.key]["error"]} for r in runs if not ok(metrics[r.key])],
           "seeds": [r.labels["seed"] for r in runs], "mass_factors": [r.labels["mass_factor"] for r in runs],
           "rms_m": _stats(rms),
           "final_m": _stats([metrics[r.key]["position_error_final_m"] for r in good]),
           "settled": sum(1 for r in good if metrics[r.key]["settle_time_s"] is not None),
           "settle_median_s": _settle_median([metrics[r.key]["settle_time_s"] for r in good]),
           "worst": None if worst is None else {"seed": worst.labels["seed"],
                                                "mass_factor": worst.labels["mass_factor"],
                                                "rms_m": metrics[worst.key]["position_error_rms_second_half_m"]},
           "rms_mass_correlation": None, "bands": None}
    if len(good) >= 3:
        x = [r.labels["mass_factor"] for r in good]
        out["rms_mass_correlation"] = float(np.corrcoef(x, rms)[0, 1])
    curves = [errors_of(series.get(r.key)) for r in good]
    curves = [c for c in curves if c is not None]
    if curves:
        n = min(len(c["time"]) for c in curves)
        stack = np.array([c["position"][:n] for c in curves])
        out["bands"] = {"time": curves[0]["time"][:n].tolist(), "runs": len(curves),
                        **{f"p{p}": np.percentile(stack, p, axis=0).tolist() for p in BAND_PERCENTILES}}
    return out


def stability(metrics: dict, plan, period: float = 0.01) -> dict:
    """The (mass factor, K_s2) grid: stable = the run ends and stays near the path."""
    cells = []
    for r in plan:
        if r.group != "stability":
            continue
        m = metrics[r.key]
        stable = ok(m) and m["position_error_rms_second_half_m"] <= OFF_PATH_RMS_M
        cells.append({**r.labels, "status": m["status"], "rms_m": m["position_error_rms_second_half_m"],
                      "t_reached_s": m["t_reached_s"], "stable": bool(stable), "error": m["error"]})
    I_m = RobotParameters().I_m
    gains = sorted({c["K_s2"] for c in cells})
    # single-loop estimate: unstable when the plant's I_m < T K_s2 / 2, i.e. mass factor below:
    predicted = {k: period * k / (2.0 * I_m) for k in gains}
    agree = sum(1 for c in cells if c["stable"] == (c["mass_factor"] > predicted[c["K_s2"]]))
    return {"mass_factors": sorted({c["mass_factor"] for c in cells}), "K_s2": gains, "cells": cells,
            "predicted_min_mass_factor": {f"{k:g}": v for k, v in predicted.items()},
            "agree_with_estimate": agree, "off_path_rms_m": OFF_PATH_RMS_M}


def radius(metrics: dict, plan, baseline_clean: dict) -> dict:
    rows = [{"radius_factor": 1.0, "mismatch_percent": 0.0, **_short(baseline_clean)}]
    for r in plan:
        if r.group == "radius":
            f = r.labels["radius_factor"]
            rows.append({"radius_factor": f, "mismatch_percent": round(100 * (f - 1.0), 6), **_short(metrics[r.key])})
    return {"rows": sorted(rows, key=lambda x: x["radius_factor"])}


def _short(m):
    return {k: m.get(k) for k in ("status", "position_error_rms_second_half_m", "position_error_final_m",
                                  "settle_time_s",
                                  "heading_error_final_deg", "error")}


def theta(baseline_clean: dict) -> dict:
    """Theta_hat at the end of the clean run against the plant's true Theta."""
    true = list(RobotParameters().Theta)
    final = baseline_clean.get("theta_hat_final")
    rel = None if not final else [abs(f - t) / t for f, t in zip(final, true, strict=True)]
    return {"true": true, "final": final, "relative_error": rel,
            "max_relative_error": None if rel is None else max(rel)}


def no_compensator_heading(series) -> dict | None:
    """How the heading error of the run without compensator behaves: its start and its spread after."""
    err = errors_of(series)
    if err is None:
        return None
    half = err["time"] >= err["time"][-1] / 2
    th = np.degrees(err["theta"])
    return {"initial_deg": float(th[0]), "second_half_mean_deg": float(th[half].mean()),
            "second_half_std_deg": float(th[half].std())}
