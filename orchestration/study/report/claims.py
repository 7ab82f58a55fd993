"""The claims table of ``triwheel report``: each claim, its threshold and reason, what the runs show.

Every row is computed from the report's numbers (``report_analysis``, ``report_checks``);
nothing here is typed in but the thresholds, each with its reason.
"""

import math

#: Clean run, final errors: position 1 cm (the 10 m initial error down 1000 x: three decades on
#: the log panel), heading and steering 0.5 deg (the 45 deg initial heading error down 90 x).
FINAL_POSITION_M, FINAL_ANGLE_DEG = 0.01, 0.5
#: Sensor noise of Sec. V: 10 cm on x and y, so the measured position is off by sqrt(2) 10 cm =
#: 14.1 cm RMS. "Works quite well" read as: the true error stays well below what the sensor sees,
#: median second-half RMS <= 8.5 cm (0.6 of it) and 95th percentile <= 13 cm (below it), no run lost.
NOISY_MEDIAN_M, NOISY_P95_M = 0.085, 0.13
SENSOR_RMS_M = math.sqrt(2) * 0.10
#: "Significantly reduce the steady-state errors": with the line-of-sight input the second-half
#: RMS is at most half the RMS without it, clean and noisy (median).
LOS_FACTOR = 2.0
#: "Parallel to the reference": the position error stays above 5 sensor sigmas (0.5 m) in the
#: second half while the heading error is within one sensor sigma (5 deg) RMS.
PARALLEL_MIN_M, PARALLEL_MAX_HEADING_DEG = 0.5, 5.0
#: No compensator: the robot does not come back, second-half RMS >= 1 m (10 % of the start error).
NO_COMPENSATOR_MIN_M = 1.0
#: Theta_hat "need not converge": some entry ends more than 10 % away from the true value.
THETA_OFF = 0.10
#: Plant-mass uncertainty accommodated: the RMS does not follow the mass factor, |r| <= 0.5.
MASS_CORRELATION_MAX = 0.5


def _f(v, unit="", digits=3):
    if v is None:
        return "n/a"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return f"{v:.{digits}g}{unit}"


def _cm(v):
    return "n/a" if v is None else f"{100 * v:.3g} cm"


def _claim(cid, source, claim, threshold, shown, passed):
    return {"id": cid, "source": source, "claim": claim, "threshold": threshold, "shown": shown,
            "passed": bool(passed)}


