"""``triwheel bench``: how fast the loop runs, in process and through the FMUs, and where the time goes.

Every measurement runs the Section V scenario (``--quick``: its first 2 s) at
least three times in this one process and reports median, min and max. A
benchmark, not a test: the tests only check that ``bench --quick`` runs and
writes well-formed JSON.
"""

import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from ..components.errors import TriwheelError
from ..core.errors import CosimError
from .section_v.scenario import section_v_system, with_built_fmus

#: Simulated seconds of `--quick` (for the tests).
QUICK_T_END = 2.0
#: Targets the bench holds its measurements against (ratios measured side by side in one run).
TARGETS = {"fmu_sampled_over_in_process": 1.2, "master_overhead_fraction": 0.10,
           "in_process_realtime_factor": 60.0, "fmu_sampled_realtime_factor": 50.0}
#: Runs of the sweep-throughput measurement (``--quick``: 4). Sixteen, not eight: with 2 workers
#: each takes 8, and a sweep's start and its last, unshared run weigh less in the rate.
SWEEP_RUNS = 16
#: Runs per measurement: five medians are steadier than three on a machine whose speed wanders.
DEFAULT_REPEAT = 5
#: The four loop measurements (a quarter second each; the first two targets rest on them) run
#: this many times --repeat: a median of 15 stays put when a slow spell of the machine catches
#: a few runs in a row, one of 5 did not (the FMU / in-process ratio came out 1.09-1.24 in three
#: bench runs of the same code, with the ratio of the fastest runs at 1.09-1.13).
LOOP_RUNS_PER_REPEAT = 3
#: jacobi needs a softer steering gain to stay stable (docs/coupling.md).
JACOBI_OVERRIDES = {"DynamicController": {"K_s2": 5.0}}


class MeasurementFailed(TriwheelError, RuntimeError):
    """A run the bench measures failed: no number for it (exit 1, not a usage error).

    ``partial``: what the failed section had measured before (kept in the JSON).
    """

    def __init__(self, message, partial=None):
        super().__init__(message)
        self.partial = partial or {}


def _stats(values):
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "runs": values}


def machine() -> dict:
    """What the numbers were measured on."""
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import fmpy
    import numpy
    import pythonfmu
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(),
            "python": sys.version.split()[0], "numpy": numpy.__version__, "fmpy": fmpy.__version__,
            "pythonfmu": pythonfmu.__version__}



def _wall(summary) -> float:
    """Seconds from the first initialisation until the results are on disk (the writer has finished)."""
    return summary["wall_time_s"] + summary["recorder_wait_time_s"]


def _one(system, t_end, coupling, in_process, library, work):
    from .section_v.run import run_system
    out = Path(tempfile.mkdtemp(dir=work))
    kind = f"{coupling} {'in-process' if in_process else 'FMU'} run"
    try:
        result = run_system(system, out, t_end=t_end, coupling=coupling, in_process=in_process, library=library)
    except (TriwheelError, CosimError) as exc:      # refused before it ran (an FMU that does not load ...)
        raise MeasurementFailed(f"{kind} failed: {exc}") from None
    s = result.summary
    if s["status"] != "ok":
        raise MeasurementFailed(f"{kind} failed: {s['error']}")
    return s


