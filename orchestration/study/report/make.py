"""``triwheel report``: the Section V study, every claim with a falsifier, written up as one HTML page.

Runs the plan of ``plan`` (the FMU runs, their in-process twins, the held-out seeds of the fuzzy
law and the two baselines, ablations, adaptation, sensitivities, the stability grid) on Dask
(``runs``), computes the numbers (``analysis``, ``stats``) and the checks of Lemma 1-2 and eq.
(40) (``checks``), evaluates the claims (``claims``), the notes (``notes``), draws the figures
(``figures``) and writes, in ``--out``: ``report.html`` (self-contained), ``report.json`` (every
number, the claims; ``markdown.render`` turns it into docs/report.md), ``runs.json`` (each run's
metrics), ``figures/*.png`` and the rule files the ablations used.
"""

import math
import os
import resource
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime
from pathlib import Path
from typing import Any

from ...components.compensator import baseline_gains
from ...components.fuzzy import load_rule_base
from ...components.planner import parse_waypoints
from ..errors import BadUsageError
from ..outputs import results_folder, write_json, write_text
from ..section_v.figures import noise_text
from ..section_v.models import defaults
from ..section_v.run import check_duration
from ..section_v.scenario import COMPENSATOR, CONTROLLER, section_v_system
from ..sweeps.cluster import WORKER_TIMEOUT_S, check_worker_options, note
from . import analysis, figures, plots
from . import plan as report_plan
from .candidates import CANDIDATES, rule_file_text
from .checks import all_checks, lemma1
from .claims import evaluate
from .document import notes
from .html import page
from .rules import RULE_VARIANTS, max_compensation, rule_text, write_variants
from .runs import execute_plan

#: The shipped reading of Fig. 5 (the others are the membership-function sensitivity).
SHIPPED_CANDIDATE = "uniform"
#: Where the baseline laws come from.
CITATIONS = {
    "fuzzy": "Tsai, Wang and Chang, Sec. IV-B, Table I (as reconstructed)",
    "proportional": "a saturated proportional law on the posture error (eq. 35)",
    "kanayama": "Kanayama, Kimura, Miyazaki and Noguchi, 'A stable tracking control method for an autonomous "
                "mobile robot', Proc. IEEE ICRA 1990, pp. 384-389",
}


def rule_files(out_dir) -> dict[str, str]:
    """{rule name: text} of every rule file a run may use: the ablation variants and the candidates;
    the ablation variants also written into ``out_dir``."""
    base_text = rule_text()
    paths = write_variants(out_dir, base_text)
    texts = {name: paths[name].read_text() for name in RULE_VARIANTS}
    texts.update({f"candidate:{name}": rule_file_text(name) for name in CANDIDATES if name != SHIPPED_CANDIDATE})
    return texts


def _cm(v):
    return None if v is None else 100.0 * v


def heldout_summary(held: dict, seeds: list) -> dict[str, Any]:
    """The fuzzy compensator on the held-out seeds, in cm (report.json ``heldout``)."""
    d = held["fuzzy"]["noisy"]
    clean = held["fuzzy"]["clean"] or {}
    return {"n": d["n"], "first_seed": seeds[0], "last_seed": seeds[-1], "median_cm": _cm(d["median"]),
            "p95_cm": _cm(d["p95"]), "worst_cm": _cm(d["worst"]),
            "worst_seed": seeds[held["fuzzy"]["rms_m"].index(max(held["fuzzy"]["rms_m"]))],
            "median_ci95_cm": None if d["median_ci95"] is None else [_cm(v) for v in d["median_ci95"]],
            "failed": d["failed"], "clean_final_cm": _cm(clean.get("position_error_final_m")),
            "clean_rms_cm": _cm(clean.get("position_error_rms_second_half_m")),
            "clean_settle_s": clean.get("settle_time_s")}


def baselines_summary(held: dict) -> dict[str, Any]:
    """Each baseline: its law, gains, the held-out statistics and the seed-by-seed comparison (cm)."""
    gains = baseline_gains()
    out = {}
    for law, b in analysis.baselines(held).items():
        d, cmp = b["noisy"], b["paired_rms"]
        out[law] = {"citation": CITATIONS[law], "gains": gains[law],
                    "heldout": {"n": d["n"], "median_cm": _cm(d["median"]), "p95_cm": _cm(d["p95"]),
                                "worst_cm": _cm(d["worst"]),
                                "median_ci95_cm": None if d["median_ci95"] is None
                                else [_cm(v) for v in d["median_ci95"]]},
                    "clean": b["clean"], "noisy": d, "paired_rms": cmp,
                    "wins": b["wins"], "losses": b["losses"], "ties": cmp["ties"], "p_value": b["p_value"],
                    "median_difference_cm": _cm(b["median_difference_m"])}
    return out


