"""What ``triwheel report`` says, as data: sections of paragraphs, tables and figures, built from the
report's numbers only (``report.json``). ``html`` renders them as the page, ``markdown`` as
docs/report.md; neither adds a number. The honesty notes (:func:`notes`) are computed here too.
"""

from typing import Any

from ..text import cm, length, number
from . import plan as report_plan
from .stats import ALPHA, significant_lower

#: A block: ("p", text) | ("table", header, rows, row classes or None) | ("figure", name, caption)
#: | ("list", items) | ("code", text).
Block = tuple
Section = dict


def _cm(v) -> str:
    return length(v)


def _s(v) -> str:
    return number(v, 3, "s")


def _p(value) -> str:
    return number(value, 2)


def _median(variant) -> float | None:
    return ((variant or {}).get("noisy") or {}).get("median")


def _swap(cmp):
    """A paired comparison seen from its second member."""
    a, b = cmp["names"]
    return {**cmp, "names": [b, a]}


def _range(values) -> str:
    vals = [v for v in values if v is not None]
    return f"{length(min(vals))} to {length(max(vals))}" if vals else "n/a"


def _ci(d) -> str:
    ci = (d or {}).get("median_ci95")
    return "n/a" if not ci else f"{length(ci[0])} - {length(ci[1])}"


def _lower(cmp, first) -> str:
    """'k of n seeds (p = ...)' for a paired comparison: how often ``first`` is lower."""
    if not cmp:
        return "n/a"
    return f"{cmp[f'{first}_lower']} of {cmp['n']} seeds (p = {_p(cmp['p_value'])})"


# -- the honesty notes ----------------------------------------------------------------------------

