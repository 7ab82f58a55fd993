"""The claims of ``triwheel report``: each a test with a threshold and its reason, applied to the runs
that make the claim and, the same test, to a falsifier that must fail it.

A row: ``{id, source, quote, test, reason, result, holds, falsifier, falsifier_result,
falsifier_holds}``. ``source`` is "paper" (``quote`` is the paper's sentence) or "check" (a check of
the code: the lemmas, eq. (40), the FMUs against the in-process models). A claim is shown when it
holds and its falsifier does not. Nothing here is typed in but the thresholds, each with its reason.
"""

import math
from collections.abc import Callable
from typing import Any

from ..text import length, number
from . import plan as report_plan
from .analysis import OFF_PATH_RMS_M, ok
from .stats import ALPHA, significant_lower

#: Clean run, final errors: position 1 cm (the 10 m initial error down 1000 times: three decades),
#: heading and steering 0.5 deg (the 45 deg initial heading error down 90 times).
FINAL_POSITION_M, FINAL_ANGLE_DEG = 0.01, 0.5
#: The sensor's own position error: 10 cm on x and y, so sqrt(2) x 10 cm RMS (Sec. V).
SENSOR_RMS_M = math.sqrt(2) * 0.10
#: The sensor's heading noise, one standard deviation (Sec. V) [deg].
SENSOR_HEADING_DEG = 5.0
#: "Significantly reduce": at least halve.
LOS_FACTOR = 2.0
#: "Parallel": off the path by at least 5 position sigmas, aligned with it to a heading sigma, and the
#: error vector changing by at most a quarter of the distance the reference covers (0 for a shifted
#: copy of the reference, 1/2 for a copy 1.5 times its size).
PARALLEL_MIN_M, PARALLEL_MAX_DRIFT = 0.5, 0.25
#: "Zig-zag": the heading swings wider than one sigma of the sensor's heading noise, in a clean run,
#: while the robot stays within 1 m of the path (it swings about it, it has not left it).
ZIGZAG_MIN_STD_DEG, ZIGZAG_MAX_M = SENSOR_HEADING_DEG, 1.0
#: "Not tracked": 10 % of the 10 m start error remains.
NOT_TRACKED_M = 1.0
#: "Accommodates uncertain parameters": at a tenth of the paper's spin gain, the clean error of any
#: plant condition at most half again that of the nominal plant at the paper's gains.
ADAPTATION_FACTOR = 1.5
#: The paper's rates [Hz]: compensator, controller, plant (Sec. V).
PAPER_RATES_HZ = {"KinematicCompensator": 10.0, "DynamicController": 100.0, "Plant": 1000.0}


def _cm(v) -> str:
    return length(v, 4)


def _deg(v) -> str:
    return "n/a" if v is None else f"{number(v)} deg"


def row(cid: str, source: str, quote: str | None, test: str, reason: str, subject: Any, falsifier: str,
        counter: Any, judge: Callable[[Any], tuple[bool, str]]) -> dict[str, Any]:
    """A claim: ``judge`` (the test) applied to ``subject`` and to the falsifier's ``counter``."""
    holds, result = judge(subject)
    f_holds, f_result = judge(counter)
    return {"id": cid, "source": source, "quote": quote, "test": test, "reason": reason, "result": result,
            "holds": bool(holds), "falsifier": falsifier, "falsifier_result": f_result,
            "falsifier_holds": bool(f_holds), "shown": bool(holds and not f_holds)}


def _failed(m) -> str:
    """'failed at t = ... s' (the error's first clause), or 'missing'."""
    if not m:
        return "missing"
    error = str(m.get("error") or "")
    why = " (diverged)" if "diverged" in error else (f": {error[:60]}" if error else "")
    return f"{m.get('status')} at t = {number(m.get('t_reached_s'))} s{why}"