def build_numbers(plan, results, settings, checks) -> tuple[dict[str, Any], dict[str, Any]]:
    """Every number of the report (what report.json holds, claims included) and the runs' metrics."""
    metrics = {r.key: results[r.key]["metrics"] for r in plan}
    held = analysis.heldout(metrics, plan)
    seeds = report_plan.heldout_seeds(settings["seeds"])
    fuzzy_clean = held["fuzzy"]["clean"] or {}
    checks = dict(checks)
    checks["lemma1_falsifier"] = lemma1(Theta=fuzzy_clean.get("theta_hat_final") or (0.0, 0.0, 0.0, 0.0))
    series = {k: v.get("series") for k, v in results.items() if k is not None}
    oracle = {"same": {"clean": analysis.same_bits(series.get("fmu/clean"), series.get("oracle/clean"),
                                                   analysis.DETAIL_COLUMNS),
                       f"seed {seeds[0]}": analysis.same_bits(series.get(f"fmu/seed{seeds[0]}"),
                                                              series.get(f"oracle/seed{seeds[0]}"),
                                                              analysis.DETAIL_COLUMNS)},
              "perturbed": {"clean, m_p perturbed": analysis.same_bits(series.get("fmu/clean"),
                                                                       series.get("oracle/perturbed"),
                                                                       analysis.DETAIL_COLUMNS)}}
    errors = [results[f"heldout/fuzzy/seed{s}"].get("position_error") for s in seeds]
    numbers: dict[str, Any] = {
        "settings": {**settings, "failed_runs": sum(1 for m in metrics.values() if m["status"] != "ok")},
        "heldout": heldout_summary(held, seeds),
        "heldout_per_seed": {"seeds": seeds, **{f"{law}_cm": [_cm(v) for v in held[law]["rms_m"]]
                                                 for law in report_plan.LAWS}},
        "baselines": baselines_summary(held),
        "laws": held,
        "fmu": {"clean": metrics["fmu/clean"], "noisy": metrics[f"fmu/seed{seeds[0]}"],
                "controller_50hz": metrics["fmu/controller_50hz"]},
        "oracle": oracle,
        "checks": checks,
        "ablation": analysis.ablation(metrics, plan),
        "adaptation": analysis.adaptation(metrics, plan),
        "sensitivity": analysis.sensitivity(metrics, plan),
        "stability": analysis.stability(metrics, plan),
        "radius": analysis.radius(metrics, plan, fuzzy_clean),
        "theta": analysis.theta(fuzzy_clean),
        "bands": {"time_step_s": report_plan.COARSE_INTERVAL, **(analysis.bands(errors) or {})},
    }
    numbers["claims"] = evaluate(numbers)
    numbers["notes"] = notes(numbers)
    return numbers, metrics


def without_runs(rb, out_dir) -> tuple:
    """(checks, Fig. 5 files): the parts that need no co-simulation (done while the runs run)."""
    checks = all_checks()
    checks["no_compensator_zero"] = max_compensation(Path(out_dir) / "rules_no_compensator.toml")
    d = Path(out_dir) / "figures"
    d.mkdir(parents=True, exist_ok=True)
    figs = {"fig5_memberships": figures.memberships(rb, d / "fig5_memberships.png")}
    figs["fig5_surface"], _ = figures.surface(rb, d / "fig5_surface.png")
    return checks, figs