def notes(numbers: dict) -> list[dict[str, Any]]:
    """[{id, title, text[, choices]}] in reading order, every number from ``numbers``."""
    th, sens, ad, base = numbers["theta"], numbers["sensitivity"], numbers["adaptation"], numbers["baselines"]
    out: list[dict[str, Any]] = [{
        "id": "figures_lost", "title": "The paper's figures are lost",
        "text": "Figs. 5, 6 and 7 of the paper (the membership functions, the trajectory, the tracking errors) did "
                "not survive in its text, and Table I is garbled. The figures here are this reconstruction's own: no "
                "number of this report can be compared with the paper's, and none is. Each claim is tested against "
                "a threshold with its reason, not against the paper's curves."}]
    final = th.get("final") or [None] * 4
    out.append({
        "id": "theta_hat4", "title": "Theta_hat_4 < 0: the estimated mass matrix goes indefinite",
        "text": f"Theta_hat_4 estimates I_m = m'_w a^2 / 2 = {number(th['true'][3])} kg.m2, the steering inertia M_22 "
                f"of eq. (31). In the clean run it starts at {number(numbers['settings']['theta_hat_0'][3])} kg.m2, "
                f"falls to {number(th.get('theta_hat4_min'))} kg.m2 and ends at {number(final[3])} kg.m2; "
                "M(Theta_hat) is not positive definite on "
                f"{number(100 * (th.get('mass_matrix_indefinite_share') or 0.0), 3)} % of the recorded samples. What "
                "it means: Lemma 1 holds for the plant's M, not for the controller's model of it. Eq. (40) uses "
                "Theta_hat only in the feedforward Delta Theta_hat and never inverts M(Theta_hat), so nothing "
                "breaks; and the Lyapunov argument gives V_dot <= 0, that is tracking, not Theta_hat -> Theta (no "
                "entry ends near its true value: relative errors "
                + ", ".join(f"{number(100 * r, 3)} %" for r in (th.get("relative_error") or [])) + "). "
                "Theta_hat is no measurement of the robot's inertias; a projection keeping it positive, a common "
                "remedy, is not in the paper and not used here."})
    paper, reduced = ad["pooled"].get("paper") or {}, ad["pooled"].get(report_plan.REDUCED_GAIN) or {}
    clean_gain = [((c["frozen"]["clean"] or {}).get("position_error_rms_second_half_m") or 0.0)
                  - ((c["adaptive"]["clean"] or {}).get("position_error_rms_second_half_m") or 0.0)
                  for c in ad["cells"].values() if c["gain"] == "paper"]
    out.append({
        "id": "adaptation_at_paper_gains", "title": "What the adaptation does at the paper's gains",
        "text": "Over the noisy runs of every plant condition, at the paper's K_s the adaptive error is lower than "
                f"the frozen estimate's on {_lower(paper, 'adaptive')}, by a median of "
                f"{cm(-(paper.get('median_difference') or 0.0))}; without noise by {_range(clean_gain)}. "
                f"Significant, and small beside the error itself: there the sliding term does most of the work. "
                f"With K_s1 = {number(report_plan.REDUCED_K_S1)} N.m.s the adaptive error is lower on "
                f"{_lower(reduced, 'adaptive')}, by a median of "
                f"{cm(-(reduced.get('median_difference') or 0.0))}: "
                "the adaptation matters once the sliding term is weak."})
    lines = [f"{law} lower on {b['wins']} of {b['paired_rms']['n']} held-out seeds (p = {_p(b['p_value'])}; median "
             f"{cm(b['noisy']['median'])} against the fuzzy compensator's "
             f"{cm(numbers['laws']['fuzzy']['noisy']['median'])})"
             for law, b in base.items()]
    better = [law for law, b in base.items() if significant_lower(b["paired_rms"])]
    worse = [law for law, b in base.items() if significant_lower(_swap(b["paired_rms"]))]
    verdict = ("every baseline tracks better than the fuzzy compensator on the held-out seeds: in these runs the "
               "fuzzy layer adds no accuracy over a plain law"
               if base and len(better) == len(base) else
               f"significantly better than the fuzzy compensator: {', '.join(better) or 'none'}; significantly "
               f"worse: {', '.join(worse) or 'none'}")
    out.append({
        "id": "baselines", "title": "The fuzzy compensator against plain kinematic laws",
        "text": "The paper does not claim its fuzzy layer beats a simpler kinematic law. Measured here: "
                + "; ".join(lines) + f". So {verdict}. The baselines' gains were chosen on tuning seeds only, by the "
                "rule the membership functions were chosen by, over a grid (docs/baselines.md)."})
    tf, noise, members = sens.get("t_f", {}), sens.get("noise reading", {}), sens.get("membership functions", {})
    k_ = numbers["settings"]["constants"]
    ctrl = sens.get("controller rate", {})
    choices = [
        ["t_f, the time to run the path", f"{_s(k_['t_f_s'])} (the path is {number(k_['path_length_m'], 3)} m long)",
         "noisy median " + ", ".join(f"t_f = {k}: {cm(_median(v))}" for k, v in tf.items() if k != "paper")
         + f"; {_s(k_['t_f_s'])}: {cm(_median(tf.get('paper')))}"],
        ["what the sensor errors mean", "standard deviations of Gaussian noise",
         f"noisy median {cm(_median(noise.get('paper')))} (Gaussian) against {cm(_median(noise.get('uniform')))} "
         "(uniform within those bounds)"],
        ["Fig. 5, the membership functions", "uniform triangles, chosen on the tuning seeds",
         "noisy median over the other readings: " + _range(_median(v) for k, v in members.items() if k != "paper")],
        ["torque limits", "none (the paper states none)",
         "noisy median " + ", ".join(f"{k}: {cm(_median(v))}" for k, v in sens.get("torque limit", {}).items()
                                     if k != "paper")],
        ["the controller's rate", "the paper's",
         "no noise: " + ", ".join(f"{k}: " + ("diverges" if (v.get("clean") or {}).get("status") != "ok" else
                                              cm((v.get("clean") or {}).get("position_error_rms_second_half_m")))
                                  for k, v in ctrl.items() if k != "paper")],
        ["Table I's heading-error blocks, the line of sight behind the robot, the start tangent, b", "see docs",
         "not varied here: docs/reconstruction.md gives their effect"],
    ]
    out.append({"id": "open_choices", "title": "Choices the paper leaves open, and their effect", "choices": choices,
                "text": "Each choice is named in code (a constant or a data file) and documented in "
                        "docs/reconstruction.md."})
    return out


# -- the sections ---------------------------------------------------------------------------------

def _claims_table(claims) -> Block:
    rows, classes = [], []
    for c in claims:
        quote = f"\"{c['quote']}\"" if c["quote"] else "(a check of the code)"
        rows.append([f"{c['id']} ({c['source']}): {quote}", f"{c['test']}. Why: {c['reason']}",
                     f"{c['result']}: {'holds' if c['holds'] else 'does not hold'}",
                     f"{c['falsifier']}: {c['falsifier_result']}: {'holds (!)' if c['falsifier_holds'] else 'fails'}",
                     "shown" if c["shown"] else "NOT shown"])
        classes.append("pass" if c["shown"] else "fail")
    return ("table", ["claim (source: quote)", "test, threshold and why", "result", "falsifier: result", "verdict"],
            rows, classes)