def measure(t_end, repeat, fmu_dir, work, log=print) -> dict:
    """All measurements; returns the JSON-ready dict."""
    from .section_v.run import fmu_library
    system = with_built_fmus(section_v_system(), fmu_dir)
    library = fmu_library()
    runs: dict = {}
    plan = [("in_process", system, "sampled", True), ("fmu_sampled", system, "sampled", False),
            ("fmu_jacobi", system.with_parameters(JACOBI_OVERRIDES), "jacobi", False),
            ("in_process_jacobi", system.with_parameters(JACOBI_OVERRIDES), "jacobi", True)]
    # interleaved (A B C D A B C D ...): a machine that slows down for a while slows every kind alike
    try:
        for _ in range(repeat * LOOP_RUNS_PER_REPEAT):
            for name, sys_, coupling, in_process in plan:
                summary = _one(sys_, t_end, coupling, in_process, library, work)
                runs.setdefault(name, []).append(summary)
    except MeasurementFailed as exc:
        raise MeasurementFailed(str(exc), {"completed_runs_wall_time_s": {
            name: [_wall(r) for r in rs] for name, rs in runs.items()}}) from None
    for name in runs:
        log(f"bench: {name}: median {statistics.median(_wall(r) for r in runs[name]):.3f} s")
    res = {name: _stats([_wall(r) for r in rs]) for name, rs in runs.items()}
    med = {name: v["median"] for name, v in res.items()}
    fmu_runs = runs["fmu_sampled"]
    overhead = [_wall(r) - sum(r["fmu_time_s"].values()) for r in fmu_runs]
    algorithm = [o - r["recorder_time_s"] - r["recorder_wait_time_s"] for o, r in zip(overhead, fmu_runs, strict=True)]
    # per FMU step: the median over the runs of each (one run's slow spell moves one sample only)
    def us_per_step(rs, comp):
        return statistics.median(1e6 * r["fmu_time_s"][comp] / r["do_step_calls"][comp] for r in rs)
    per_step = {}
    for comp, calls in fmu_runs[0]["do_step_calls"].items():
        fmu_us, own_us = us_per_step(fmu_runs, comp), us_per_step(runs["in_process"], comp)
        per_step[comp] = {"fmu_us_per_step": fmu_us, "component_us_per_step": own_us,
                          "fmi_overhead_us_per_step": fmu_us - own_us, "do_step_calls": calls}
    pairs = [_wall(f) / _wall(i) for f, i in zip(runs["fmu_sampled"], runs["in_process"], strict=True)]
    ratios = {"fmu_sampled_over_in_process": med["fmu_sampled"] / med["in_process"],
              # not targets: other views of the same ratio where the machine's speed wanders (a slow
              # spell only adds time, so the fastest runs are the least disturbed: timeit's advice)
              "fmu_sampled_over_in_process_fastest": res["fmu_sampled"]["min"] / res["in_process"]["min"],
              "fmu_sampled_over_in_process_pair_median": statistics.median(pairs),
              "fmu_jacobi_over_in_process_jacobi": med["fmu_jacobi"] / med["in_process_jacobi"],
              # each run's share of its own wall time (the machine's speed changes between runs)
              "master_overhead_fraction": statistics.median(o / _wall(r)
                                                            for o, r in zip(overhead, fmu_runs, strict=True)),
              "master_algorithm_fraction": statistics.median(a / _wall(r)
                                                             for a, r in zip(algorithm, fmu_runs, strict=True)),
              "recorder_fraction": statistics.median((r["recorder_time_s"] + r["recorder_wait_time_s"]) / _wall(r)
                                                     for r in fmu_runs),
              "in_process_realtime_factor": t_end / med["in_process"],
              "fmu_sampled_realtime_factor": t_end / med["fmu_sampled"]}
    targets = {}
    for key, target in TARGETS.items():
        lower_is_better = key in ("fmu_sampled_over_in_process", "master_overhead_fraction")
        value = ratios[key]
        met = value <= target if lower_is_better else value >= target
        targets[key] = {"value": value, "target": target, "met": met}
    return {"machine": machine(), "scenario": {"system": system.origin, "t_end_s": t_end, "repeat": repeat,
                                               "loop_runs": repeat * LOOP_RUNS_PER_REPEAT,
                                               "record_interval_s": 0.01, "jacobi_overrides": JACOBI_OVERRIDES},
            "wall_time_s": res, "master_overhead_s": _stats(overhead), "master_algorithm_s": _stats(algorithm),
            "per_fmu_step": per_step,
            # each FMU run over the in-process run just before it (interleaved): the ratio's spread
            "pair_ratios": {"fmu_sampled_over_in_process": pairs},
            "ratios": ratios, "targets": targets}


def engines(t_end, repeat, fmu_dir, work, log=print) -> dict:
    """The exported system in libcosim and Ecos (each run in its own process), wall time of the run."""
    import subprocess

    from .portability.export import export_bundle
    system = with_built_fmus(section_v_system(), fmu_dir).with_parameters(JACOBI_OVERRIDES)
    (Path(work) / "bundle").mkdir()
    bundle = export_bundle(system, Path(work) / "bundle", exact_rates=True)   # the jacobi loop's schedule
    out = {}
    for engine in ("libcosim", "ecos"):
        walls = []
        for i in range(repeat):
            res = Path(work) / f"{engine}{i}"
            proc = subprocess.run([sys.executable, str(bundle.runner), engine, "--system", str(bundle.ssp),
                                   "--t-end", repr(t_end), "--out", str(res)], capture_output=True, text=True)
            if proc.returncode != 0:
                raise MeasurementFailed(f"{engine} run failed: {proc.stderr.strip()[-300:]}")
            walls.append(json.loads((res / "summary.json").read_text())["wall_time_s"])
        out[engine] = _stats(walls)
        log(f"bench: {engine}: median {out[engine]['median']:.3f} s")
    return out