def make_report(out_dir, *, seeds=report_plan.DEFAULT_SEEDS, scheduler=None, workers=None, t_end=None,
                fmu_dir=None, progress=True, verbose=False, overwrite=False) -> dict[str, Any]:
    """Run everything and write the report into ``out_dir``; returns the numbers."""
    t0, tree0, load0 = time.perf_counter(), _tree_cpu(), _load()
    check_seeds(seeds)
    check_worker_options(workers, WORKER_TIMEOUT_S)
    system = section_v_system()
    cap = None if t_end is None else check_duration(t_end, system.start_time)
    stop = check_duration(system.stop_time, system.start_time)
    with results_folder(out_dir, "report", overwrite) as out_dir:
        texts = rule_files(out_dir)
        rb = load_rule_base()
        plan = report_plan.make_plan(seeds, candidates=[n for n in CANDIDATES if n != SHIPPED_CANDIDATE])
        if progress:
            note(f"report: {len(plan)} runs, {sum(r.engine == 'fmu' for r in plan)} through the FMUs; "
                 f"results in {out_dir}")
        with ThreadPoolExecutor(1) as pool:         # the client mostly waits for the workers meanwhile
            side = pool.submit(without_runs, rb, out_dir)
            results = execute_plan(plan, cap, texts, fmu_dir=fmu_dir, scheduler=scheduler, workers=workers,
                                   progress=progress, verbose=verbose)
            checks, figs = side.result()
        cluster = results[None]
        comp, ctrl = defaults(COMPENSATOR), defaults(CONTROLLER)
        held = report_plan.heldout_seeds(seeds)
        settings = {"constants": constants(), "runs": len(plan), "runs_by_group": report_plan.summary_of(plan),
                    "t_end_s": stop if cap is None else min(cap, stop),
                    "t_end_cap_s": cap,
                    "seeds": seeds, "heldout_seeds": [held[0], held[-1]],
                    "variant_seeds": len(held[:report_plan.VARIANT_SEEDS]),
                    "tuning_seeds": {k: list(v) for k, v in report_plan.TUNING_SEEDS.items()},
                    "rule_file": f"{Path(rb.source).name} (packaged)", "laws": list(report_plan.LAWS),
                    "detail_noise": noise_text({**comp, "noise": True, "seed": held[0]}),
                    "theta_hat_0": [ctrl[f"theta_hat{i}_0"] for i in range(1, 5)],
                    "scheduler": scheduler or "local cluster", "created": datetime.now().isoformat(timespec="seconds")}
        numbers, metrics = build_numbers(plan, results, settings, checks)
        figs = draw(numbers, results, plan, Path(out_dir), figs)
        numbers["timing"] = {"wall_time_s": time.perf_counter() - t0, "runs_wall_time_s": cluster["wall_time_s"],
                             "workers": cluster["workers"],
                             "runs_cpu_time_s": sum(m.get("cpu_time_s") or 0.0 for m in metrics.values()),
                             "cpu_time_s": _tree_cpu() - tree0,
                             "load_average": {"start": load0, "end": _load(), "cores": os.cpu_count()}}
        numbers["figures"] = {k: str(Path(v).relative_to(out_dir)) for k, v in figs.items()}
        write_text(out_dir / "report.html", page(numbers, figs))
        write_json(out_dir / "report.json", numbers, indent=1)
        write_json(out_dir / "runs.json", metrics, indent=1)
    return numbers


def draw(numbers, results, plan, out_dir, out) -> dict:
    """The figures of the runs into out_dir/figures, added to ``out`` ({name: path})."""
    d = Path(out_dir) / "figures"
    d.mkdir(parents=True, exist_ok=True)
    series = {r.key: results[r.key].get("series") for r in plan}
    seed = numbers["heldout"]["first_seed"]
    clean, noisy = series["fmu/clean"], series.get(f"fmu/seed{seed}")
    if clean is None or analysis.errors_of(clean) is None:
        raise BadUsageError("the clean Section V run through the FMUs sent back no results: cannot draw Fig. 6 "
                            f"and 7 ({numbers['fmu']['clean'].get('error')})")
    waypoints = parse_waypoints(defaults(COMPENSATOR)["waypoints"])
    title = numbers["settings"]["detail_noise"]
    out["fig6_trajectory"] = figures.trajectory(clean, noisy, title, waypoints, d / "fig6_trajectory.png")
    out["fig7_errors"] = figures.errors(clean, noisy, title, d / "fig7_errors.png")
    out["fig7_log_errors"] = figures.log_errors(clean, noisy, title, d / "fig7_log_errors.png")
    out["internals"] = figures.internals(clean, d / "internals.png", "no noise, through the FMUs")
    out["heldout"] = plots.heldout(numbers, d / "heldout.png")
    out["baselines"] = plots.baselines(numbers, d / "baselines.png")
    out["ablation_parallel"] = plots.ablation_trajectory(
        series, "no line of sight in Delta omega", numbers, d / "ablation_parallel.png")
    out["ablation_zigzag"] = plots.ablation_trajectory(series, "line of sight only", numbers,
                                                         d / "ablation_zigzag.png")
    out["ablation_others"] = plots.ablation_others(series, numbers, d / "ablation_others.png")
    out["adaptation"] = plots.adaptation(numbers["adaptation"], d / "adaptation.png")
    out["sensitivity_t_f"] = plots.sensitivity_t_f(numbers["sensitivity"], numbers["settings"]["constants"]["t_f_s"],
                                                   d / "sensitivity_t_f.png")
    out["sensitivity_rates"] = plots.sensitivity_rates(numbers["sensitivity"], d / "sensitivity_rates.png")
    out["sensitivity_torque"] = plots.sensitivity_torque(numbers["sensitivity"]["torque limit"],
                                                           d / "sensitivity_torque.png")
    out["stability"] = figures.stability(numbers["stability"], d / "stability.png")
    out["wheel_radius"] = figures.radius(numbers["radius"]["rows"], d / "wheel_radius.png")
    return out


