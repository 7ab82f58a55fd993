"""``triwheel sweep``: Monte-Carlo, gain and rate sweeps of full FMU co-simulations on Dask.

The client parses the spec (``spec``), builds the FMUs once, and submits one task per run to a
Dask cluster: a LocalCluster of process workers by default, or an existing cluster
(``scheduler``). The FMU files are scattered to the workers as bytes (no shared filesystem
needed); each task runs one co-simulation on its worker (``worker.execute_run``) and sends back
its summary, parameters.json and SystemStructure.ssd, which the client keeps in
``OUT/runs/NNNN/``. Rows go to the table (``table``) as runs finish; the table is sorted by run
index, so its content does not depend on the workers.
"""

import os
import shutil
import time
from datetime import datetime

from ..errors import BadUsageError
from ..outputs import results_folder, write_json, write_text
from ..section_v.run import check_options, with_fmus
from .cluster import WORKER_TIMEOUT_S, RunProgress, check_worker_options, check_workers, connect, note, shut_down
from .table import JOURNAL, Table, make_row, resumed
from .worker import execute_run, fmu_bundle, keep_foreign_fmus

#: How often a run is submitted again after the cluster lost it (a worker died, the shared FMU data
#: went with every worker that held it): such a failure is the cluster's, never journaled as the run's.
INFRASTRUCTURE_RETRIES = 3


class ClusterGone(RuntimeError):
    """The cluster has no worker left to run on."""


class SharedBundle:
    """The FMU bundle scattered to the workers, scattered again when the cluster has lost it (every
    worker that held it died: their nannies restart them empty)."""

    def __init__(self, client, bundle, timeout=WORKER_TIMEOUT_S):
        self.client, self.bundle, self.timeout = client, bundle, timeout
        self._future = None

    def future(self):
        """The scattered bundle; :class:`ClusterGone` if no worker is there to hold it."""
        if self._future is None or self._future.status != "finished":
            try:
                self.client.wait_for_workers(1, timeout=self.timeout)
                [self._future] = self.client.scatter([self.bundle], broadcast=True, hash=False)
            except Exception as exc:      # noqa: BLE001 - WorkerStartTimeoutError, TimeoutError, CommClosedError ...
                raise ClusterGone(f"no worker came back within {self.timeout:g} s (--worker-timeout) "
                                  f"({type(exc).__name__}: {exc})") from None
        return self._future

    def lost(self, used) -> None:
        """A task that had ``used`` failed on the cluster: scatter again before the next submission
        (once for all the tasks that failed with the same data)."""
        if used is self._future:
            self._future = None


def make_tasks(spec, base, points) -> list:
    """The task of each of ``points`` (of ``spec``): what ``worker.execute_run`` takes, ``base`` the
    system whose FMU sources are bare file names (``worker.fmu_bundle``)."""
    from .spec import build_system
    return [{"index": p.index, "system": build_system(base, {**spec.fixed, **p.values}, spec.t_end),
             "t_end": spec.t_end, "coupling": spec.coupling, "record_interval": spec.record_interval}
            for p in points]


def _run_dir_name(index, total):
    return f"runs/{index:0{max(4, len(str(total - 1)))}d}"


def _keep_run(out_dir, rel, result):
    d = out_dir / rel
    d.mkdir(parents=True, exist_ok=True)
    write_json(d / "summary.json", result["summary"])
    for name, text in result["files"].items():
        write_text(d / name, text)


def run_sweep(spec, out_dir, *, scheduler=None, workers=None, fmu_dir=None, resume=False, progress=False,
              verbose=False, plots=True, worker_timeout=WORKER_TIMEOUT_S, overwrite=False) -> dict:
    """Run every point of ``spec`` (a SweepSpec) that ``out_dir`` does not hold yet.

    Returns {"rows": rows by index, "table": files, "plots": files, "failed": n, "workers": n,
    "wall_time_s": s}. Ctrl-C leaves the journal and the sorted CSV of the finished runs.
    """
    check_worker_options(workers, worker_timeout)
    if spec.points:                           # the first run stands for all: one system, its checks
        check_options(spec.system_for(spec.points[0]), spec.t_end, spec.record_interval, spec.coupling)

    def resumable(entries):
        return resume and JOURNAL in entries
    with results_folder(out_dir, "sweep", overwrite, keep=resumable) as out:
        return _sweep_owned(spec, out, scheduler, workers, fmu_dir, resume, progress, verbose, plots,
                            worker_timeout)


