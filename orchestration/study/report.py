"""``triwheel report``: the Section V study on the sweep engine, written up as one HTML page.

Runs the plan of ``report_plan`` (ablations, Monte-Carlo, stability grid, wheel-radius
mismatch) on Dask (``report_runs``), computes the numbers (``report_analysis``) and the
checks of Lemma 1-2 and eq. (40) (``report_checks``), evaluates the claims
(``report_claims``), draws the figures (``report_figures``) and writes, in ``--out``:
``report.html`` (self-contained), ``report.json`` (every number and the claims),
``figures/*.png`` and the ablation rule files.
"""

import resource
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime
from pathlib import Path

from ...components.fuzzy import load_rule_base
from ...components.planner import parse_waypoints
from .errors import BadUsageError
from .json_files import write_json
from .models import defaults
from .plots import noise_text
from . import report_analysis as analysis
from . import report_figures as figures
from .report_checks import all_checks
from .report_claims import evaluate
from .report_html import page
from .report_plan import DEFAULT_SEEDS, make_plan
from .report_rules import RULE_VARIANTS, max_compensation, rule_text, write_variants
from .results_folder import make_out_dir
from .report_runs import execute_plan
from .scenario import COMPENSATOR, section_v_system

HELP = "run the Section V study (ablations, Monte-Carlo, robustness) and write an HTML report"


def add_arguments(parser):
    parser.add_argument("--out", type=Path, help="output folder (default: results/report-<time>)")
    parser.add_argument("--seeds", type=int, default=DEFAULT_SEEDS, metavar="N",
                        help=f"Monte-Carlo runs (noise seeds from 10001, plant masses x U(0.7, 1.3); default {DEFAULT_SEEDS})")
    parser.add_argument("--scheduler", metavar="ADDR", help="address of an existing Dask scheduler "
                        "(default: a local cluster of process workers)")
    parser.add_argument("--workers", type=int, metavar="N", help="local cluster: worker processes (default: CPU "
                        "count); with --scheduler: wait for N workers (default 1)")
    parser.add_argument("--t-end", type=float, help="run length [s] (default: the system's, 45 s); the claims' "
                        "thresholds are meant for the full run")
    parser.add_argument("--fmu-dir", type=Path, default=None, help="where the FMUs are built (default build/fmus)")
    parser.add_argument("--no-progress", action="store_true", help="no progress output")


def _note(text):
    print(f"triwheel: {text}", file=sys.stderr)


def build_numbers(plan, results, settings, checks) -> dict:
    """Every number of the report (what report.json holds, claims included)."""
    metrics = {r.key: analysis.run_metrics(results[r.key]["summary"]) for r in plan}
    series = {r.key: results[r.key].get("series") for r in plan}
    ab = analysis.ablation(metrics, plan)
    mc = analysis.montecarlo(metrics, series, plan)
    mc["per_run_rms_m"] = [(r.labels["mass_factor"], metrics[r.key]["position_error_rms_m"]) for r in plan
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
                progress=True) -> dict:
    """Run everything and write the report into ``out_dir``; returns the numbers."""
    t0, c0, tree0 = time.perf_counter(), time.process_time(), _tree_cpu()
    if seeds < 1:
        raise BadUsageError(f"--seeds {seeds}: must be >= 1")
    if workers is not None and workers < 1:
        raise BadUsageError(f"--workers {workers}: must be >= 1")
    system = section_v_system()
    t_end = system.stop_time if t_end is None else t_end
    if not t_end > system.start_time:
        raise BadUsageError(f"--t-end {t_end!r}: must be > {system.start_time!r} s")
    out_dir = make_out_dir(out_dir)
    base_text = rule_text()
    rule_paths = write_variants(out_dir, base_text)
    rule_texts = {name: rule_paths[name].read_text() for name in RULE_VARIANTS}
    rb = load_rule_base()
    plan = make_plan(seeds)
    if progress:
        _note(f"report: {len(plan)} runs of {t_end:g} s; results in {out_dir}")
    from ...fmus.build import DEFAULT_FMU_DIR
    with ThreadPoolExecutor(1) as pool:         # the client mostly waits for the workers meanwhile
        side = pool.submit(without_runs, rb, rule_paths, out_dir)
        results = execute_plan(plan, system, t_end, rule_texts, fmu_dir=fmu_dir or DEFAULT_FMU_DIR,
                               scheduler=scheduler, workers=workers, progress=progress)
        checks, figs = side.result()
    cluster = results[None]
    comp = defaults(COMPENSATOR)
    ablation_seeds = sorted({r.labels["seed"] for r in plan if r.group == "ablation" and r.labels["noise"]})
    detail_noise = noise_text({**comp, "noise": True, "seed": ablation_seeds[0]}) if ablation_seeds else "no noisy run"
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
                         "workers": cluster["workers"], "runs_cpu_time_s": runs_cpu, "client_cpu_time_s": client_cpu,
                         "cpu_time_s": _tree_cpu() - tree0}
    numbers["figures"] = {k: str(Path(v).relative_to(out_dir)) for k, v in figs.items()}
    (out_dir / "report.html").write_text(page(numbers, figs))
    write_json(out_dir / "report.json", numbers, indent=1)
    return numbers


def _tree_cpu() -> float:
    """User + system CPU seconds of this process and of its children that have ended."""
    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


def claims_text(claims) -> str:
    width = max(len(c["id"]) for c in claims)
    lines = [f"{'PASS' if c['passed'] else 'FAIL'}  {c['id']:<{width}}  {c['shown']}" for c in claims]
    return "\n".join(lines) + f"\nclaims: {sum(c['passed'] for c in claims)} of {len(claims)} pass\n"


def run(args) -> int:
    out = args.out or Path("results") / f"report-{datetime.now():%Y%m%d-%H%M%S}"
    numbers = make_report(out, seeds=args.seeds, scheduler=args.scheduler, workers=args.workers, t_end=args.t_end,
                          fmu_dir=args.fmu_dir, progress=not args.no_progress)
    print(claims_text(numbers["claims"]), end="")
    t = numbers["timing"]
    print(f"report: {out / 'report.html'} ({numbers['settings']['runs']} runs, {t['wall_time_s']:.0f} s wall, "
          f"{t['cpu_time_s']:.0f} s CPU)")
    return 0
