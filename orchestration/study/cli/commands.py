"""The commands of ``triwheel``: each takes the parsed arguments and returns the exit code.

Every command checks all of its input (the system, the options, the parameters) before it
writes anything, then owns its output folder for as long as it writes (``outputs``).
"""

import sys
from pathlib import Path

from ...core.values import INTEGER_MAX, parse_assignments
from .. import interrupts
from ..errors import BadUsageError
from ..outputs import default_folder, results_folder
from ..progress import Progress
from ..section_v.scenario import NOISE_PARAMETER, SEED_PARAMETER, load, noise_on


def _note(args, text: str) -> None:
    if not getattr(args, "quiet", False):
        print(f"triwheel: {text}", file=sys.stderr)


def _progress(args, unit="s", desc="") -> Progress:
    quiet = getattr(args, "quiet", False) or getattr(args, "no_progress", False)
    return Progress(enabled=not quiet, verbose=getattr(args, "verbose", False), unit=unit, desc=desc)


def _system_path(args):
    return Path(args.system) if getattr(args, "system", None) else None


def _parameter_types(system, in_process: bool, library) -> dict:
    """{component: {parameter: type}} from the in-process models, or from the FMUs (loaded once)."""
    if in_process:
        from ..section_v.models import parameter_types
        return {c.name: parameter_types(c.kind) for c in system.components}
    from ...core.fmi import load_fmus
    return {name: fmu.parameter_types() for name, fmu in load_fmus(system, library).items()}


def _overrides(args, types) -> dict:
    """--set, --noise and --seed as {component: {parameter: value}}, each typed."""
    out = parse_assignments(args.set, types)
    if getattr(args, "noise", False):
        out.setdefault(NOISE_PARAMETER[0], {})[NOISE_PARAMETER[1]] = True
    if getattr(args, "seed", None) is not None:
        out.setdefault(SEED_PARAMETER[0], {})[SEED_PARAMETER[1]] = args.seed
    return out


def _prepared(args, in_process: bool):
    """(system with --set/--noise/--seed applied and its FMUs found, FMU library)."""
    from ..section_v.run import fmu_library, with_fmus
    system, _ = load(_system_path(args))
    if not in_process:
        system = with_fmus(system, args.fmu_dir, log=lambda text: _note(args, text),
                           standalone=getattr(args, "standalone", False))
    library = fmu_library()
    system = system.with_parameters(_overrides(args, _parameter_types(system, in_process, library)))
    return system, library


# -- run -------------------------------------------------------------------------------------

def run(args) -> int:
    with interrupts.importing():
        from ..section_v.run import check_run, run_system
    if args.seed is not None and not 0 <= args.seed <= INTEGER_MAX:     # before any FMU is built or loaded
        raise BadUsageError(f"--seed {args.seed}: must be in [0, {INTEGER_MAX}] (an FMI Integer)")
    progress = _progress(args)
    progress.stage("checking the system")
    system, library = _prepared(args, args.in_process)
    checked = check_run(system, args.t_end, args.record_interval, args.in_process, library, args.coupling)
    for warning in checked.warnings:
        _note(args, f"warning: {warning}")
    if args.seed is not None and not noise_on(system):
        _note(args, f"warning: --seed {args.seed} has no effect: sensor noise is off (add --noise)")
    out = args.out if args.out is not None else default_folder(system.name)
    with results_folder(out, "run", args.overwrite, inputs=[p for p in [_system_path(args)] if p]) as out:
        result = run_system(system, out, coupling=args.coupling, in_process=args.in_process, library=library,
                            progress=progress, coalesce=not args.no_coalesce, checked=checked)
    print_summary(result)
    if result.summary.get("error"):
        print(f"triwheel: error: {result.summary['error']}", file=sys.stderr)
    return 0 if result.exit_code == 0 else 1


