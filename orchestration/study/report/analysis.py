"""The numbers of ``triwheel report``: per run (:func:`run_metrics`, computed where the run ran), then per
study (held-out statistics, baselines, ablations, adaptation, sensitivities, robustness).

Input: {run key: metrics} and the plan. Output: plain dicts and lists of floats (``report.json``).
"""

import math
from typing import Any

import numpy as np

from ...components.robot import RobotParameters
from ..section_v.metrics import second_half, tracking_errors
from ..section_v.scenario import COMPENSATOR, CONTROLLER, ROLES
from . import plan as report_plan
from .stats import describe, paired

#: A clean run whose second-half position RMS exceeds this is "far off the path" (unstable in the
#: stability grid): more than half the platform's length (1.75 m), fifty times a tracking run's.
OFF_PATH_RMS_M = 1.0
#: Percentiles of the bands of the position error over time.
BAND_PERCENTILES = (5, 50, 95)
#: What the report keeps of a run's summary.
SUMMARY_KEYS = ("status", "error", "t_reached_s", "position_error_rms_second_half_m", "position_error_final_m",
                "settle_time_s", "heading_error_rms_second_half_deg", "steering_error_rms_second_half_deg",
                "heading_error_final_deg", "steering_error_final_deg", "theta_hat_final", "steps", "cpu_time_s")
#: The tracking columns every figure of a trajectory needs.
TRACKING_COLUMNS = ("time",) + tuple(ROLES[k] for k in ("x", "y", "theta", "phi", "x_d", "y_d", "theta_d",
                                                         "phi_d", "t_sample"))
#: The controller's columns the metrics read when a run recorded them.
TAU_DEMAND = (f"{CONTROLLER}.tau1_demand", f"{CONTROLLER}.tau2_demand")
#: ... and what the detail runs (Fig. 6, 7, internals) send back.
DETAIL_COLUMNS = (*TRACKING_COLUMNS, *ROLES["theta_hat"], f"{CONTROLLER}.s1", f"{CONTROLLER}.s2", *ROLES["tau"],
                  *TAU_DEMAND, f"{COMPENSATOR}.x_m", f"{COMPENSATOR}.y_m")


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def run_metrics(summary: dict, data: dict | None, t_start: float, t_end: float) -> dict[str, Any]:
    """What the report keeps of one run: the summary's figures and, from its recorded columns
    (``data``: {column: array}), the shape of its error over the second half:

    - ``heading_error_std_second_half_deg``: the swing of the heading error about its mean;
    - ``error_drift``: sum |e_k+1 - e_k| / sum |p_d,k+1 - p_d,k| with e = p_d - p the error
      vector: 0 when the robot moves as the reference does (a path parallel to it), |1 - s| for
      a copy scaled by s about any point;
    - Theta_hat4's minimum, the share of samples where M(Theta_hat) is not positive definite;
    - torque peaks and the share of controller samples where a limit clipped the torque.
    """
    out: dict[str, Any] = {k: summary.get(k) for k in SUMMARY_KEYS}
    out["status"] = summary.get("status", "failed")
    if data is None or ROLES["x"] not in data or len(data["time"]) == 0:
        return out
    th = [np.asarray(data[c]) for c in ROLES["theta_hat"] if c in data]
    if len(th) == 4 and len(th[0]):
        out["theta_hat4_min"] = float(th[3].min())
        out["mass_matrix_indefinite_share"] = float(np.mean(~_positive_definite(np.asarray(data[ROLES["phi"]]), *th)))
    if ROLES["tau"][0] in data:
        tau = np.abs(np.vstack([data[c] for c in ROLES["tau"]]))
        out["tau_peak_Nm"] = [float(v) for v in tau.max(axis=1)]
        if TAU_DEMAND[0] in data:
            demand = np.vstack([data[c] for c in TAU_DEMAND])
            out["tau_demand_peak_Nm"] = [float(v) for v in np.abs(demand).max(axis=1)]
            clipped = np.any(np.vstack([data[c] for c in ROLES["tau"]]) != demand, axis=0)
            out["tau_clipped_share"] = float(np.mean(clipped))
    if out["status"] != "ok":
        return out
    err = tracking_errors(data, ROLES)
    half = second_half(err["time"], t_start, t_end)
    if not half.any() or not np.isfinite(err["position"][half]).all():
        return out
    heading = np.degrees(err["theta"][half])
    out["heading_error_std_second_half_deg"] = float(heading.std())
    ex, ey = err["x"][half], err["y"][half]
    fresh = np.abs(np.asarray(data["time"]) - np.asarray(data[ROLES["t_sample"]])) <= 1e-9
    xd, yd = np.asarray(data[ROLES["x_d"]])[fresh][half], np.asarray(data[ROLES["y_d"]])[fresh][half]
    travelled = float(np.sum(np.hypot(np.diff(xd), np.diff(yd))))
    out["error_drift"] = float(np.sum(np.hypot(np.diff(ex), np.diff(ey)))) / travelled if travelled > 0 else None
    out["error_mean_second_half_m"] = float(np.hypot(ex, ey).mean())
    return out