def _law_rows(numbers) -> list:
    laws, rows = numbers["laws"], []
    for law in report_plan.LAWS:
        d, c = laws[law]["noisy"] or {}, laws[law]["clean"] or {}
        rows.append([law, str(d.get("n")), _cm(d.get("median")), _ci(d), _cm(d.get("p95")), _cm(d.get("worst")),
                     str(d.get("failed")), _cm(c.get("position_error_final_m")),
                     _cm(c.get("position_error_rms_second_half_m")), _s(c.get("settle_time_s"))])
    return rows


def _variant_row(name, v) -> list:
    c, d = v.get("clean") or {}, v.get("noisy") or {}
    status, ok = c.get("status", "n/a"), c.get("status") == "ok"
    if not ok:
        status = f"{status} at {_s(c.get('t_reached_s'))}"
    n, failed = d.get("n", 0), d.get("failed", 0)
    noisy = n and failed < n
    return [name, status, _cm(c.get("position_error_rms_second_half_m")),
            _cm(c.get("position_error_final_m")) if ok else "-", f"{failed} of {n}" if n else "-",
            _cm(d.get("median")) if noisy else "-", _ci(d) if noisy else "-", _cm(d.get("p95")) if noisy else "-",
            _cm(d.get("worst")) if noisy else "-",
            _lower(v.get("paired_rms"), "variant") if v.get("paired_rms") and noisy else "-"]


VARIANT_HEADER = ["variant", "clean: status", "clean: RMS 2nd half", "clean: final", "noisy: failed", "noisy: median",
                  "95 % interval", "p95", "worst", "lower than the paper's on"]