#: What the run's summary prints: (label, summary key, digits).
SUMMARY_LINES = (("status", "status", None), ("simulated [s]", "t_reached_s", 6), ("wall time [s]", "wall_time_s", 3),
                 ("real-time factor", "realtime_factor", 3),
                 ("position error final [m]", "position_error_final_m", 4),
                 ("position error RMS 2nd half [m]", "position_error_rms_second_half_m", 4),
                 ("heading error RMS 2nd half [deg]", "heading_error_rms_second_half_deg", 4),
                 ("steering error RMS 2nd half [deg]", "steering_error_rms_second_half_deg", 4),
                 ("settle time (< 0.2 m) [s]", "settle_time_s", 4))


def print_summary(result) -> None:
    from ..text import number
    s = result.summary
    rows = [(label, number(s.get(key), digits) if digits else str(s.get(key))) for label, key, digits in SUMMARY_LINES]
    if s.get("settle_time_s") is None and s.get("status") == "ok":
        rows[-1] = (rows[-1][0], "not settled")
    rows.append(("results", str(result.out_dir)))
    width = max(len(k) for k, _ in rows)
    for key, text in rows:
        print(f"{key:<{width}}  {text}")


# -- build, info, validate ------------------------------------------------------------------------

def build(args) -> int:
    with interrupts.importing():
        from ..fmu_cache import ensure_built
    folder = ensure_built(args.out, log=lambda text: _note(args, text), standalone=args.standalone)
    print(f"FMUs in {folder}")
    return 0


def info(args) -> int:
    with interrupts.importing():
        from ..section_v.run import fmu_library
    target = Path(args.target) if args.target else None
    if target is not None and target.suffix.lower() == ".fmu":
        _print_fmu(fmu_library().load(target))
        return 0
    system, _ = load(target)
    print(f"system {system.name} ({system.origin}): base step {system.base_step} s, "
          f"start {system.start_time} s, stop {system.stop_time} s")
    factors = system.step_factors()
    for c in system.components:
        params = ", ".join(f"{k}={v!r}" for k, v in c.parameters.items()) or "defaults"
        print(f"  {c.name:<22} step {c.step_size} s (x{factors[c.name]})  {Path(c.source).name}  [{params}]")
    print(f"connections ({len(system.connections)}):")
    for conn in system.connections:
        print(f"  {conn}")
    return 0


def _print_fmu(fmu) -> None:
    md = fmu.md
    exp = md.defaultExperiment
    experiment = "no default experiment" if exp is None else \
        f"default experiment: start {exp.startTime}, stop {exp.stopTime}, step {exp.stepSize} s"
    print(f"{fmu.path.name}: {md.modelName} (FMI {md.fmiVersion}, co-simulation, {experiment})")
    print(f"  {md.description or ''}")
    print(f"  generated by {md.generationTool or '?'} on {md.generationDateAndTime or '?'}")
    docs = Path(fmu.folder, "documentation", "index.html")
    print(f"  documentation: {'documentation/index.html' if docs.is_file() else 'none'}")
    for causality in ("parameter", "input", "output"):
        vars_ = [v for v in md.modelVariables if v.causality == causality]
        print(f"{causality}s ({len(vars_)}):")
        for v in vars_:
            start = f" = {v.start}" if v.start is not None else ""
            unit = f" [{v.unit}]" if v.unit else ""
            print(f"  {v.name:<20} {v.type:<8}{start:<28} {v.description or ''}{unit}")


def validate(args) -> int:
    with interrupts.importing():
        from ..section_v.run import check_run, fmu_library, with_fmus
    target = Path(args.target) if args.target else None
    library = fmu_library()
    if target is not None and target.suffix.lower() == ".fmu":
        from fmpy.validation import validate_fmu

        from ...core.errors import BadSystemError
        library.load(target)
        problems = validate_fmu(str(target))
        if problems:
            raise BadSystemError(f"{target}: " + "; ".join(problems))
        print(f"{target}: valid")
        return 0
    system, _ = load(target)
    system = with_fmus(system, args.fmu_dir, log=lambda text: _note(args, text))
    checked = check_run(system, library=library, coupling=args.coupling, check_fmus=True)
    for warning in checked.warnings:
        _note(args, f"warning: {warning}")
    print(f"{system.origin}: valid ({len(system.components)} components, {len(system.connections)} connections)")
    return 0