def _positive_definite(phi, t1, t2, t3, t4) -> np.ndarray:
    """Per sample: M(y) of eq. (31) with Theta_hat in place of Theta positive definite at the steering
    angle of that sample (M22 = Theta4 > 0 and det M > 0)."""
    eta = RobotParameters().eta_a
    s, c = np.sin(phi), np.cos(phi)
    m11 = t1 * s * s + t2 * c * c + t3
    return (t4 > 0) & (m11 * t4 - (eta * t4 * s) ** 2 > 0)


def errors_of(series: dict | None) -> dict | None:
    """Tracking errors (eq. 35 sign) of a series, or None if it has none."""
    if not series or len(series.get("time", ())) == 0:
        return None
    err = tracking_errors(series, ROLES)
    return err if len(err["time"]) else None


def position_error_series(data: dict) -> list[float]:
    """|position error| at the compensator's samples (the bands of the held-out runs)."""
    return [float(v) for v in tracking_errors(data, ROLES)["position"]]


def ok(m: dict | None) -> bool:
    """True if a run reached its stop time with a second-half RMS."""
    return m is not None and m["status"] == "ok" and isinstance(m.get("position_error_rms_second_half_m"), float)


def rms_of(m: dict | None) -> float:
    """Second-half position RMS; a failed run counts as infinitely far off."""
    return float(m["position_error_rms_second_half_m"]) if m is not None and ok(m) else math.inf


def _runs(plan, group, **labels):
    return [r for r in plan if r.group == group and all(r.labels.get(k) == v for k, v in labels.items())]


def _clean_and_noisy(metrics, runs) -> tuple:
    clean = next((metrics[r.key] for r in runs if r.labels["seed"] is None), None)
    noisy = [(r.labels["seed"], metrics[r.key]) for r in runs if r.labels["seed"] is not None]
    return clean, noisy


def _variant(metrics, runs, reference=None, extra=("heading_error_std_second_half_deg",)) -> dict[str, Any]:
    """A variant's clean run and noisy statistics, paired with ``reference`` ({seed: metrics}) if given."""
    clean, noisy = _clean_and_noisy(metrics, runs)
    out: dict[str, Any] = {"clean": clean, "seeds": [s for s, _ in noisy],
                           "rms_m": [rms_of(m) for _, m in noisy], "noisy": describe([rms_of(m) for _, m in noisy])}
    for key in extra:
        values = [m.get(key) for _, m in noisy]
        out[key] = describe([math.inf if v is None else v for v in values]) if values else None
    if reference is not None and noisy:
        ref = [rms_of(reference.get(s)) for s, _ in noisy]
        out["paired_rms"] = paired([rms_of(m) for _, m in noisy], ref, ("variant", "reference"))
    return out


def heldout(metrics: dict, plan) -> dict[str, Any]:
    """Per law: the clean run, the held-out seeds' second-half RMS (per seed and described)."""
    out: dict[str, Any] = {}
    for law in report_plan.LAWS:
        out[law] = _variant(metrics, _runs(plan, "heldout", law=law), extra=())
    return out