def _seconds_per_run(tasks, bundle, work) -> float:
    """In a child process: mean seconds of :func:`~triwheel.study.sweeps.worker.execute_run` (the
    sweep's task, without Dask) over ``tasks``, after one warm-up run. Its FMU files and run
    folders go into the bench's ``work`` folder (removed with it), not the system's temp folder."""
    tempfile.tempdir = str(work)
    from .sweeps.worker import execute_run
    execute_run(tasks[0], bundle)
    t0 = time.perf_counter()
    for task in tasks:
        summary = execute_run(task, bundle)["summary"]
        if summary["status"] != "ok":
            raise RuntimeError(f"run {task['index']}: {summary['error']}")
    return (time.perf_counter() - t0) / len(tasks)


def _in_processes(ctx, arguments) -> list:
    """:func:`_seconds_per_run` of each of ``arguments``, all at once, one process each. The pool
    is closed and joined, not terminated: its processes exit normally and remove their FMU
    extractions (a terminated one leaves them in the temp folder)."""
    pool = ctx.Pool(len(arguments))
    try:
        return pool.starmap(_seconds_per_run, arguments)
    finally:
        pool.close()
        pool.join()


def machine_ceiling(spec, fmu_dir, runs, work) -> dict:
    """The speedup two plain processes get on this machine: the same runs of the sweep's task, once
    in one process and once split over two running at the same time (no Dask). Two cores that
    slow each other down (shared caches, a hypervisor's siblings) cap any scheduler below 2."""
    import multiprocessing

    from .sweeps.engine import make_tasks
    from .sweeps.worker import fmu_bundle
    bundle, base = fmu_bundle(with_built_fmus(spec.system, fmu_dir))
    tasks = make_tasks(spec, base, spec.points[:runs])
    ctx = multiprocessing.get_context("spawn")          # as Dask's workers: nothing inherited
    half = max(1, len(tasks) // 2)
    try:
        (alone,) = _in_processes(ctx, [(tasks, bundle, work)])
        both = _in_processes(ctx, [(tasks[:half], bundle, work), (tasks[half:] or tasks[:half], bundle, work)])
    except RuntimeError as exc:
        raise MeasurementFailed(f"two plain processes: {exc}") from None
    together = statistics.mean(both)
    return {"seconds_per_run_alone": alone, "seconds_per_run_two_at_once": together, "speedup": 2 * alone / together}


def sweep_throughput(t_end, runs, fmu_dir, work, repeat=DEFAULT_REPEAT, log=print) -> dict:
    """Runs per second of a sweep of ``runs`` noise seeds on warmed-up local clusters of 1 and 2
    workers, ``repeat`` times each, interleaved (1 2 1 2 ...: a slow spell of the machine slows
    both alike), and the ceiling two plain processes reach on this machine (:func:`machine_ceiling`).
    The speedup is the ratio of the median rates; the ratio of each pair is kept too."""
    from contextlib import ExitStack

    from .sweeps.cluster import local_cluster
    from .sweeps.engine import run_sweep
    from .sweeps.spec import parse_spec
    def spec(n, name):
        return parse_spec({"sweep": {"name": name, "t_end": t_end}, "fixed": {"KinematicCompensator.noise": True},
                           "axes": {"KinematicCompensator.seed": {"range": {"start": 1, "stop": n}}}})
    rates: dict[int, list[float]] = {1: [], 2: []}
    with ExitStack() as stack:
        clusters = {n: stack.enter_context(local_cluster(n)) for n in rates}
        for n, cluster in clusters.items():
            # warm up: every worker imports triwheel and unpacks the FMUs before the clock starts
            run_sweep(spec(n, "warmup"), Path(work) / f"warmup{n}", scheduler=cluster.scheduler_address,
                      fmu_dir=fmu_dir, plots=False)
        for r in range(repeat):
            for n, cluster in clusters.items():
                t0 = time.perf_counter()
                result = run_sweep(spec(runs, "bench"), Path(work) / f"sweep{n}-{r}",
                                   scheduler=cluster.scheduler_address, fmu_dir=fmu_dir, plots=False)
                wall = time.perf_counter() - t0
                if result["failed"]:
                    first = next(row["error"] for row in result["rows"] if row["status"] != "ok")
                    raise MeasurementFailed(f"sweep with {n} worker(s): {result['failed']} of {runs} runs "
                                            f"failed (first: {first})")
                rates[n].append(runs / wall)
            log(f"bench: sweep {r + 1}/{repeat}: {rates[1][-1]:.2f} runs/s with 1 worker, "
                f"{rates[2][-1]:.2f} with 2")
    out: dict[str, Any] = {f"{n}_workers": {"runs": runs, "runs_per_s": _stats(rs)} for n, rs in rates.items()}
    out["speedup"] = out["2_workers"]["runs_per_s"]["median"] / out["1_workers"]["runs_per_s"]["median"]
    out["pair_speedups"] = [b / a for a, b in zip(rates[1], rates[2], strict=True)]
    out["two_plain_processes"] = machine_ceiling(spec(runs, "ceiling"), fmu_dir, runs, work)
    log(f"bench: two plain processes: x{out['two_plain_processes']['speedup']:.2f} (the machine's ceiling)")
    return out


def table(report) -> str:
    lines = [f"{'measurement':<28}{'median s':>10}{'min s':>10}{'max s':>10}"]
    for name, v in report["wall_time_s"].items():
        lines.append(f"{name:<28}{v['median']:>10.3f}{v['min']:>10.3f}{v['max']:>10.3f}")
    for name, v in report.get("engines", {}).items():
        lines.append(f"{name + ' (K_s2 = 5)':<28}{v['median']:>10.3f}{v['min']:>10.3f}{v['max']:>10.3f}")
    for key, label in (("master_overhead_s", "master + recorder"), ("master_algorithm_s", "master algorithm")):
        v = report[key]
        lines.append(f"{label:<28}{v['median']:>10.3f}{v['min']:>10.3f}{v['max']:>10.3f}")
    lines.append("")
    lines.append(f"{'per FMU step':<24}{'FMU us':>10}{'own us':>10}{'FMI us':>10}{'calls':>8}")
    for comp, v in report["per_fmu_step"].items():
        lines.append(f"{comp:<24}{v['fmu_us_per_step']:>10.1f}{v['component_us_per_step']:>10.1f}"
                     f"{v['fmi_overhead_us_per_step']:>10.1f}{v['do_step_calls']:>8}")
    sw = report.get("sweep_throughput")
    if sw:
        lines.append("")
        one, two = sw["1_workers"]["runs_per_s"], sw["2_workers"]["runs_per_s"]
        lines.append(f"sweep of {sw['1_workers']['runs']} runs, {len(one['runs'])} times (median, min-max): "
                     f"{one['median']:.2f} ({one['min']:.2f}-{one['max']:.2f}) runs/s with 1 worker, "
                     f"{two['median']:.2f} ({two['min']:.2f}-{two['max']:.2f}) with 2 (x{sw['speedup']:.2f}; "
                     f"pairs {min(sw['pair_speedups']):.2f}-{max(sw['pair_speedups']):.2f}); two plain "
                     f"processes without Dask: x{sw['two_plain_processes']['speedup']:.2f}")
    r = report["ratios"]
    lines.append("")
    lines.append(f"FMU / in-process: {r['fmu_sampled_over_in_process']:.3f} (medians), "
                 f"{r['fmu_sampled_over_in_process_fastest']:.3f} (fastest runs), "
                 f"{r['fmu_sampled_over_in_process_pair_median']:.3f} (median of the interleaved pairs)")
    lines.append("")
    for key, v in report["targets"].items():
        lines.append(f"{key:<36}{v['value']:>8.3f}  target {v['target']:<6} {'met' if v['met'] else 'NOT met'}")
    return "\n".join(lines)


def measure_all(report, t_end, repeat, quick, fmu_dir, work, log) -> None:
    """Fill ``report`` section by section (a failure leaves the sections measured before it)."""
    report.update(measure(t_end, repeat, fmu_dir, work, log=log))
    report["engines"] = engines(t_end, repeat, fmu_dir, work, log=log)
    fastest = min(v["median"] for v in report["engines"].values())
    report["targets"]["faster_than_libcosim_and_ecos"] = {
        "value": report["wall_time_s"]["fmu_sampled"]["median"] / fastest, "target": 1.0,
        "met": report["wall_time_s"]["fmu_sampled"]["median"] < fastest}
    report["sweep_throughput"] = sweep_throughput(t_end, 4 if quick else SWEEP_RUNS, fmu_dir, work,
                                                  repeat=repeat, log=log)
    report["targets"]["two_workers_speedup"] = {"value": report["sweep_throughput"]["speedup"], "target": 1.8,
                                                "met": report["sweep_throughput"]["speedup"] >= 1.8}