# -- export, compare, host-env --------------------------------------------------------------------

def export(args) -> int:
    with interrupts.importing():
        from ..portability.export import export_bundle
        from ..section_v.run import check_run
    system, library = _prepared(args, in_process=False)
    check_run(system, library=library)          # what run refuses is not exported either
    out = args.out if args.out is not None else default_folder("bundle", system.name)
    with results_folder(out, "export", args.overwrite, inputs=[p for p in [_system_path(args)] if p]) as out:
        bundle = export_bundle(system, out, library, system.connectors, exact_rates=args.exact_rates,
                               parameter_files=args.parameter_files)
    print(f"bundle {bundle.out_dir}:")
    for label, path in (("SSP", bundle.ssp), ("libcosim", bundle.osp), ("runner", bundle.runner),
                        ("README", bundle.readme)):
        print(f"  {label:<9} {path}")
    for comp, path in bundle.fmus.items():
        print(f"  {'FMU':<9} {path}  ({comp})")
    return 0


def compare(args) -> int:
    with interrupts.importing():
        import matplotlib.pyplot  # noqa: F401 - the figure's, imported now (a signal cannot cut it in half)

        from ..portability.compare import compare as compare_engines
        from ..portability.compare import table
        from ..section_v.run import check_run
        from .main import ENGINES
    engines = [e.strip() for e in args.engines.split(",") if e.strip()]
    unknown = [e for e in engines if e not in ENGINES]
    if unknown or not engines:
        raise BadUsageError(f"--engines {args.engines!r}: expected a comma-separated subset of {', '.join(ENGINES)}")
    args.set = []
    system, library = _prepared(args, in_process=False)
    checked = check_run(system, args.t_end, library=library)
    out = args.out if args.out is not None else default_folder("compare", system.name)
    with results_folder(out, "compare", args.overwrite, inputs=[p for p in [_system_path(args)] if p]) as out:
        report = compare_engines(system, out, engines, checked.t_end, log=lambda text: _note(args, f"compare: {text}"),
                                 library=library, progress=lambda engine: _progress(args, desc=engine))
    print(table(report["rows"]))
    print(f"\nresults in {out}")
    # a run that diverges is a result of the comparison, not a failure of the command; an engine
    # that ended without a result, or no engine run at all, is
    ran = [r for r in report["rows"] if r["status"] != "not run"]
    crashed = [r for r in ran if r["status"] == "failed" and r.get("t_reached_s") is None]
    return 0 if ran and not crashed else 1


def host_env(args) -> int:
    from ..portability import hostenv
    return hostenv.run(args)


# -- sweep, report, bench -------------------------------------------------------------------------

def sweep(args) -> int:
    with interrupts.importing():
        from ..sweeps.cluster import check_worker_options
        from ..sweeps.spec import read_spec
    check_worker_options(args.workers, args.worker_timeout)
    spec = read_spec(args.spec)
    for warning in spec.warnings():
        _note(args, f"warning: {args.spec}: {warning}")
    if args.resume and args.out is None:
        raise BadUsageError("--resume needs --out (the folder of the sweep to continue)")
    if args.dry_run:
        print(_plan_text(spec))
        return 0
    with interrupts.importing():
        import dask.distributed  # noqa: F401 - imported now: a signal cannot cut it in half
        import matplotlib.pyplot  # noqa: F401

        from ..sweeps.engine import run_sweep
        from ..sweeps.plots import summary_text
    out = args.out if args.out is not None else default_folder("sweep", spec.name)
    _note(args, f"sweep {spec.name}: {len(spec.points)} runs of {spec.t_end:g} s, axes "
                f"{', '.join(spec.axis_names)}; results in {out}")
    result = run_sweep(spec, out, scheduler=args.scheduler, workers=args.workers, fmu_dir=args.fmu_dir,
                       resume=args.resume, progress=not (args.quiet or args.no_progress), verbose=args.verbose,
                       plots=not args.no_plots, worker_timeout=args.worker_timeout, overwrite=args.overwrite)
    text = summary_text(result["rows"], spec, result)
    from ..outputs import write_text
    write_text(Path(out) / "summary.txt", text)
    print(text, end="")
    return 0 if result["failed"] == 0 else 1


