"""Run the report's plan on the sweep engine: the FMUs on a Dask cluster, one task per run.

The same machinery as ``triwheel sweep`` (``sweeps``): the FMUs built once and shipped to
the workers as bytes, ``execute_run`` on each worker, a LocalCluster unless ``scheduler``
names one. Ablation rule files travel with their tasks as text (``attachments``), and each
run sends back the columns its plan entry asks for (``series``).
"""

import time

from ..section_v.run import with_fmus
from ..section_v.scenario import COMPENSATOR
from ..sweeps.cluster import RunProgress, check_workers, connect, note, shut_down
from ..sweeps.spec import build_system
from ..sweeps.worker import execute_run, fmu_bundle
from .plan import PlannedRun


def make_task(index: int, run: PlannedRun, base, t_end: float, rule_texts: dict) -> dict:
    """The task of one planned run (what ``execute_run`` takes)."""
    task = {"index": index, "system": build_system(base, run.settings, t_end), "t_end": t_end,
            "coupling": "sampled", "record_interval": run.record_interval, "series": list(run.series)}
    if run.rule is not None:
        task["attachments"] = [(COMPENSATOR, "rule_file", f"rules_{run.rule}.toml", rule_texts[run.rule])]
    return task


def execute_plan(plan, system, t_end, rule_texts, *, fmu_dir=None, scheduler=None, workers=None,
                 progress=True, verbose=False) -> dict:
    """{run key: {"summary", "series"}} of every planned run, and the cluster's size and wall time
    under the key None."""
    system = with_fmus(system, fmu_dir, log=note if progress else None)
    bundle, base = fmu_bundle(system)
    tasks = [make_task(i, run, base, t_end, rule_texts) for i, run in enumerate(plan)]
    t0 = time.perf_counter()
    client, cluster, n_workers = connect(scheduler, workers, len(tasks))
    results, bar, pending = {}, None, {}
    try:
        check_workers(client)
        from dask.distributed import as_completed
        [shared] = client.scatter([bundle], broadcast=True, hash=False)
        for task in tasks:
            # in plan order: the stability grid (short diverging runs) comes last
            future = client.submit(execute_run, task, shared, key=f"triwheel-report-{id(tasks)}-{task['index']}",
                                   priority=-task["index"], pure=False)
            pending[future.key] = (future, task["index"])
        bar = RunProgress(len(tasks), 0, 0, progress, verbose, "report")
        for future in as_completed([f for f, _ in pending.values()]):
            _, index = pending.pop(future.key)
            try:
                result = future.result()
            except Exception as exc:        # noqa: BLE001 - the worker died (KilledWorker): a failed run
                result = {"summary": {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}}
            future.release()
            results[plan[index].key] = {"summary": result["summary"], "series": result.get("series")}
            bar.update(result["summary"].get("status") == "ok")
    finally:
        if bar is not None:
            bar.close()
        shut_down(client, cluster, pending)
    results[None] = {"workers": n_workers, "wall_time_s": time.perf_counter() - t0}
    return results