def fuzzy_reference(metrics: dict, plan) -> dict:
    """{seed: metrics} of the held-out fuzzy runs (the paper's controller), and the clean one under None."""
    return {r.labels["seed"]: metrics[r.key] for r in _runs(plan, "heldout", law="fuzzy")}


def baselines(held: dict) -> dict[str, Any]:
    """Each baseline against the fuzzy compensator, seed by seed on the held-out seeds."""
    fuzzy = held["fuzzy"]
    out: dict[str, Any] = {}
    for law in report_plan.LAWS[1:]:
        b = held[law]
        cmp = paired(b["rms_m"], fuzzy["rms_m"], (law, "fuzzy"))
        assert cmp is not None
        out[law] = {"noisy": b["noisy"], "clean": b["clean"], "paired_rms": cmp,
                    "wins": cmp[f"{law}_lower"], "losses": cmp["fuzzy_lower"], "p_value": cmp["p_value"],
                    "median_difference_m": cmp["median_difference"]}
    return out


def ablation(metrics: dict, plan) -> dict[str, Any]:
    ref = fuzzy_reference(metrics, plan)
    return {name: _variant(metrics, _runs(plan, "ablation", variant=name), ref) for name in report_plan.ABLATIONS}


def adaptation(metrics: dict, plan) -> dict[str, Any]:
    """Every (plant, gain, estimate) cell, adaptive against frozen per (plant, gain), and pooled over plants."""
    cells: dict[str, Any] = {}
    for plant in report_plan.PLANTS:
        for gain in report_plan.GAINS:
            pair = {}
            for est in report_plan.ESTIMATES:
                runs = _runs(plan, "adaptation", plant=plant, gain=gain, estimate=est)
                if not runs:                        # nominal, paper, adaptive: the held-out fuzzy runs
                    runs = [r for r in _runs(plan, "heldout", law="fuzzy")
                            if r.labels["seed"] is None or r.labels["seed"] in _adaptation_seeds(plan)]
                pair[est] = _variant(metrics, runs, extra=())
            cmp = paired(pair["adaptive"]["rms_m"], pair["frozen"]["rms_m"], ("adaptive", "frozen"))
            cells[f"{plant} / {gain}"] = {"plant": plant, "gain": gain, **pair, "paired_rms": cmp}
    pooled = {}
    for gain in report_plan.GAINS:
        a: list[float] = sum((c["adaptive"]["rms_m"] for c in cells.values() if c["gain"] == gain), [])
        f: list[float] = sum((c["frozen"]["rms_m"] for c in cells.values() if c["gain"] == gain), [])
        pooled[gain] = paired(a, f, ("adaptive", "frozen"))
    return {"cells": cells, "pooled": pooled}


def _adaptation_seeds(plan) -> set:
    return {r.labels["seed"] for r in plan if r.group == "adaptation" and r.labels["seed"] is not None}


def sensitivity(metrics: dict, plan) -> dict[str, Any]:
    """Per sensitivity: the paper's setting (the held-out fuzzy runs on the same seeds) and each value."""
    ref = fuzzy_reference(metrics, plan)
    seeds = sorted({r.labels["seed"] for r in plan if r.group == "sensitivity" and r.labels["seed"] is not None})
    paper_runs = [r for r in _runs(plan, "heldout", law="fuzzy")
                  if r.labels["seed"] is None or r.labels["seed"] in seeds]
    paper = _variant(metrics, paper_runs, extra=())
    out: dict[str, Any] = {}
    for name in dict.fromkeys(r.labels["sensitivity"] for r in plan if r.group == "sensitivity"):
        values = list(dict.fromkeys(r.labels["value"] for r in _runs(plan, "sensitivity", sensitivity=name)))
        rows = {"paper": paper}
        for value in values:
            runs = _runs(plan, "sensitivity", sensitivity=name, value=value)
            rows[value] = _variant(metrics, runs, ref, extra=())
            clipped = [metrics[r.key].get("tau_clipped_share") for r in runs]
            if any(c is not None for c in clipped):
                rows[value]["tau_clipped_share"] = describe([c for c in clipped if c is not None])
        out[name] = rows
    baselines_tf = out.get("t_f, baselines", {})
    baselines_tf.pop("paper", None)             # compared with the fuzzy law at the same t_f instead
    for value, row in baselines_tf.items():
        law, t_f = value.split(", ")
        fuzzy = out.get("t_f", {}).get(t_f)
        if fuzzy is not None:
            row["paired_rms"] = paired(row["rms_m"], fuzzy["rms_m"], (law, "fuzzy"))
    return out