def _plan_text(spec) -> str:
    from ..sweeps.estimate import estimate_text
    axes = ", ".join(f"{a.name} ({len(a.values)} values)" for a in spec.axes)
    return (f"sweep {spec.name}: {len(spec.points)} runs of {spec.t_end:g} s simulated; axes {axes}\n"
            + estimate_text(len(spec.points), spec.t_end))


def report(args) -> int:
    with interrupts.importing():
        from ..report.make import check_seeds, make_report
        from ..sweeps.cluster import check_worker_options
    check_seeds(args.seeds)
    check_worker_options(args.workers, args.worker_timeout)
    if args.dry_run:
        from ..report.make import dry_run_text
        print(dry_run_text(args.seeds, args.t_end, args.workers))
        return 0
    with interrupts.importing():
        import dask.distributed  # noqa: F401 - imported now: a signal cannot cut it in half
        import matplotlib.pyplot  # noqa: F401
    out = args.out if args.out is not None else default_folder("report")
    numbers = make_report(out, seeds=args.seeds, scheduler=args.scheduler, workers=args.workers, t_end=args.t_end,
                          fmu_dir=args.fmu_dir, progress=not (args.quiet or args.no_progress), verbose=args.verbose,
                          overwrite=args.overwrite)
    from ..report.claims import claims_text
    print(claims_text(numbers["claims"]), end="")
    t = numbers["timing"]
    print(f"report: {Path(out) / 'report.html'} ({numbers['settings']['runs']} runs, {t['wall_time_s']:.0f} s wall, "
          f"{t['cpu_time_s']:.0f} s CPU)")
    return 0


def bench(args) -> int:
    with interrupts.importing():
        import tempfile
        import time

    from .. import bench as measure
    from ..fmu_cache import ensure_built
    from ..outputs import write_json
    if args.repeat < 3:
        raise BadUsageError(f"--repeat {args.repeat}: at least 3 runs per measurement")
    from ..section_v.scenario import section_v_system
    t_end = measure.QUICK_T_END if args.quick else section_v_system().stop_time
    fmu_dir = ensure_built(args.fmu_dir, log=lambda text: _note(args, text))
    report: dict = {}
    with tempfile.TemporaryDirectory(prefix="triwheel-bench-") as work:
        t0 = time.perf_counter()
        try:
            measure.measure_all(report, t_end, args.repeat, args.quick, fmu_dir, work,
                                log=lambda m: print(m, file=sys.stderr))
        except measure.MeasurementFailed as exc:
            # what was measured before the failure is kept (--out), without the table of targets
            report.update(exc.partial)
            report["error"] = str(exc)
            if args.out:
                write_json(args.out, report)
            print(f"triwheel: bench: {exc}" + (f" (measured so far: {args.out})" if args.out else ""), file=sys.stderr)
            return 1
        report["bench_wall_time_s"] = time.perf_counter() - t0
    print(measure.table(report))
    if args.out:
        write_json(args.out, report)
    return 0


COMMANDS = {"run": run, "build": build, "info": info, "validate": validate, "export": export, "compare": compare,
            "host-env": host_env, "sweep": sweep, "report": report, "bench": bench}