def _sweep_owned(spec, out_dir, scheduler, workers, fmu_dir, resume, progress, verbose, plots,
                 worker_timeout) -> dict:
    digest = spec.digest()
    journal = out_dir / JOURNAL
    done = resumed(journal, digest, len(spec.points)) if resume and journal.exists() else None
    todo = [p for p in spec.points if p.index not in (done or {})]
    total = len(spec.points)
    t0 = time.perf_counter()
    n_workers, client, cluster = 0, None, None
    if todo:            # connect before the journal: a bad address leaves no sweep behind
        system = with_fmus(spec.system, fmu_dir, log=note if progress else None)
        bundle, base = fmu_bundle(system)
        keep_foreign_fmus(bundle, out_dir)
        client, cluster, n_workers = connect(scheduler, workers, len(todo), worker_timeout)
    header = {"name": spec.name, "spec": str(spec.path), "digest": digest, "runs": total,
              "axes": list(spec.axis_names), "started": datetime.now().isoformat(timespec="seconds")}
    try:
        table = Table(out_dir, header, done)
    except OSError as exc:
        if client is not None:
            shut_down(client, cluster, {})
        raise BadUsageError(f"--out {out_dir}: cannot be written: {exc.strerror}") from None
    try:
        shutil.copyfile(spec.path, out_dir / "spec.toml")
    except (OSError, shutil.SameFileError):
        pass
    failed_before = sum(1 for r in table.rows.values() if r["status"] != "ok")
    unfinished: dict = {}               # run index -> the cluster's last error (not journaled)
    if todo:
        bar = None
        pending: dict = {}
        assert client is not None           # connected above, as there is work
        try:
            check_workers(client)
            from dask.distributed import as_completed
            shared = SharedBundle(client, bundle, worker_timeout)
            tag = digest[:10] + "-" + os.urandom(4).hex()
            points = {p.index: p for p in todo}
            tasks = dict(zip((p.index for p in todo), make_tasks(spec, base, todo), strict=True))
            attempts: dict = {}
            used: dict = {}

            def submit(index):
                attempts[index] = attempts.get(index, 0) + 1
                used[index] = shared.future()
                future = client.submit(execute_run, tasks[index], used[index],
                                       key=f"triwheel-run-{tag}-{index}-{attempts[index]}",
                                       priority=-index, pure=False)
                pending[future.key] = (future, index)
                return future
            queue = as_completed([submit(p.index) for p in todo])
            bar = RunProgress(total, total - len(todo), failed_before, progress, verbose, f"sweep {spec.name}")
            for future in queue:
                _, index = pending.pop(future.key)
                try:
                    result = future.result()
                except Exception as exc:        # noqa: BLE001 - the cluster's failure, not the run's (execute_run
                    future.release()            # returns a run's own failure as its summary)
                    if attempts[index] > INFRASTRUCTURE_RETRIES:
                        unfinished[index] = f"{type(exc).__name__}: {exc}"
                        continue
                    shared.lost(used[index])
                    try:
                        queue.add(submit(index))
                    except ClusterGone as gone:   # stop: what is left is not journaled, --resume runs it
                        unfinished.update({i: str(gone) for i in [index] + [i for _, i in pending.values()]})
                        break
                    continue
                future.release()
                rel = _run_dir_name(index, total)
                _keep_run(out_dir, rel, result)
                row = make_row(index, points[index].values, result["summary"], rel)
                table.add(row)
                bar.update(row["status"] == "ok")
        except KeyboardInterrupt:
            table.close()
            note(f"interrupted: {len(table.rows)} of {total} runs are in {out_dir / 'sweep.csv'} "
                 f"(continue with --resume)")
            raise
        except Exception:
            table.close()
            raise
        finally:
            if bar is not None:
                bar.close()
            shut_down(client, cluster, pending)
    files = table.close()
    rows = [table.rows[i] for i in sorted(table.rows)]
    plot_files = []
    if plots and rows:
        from .plots import make_plots
        plot_files = make_plots(rows, spec, out_dir / "plots")
    if unfinished:
        first = min(unfinished)
        note(f"{len(unfinished)} run(s) not completed because the cluster failed (run {first}: "
             f"{unfinished[first][:200]}); they are not in the journal: continue with --resume")
    return {"rows": rows, "table": files, "plots": plot_files, "workers": n_workers, "unfinished": sorted(unfinished),
            "failed": sum(1 for r in rows if r["status"] != "ok") + len(unfinished),
            "wall_time_s": time.perf_counter() - t0}