def stability(metrics: dict, plan, period: float = 0.01) -> dict[str, Any]:
    """The (mass factor, K_s2) grid: stable = the run ends and stays near the path."""
    cells = []
    for r in _runs(plan, "stability"):
        m = metrics[r.key]
        stable = ok(m) and m["position_error_rms_second_half_m"] <= OFF_PATH_RMS_M
        cells.append({"mass_factor": r.labels["mass_factor"], "K_s2": r.labels["K_s2"], "status": m["status"],
                      "rms_m": m.get("position_error_rms_second_half_m"), "t_reached_s": m.get("t_reached_s"),
                      "stable": bool(stable), "error": m.get("error")})
    I_m = RobotParameters().I_m
    gains = sorted({c["K_s2"] for c in cells})
    # single-loop estimate: unstable when the plant's I_m < T K_s2 / 2, i.e. mass factor below:
    predicted = {k: period * k / (2.0 * I_m) for k in gains}
    agree = sum(1 for c in cells if c["stable"] == (c["mass_factor"] > predicted[c["K_s2"]]))
    return {"mass_factors": sorted({c["mass_factor"] for c in cells}), "K_s2": gains, "cells": cells,
            "predicted_min_mass_factor": {f"{k:g}": v for k, v in predicted.items()},
            "agree_with_estimate": agree, "off_path_rms_m": OFF_PATH_RMS_M}


def radius(metrics: dict, plan, nominal_clean: dict) -> dict[str, Any]:
    rows = [{"radius_factor": 1.0, "mismatch_percent": 0.0, **_short(nominal_clean)}]
    for r in _runs(plan, "radius"):
        f = r.labels["radius_factor"]
        rows.append({"radius_factor": f, "mismatch_percent": round(100 * (f - 1.0), 6), **_short(metrics[r.key])})
    return {"rows": sorted(rows, key=lambda x: x["radius_factor"])}


def _short(m):
    return {k: m.get(k) for k in ("status", "position_error_rms_second_half_m", "position_error_final_m",
                                  "settle_time_s", "heading_error_final_deg", "error")}


def theta(clean: dict) -> dict[str, Any]:
    """Theta_hat of the clean run against the plant's true Theta; Theta_hat4's sign."""
    true = list(RobotParameters().Theta)
    final = clean.get("theta_hat_final")
    rel = None if not final else [abs(f - t) / t for f, t in zip(final, true, strict=True)]
    return {"true": true, "final": final, "relative_error": rel,
            "max_relative_error": None if rel is None else max(rel),
            "theta_hat4_min": clean.get("theta_hat4_min"),
            "mass_matrix_indefinite_share": clean.get("mass_matrix_indefinite_share")}


def bands(series: list) -> dict[str, Any] | None:
    """Percentile bands over time of the |position error| series of several runs (same sample times)."""
    curves = [np.asarray(s) for s in series if s]
    if not curves:
        return None
    n = min(len(c) for c in curves)
    stack = np.array([c[:n] for c in curves])
    return {"runs": len(curves), **{f"p{p}": np.percentile(stack, p, axis=0).tolist() for p in BAND_PERCENTILES}}


def same_bits(a: dict | None, b: dict | None, columns) -> bool:
    """True if two runs' series hold the same floats, column by column, bit for bit."""
    if not a or not b:
        return False
    return all(c in a and c in b and np.asarray(a[c]).tobytes() == np.asarray(b[c]).tobytes() for c in columns)