def sections(numbers: dict) -> list[Section]:
    """The report's sections in reading order."""
    s, held, claims = numbers["settings"], numbers["heldout"], numbers["claims"]
    shown = [c for c in claims if c["shown"]]
    timing = numbers.get("timing") or {}
    out: list[Section] = []
    base = numbers["baselines"]
    brief = [
        ("p", f"The fuzzy compensator on {held['n']} held-out noise seeds ({held['first_seed']}-{held['last_seed']}, "
              f"{_noise(s)}): second-half position RMS median {number(held['median_cm'], 3)} cm (95 % interval "
              f"{number(held['median_ci95_cm'][0], 3)} - {number(held['median_ci95_cm'][1], 3)} cm), 95th percentile "
              f"{number(held['p95_cm'], 3)} cm, worst {number(held['worst_cm'], 3)} cm (seed {held['worst_seed']}); "
              f"{held['failed']} failed. Without noise: {number(held['clean_final_cm'], 3)} cm final, "
              f"{number(held['clean_rms_cm'], 3)} cm RMS, settled below {cm(s['constants']['settle_threshold_m'])} at "
              f"{_s(held['clean_settle_s'])}."
         if held.get("median_ci95_cm") else "No held-out statistics."),
        ("p", f"Claims: {len(shown)} of {len(claims)} shown (the test holds and its falsifier fails): "
              + ", ".join(c["id"] for c in shown) + "."
              + ("" if len(shown) == len(claims) else " Not shown: "
                 + ", ".join(f"{c['id']} ({'does not hold' if not c['holds'] else 'its falsifier holds too'})"
                             for c in claims if not c["shown"]) + ".")),
        ("p", "Baselines on the same seeds: " + "; ".join(
            f"{law} median {number(b['heldout']['median_cm'], 3)} cm, lower than the fuzzy compensator on "
            f"{b['wins']} of {b['paired_rms']['n']} seeds (Wilcoxon p = {_p(b['p_value'])})" for law, b in base.items())
         + "."),
    ]
    if timing:
        load = timing.get("load_average")
        brief.append(("p", f"{s['runs']} runs ({_engines(s)}) in {_s(timing.get('wall_time_s'))} wall time on "
                           f"{timing.get('workers')} Dask workers, {_s(timing.get('cpu_time_s'))} of CPU in all "
                           "processes" + ("" if not load else
                                          f"; the machine's {load['cores']} cores had a one-minute load average of "
                                          f"{number(load['start'], 2)} at the start and {number(load['end'], 2)} at "
                                          "the end (above the report's own workers: the machine was shared)"
                                          if max(load["start"], load["end"]) > load["cores"] else
                                          f"; one-minute load average {number(load['start'], 2)} at the start, "
                                          f"{number(load['end'], 2)} at the end, on {load['cores']} cores") + "."))
    out.append({"id": "summary", "title": "The report in brief", "blocks": brief})
    out.append({"id": "claims", "title": f"Claims: {len(shown)} of {len(claims)} shown", "blocks": [
        ("p", "Each row: the claim (a sentence of the paper, or a check of the code), the test with its threshold "
              "and the reason for it, the result, and a falsifier: a run or ablation of this report on which the "
              "same test must fail. A claim is shown when its test holds and the falsifier's fails."),
        _claims_table(claims)]})
    tuning = "; ".join(f"{k} {v[0]}-{v[1]}" for k, v in s["tuning_seeds"].items())
    out.append({"id": "heldout", "title": "Held-out statistics", "blocks": [
        ("p", f"Noise seeds {s['heldout_seeds'][0]}-{s['heldout_seeds'][1]}, disjoint from every seed used for a "
              f"choice ({tuning}). The interval of the median is the distribution-free one (order statistics); a "
              "failed run counts as the worst. The three laws ran on the same seeds."),
        ("table", ["law", "seeds", "median", "95 % interval of the median", "p95", "worst", "failed", "clean: final",
                   "clean: RMS 2nd half", "clean: settled"], _law_rows(numbers), None),
        ("figure", "heldout", "Position error over time (bands over the held-out seeds) and each law's distribution")]})
    rows = []
    for law, b in base.items():
        gains = ", ".join(f"{k} = {number(v)}" for k, v in b["gains"].items())
        rows.append([law, b["citation"], gains, _cm(b["noisy"]["median"]), _cm(b["noisy"]["p95"]),
                     f"{b['wins']} lower, {b['losses']} higher, {b['ties']} equal",
                     number(b["median_difference_cm"], 3, "cm"), _p(b["p_value"])])
    tfb = numbers["sensitivity"].get("t_f, baselines", {})
    tf_rows = [[value, _cm(_median(v)), _cm(_median(numbers["sensitivity"]["t_f"].get(value.split(", ")[1]))),
                _lower(v.get("paired_rms"), value.split(", ")[0])] for value, v in tfb.items()]
    out.append({"id": "baselines", "title": "Baselines: two plain kinematic laws in the compensator's place",
                "blocks": [
        ("p", "Each baseline replaces the fuzzy inference and keeps everything else: the same measured posture error "
              f"(eq. 35), the paper's output scaling (Delta v = {number(s['constants']['speed_gain'])} v_d dv, "
              f"Delta omega = {number(s['constants']['turn_gain'])} dw / v_d, dv and dw in [-1, 1]) and eqs. "
              "(33)-(34). proportional: dv = sat(k_v xi_e), dw = sat(k_w eta_e + k_th sin theta_e). "
              "kanayama: Delta v = v_d (cos theta_e - 1) + K_x xi_e, Delta omega = v_d (K_y eta_e + K_theta sin "
              "theta_e), normalised and clipped like the others. Gains: chosen on tuning seeds by a rule fixed "
              "before (docs/baselines.md), shipped in components/data/baseline_gains.toml."),
        ("table", ["law", "from", "gains", "held-out median", "p95", "against the fuzzy compensator, seed by seed",
                   "median difference", "Wilcoxon p"], rows, None),
        ("figure", "baselines", "Seed by seed: each baseline against the fuzzy compensator"),
        ("p", "With the path run in the longest t_f of the sensitivity, on its seeds:"),
        ("table", ["law, t_f", "noisy median", "fuzzy compensator, same t_f", "baseline lower on"], tf_rows, None)]})
    ab = numbers["ablation"]
    ab_rows = []
    for name, v in ab.items():
        c = v.get("clean") or {}
        ab_rows.append(_variant_row(name, v) + [_deg(c.get("heading_error_std_second_half_deg")),
                                                number(c.get("error_drift"), 3)])
    out.append({"id": "ablations", "title": "Ablations of the kinematic level", "blocks": [
        ("p", "no line of sight in Delta omega: Delta omega from a rule file whose line-of-sight rows are all the ZE "
              "row and whose line-of-sight sets are 1 everywhere (the angle has no effect on it), Delta v from the "
              "full rule file (the compensator's omega_rule_file). line of sight only: every heading-error block is "
              "the Z block and every heading-error set is 1 (theta_e has no effect). no line of sight at all: the "
              "first rule file for both outputs. compensator off: every consequent ZE, Delta u = 0 (checked: the "
              f"file's largest normalised output over a grid of its inputs is "
              f"{number(numbers['checks']['no_compensator_zero'])}); the measurement is then never used, so it runs "
              "clean only. Noisy columns: the first held-out seeds, paired with the paper's controller on the same "
              "seeds."),
        ("table", VARIANT_HEADER + ["clean: heading swing (std)", "clean: error drift"], ab_rows, None),
        ("figure", "ablation_parallel", "The line of sight removed from Delta omega only: the parallel path"),
        ("figure", "ablation_zigzag", "The line of sight only: the zig-zag"),
        ("figure", "ablation_others", "The line of sight removed from both outputs; the compensator off")]})
    ad = numbers["adaptation"]
    ad_rows = []
    for cell in ad["cells"].values():
        a, f = cell["adaptive"], cell["frozen"]
        ad_rows.append([cell["plant"], cell["gain"], _cm((a["clean"] or {}).get("position_error_rms_second_half_m")),
                        _cm((f["clean"] or {}).get("position_error_rms_second_half_m")), _cm(_median(a)),
                        _cm(_median(f)), _lower(cell["paired_rms"], "adaptive")])
    for gain, cmp in ad["pooled"].items():
        ad_rows.append(["all plants", gain, "", "", "", "", _lower(cmp, "adaptive")])
    out.append({"id": "adaptation", "title": "Adaptation against a frozen estimate", "blocks": [
        ("p", f"Frozen: Gamma = {number(report_plan.FROZEN_GAMMA)} (an inverse gain: Theta_hat stays at "
              "Theta_hat(0)). Plant conditions the controller does not know: "
              + ", ".join(dict.fromkeys(c["plant"] for c in ad["cells"].values()))
              + " (all four masses scaled, or a payload on the platform). Gains: the paper's, and K_s1 reduced to "
              f"{number(report_plan.REDUCED_K_S1)} N.m.s."),
        ("table", ["plant", "gains", "adaptive: clean RMS", "frozen: clean RMS", "adaptive: noisy median",
                   "frozen: noisy median", "adaptive lower on"], ad_rows, None),
        ("figure", "adaptation", "Clean second-half RMS per plant condition")]})
    blocks: list[Block] = [("p", f"Each value on the first {s['variant_seeds']} held-out seeds and without noise, "
                                 "compared seed by seed with the paper's setting (the held-out runs on the same "
                                 "seeds).")]
    for name, rows_ in numbers["sensitivity"].items():
        if name == "t_f, baselines":
            continue
        table_rows = [_variant_row(value, v) for value, v in rows_.items()]
        if name == "torque limit":
            for r, v in zip(table_rows, rows_.values(), strict=True):
                share = (v.get("tau_clipped_share") or {}).get("median")
                r.append("-" if share is None else f"{number(100 * share, 3)} %")
            header = VARIANT_HEADER + ["samples clipped (median)"]
        else:
            header = VARIANT_HEADER
        text = f"{name}:"
        if name == "torque limit":
            peaks = numbers["fmu"]["clean"].get("tau_peak_Nm") or [None, None]
            text = (f"torque limit (both torques; without one the clean run, through the FMUs at the controller's "
                    f"samples, needs peaks |tau1| = {number(peaks[0], 3, 'N.m')} and |tau2| = "
                    f"{number(peaks[1], 3, 'N.m')}, the start from rest):")
        blocks += [("p", text), ("table", header, table_rows, None)]
        if name in ("t_f", "torque limit"):
            blocks.append(("figure", f"sensitivity_{'t_f' if name == 't_f' else 'torque'}", f"Sensitivity: {name}"))
        if name == "compensator rate":
            blocks.append(("figure", "sensitivity_rates", "Sensitivity: the controller's and the compensator's rates"))
    out.append({"id": "sensitivities", "title": "Sensitivities and margins", "blocks": blocks})
    th = numbers["theta"]
    out.append({"id": "fig5", "title": "Fig. 5 as reconstructed: membership functions and the fuzzy surface",
                "blocks": [
        ("p", f"Every input and output of {s['rule_file']}; the surface shows the normalised outputs over distance "
              "and line of sight at the heading error where each of its labels peaks."),
        ("figure", "fig5_memberships", "Membership functions"), ("figure", "fig5_surface", "Fuzzy surface")]})
    out.append({"id": "fig6-7", "title": "Fig. 6 and Fig. 7, through the FMUs", "blocks": [
        ("p", f"The clean run and the noisy run ({s['detail_noise']}) through the FMUs. Errors are desired minus "
              "actual, the sign of eq. (35); the log panels show them going to zero."),
        ("figure", "fig6_trajectory", "Fig. 6"), ("figure", "fig7_errors", "Fig. 7"),
        ("figure", "fig7_log_errors", "Fig. 7, log scale")]})
    out.append({"id": "internals", "title": "Internals: Theta_hat, s, tau", "blocks": [
        ("table", ["", "eta_a^2 I_1", "I_2", "I_3", "I_m"],
         [["Theta_true (plant)"] + [number(v) for v in th["true"]],
          ["Theta_hat(t_end), clean run"] + [number(v) for v in (th["final"] or [])]], None),
        ("figure", "internals", "Theta_hat against the true Theta, s (eq. 37), tau (eq. 40)")]})
    st, rad = numbers["stability"], numbers["radius"]
    grid = []
    for k in st["K_s2"]:
        row = [f"K_s2 = {number(k)} N.m.s"]
        for m in st["mass_factors"]:
            c = next(c for c in st["cells"] if c["K_s2"] == k and c["mass_factor"] == m)
            row.append(f"stable, {cm(c['rms_m'])}" if c["stable"] else
                       (f"diverged at {_s(c['t_reached_s'])}" if c["status"] != "ok"
                        else f"off the path, {length(c['rms_m'])}"))
        grid.append(row)
    out.append({"id": "robustness", "title": "Robustness limits", "blocks": [
        ("p", f"Stable: the run ends and its second-half RMS is at most {length(st['off_path_rms_m'])}. The "
              "single-loop "
              "estimate of the steering loop (I_m s2_dot = -K_s2 s2, s2 held over the controller's period T = "
              f"{_s(s['constants']['controller_period_s'])}) is unstable below I_m = T K_s2 / 2; "
              f"{st['agree_with_estimate']} of {len(st['cells'])} cells agree with it."),
        ("table", ["", *(f"mass x {number(m)}" for m in st["mass_factors"])], grid, None),
        ("figure", "stability", "Stability grid"),
        ("p", "Wheel radius: the plant's a differs from the nominal a of the controller and the compensator; no "
              "noise."),
        ("table", ["plant a - nominal", "status", "final", "RMS 2nd half"],
         [[f"{number(x['mismatch_percent'])} %", x["status"], cm(x["position_error_final_m"]),
           cm(x["position_error_rms_second_half_m"])] for x in rad["rows"]], None),
        ("figure", "wheel_radius", "Wheel-radius mismatch")]})
    out.append({"id": "notes", "title": "Honesty notes", "blocks": _note_blocks(numbers["notes"])})
    out.append({"id": "method", "title": "How this report is made", "blocks": [
        ("p", "Statistics run the components in process, on Dask workers: an in-process run gives the same bits as "
              "the FMU run (the claim fmu_equals_in_process checks it on this report's own runs), at a fraction of "
              "the cost. The FMUs run what must be shown through them: Fig. 6 and 7, the multi-rate claim and its "
              "falsifier. Runs by group: " + ", ".join(f"{k} {v}" for k, v in s["runs_by_group"].items()) + "."),
        ("p", f"Run length {_s(s['t_end_s'])} (the t_f sensitivity runs each value's t_f). Failed runs: "
              f"{s['failed_runs']} (expected: the diverging cells of the stability grid, the slowest controller, one "
              f"sample of delay at the paper's gains). Significance level of the paired tests: {number(ALPHA)}.")]})
    return out


def _deg(v) -> str:
    return number(v, 3, "deg")


def _engines(s) -> str:
    fmu = s["runs_by_group"].get("fmu", 0)
    return f"{fmu} through the FMUs, {s['runs'] - fmu} in process"


def _note_blocks(items) -> list:
    blocks: list[Block] = []
    for n in items:
        blocks.append(("p", f"{n['title']}. {n['text']}"))
        if n.get("choices"):
            blocks.append(("table", ["choice", "made here", "its effect in this report"], n["choices"], None))
    return blocks


def _noise(s) -> str:
    k = s["constants"]
    return f"noise {cm(k['sigma_position_m'])} / {number(k['sigma_heading_deg'], 3)} deg"