def _final(m) -> tuple[bool, str]:
    if not ok(m) or m.get("position_error_final_m") is None:
        return False, _failed(m)
    p, h, s = m["position_error_final_m"], m["heading_error_final_deg"], m["steering_error_final_deg"]
    holds = p < FINAL_POSITION_M and abs(h) < FINAL_ANGLE_DEG and abs(s) < FINAL_ANGLE_DEG
    return holds, f"final position {_cm(p)}, heading {_deg(h)}, steering {_deg(s)}"


def _noise(d) -> tuple[bool, str]:
    if not d:
        return False, "no runs"
    ci = d["median_ci95"] or [math.inf, math.inf]
    holds = d["failed"] == 0 and ci[1] < SENSOR_RMS_M and d["p95"] < SENSOR_RMS_M and d["worst"] < OFF_PATH_RMS_M / 2
    return holds, (f"{d['n']} seeds, {d['failed']} failed: median {_cm(d['median'])} (95 % interval "
                   f"{_cm(ci[0])} - {_cm(ci[1])}), p95 {_cm(d['p95'])}, worst {_cm(d['worst'])}")


def _rates(m) -> tuple[bool, str]:
    m, configured = m
    steps, t = m.get("steps") or {}, m.get("t_reached_s") or 0.0
    rates = {k: steps.get(k, 0) / t if t else 0.0 for k in configured}
    at_rates = all(abs(rates[k] - configured[k]) < 1e-6 * configured[k] for k in configured)
    holds, text = _final(m)
    text = ("steps per second " + ", ".join(f"{k} {number(v)}" for k, v in rates.items())
            + f" up to t = {number(t)} s; " + text)
    return holds and at_rates, text


def _reduces(pair) -> tuple[bool, str]:
    a, b = pair                                  # with, without (each a variant of analysis._variant)
    ca, cb = (a["clean"] or {}).get("position_error_rms_second_half_m"), \
        (b["clean"] or {}).get("position_error_rms_second_half_m")
    cmp = a.get("paired")
    ratio = None
    if a["noisy"] and b["noisy"] and b["noisy"]["median"] > 0:
        ratio = a["noisy"]["median"] / b["noisy"]["median"]
    holds = (ca is not None and cb is not None and ca * LOS_FACTOR <= cb and ratio is not None
             and ratio * LOS_FACTOR <= 1.0 and significant_lower(cmp))
    p = None if not cmp else cmp["p_value"]
    return holds, (f"clean {_cm(ca)} against {_cm(cb)}; noisy median {_cm((a['noisy'] or {}).get('median'))} "
                   f"against {_cm((b['noisy'] or {}).get('median'))}, lower on "
                   f"{cmp['variant_lower'] if cmp else 'n/a'} of {cmp['n'] if cmp else 'n/a'} seeds, "
                   f"p = {number(p) if p is not None else 'n/a'}")


def _parallel(m) -> tuple[bool, str]:
    if not ok(m) or m.get("error_drift") is None:
        return False, f"{(m or {}).get('status', 'missing')}"
    e, d, h = m["error_mean_second_half_m"], m["error_drift"], m["heading_error_rms_second_half_deg"]
    holds = e >= PARALLEL_MIN_M and h <= SENSOR_HEADING_DEG and d <= PARALLEL_MAX_DRIFT
    return holds, f"mean |error| {_cm(e)}, heading RMS {_deg(h)}, error drift {number(d)}"


def _zigzag(m) -> tuple[bool, str]:
    if not ok(m) or m.get("heading_error_std_second_half_deg") is None:
        return False, f"{(m or {}).get('status', 'missing')}"
    s, e = m["heading_error_std_second_half_deg"], m["error_mean_second_half_m"]
    return s >= ZIGZAG_MIN_STD_DEG and e <= ZIGZAG_MAX_M, f"heading swing (std) {_deg(s)}, mean |error| {_cm(e)}"


def _not_tracked(m) -> tuple[bool, str]:
    r = (m or {}).get("position_error_rms_second_half_m")
    return r is not None and r >= NOT_TRACKED_M, f"second-half RMS {_cm(r)}"


