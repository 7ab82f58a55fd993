"""``triwheel report``: the Section V study on the sweep engine, written up as one HTML page.

Runs the plan of ``plan`` (ablations, Monte-Carlo, stability grid, wheel-radius mismatch) on
Dask (``runs``), computes the numbers (``analysis``) and the checks of Lemma 1-2 and eq. (40)
(``checks``), evaluates the claims (``claims``), draws the figures (``figures``) and writes, in
``--out``:
``report.html`` (self-contained), ``report.json`` (every number and the claims),
``figures/*.png`` and the ablation rule files.
"""

import resource
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime
from pathlib import Path

from ...components.fuzzy import load_rule_base
from ...components.planner import parse_waypoints
from ..errors import BadUsageError
from ..outputs import results_folder, write_json, write_text
from ..section_v.figures import noise_text
from ..section_v.models import defaults
from ..section_v.run import check_duration
from ..section_v.scenario import COMPENSATOR, section_v_system
from ..sweeps.cluster import WORKER_TIMEOUT_S, check_worker_options, note
from . import analysis, figures
from .checks import all_checks
from .claims import evaluate
from .html import page
from .plan import DEFAULT_SEEDS, make_plan
from .rules import RULE_VARIANTS, max_compensation, rule_text, write_variants
from .runs import execute_plan


def build_numbers(plan, results, settings, checks) -> dict:
    """Every number of the report (what report.json holds, claims included)."""
    metrics = {r.key: analysis.run_metrics(results[r.key]["summary"]) for r in plan}
    series = {r.key: results[r.key].get("series") for r in plan}
    ab = analysis.ablation(metrics, plan)
    mc = analysis.montecarlo(metrics, series, plan)
    mc["per_run_rms_m"] = [(r.labels["mass_factor"], metrics[r.key]["position_error_rms_second_half_m"]) for r in plan
                           if r.group == "montecarlo" and analysis.ok(metrics[r.key])]
    base = ab["baseline"]["clean"]
    numbers = {
        "settings": {**settings, "failed_runs": sum(1 for m in metrics.values() if m["status"] != "ok")},
        "checks": checks, "ablation": ab, "montecarlo": mc,
        "stability": analysis.stability(metrics, plan),
        "radius": analysis.radius(metrics, plan, base),
        "theta": analysis.theta(base),
        "no_compensator_heading": analysis.no_compensator_heading(series.get("ablation/no_compensator/clean")),
        "runs": metrics,
    }
    numbers["claims"] = evaluate(numbers)
    return numbers


def without_runs(rb, rule_paths, out_dir) -> tuple:
    """(checks, Fig. 5 files): the parts that need no co-simulation (done while the runs run)."""
    checks = all_checks()
    checks["no_compensator_zero"] = max_compensation(rule_paths["no_compensator"])
    d = Path(out_dir) / "figures"
    d.mkdir(parents=True, exist_ok=True)
    figs = {"fig5_memberships": figures.memberships(rb, d / "fig5_memberships.png")}
    figs["fig5_surface"], _ = figures.surface(rb, d / "fig5_surface.png")
    return checks, figs


def draw(numbers, results, plan, out_dir, detail_noise, out) -> dict:
    """The figures of the runs into out_dir/figures, added to ``out`` ({name: path})."""
    d = Path(out_dir) / "figures"
    d.mkdir(parents=True, exist_ok=True)
    series = {r.key: results[r.key].get("series") for r in plan}
    clean = series["ablation/baseline/clean"]
    noisy_key = next((r.key for r in plan if r.labels.get("variant") == "baseline" and r.labels.get("noise")), None)
    noisy = series.get(noisy_key) if noisy_key else None
    waypoints = parse_waypoints(defaults(COMPENSATOR)["waypoints"])
    if clean is None or analysis.errors_of(clean) is None:
        raise BadUsageError("the clean Section V run sent back no results: cannot draw Fig. 6 and 7 "
                            f"({numbers['runs']['ablation/baseline/clean']['error']})")
    out["fig6_trajectory"] = figures.trajectory(clean, noisy, detail_noise, waypoints, d / "fig6_trajectory.png")
    out["fig7_errors"] = figures.errors(clean, noisy, detail_noise, d / "fig7_errors.png")
    out["fig7_log_errors"] = figures.log_errors(clean, noisy, detail_noise, d / "fig7_log_errors.png")
    out["internals"] = figures.internals(clean, d / "internals.png", "no noise")
    out["ablations"] = figures.ablations(numbers["ablation"], series, plan, d / "ablations.png")
    out["montecarlo"] = figures.montecarlo(numbers["montecarlo"], d / "montecarlo.png")
    out["stability"] = figures.stability(numbers["stability"], d / "stability.png")
    out["wheel_radius"] = figures.radius(numbers["radius"]["rows"], series, plan, d / "wheel_radius.png")
    return out