def evaluate(numbers: dict) -> list:
    """The claims table from the report's numbers (the dict written to report.json)."""
    ab, mc, checks, th = numbers["ablation"], numbers["montecarlo"], numbers["checks"], numbers["theta"]
    base = ab["baseline"]["clean"]
    rows = []

    fin = [base.get(k) for k in ("position_error_final_m", "heading_error_final_deg", "steering_error_final_deg")]
    good = base["status"] == "ok" and None not in fin
    rows.append(_claim(
        "errors_to_zero", "Sec. V, Fig. 7",
        "The errors of x_r, y_r, theta and phi are driven asymptotically to zero.",
        f"clean run, final |position error| < {_cm(FINAL_POSITION_M)}, |heading|, |steering| < {FINAL_ANGLE_DEG} deg",
        f"final {_cm(fin[0])}, heading {_f(fin[1], ' deg')}, steering {_f(fin[2], ' deg')}; "
        f"settled below 0.2 m at {_f(base.get('settle_time_s'), ' s')}",
        good and fin[0] < FINAL_POSITION_M and abs(fin[1]) < FINAL_ANGLE_DEG and abs(fin[2]) < FINAL_ANGLE_DEG))

    rms = mc.get("rms_m") or {}
    rows.append(_claim(
        "noise", "Sec. V",
        "With 10 cm / 5 deg sensor errors the hierarchical controller works quite well.",
        f"Monte-Carlo (seeds > 10000, plant masses x U(0.7, 1.3)): no failed run, median second-half RMS "
        f"<= {_cm(NOISY_MEDIAN_M)}, 95th percentile <= {_cm(NOISY_P95_M)} (the sensor's own error is "
        f"{_cm(SENSOR_RMS_M)} RMS)",
        f"{mc['runs']} runs, {mc['failed']} failed; median {_cm(rms.get('median'))}, p95 {_cm(rms.get('p95'))}, "
        f"worst {_cm(rms.get('max'))}",
        mc["failed"] == 0 and rms.get("median") is not None and rms["median"] <= NOISY_MEDIAN_M
        and rms["p95"] <= NOISY_P95_M))

    steps = base.get("steps") or {}
    noisy_base = ab["baseline"]["noisy_median_rms_m"]
    t = base.get("t_reached_s") or 0.0
    rates = {k: (v / t if t else None) for k, v in steps.items()}
    rates_ok = (steps and abs(rates.get("KinematicCompensator", 0) - 10) < 1e-6
                and abs(rates.get("DynamicController", 0) - 100) < 1e-6 and abs(rates.get("Plant", 0) - 1000) < 1e-6)
    rows.append(_claim(
        "multirate", "Sec. IV-A, V",
        "Compensator, controller and plant at 10 Hz, 100 Hz and 1 kHz are feasible.",
        f"the baseline ran at those rates (steps counted), its clean run meets the first claim and its noisy "
        f"runs' median RMS is below the sensor's error ({_cm(SENSOR_RMS_M)})",
        "steps per second " + ", ".join(f"{k} {_f(v)}" for k, v in rates.items()) + f"; noisy median {_cm(noisy_base)}",
        bool(rates_ok) and rows[0]["passed"] and noisy_base is not None and noisy_base < SENSOR_RMS_M))

    nl = ab["no_line_of_sight"]
    c_with, c_without = base.get("position_error_rms_second_half_m"), (nl["clean"] or {}).get("position_error_rms_second_half_m")
    n_with, n_without = noisy_base, nl["noisy_median_rms_m"]
    vals = (c_with, c_without, n_with, n_without)
    los_ok = None not in vals and c_with * LOS_FACTOR <= c_without and n_with * LOS_FACTOR <= n_without \
        and nl["clean"]["status"] == "ok"
    rows.append(_claim(
        "line_of_sight", "Sec. IV-B",
        "Including the line-of-sight angle significantly reduces the steady-state errors.",
        f"second-half RMS with it at most 1/{LOS_FACTOR:g} of the RMS without it (the angle without effect), clean and noisy median",
        f"clean {_cm(c_with)} with vs {_cm(c_without)} without; noisy median {_cm(n_with)} vs {_cm(n_without)}",
        los_ok))

    nlc = nl["clean"] or {}
    par = nlc.get("position_error_rms_second_half_m"), nlc.get("heading_error_rms_second_half_deg")
    rows.append(_claim(
        "parallel_without_los", "Sec. IV-B",
        "With the heading error only (no line of sight) the vehicle may trace a trajectory parallel to the reference.",
        f"clean run without line of sight: second-half position RMS >= {_cm(PARALLEL_MIN_M)} with heading RMS "
        f"<= {PARALLEL_MAX_HEADING_DEG} deg",
        f"position RMS {_cm(par[0])}, heading RMS {_f(par[1], ' deg')}",
        None not in par and par[0] >= PARALLEL_MIN_M and par[1] <= PARALLEL_MAX_HEADING_DEG))

    nc = ab["no_compensator"]["clean"] or {}
    head = numbers.get("no_compensator_heading") or {}
    rows.append(_claim(
        "no_compensator", "Sec. IV-A (the reason for the hierarchy)",
        "Without the kinematic compensator the robot does not return to the path: it replays the planned motion "
        "from its own start.",
        f"clean run with every consequent ZE (Delta u = 0): second-half position RMS >= {_cm(NO_COMPENSATOR_MIN_M)}",
        f"position RMS {_cm(nc.get('position_error_rms_second_half_m'))}, final {_cm(nc.get('position_error_final_m'))}; heading "
        f"error {_f(head.get('initial_deg'), ' deg')} at the start, {_f(head.get('second_half_mean_deg'), ' deg')} "
        f"+- {_f(head.get('second_half_std_deg'), ' deg')} in the second half",
        nc.get("position_error_rms_second_half_m") is not None and nc["position_error_rms_second_half_m"] >= NO_COMPENSATOR_MIN_M))

    rel = th.get("relative_error")
    rows.append(_claim(
        "theta_hat", "not claimed (Sec. V gives Theta_true only)",
        "Tracking does not need Theta_hat to converge to Theta_true.",
        f"the clean run meets the first claim while some entry of Theta_hat(t_end) is more than "
        f"{100 * THETA_OFF:.0f} % from Theta_true",
        "Theta_hat(t_end) = [" + ", ".join(_f(v) for v in (th.get("final") or [])) + "], Theta_true = ["
        + ", ".join(_f(v) for v in th["true"]) + "], relative errors ["
        + ", ".join(f"{100 * v:.0f} %" for v in (rel or [])) + "]",
        rows[0]["passed"] and rel is not None and max(rel) > THETA_OFF))

    fr = ab["frozen_adaptation"]
    corr = mc.get("rms_mass_correlation")
    rows.append(_claim(
        "adaptation", "Sec. IV-C, V",
        "The adaptive law accommodates the unknown parameters (plant masses off by up to 30 %).",
        f"no Monte-Carlo run fails and the RMS does not follow the mass factor (|correlation| <= {MASS_CORRELATION_MAX})",
        f"correlation of RMS with the mass factor {_f(corr, digits=2)}; frozen adaptation (Gamma = 1e12): clean "
        f"{_cm((fr['clean'] or {}).get('position_error_rms_second_half_m'))}, noisy median {_cm(fr['noisy_median_rms_m'])} "
        f"vs adaptive {_cm(c_with)}, {_cm(noisy_base)}",
        mc["failed"] == 0 and corr is not None and abs(corr) <= MASS_CORRELATION_MAX))

    f_clean, f_noisy = (fr["clean"] or {}).get("position_error_rms_second_half_m"), fr["noisy_median_rms_m"]
    rows.append(_claim(
        "adaptation_matters", "implied by Sec. IV-C (not stated)",
        "The adaptation improves tracking over a frozen estimate Theta_hat = Theta_hat(0).",
        "second-half RMS of the adaptive controller below that with Gamma = 1e12, clean and noisy median",
        f"adaptive {_cm(c_with)} clean, {_cm(noisy_base)} noisy; frozen {_cm(f_clean)}, {_cm(f_noisy)}",
        None not in (c_with, noisy_base, f_clean, f_noisy) and c_with < f_clean and noisy_base < f_noisy))

    l1, l2, ly = checks["lemma1"], checks["lemma2"], checks["lyapunov"]
    rows.append(_claim(
        "lemma1", "Lemma 1", "M(y) is symmetric positive definite.",
        f"on {l1['grid_points']} values of phi in [-pi, pi]: M exactly symmetric, smallest eigenvalue > 0",
        f"smallest eigenvalue {_f(l1['min_eigenvalue'])} kg m^2, largest asymmetry {_f(l1['max_asymmetry'])}",
        l1["passed"]))
    rows.append(_claim(
        "lemma2", "Lemma 2", "Mdot - 2C is skew-symmetric.",
        f"on a {l2['grid_points']}-point grid of (phi, u2): max|Pi + Pi^T| <= {l2['tolerance']:g} max|Pi| "
        "(Mdot by central differences)",
        f"max|Pi + Pi^T| / max|Pi| = {_f(l2['relative'], digits=2)}", l2["passed"]))
    rows.append(_claim(
        "lyapunov", "eq. (40)",
        "With the control and adaptive laws, V = 1/2 s'Ms + 1/2 Theta_tilde' Gamma Theta_tilde has V_dot = -s'K_s s.",
        f"on {ly['states']} random states (continuous time): |V_dot + s'K_s s| <= {ly['tolerance']:g} x the largest term",
        f"largest relative residual {_f(ly['max_relative_residual'], digits=2)}, largest V_dot {_f(ly['max_V_dot'])}",
        ly["passed"]))
    return rows