def constants() -> dict[str, float]:
    """The scenario's numbers the report's text names (the paper's and this reconstruction's)."""
    from math import degrees

    import numpy as np

    from ...components.planner import Planner, PlannerParameters
    from ..section_v.metrics import SETTLE_THRESHOLD_M
    comp, ctrl = defaults(COMPENSATOR), defaults(CONTROLLER)
    planner = Planner(PlannerParameters())
    t = np.linspace(0.0, planner.params.duration, 4501)
    xy = np.array([planner.flat_outputs(float(x))[0] for x in t])
    return {"speed_gain": comp["speed_gain"], "turn_gain": comp["turn_gain"],
            "sigma_position_m": comp["sigma_position"], "sigma_heading_deg": degrees(comp["sigma_heading"]),
            "settle_threshold_m": SETTLE_THRESHOLD_M, "controller_period_s": ctrl["sample_period"],
            "t_f_s": planner.params.duration, "path_length_m": float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))}


#: Simulated seconds of the dry run's timing probes: a short one (the fixed cost of a run) and a long one.
PROBE_SHORT_S, PROBE_LONG_S = 0.5, 5.0


def _seconds(t_end: float) -> float:
    from ..section_v.run import run_system
    t0 = time.perf_counter()
    run_system(section_v_system(), None, t_end=t_end, in_process=True, record_interval=0.1, keep_results=True,
               figures=False)
    return time.perf_counter() - t0


def dry_run_text(seeds: int, t_end: float | None = None, workers: int | None = None) -> str:
    """The runs of a report by group and engine, and an estimate of their time measured on this machine now
    (two in-process runs, after one to warm up; the FMU runs are few and counted as in-process ones)."""
    check_seeds(seeds)
    plan = report_plan.make_plan(seeds, candidates=[n for n in CANDIDATES if n != SHIPPED_CANDIDATE])
    stop = check_duration(section_v_system().stop_time, 0.0)
    lengths = [min(r.t_end or stop, t_end or math.inf) for r in plan]
    _seconds(PROBE_SHORT_S)
    short, long = _seconds(PROBE_SHORT_S), _seconds(PROBE_LONG_S)
    rate = max(long - short, 1e-9) / (PROBE_LONG_S - PROBE_SHORT_S)
    fixed = max(short - rate * PROBE_SHORT_S, 0.0)
    n = max(1, min(workers or os.cpu_count() or 1, len(plan)))
    total = sum(fixed + rate * t for t in lengths) / n
    groups = ", ".join(f"{v} {k}" for k, v in report_plan.summary_of(plan).items())
    return (f"report: {len(plan)} runs ({groups}; the group fmu through the FMUs, the others in process), "
            f"{sum(lengths):.0f} s simulated in all\n"
            f"estimate: at most {total / 60:.1f} min of runs on {n} worker(s), if each has a core to itself (this "
            f"machine runs the loop at {1 / rate:.0f} x real time, measured now; diverging runs end early)")


def check_seeds(seeds) -> None:
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 6 <= seeds <= report_plan.MAX_SEEDS:
        raise BadUsageError(f"--seeds {seeds!r}: must be a whole number from 6 (an interval of the median needs 6) "
                            f"to {report_plan.MAX_SEEDS}")


def _load() -> float:
    """The machine's 1-minute load average (what else ran while the report did)."""
    return os.getloadavg()[0]


def _tree_cpu() -> float:
    """User + system CPU seconds of this process and of its children that have ended."""
    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))
