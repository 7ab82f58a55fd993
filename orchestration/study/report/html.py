"""The page of ``triwheel report``: one self-contained HTML file, the figures embedded as base64 PNG."""

import base64
import html
import math
from pathlib import Path

STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}td,th{border:1px solid #bbb;padding:4px 8px;
vertical-align:top}th{background:#eee}.pass{background:#d8f5d8}.fail{background:#f8d0d0}
img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}code{background:#f4f4f4}"""

#: Section ids in order: the tests check that each is on the page.
SECTIONS = ("summary", "claims", "fig5", "fig6-7", "internals", "ablations", "montecarlo", "robustness", "checks")


def _e(text):
    return html.escape(str(text))


def _num(v, unit="", scale=1.0, digits=3):
    if v is None:
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    return f"{v * scale:.{digits}g}{unit}"


def _cm(v):
    return _num(v, " cm", 100.0)


def image(path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img alt="{_e(Path(path).stem)}" src="data:image/png;base64,{data}">'


def _table(header, rows, classes=None):
    out = ["<table><tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr>"]
    for i, r in enumerate(rows):
        cls = f' class="{classes[i]}"' if classes and classes[i] else ""
        out.append(f"<tr{cls}>" + "".join(f"<td>{_e(c)}</td>" for c in r) + "</tr>")
    return "\n".join(out) + "</table>"


def _section(sid, title, *parts):
    return f'<section id="{sid}"><h2>{_e(title)}</h2>\n' + "\n".join(parts) + "\n</section>"


def _p(text):
    return f"<p>{_e(text)}</p>"


def page(numbers: dict, figures: dict) -> str:
    """The HTML text of the report from its numbers and {figure name: PNG path}."""
    s, claims, ab, mc = numbers["settings"], numbers["claims"], numbers["ablation"], numbers["montecarlo"]
    fig = {k: image(v) for k, v in figures.items()}
    timing = numbers["timing"]
    passed = sum(1 for c in claims if c["passed"])
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>triwheel report</title>"
             f"<style>{STYLE}</style></head><body>",
             "<h1>triwheel report: Section V of Tsai, Wang &amp; Chang, reproduced</h1>"]
    parts.append(_section("summary", "Settings", _table(["setting", "value"], [
        ("runs", f"{s['runs']} co-simulations through the FMUs ({timing['workers']} Dask workers)"),
        ("run length", f"{s['t_end_s']:g} s"),
        ("Monte-Carlo", f"{s['seeds']} runs: noise seeds {s['first_seed']}-{s['first_seed'] + s['seeds'] - 1}, "
                        "plant masses x U(0.7, 1.3)"),
        ("ablation seeds", ", ".join(str(x) for x in s["ablation_seeds"])),
        ("rule file", s["rule_file"]),
        ("wall time", f"{timing['wall_time_s']:.1f} s (runs {timing['runs_wall_time_s']:.1f} s)"),
        ("CPU time", f"{timing['cpu_time_s']:.1f} s on this machine, all processes ({timing['runs_cpu_time_s']:.1f} s "
                     f"inside the co-simulations, {timing['client_cpu_time_s']:.1f} s in this process)"),
        ("failed runs", f"{s['failed_runs']} (diverging runs are expected in the stability grid and at 50 Hz)"),
    ]), _p("Noise seeds 1-100 tuned the membership functions; every noisy run here uses seeds above 10 000.")))

    parts.append(_section("claims", f"Claims: {passed} of {len(claims)} pass", _table(
        ["claim", "source", "threshold (and why)", "shown", "result"],
        [(c["claim"], c["source"], c["threshold"], c["shown"], "pass" if c["passed"] else "FAIL") for c in claims],
        ["pass" if c["passed"] else "fail" for c in claims]),
        _p("Each threshold's reason is in orchestration/study/report_claims.py and docs/report.md.")))

    parts.append(_section("fig5", "Fig. 5 as reconstructed: membership functions and the fuzzy surface",
                          _p(f"Every input and output of {s['rule_file']}. The surface shows the normalised outputs "
                             "over distance and line of sight at the heading error where each of its labels peaks."),
                          fig["fig5_memberships"], fig["fig5_surface"]))
    parts.append(_section("fig6-7", "Fig. 6 and Fig. 7",
                          _p(f"The clean run and the noisy run ({s['detail_noise']}) overlaid. Errors are desired "
                             "minus actual, the sign of eq. (35); the log panels show them going to zero."),
                          fig["fig6_trajectory"], fig["fig7_errors"], fig["fig7_log_errors"]))
    th = numbers["theta"]
    parts.append(_section("internals", "Internals: Theta_hat, s, tau",
                          _table(["", "eta_a^2 I_1", "I_2", "I_3", "I_m"], [
                              ["Theta_true (plant)"] + [_num(v, digits=4) for v in th["true"]],
                              ["Theta_hat(t_end), clean run"] + [_num(v, digits=4) for v in (th["final"] or [])]]),
                          fig["internals"]))

    rows = []
    for name, a in ab.items():
        c = a["clean"] or {}
        rows.append((name, c.get("status", "-"), _cm(c.get("position_error_rms_second_half_m")),
                     _cm(c.get("position_error_final_m")) if c.get("status") == "ok" else "-",
                     _num(c.get("settle_time_s"), " s") if c.get("status") == "ok" else "-",
                     _cm(a["noisy_median_rms_m"]), _cm(a["noisy_median_final_m"]),
                     _num(a["noisy_median_settle_s"], " s"), f"{a['noisy_failed']}/{len(a['noisy_seeds'])}"))
    parts.append(_section("ablations", "Ablations", _table(
        ["variant", "clean: status", "RMS 2nd half", "final", "settle (< 0.2 m)", "noisy median: RMS", "final",
         "settle", "noisy failed"], rows),
        _p("no_compensator: every consequent ZE/ZE (Delta u = 0); no_line_of_sight: every line-of-sight row "
           "is the ZE row of its heading-error block and every line-of-sight set is 1 everywhere (the angle has "
           "no effect); frozen_adaptation: Gamma1..4 = 1e12; the rate variants set step size and sample period "
           "together. The two rule files are in this folder. Noisy columns: median over the ablation seeds."),
        fig["ablations"]))

    r, f = mc.get("rms_m") or {}, mc.get("final_m") or {}
    parts.append(_section("montecarlo", "Monte-Carlo: noise seeds and plant uncertainty", _table(
        ["runs", "failed", "RMS median", "RMS p95", "RMS worst", "final median", "final p95", "settled",
         "settle median", "corr(RMS, mass)"],
        [(mc["runs"], mc["failed"], _cm(r.get("median")), _cm(r.get("p95")), _cm(r.get("max")), _cm(f.get("median")),
          _cm(f.get("p95")), f"{mc['settled']}/{mc['runs'] - mc['failed']}", _num(mc["settle_median_s"], " s"),
          _num(mc["rms_mass_correlation"], digits=2))]),
        fig["montecarlo"]))

    st, rad = numbers["stability"], numbers["radius"]
    grid = []
    for k in st["K_s2"]:
        row = [f"K_s2 = {k:g}"]
        for m in st["mass_factors"]:
            c = next(c for c in st["cells"] if c["K_s2"] == k and c["mass_factor"] == m)
            row.append(("stable " + _cm(c["rms_m"])) if c["stable"] else
                       (f"failed at {_num(c['t_reached_s'], ' s')}" if c["status"] != "ok" else f"off path {_cm(c['rms_m'])}"))
        grid.append(row)
    parts.append(_section("robustness", "Robustness limits",
                          _p("Stable = the run ends and its second-half RMS is at most "
                             f"{_cm(st['off_path_rms_m'])}. Dashed: the single-loop estimate I_m = T K_s2 / 2 "
                             f"({st['agree_with_estimate']} of {len(st['cells'])} cells agree with it)."),
                          _table(["", *(f"mass x {m:g}" for m in st["mass_factors"])], grid), fig["stability"],
                          _p("Wheel radius: the plant's a differs from the nominal a of the controller and the "
                             "compensator; no noise."),
                          _table(["plant a - nominal", "status", "final", "RMS 2nd half"],
                                 [(f"{x['mismatch_percent']:+g} %" if x["mismatch_percent"] else "0 (nominal)",
                                   x["status"], _cm(x["position_error_final_m"]),
                                   _cm(x["position_error_rms_second_half_m"])) for x in rad["rows"]]),
                          fig["wheel_radius"]))

    ch = numbers["checks"]
    parts.append(_section("checks", "Numerical checks of Lemma 1, Lemma 2 and eq. (40)", _table(
        ["check", "result", "numbers"],
        [("Lemma 1: M symmetric positive definite", "pass" if ch["lemma1"]["passed"] else "FAIL",
          f"min eigenvalue {ch['lemma1']['min_eigenvalue']:.4g}, max asymmetry {ch['lemma1']['max_asymmetry']:.3g}"),
         ("Lemma 2: Mdot - 2C skew-symmetric", "pass" if ch["lemma2"]["passed"] else "FAIL",
          f"max|Pi + Pi^T| / max|Pi| = {ch['lemma2']['relative']:.3g}"),
         ("eq. (40): V_dot = -s'K_s s", "pass" if ch["lyapunov"]["passed"] else "FAIL",
          f"max relative residual {ch['lyapunov']['max_relative_residual']:.3g} over {ch['lyapunov']['states']} states"),
         ("no_compensator rule file gives Delta u = 0", "pass" if ch["no_compensator_zero"] == 0.0 else "FAIL",
          f"max |normalised output| on a grid: {ch['no_compensator_zero']:.3g}")])))
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