def make_report(out_dir, *, seeds=DEFAULT_SEEDS, scheduler=None, workers=None, t_end=None, fmu_dir=None,
                progress=True, verbose=False, overwrite=False) -> dict:
    """Run everything and write the report into ``out_dir``; returns the numbers."""
    t0, c0, tree0 = time.perf_counter(), time.process_time(), _tree_cpu()
    check_seeds(seeds)
    check_worker_options(workers, WORKER_TIMEOUT_S)
    system = section_v_system()
    t_end = check_duration(system.stop_time if t_end is None else t_end, system.start_time)
    with results_folder(out_dir, "report", overwrite) as out_dir:
        base_text = rule_text()
        rule_paths = write_variants(out_dir, base_text)
        rule_texts = {name: rule_paths[name].read_text() for name in RULE_VARIANTS}
        rb = load_rule_base()
        plan = make_plan(seeds)
        if progress:
            note(f"report: {len(plan)} runs of {t_end:g} s; results in {out_dir}")
        with ThreadPoolExecutor(1) as pool:         # the client mostly waits for the workers meanwhile
            side = pool.submit(without_runs, rb, rule_paths, out_dir)
            results = execute_plan(plan, system, t_end, rule_texts, fmu_dir=fmu_dir, scheduler=scheduler,
                                   workers=workers, progress=progress, verbose=verbose)
            checks, figs = side.result()
        cluster = results[None]
        comp = defaults(COMPENSATOR)
        ablation_seeds = sorted({r.labels["seed"] for r in plan if r.group == "ablation" and r.labels["noise"]})
        detail_noise = noise_text({**comp, "noise": True, "seed": ablation_seeds[0]}) if ablation_seeds \
            else "no noisy run"
        settings = {"runs": len(plan), "t_end_s": t_end, "seeds": seeds,
                    "first_seed": min(r.labels["seed"] for r in plan if r.group == "montecarlo"),
                    "ablation_seeds": ablation_seeds, "rule_file": f"{Path(rb.source).name} (packaged)",
                    "detail_noise": detail_noise, "scheduler": scheduler or "local cluster",
                    "created": datetime.now().isoformat(timespec="seconds")}
        numbers = build_numbers(plan, results, settings, checks)
        figs = draw(numbers, results, plan, out_dir, detail_noise, figs)
        runs_cpu = sum(m["cpu_time_s"] or 0.0 for m in numbers["runs"].values())
        client_cpu = time.process_time() - c0
        # CPU of this process and of its finished children (the local cluster's workers and their CSV
        # writers): the whole cost on this machine; with --scheduler the runs' own CPU is runs_cpu_time_s
        numbers["timing"] = {"wall_time_s": time.perf_counter() - t0, "runs_wall_time_s": cluster["wall_time_s"],
                             "workers": cluster["workers"], "runs_cpu_time_s": runs_cpu,
                             "client_cpu_time_s": client_cpu, "cpu_time_s": _tree_cpu() - tree0}
        numbers["figures"] = {k: str(Path(v).relative_to(out_dir)) for k, v in figs.items()}
        write_text(out_dir / "report.html", page(numbers, figs))
        write_json(out_dir / "report.json", numbers, indent=1)
    return numbers


#: The most Monte-Carlo seeds a report runs (each a 45 s co-simulation).
MAX_SEEDS = 10_000


def check_seeds(seeds) -> None:
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS:
        raise BadUsageError(f"--seeds {seeds!r}: must be a whole number from 1 to {MAX_SEEDS}")


def _tree_cpu() -> float:
    """User + system CPU seconds of this process and of its children that have ended."""
    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


def claims_text(claims) -> str:
    width = max(len(c["id"]) for c in claims)
    lines = [f"{'PASS' if c['passed'] else 'FAIL'}  {c['id']:<{width}}  {c['shown']}" for c in claims]
    return "\n".join(lines) + f"\nclaims: {sum(c['passed'] for c in claims)} of {len(claims)} pass\n"