def _accommodates(subject) -> tuple[bool, str]:
    cells, nominal = subject
    limit = ADAPTATION_FACTOR * nominal
    values = {plant: (c["clean"] or {}).get("position_error_rms_second_half_m") for plant, c in cells.items()}
    holds = all(v is not None and v <= limit for v in values.values())
    return holds, ", ".join(f"{p} {_cm(v)}" for p, v in values.items()) + f" (limit {_cm(limit)})"


def _lemma1(c) -> tuple[bool, str]:
    return c["passed"], (f"smallest eigenvalue {number(c['min_eigenvalue'])} kg.m2, "
                         f"asymmetry {number(c['max_asymmetry'])}")


def _lemma2(c) -> tuple[bool, str]:
    return c["passed"], f"max|Pi + Pi'| / max|Pi| = {number(c['relative'])}"


def _lyapunov(c) -> tuple[bool, str]:
    return c["passed"], f"largest relative residual {number(c['max_relative_residual'])} over {c['states']} states"


def _same_bits(c) -> tuple[bool, str]:
    return all(c.values()), ", ".join(f"{k}: {'same bits' if v else 'differs'}" for k, v in c.items())


def evaluate(numbers: dict) -> list[dict[str, Any]]:
    """The claims from the report's numbers (the dict written to report.json)."""
    held, ab, ad, sens, checks = (numbers["laws"], numbers["ablation"], numbers["adaptation"],
                                  numbers["sensitivity"], numbers["checks"])
    fuzzy_clean = held["fuzzy"]["clean"]
    rows = []
    rows.append(row(
        "errors_to_zero", "paper",
        "It is seen that not only the errors of the privileged coordinates, but also those of the non-privileged "
        "coordinates, in the set of system variables are driven asymptotically to zero.",
        f"clean Section V run: final |position error| < {_cm(FINAL_POSITION_M)}, |heading| and |steering| errors "
        f"< {_deg(FINAL_ANGLE_DEG)}",
        "the 10 m start error down 1000 times (three decades on the log panel), the 45 deg heading error 90 times",
        fuzzy_clean, "the compensator off (every consequent ZE)", ab["compensator off"]["clean"], _final))
    tf_last = f"{report_plan.T_F_VALUES_S[-1]:g} s"
    rows.append(row(
        "noise", "paper",
        "Furthermore, simulations were also conducted in the presence of sensor errors, such as 10 cm in position "
        "and 5° in angle, for which the hierarchical controller works quite well.",
        f"held-out seeds: no failed run, the 95 % interval of the median second-half RMS and the 95th percentile "
        f"below {_cm(SENSOR_RMS_M)}, the worst below {_cm(OFF_PATH_RMS_M / 2)}",
        f"{_cm(SENSOR_RMS_M)} is the sensor's own error (sqrt(2) x 10 cm): the robot is nearer the path than its "
        "measurement is to the robot, for 95 % of the seeds, and no run leaves the path; not the targets the "
        "membership functions were chosen for",
        held["fuzzy"]["noisy"], f"the same controller with the path run in t_f = {tf_last}",
        sens["t_f"][tf_last]["noisy"], _noise))
    fmu = numbers["fmu"]
    rows.append(row(
        "multirate", "paper",
        "It shall be shown later by simulation that the proposed hierarchical controller with different sampling "
        "rates is feasible.",
        "through the FMUs, each stepping at its own rate (steps counted against the rates set): the clean run "
        "reaches t_end and meets the test of errors_to_zero",
        "the rates are the claim (10 Hz, 100 Hz, 1 kHz in Sec. V); feasible = the co-simulation at those rates "
        "tracks",
        (fmu["clean"], PAPER_RATES_HZ), "the FMUs with the controller at 50 Hz",
        (fmu["controller_50hz"], {**PAPER_RATES_HZ, "DynamicController": 50.0}), _rates))
    paper_few = sens["t_f"]["paper"]
    rows.append(row(
        "line_of_sight", "paper", "Its inclusion in the algorithm here can significantly reduce the steady-state "
        "errors.",
        f"second-half RMS with the line of sight at most 1/{LOS_FACTOR:g} of that without it (removed from Delta "
        f"omega, Delta v unchanged): clean, and noisy median with the lower RMS on most seeds, Wilcoxon p < {ALPHA:g}",
        "'significantly' read as at least halving, and not by chance over the seeds",
        ({**paper_few, "paired": _reverse(ab["no line of sight in Delta omega"].get("paired_rms"))},
         ab["no line of sight in Delta omega"]),
        "the same test on a change that should not matter: the controller at 200 Hz against the paper's",
        (_as_with(sens["controller rate"]["200 Hz"]), paper_few), _reduces))
    rows.append(row(
        "parallel_path", "paper",
        "This is because if only θ_e is considered, the line-of-sight angle can not be adjusted and the vehicle "
        "may trace a trajectory parallel to the reference one.",
        f"clean run: second half, mean |error| >= {_cm(PARALLEL_MIN_M)}, heading RMS <= {_deg(SENSOR_HEADING_DEG)}, "
        f"error drift <= {PARALLEL_MAX_DRIFT:g}",
        "off the path by 5 sensor sigmas, aligned with it to one, and moving as the reference moves: the error "
        "drift sum|e_k+1 - e_k| / sum|p_d,k+1 - p_d,k| is 0 for a shifted copy of the reference, 1/2 for a copy "
        "1.5 times its size",
        ab["no line of sight in Delta omega"]["clean"], "the line of sight removed from Delta v too",
        ab["no line of sight at all"]["clean"], _parallel))
    rows.append(row(
        "zig_zag", "paper",
        "On the other hand, if only ϑ_e is included, the compensated value $\\Delta \\omega$ may exhibit a chattering "
        "phenomenon, which may lead to zig-zag motions of the vehicle.",
        f"clean run: second-half heading error's standard deviation >= {_deg(ZIGZAG_MIN_STD_DEG)}, mean |error| "
        f"<= {_cm(ZIGZAG_MAX_M)}",
        "without noise, a heading that swings wider than the sensor's heading noise (one sigma) about a path the "
        "robot still follows",
        ab["line of sight only"]["clean"], "the paper's controller (heading error and line of sight)", fuzzy_clean,
        _zigzag))
    rows.append(row(
        "no_compensator", "paper",
        "However, the desired $\\mathbf{z}_d(t)$ may not be tracked if the initial condition is not perfect, or "
        "disturbances occur during the motion without taking (16) into consideration.",
        f"clean run with Delta u = 0 (every consequent ZE): second-half RMS >= {_cm(NOT_TRACKED_M)}",
        "10 % of the 10 m start error: the robot has not come back",
        ab["compensator off"]["clean"], "the paper's controller", fuzzy_clean, _not_tracked))
    gain = report_plan.REDUCED_GAIN
    cells = {k: c for k, c in ad["cells"].items() if c["gain"] == gain}
    nominal_rms = (fuzzy_clean or {}).get("position_error_rms_second_half_m") or math.inf
    rows.append(row(
        "adaptation", "paper",
        "A fuzzy logic system is used to implement the kinematic compensator, and an adaptive sliding-mode "
        "controller is adopted in the dynamic level to accommodate uncertain parameters.",
        f"K_s1 = {report_plan.REDUCED_K_S1:g} N.m.s (a tenth of the paper's), clean runs of the plant nominal, "
        f"masses x 0.8 and x 1.2, payloads +20 and +40 kg: every second-half RMS at most {ADAPTATION_FACTOR:g} "
        "times the nominal plant's at the paper's gains",
        "at the paper's gains the sliding term alone tracks (see the adaptation table); with a weaker one the "
        "estimate must do the work: the unknown parameters may cost half again the nominal error, not more",
        ({c["plant"]: c["adaptive"] for c in cells.values()}, nominal_rms),
        f"the estimate frozen at Theta_hat(0) (Gamma = {report_plan.FROZEN_GAMMA:g}), same gains and plants",
        ({c["plant"]: c["frozen"] for c in cells.values()}, nominal_rms), _accommodates))
    rows.append(row(
        "lemma1", "check",
        "Lemma 1: $\\mathbf{M}(\\mathbf{y})$ is an $m \\times m$ positive-definite symmetric matrix.",
        f"on {checks['lemma1']['grid_points']} values of phi in [-pi, pi]: M(Theta_true) exactly symmetric, smallest "
        "eigenvalue > 0", "a positive-definite matrix has a positive smallest eigenvalue; M is built symmetric",
        checks["lemma1"], "the same test on M(Theta_hat(t_end)) of the clean run (an estimate, not the plant)",
        checks["lemma1_falsifier"], _lemma1))
    rows.append(row(
        "lemma2", "check",
        "Lemma 2: The matrix $\\mathbf{\\Pi} = \\dot{\\mathbf{M}}(\\mathbf{y}) - 2\\mathbf{C}(\\mathbf{y}, "
        "\\dot{\\mathbf{y}})$ is skew-symmetric.",
        f"on a {checks['lemma2']['grid_points']}-point grid of (phi, u2): max|Pi + Pi'| <= "
        f"{number(checks['lemma2']['tolerance'])} max|Pi|, Mdot by central differences",
        "the central difference's error (h = 1e-6: truncation 1e-12, rounding 2e-10) with a margin of 5000",
        checks["lemma2"], "the same test with C_11 missing the paper's factor 0.5", checks["lemma2_falsifier"],
        _lemma2))
    rows.append(row(
        "lyapunov", "check",
        "one can show by Lyapunov analysis [24] that $\\mathbf{u} \\rightarrow \\mathbf{u}_c$ and $\\mathbf{y} "
        "\\rightarrow \\mathbf{y}_c$ asymptotically.",
        f"on {checks['lyapunov']['states']} random states: V = 1/2 s'Ms + 1/2 Theta_tilde' Gamma Theta_tilde has "
        f"|V_dot + s'K_s s| <= {number(checks['lyapunov']['tolerance'])} x its largest term",
        "Theta_hat_dot is read off one forward-Euler step of the block (rounding ~1e-10), a margin of 100",
        checks["lyapunov"], "the same test with Gamma read as a direct gain (Theta_hat_dot = -Gamma Delta' s)",
        checks["lyapunov_falsifier"], _lyapunov))
    oracle = numbers["oracle"]
    rows.append(row(
        "fmu_equals_in_process", "check", None,
        "every column the detail runs record (every 10 ms) is the same float, bit for bit, through the FMUs and "
        "in process: the clean run and the first held-out seed",
        "the statistics run in process: they stand for the FMUs only if both give the same bits",
        oracle["same"], f"the in-process clean run with the plant's m_p changed by {report_plan.ORACLE_PERTURBATION:g}"
        " (relative) against the FMU clean run", oracle["perturbed"], _same_bits))
    return rows


def _reverse(cmp):
    """A paired comparison of (variant, reference) seen from the reference."""
    if not cmp:
        return cmp
    return {**cmp, "names": ["variant", "reference"], "variant_lower": cmp["reference_lower"],
            "reference_lower": cmp["variant_lower"],
            "median_difference": None if cmp["median_difference"] is None else -cmp["median_difference"]}


def _as_with(variant):
    """A sensitivity value as the 'with' side of _reduces: its paired comparison against the paper's."""
    return {**variant, "paired": variant.get("paired_rms")}


def claims_text(claims) -> str:
    """The claims in short, one line each."""
    width = max(len(c["id"]) for c in claims)
    lines = [f"{'SHOWN' if c['shown'] else 'NOT SHOWN':9s}  {c['id']:<{width}}  holds: {c['result']}; falsifier "
             f"{'holds too' if c['falsifier_holds'] else 'fails'}: {c['falsifier_result']}" for c in claims]
    shown = sum(c["shown"] for c in claims)
    return "\n".join(lines) + f"\nclaims: {shown} of {len(claims)} shown (holds, and its falsifier fails)\n"
