"""Run the report's plan on Dask: FMU runs through the sweep engine's worker, in-process runs here.

One cluster (a LocalCluster unless ``scheduler`` names one) serves both engines. An FMU run is a
sweep task (``sweeps.worker.execute_run``: the FMUs built once, shipped as bytes); an in-process
run (:func:`execute_in_process`) builds the components on the worker, runs them with the same
master and computes its metrics there, so only numbers travel back. Rule files travel as text
and are written once per worker process.
"""

import hashlib
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ...components.errors import TriwheelError
from ...core.errors import CosimError
from ..section_v.run import run_system, with_fmus
from ..section_v.scenario import COMPENSATOR, section_v_system
from ..sweeps.cluster import RunProgress, check_workers, connect, note, shut_down
from ..sweeps.spec import build_system
from ..sweeps.worker import execute_run, fmu_bundle
from .analysis import DETAIL_COLUMNS, TRACKING_COLUMNS, ok, position_error_series, run_metrics
from .plan import DETAIL_INTERVAL, PlannedRun

#: The base system of the in-process runs, read once per worker process.
_BASE: list = []


def _base_system():
    if not _BASE:
        _BASE.append(section_v_system())
    return _BASE[0]


def rule_path(name: str, text: str) -> Path:
    """The rule file ``name`` with ``text`` on this machine, written once per process and content."""
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / f"triwheel-rules-{os.getpid()}-{digest}"
    path = folder / f"{name.replace(':', '_')}.toml"
    if not path.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{path.name}.tmp"
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def series_columns(run: PlannedRun) -> tuple:
    """The columns a run sends back: all the detail runs need, or the tracking columns, or none."""
    if not run.series:
        return ()
    return DETAIL_COLUMNS if run.record_interval == DETAIL_INTERVAL else TRACKING_COLUMNS


def make_task(index: int, run: PlannedRun, t_end: float, cap: float | None = None) -> dict[str, Any]:
    """The task of one planned run: what the worker needs, nothing of the client's. It runs to its own
    stop time (``run.t_end``, else ``t_end``), at most to ``cap`` if given (``--t-end``)."""
    run_t_end = run.t_end if run.t_end is not None else t_end
    run_t_end = run_t_end if cap is None else min(run_t_end, cap)
    return {"index": index, "key": run.key, "settings": dict(run.settings), "t_end": run_t_end,
            "coupling": run.coupling, "record_interval": run.record_interval, "rules": dict(run.rules),
            "series": list(series_columns(run)),
            "error_series": (run.group == "heldout" and run.labels.get("law") == "fuzzy"
                             and run.labels["seed"] is not None)}


def execute_in_process(task: dict, rule_texts: dict) -> dict[str, Any]:
    """One in-process run on a worker: its metrics, and the columns asked for."""
    system = build_system(_base_system(), task["settings"], task["t_end"])
    if task["rules"]:
        system = system.with_parameters({COMPENSATOR: {param: str(rule_path(name, rule_texts[name]))
                                                       for param, name in task["rules"].items()}})
    data = None
    try:
        result = run_system(system, None, t_end=task["t_end"], coupling=task["coupling"], in_process=True,
                            record_interval=task["record_interval"], keep_results=True, figures=False)
        summary = result.summary
        if result.results is not None and len(result.results):
            data = {n: np.asarray(result.results[n]) for n in result.results.dtype.names}
    except (TriwheelError, CosimError) as exc:
        summary = {"status": "failed", "error": str(exc)}
    metrics = run_metrics(summary, data, system.start_time, task["t_end"])
    out: dict[str, Any] = {"index": task["index"], "metrics": metrics}
    if task["series"] and data is not None:
        out["series"] = {c: data[c].copy() for c in task["series"] if c in data}
    if task["error_series"] and data is not None and ok(metrics):
        out["position_error"] = position_error_series(data)
    return out


def _fmu_task(index: int, run: PlannedRun, base, t_end: float, cap: float | None, rule_texts: dict) -> dict[str, Any]:
    task = make_task(index, run, t_end, cap)
    fmu = {"index": index, "system": build_system(base, run.settings, task["t_end"]), "t_end": task["t_end"],
           "coupling": run.coupling, "record_interval": run.record_interval, "series": task["series"]}
    if run.rules:
        fmu["attachments"] = [(COMPENSATOR, param, f"{name.replace(':', '_')}.toml", rule_texts[name])
                              for param, name in run.rules.items()]
    return fmu


def _fmu_result(result: dict, run: PlannedRun, t_end: float, start_time: float) -> dict[str, Any]:
    series = result.get("series")
    metrics = run_metrics(result["summary"], series, start_time, t_end)
    return {"metrics": metrics, "series": series}


def execute_plan(plan, cap, rule_texts, *, fmu_dir=None, scheduler=None, workers=None, progress=True,
                 verbose=False) -> dict:
    """{run key: {"metrics", "series"?, "position_error"?}} of every planned run (each to its stop time,
    at most ``cap`` if not None), and the cluster's size and wall time under the key None."""
    system = _base_system()
    t_end = system.stop_time
    fmu_runs = [i for i, r in enumerate(plan) if r.engine == "fmu"]
    bundle, base = (None, None)
    if fmu_runs:
        bundle, base = fmu_bundle(with_fmus(system, fmu_dir, log=note if progress else None))
    t0 = time.perf_counter()
    client, cluster, n_workers = connect(scheduler, workers, len(plan))
    results: dict = {}
    bar, pending = None, {}
    try:
        check_workers(client)
        from dask.distributed import as_completed
        shared_bundle = client.scatter([bundle], broadcast=True, hash=False)[0] if bundle is not None else None
        [shared_rules] = client.scatter([rule_texts], broadcast=True, hash=False)
        tag = f"triwheel-report-{os.getpid()}-{time.time_ns()}"
        for i, run in enumerate(plan):
            if run.engine == "fmu":
                future = client.submit(execute_run, _fmu_task(i, run, base, t_end, cap, rule_texts), shared_bundle,
                                       key=f"{tag}-{i}", priority=len(plan) - i, pure=False)
            else:
                future = client.submit(execute_in_process, make_task(i, run, t_end, cap), shared_rules,
                                       key=f"{tag}-{i}", priority=len(plan) - i, pure=False)
            pending[future.key] = (future, i)
        bar = RunProgress(len(plan), 0, 0, progress, verbose, "report")
        for future in as_completed([f for f, _ in pending.values()]):
            _, i = pending.pop(future.key)
            run = plan[i]
            try:
                result = future.result()
            except Exception as exc:        # noqa: BLE001 - the worker died (KilledWorker): a failed run
                result = {"summary": {"status": "failed", "error": f"{type(exc).__name__}: {exc}"},
                          "metrics": {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}}
            future.release()
            if run.engine == "fmu" and "summary" in result:
                run_t_end = make_task(i, run, t_end, cap)["t_end"]
                result = _fmu_result(result, run, run_t_end, system.start_time)
            results[run.key] = result
            bar.update(result["metrics"].get("status") == "ok")
    finally:
        if bar is not None:
            bar.close()
        shut_down(client, cluster, pending)
    results[None] = {"workers": n_workers, "wall_time_s": time.perf_counter() - t0}
    return results
