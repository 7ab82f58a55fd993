"""``triwheel sweep SPEC``: Monte-Carlo, gain and rate sweeps of full FMU co-simulations on Dask.

The client parses the SPEC (``sweep_spec``), builds the FMUs once, and submits one task per
run to a Dask cluster: a LocalCluster of process workers by default, or an existing cluster
with ``--scheduler tcp://HOST:PORT``. The FMU files are scattered to the workers as bytes
(no shared filesystem needed); each task runs ``run_system`` in a temporary folder on its
worker and sends back summary.json, parameters.json and SystemStructure.ssd, which the client
keeps in ``OUT/runs/NNNN/``. Rows go to the table (``sweep_table``) as runs finish; the table
is sorted by run index, so its content does not depend on the workers.
"""

import hashlib
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from datetime import datetime
from pathlib import Path

from ...components.errors import TriwheelError
from .errors import BadUsageError
from .json_files import write_json
from .results_folder import make_out_dir, owned
from .run import run_system
from ..core.scratch import scratch_dir
from ..core.ssp import SSD_NAME, write_ssd

HELP = "run a sweep (Monte-Carlo, gains, rates) of FMU co-simulations on Dask"
EXIT_OK, EXIT_SOME_FAILED = 0, 1
#: Files of a run's folder that travel back from the worker with its summary (a few kB; results.csv,
#: about 3 MB for 45 s, does not: ``triwheel run OUT/runs/NNNN`` redoes a run in full).
KEPT_FILES = ("parameters.json", "SystemStructure.ssd")
#: Seconds to wait for an existing cluster's scheduler to answer, and (default of --worker-timeout)
#: for its workers: at the start, and after the cluster lost them. A local cluster's nannies bring
#: killed workers back with triwheel imported in 2.2-3.3 s on a 2-core machine; a remote or
#: adaptive cluster that starts machines on demand may need more.
CONNECT_TIMEOUT_S, WORKER_TIMEOUT_S = 20.0, 60.0


def add_arguments(parser):
    parser.add_argument("spec", help="sweep file (TOML), or the name of a shipped one (montecarlo, rate_grid)")
    parser.add_argument("--scheduler", metavar="ADDR",
                        help="address of an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 "
                             "(default: a local cluster of process workers)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="local cluster: number of worker processes (default: CPU count); "
                             "with --scheduler: wait until N workers are connected (default 1)")
    parser.add_argument("--out", type=Path, help="output folder (default: results/sweep-<name>-<time>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue an interrupted sweep in --out: run only the runs not in its journal")
    parser.add_argument("--fmu-dir", type=Path, default=None,
                        help="where the FMUs are built (default build/fmus)")
    parser.add_argument("--worker-timeout", type=float, default=WORKER_TIMEOUT_S, metavar="S",
                        help="seconds to wait for workers, at the start and after the cluster lost them "
                             f"(default {WORKER_TIMEOUT_S:.0f})")
    parser.add_argument("--no-plots", action="store_true", help="no figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress output")


# -- the worker side ------------------------------------------------------------------

#: One run at a time per worker process: the FMUs (pythonfmu) embed this interpreter.
_RUN_LOCK = threading.Lock()
_FMU_DIRS = {}


def fmu_bundle(system, fmu_dir) -> tuple:
    """(bundle, system): the FMU files the client would load for ``system``, as
    {"digest", "files": {file name: bytes}}, and the system with each source reduced to its
    file name (what a worker finds in the folder it writes the bundle to)."""
    from dataclasses import replace
    from ..core.fmu_slave import resolve_fmu
    files, comps, sources = {}, [], {}
    for c in system.components:
        path = resolve_fmu(c, system, fmu_dir)
        sources[c.name] = str(path.resolve())
        data = path.read_bytes()
        if files.get(path.name, data) != data:
            raise BadUsageError(f"{system.origin}: two components use different FMU files named {path.name!r}")
        files[path.name] = data
        comps.append(replace(c, source=path.name))
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + hashlib.sha256(files[name]).digest())
    # sources: the client's files, named in the SystemStructure.ssd a run sends back (so that
    # `triwheel run OUT/runs/NNNN` finds them; the worker's folder is gone by then)
    return {"digest": h.hexdigest(), "files": files, "sources": sources}, replace(system, components=tuple(comps))


def materialize(bundle: dict) -> Path:
    """The bundle's FMUs as files on this worker (written once per process and digest)."""
    digest = bundle["digest"]
    if digest in _FMU_DIRS and _FMU_DIRS[digest].is_dir():
        return _FMU_DIRS[digest]
    final = scratch_dir() / f"triwheel-fmus-{digest[:16]}"
    if not final.is_dir():
        tmp = Path(tempfile.mkdtemp(prefix="triwheel-fmus-", dir=final.parent))
        for name, data in bundle["files"].items():
            (tmp / name).write_bytes(data)
        try:
            os.rename(tmp, final)           # atomic: another process of the same host may race us
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
    _FMU_DIRS[digest] = final
    return final


def execute_run(task: dict, bundle: dict) -> dict:
    """One co-simulation on a worker: {"index", "summary", "files", "worker"}, and "series" if asked.

    Optional task keys: ``attachments``, a list of (component, parameter, file name, text): each
    text is written into the run's folder on the worker and the parameter set to that file (a
    rule file travels this way, no shared filesystem needed); ``series``, a list of result
    columns: the run then writes results.csv and sends those columns back as float arrays
    ({column: array}, one value per recorded row: choose ``record_interval`` to decimate).

    Any failure, including one before the first step (a parameter the FMU refuses), is a
    summary with status "failed" and the error: a failed run is a row, not a crashed sweep.
    """
    series = None
    with _RUN_LOCK:
        fmu_dir = materialize(bundle)
        from dataclasses import replace
        system = task["system"]     # sources are bare file names: point them into this worker's folder
        system = replace(system, components=tuple(
            replace(c, source=str(fmu_dir / Path(c.source).name)) for c in system.components))
        tmp = Path(tempfile.mkdtemp(prefix=f"triwheel-run{task['index']}-", dir=scratch_dir()))
        try:
            try:
                overrides = {}
                for comp, param, name, text in task.get("attachments", ()):
                    (tmp / name).write_text(text)
                    overrides.setdefault(comp, {})[param] = str(tmp / name)
                task = {**task, "system": system.with_parameters(overrides) if overrides else system}
                # no Fig. 6 and 7 and no results.csv unless a series is asked for: the run folder is
                # temporary (KEPT_FILES come back), drawing costs ~1.2 s a run and the CSV's text as
                # much as a third of the run
                summary = run_system(task["system"], tmp, t_end=task["t_end"], coupling=task["coupling"],
                                     fmu_dir=fmu_dir, record_interval=task["record_interval"],
                                     progress=False, figures=False,
                                     results_csv=bool(task.get("series"))).summary
            except TriwheelError as exc:
                summary = {"status": "failed", "error": str(exc)}
            except Exception as exc:            # noqa: BLE001 - any failure of one run is that run's row
                summary = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
            if task.get("series") and (tmp / "results.csv").is_file():
                try:
                    series = read_columns(tmp / "results.csv", task["series"])
                except (OSError, ValueError, TriwheelError) as exc:     # the run's row stays; no series
                    summary["series_error"] = f"{type(exc).__name__}: {exc}"
            if (tmp / SSD_NAME).is_file() and bundle.get("sources"):
                write_ssd(task["system"], tmp / SSD_NAME, sources=bundle["sources"])
            files = {n: (tmp / n).read_text() for n in KEPT_FILES if (tmp / n).is_file()}
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    result = {"index": task["index"], "summary": summary, "files": files,
              "worker": f"{os.uname().nodename}:{os.getpid()}"}
    if series is not None:
        result["series"] = series
    return result


def read_columns(csv_path, columns) -> dict:
    """{column: float array} of ``columns`` of a results.csv (floats read back bit for bit)."""
    import numpy as np
    with open(csv_path) as f:
        header = f.readline().rstrip("\n").split(",")
    missing = [c for c in columns if c not in header]
    if missing:
        raise BadUsageError(f"{csv_path}: no column {missing[0]!r}")
    index = [header.index(c) for c in columns]
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1, usecols=index, ndmin=2)
    return {c: table[:, j].copy() for j, c in enumerate(columns)}


def make_tasks(spec, base, points) -> list:
    """The task of each of ``points`` (of ``spec``): what :func:`execute_run` takes, ``base`` the
    system whose FMU sources are bare file names (:func:`fmu_bundle`)."""
    from .sweep_spec import build_system
    return [{"index": p.index, "system": build_system(base, {**spec.fixed, **p.values}, spec.t_end),
             "t_end": spec.t_end, "coupling": spec.coupling, "record_interval": spec.record_interval}
            for p in points]


def worker_probe() -> dict:
    """What a worker runs: checked once per worker before the sweep starts."""
    import triwheel
    from importlib.metadata import version
    return {"python": sys.version.split()[0], "triwheel": version("triwheel"), "path": list(triwheel.__path__)[:1]}


# -- the client side ------------------------------------------------------------------

def _note(text):
    print(f"triwheel: {text}", file=sys.stderr)


def _connect(args, n_runs):
    """(client, cluster or None, worker count)."""
    import logging
    from dask.distributed import Client
    wait = getattr(args, "worker_timeout", WORKER_TIMEOUT_S)
    if args.scheduler:
        try:
            client = Client(args.scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise BadUsageError(f"--scheduler {args.scheduler}: cannot connect ({exc})") from None
        wanted = args.workers or 1
        try:
            client.wait_for_workers(wanted, timeout=wait)
        except (TimeoutError, OSError):
            client.close()
            raise BadUsageError(f"--scheduler {args.scheduler}: fewer than {wanted} worker(s) connected "
                                f"after {wait:g} s (--worker-timeout)") from None
        return client, None, len(client.scheduler_info(n_workers=-1)["workers"])
    n = args.workers or os.cpu_count() or 1
    n = max(1, min(n, n_runs))
    # Ctrl-C in a terminal signals the whole process group: the workers would die with tracebacks
    # while the client is still saving the table. Started with SIGINT ignored, they inherit that
    # (and Python keeps it), so only the client handles Ctrl-C and then closes the cluster.
    main = threading.current_thread() is threading.main_thread()     # only there can signals be set
    previous = signal.getsignal(signal.SIGINT)
    if main:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cluster = local_cluster(n, silence_logs=logging.ERROR)
    finally:
        if main:
            signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
    return Client(cluster), cluster, n


#: Dask settings of the local cluster: the workers' statistical profiler samples every thread's
#: stack every 10 ms while the pure-Python co-simulation holds the GIL (an external cluster sets
#: it with DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False, docs/sweeps.md). The periodic
#: housekeeping (event-loop tick every 20 ms, memory monitor every 100 ms, system monitor every
#: 500 ms) runs at 1-5 s: it halves the CPU the client's process (scheduler and nannies) takes
#: from the workers on a machine whose cores they all share (0.4 s to 0.2 s in a 4.5 s sweep).
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False,
                        "distributed.admin.tick.interval": "1s",
                        "distributed.worker.memory.monitor-interval": "1s",
                        "distributed.admin.system-monitor.interval": "5s"}


def local_cluster(n_workers: int, **kwargs):
    """A LocalCluster of ``n_workers`` single-threaded worker processes, without the profiler and
    without a dashboard. The scheduler's HTTP server (health routes) always starts: on a free
    port of this host only, so that two clusters on one machine do not compete for 8787 (and warn)."""
    import dask
    from dask.distributed import LocalCluster
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"}, **kwargs)


def _check_workers(client):
    try:
        info = client.run(worker_probe)
    except Exception as exc:            # noqa: BLE001 - whatever the worker raised (triwheel missing...)
        raise BadUsageError(f"the workers cannot run triwheel: {type(exc).__name__}: {exc}") from None
    from importlib.metadata import version
    mine = version("triwheel")
    for addr, probe in info.items():
        if probe["triwheel"] != mine:
            _note(f"warning: worker {addr} has triwheel {probe['triwheel']}, this client {mine}")


class _Progress:
    """tqdm on a terminal; otherwise a line every few seconds (and none with --no-progress)."""

    def __init__(self, total, done, failed, enabled):
        self.total, self.done, self.failed, self.enabled = total, done, failed, enabled
        self.bar, self._last = None, 0.0
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=done, unit="run", desc="sweep", file=sys.stderr)
            self.bar.set_postfix(failed=failed)

    def update(self, ok):
        self.done += 1
        self.failed += 0 if ok else 1
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(failed=self.failed)
        elif self.enabled and (time.monotonic() - self._last > 5.0 or self.done == self.total):
            self._last = time.monotonic()
            _note(f"sweep: {self.done}/{self.total} runs done, {self.failed} failed")

    def close(self):
        if self.bar is not None:
            self.bar.close()


#: How often a run is submitted again after the cluster lost it (a worker died, the shared FMU data
#: went with every worker that held it): such a failure is the cluster's, never journaled as the run's.
INFRASTRUCTURE_RETRIES = 3


class ClusterGone(RuntimeError):
    """The cluster has no worker left to run on."""


class _Shared:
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


def shut_down(client, cluster, pending) -> None:
    """Cancel the futures still pending ({key: (future, ...)}) and close the client and the local
    cluster, if any."""
    for future, *_ in pending.values():
        future.cancel()
    try:
        client.close()
        if cluster is not None:
            cluster.close()
    except Exception:               # noqa: BLE001 - shutting down a cluster after Ctrl-C may complain
        pass


def _run_dir_name(index, total):
    return f"runs/{index:0{max(4, len(str(total - 1)))}d}"


def _keep_run(out_dir, rel, result):
    d = out_dir / rel
    d.mkdir(parents=True, exist_ok=True)
    write_json(d / "summary.json", result["summary"])
    for name, text in result["files"].items():
        (d / name).write_text(text)


def _failed_result(index, error):
    return {"index": index, "summary": {"status": "failed", "error": error}, "files": {}, "worker": None}


def run_sweep(spec, out_dir, *, scheduler=None, workers=None, fmu_dir=None, resume=False,
              progress=False, plots=True, worker_timeout=WORKER_TIMEOUT_S) -> dict:
    """Run every point of ``spec`` (a SweepSpec) that ``out_dir`` does not hold yet.

    Returns {"rows": rows by index, "table": files, "plots": files, "failed": n, "workers": n,
    "wall_time_s": s}. Ctrl-C leaves the journal and the sorted CSV of the finished runs.
    """
    if workers is not None and workers < 1:
        raise BadUsageError(f"--workers {workers}: must be >= 1")
    if not 0 < worker_timeout < float("inf"):
        raise BadUsageError(f"--worker-timeout {worker_timeout:g}: must be a positive number of seconds")
    out_dir = make_out_dir(out_dir)
    with owned(out_dir, "sweep"):
        return _sweep_owned(spec, out_dir, scheduler, workers, fmu_dir, resume, progress, plots, worker_timeout)


def _sweep_owned(spec, out_dir, scheduler, workers, fmu_dir, resume, progress, plots, worker_timeout) -> dict:
    from argparse import Namespace
    from ...fmus.build import DEFAULT_FMU_DIR, ensure_built
    from .sweep_table import JOURNAL, Table, make_row, read_journal
    old_header, done = read_journal(out_dir / JOURNAL) if (out_dir / JOURNAL).exists() else ({}, {})
    if done and not resume:
        raise BadUsageError(f"--out {out_dir}: already holds a sweep; pass --resume to continue it, "
                            "or choose another folder")
    digest = spec.digest()
    if resume and done and old_header.get("digest") != digest:
        raise BadUsageError(f"--out {out_dir}: holds a different sweep (spec digest "
                            f"{old_header.get('digest', '?')[:12]}, this spec {digest[:12]}); use another --out")
    todo = [p for p in spec.points if p.index not in done]
    total = len(spec.points)
    t0 = time.perf_counter()
    n_workers, client, cluster = 0, None, None
    if todo:            # connect before the journal: a bad address leaves no sweep behind
        fmu_dir = ensure_built(fmu_dir or DEFAULT_FMU_DIR, log=_note if progress else None)
        bundle, base = fmu_bundle(spec.system, fmu_dir)
        client, cluster, n_workers = _connect(Namespace(scheduler=scheduler, workers=workers,
                                                        worker_timeout=worker_timeout), len(todo))
    header = {"name": spec.name, "spec": str(spec.path), "digest": digest, "runs": total,
              "axes": list(spec.axis_names), "started": datetime.now().isoformat(timespec="seconds")}
    try:
        table = Table(out_dir, header, resume)
    except OSError as exc:
        if client is not None:
            client.close()
            if cluster is not None:
                cluster.close()
        raise BadUsageError(f"--out {out_dir}: cannot be written: {exc.strerror}") from None
    try:
        shutil.copyfile(spec.path, out_dir / "spec.toml")
    except (OSError, shutil.SameFileError):
        pass
    failed_before = sum(1 for r in table.rows.values() if r["status"] != "ok")
    unfinished = {}                     # run index -> the cluster's last error (not journaled)
    if todo:
        bar = None
        pending = {}
        try:
            _check_workers(client)
            from dask.distributed import as_completed
            shared = _Shared(client, bundle, worker_timeout)
            tag = digest[:10] + "-" + os.urandom(4).hex()
            points = {p.index: p for p in todo}
            tasks = dict(zip((p.index for p in todo), make_tasks(spec, base, todo)))
            attempts = {}

            used = {}

            def submit(index):
                attempts[index] = attempts.get(index, 0) + 1
                used[index] = shared.future()
                future = client.submit(execute_run, tasks[index], used[index],
                                       key=f"triwheel-run-{tag}-{index}-{attempts[index]}",
                                       priority=-index, pure=False)
                pending[future.key] = (future, index)
                return future
            queue = as_completed([submit(p.index) for p in todo])
            bar = _Progress(total, total - len(todo), failed_before, progress)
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
            _note(f"interrupted: {len(table.rows)} of {total} runs are in {out_dir / 'sweep.csv'} "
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
        from .sweep_plots import make_plots
        plot_files = make_plots(rows, spec, out_dir / "plots")
    if unfinished:
        first = min(unfinished)
        _note(f"{len(unfinished)} run(s) not completed because the cluster failed (run {first}: "
              f"{unfinished[first][:200]}); they are not in the journal: continue with --resume")
    return {"rows": rows, "table": files, "plots": plot_files, "workers": n_workers, "unfinished": sorted(unfinished),
            "failed": sum(1 for r in rows if r["status"] != "ok") + len(unfinished),
            "wall_time_s": time.perf_counter() - t0}


def run(args) -> int:
    from .sweep_plots import summary_text
    from .sweep_spec import read_spec
    if args.workers is not None and args.workers < 1:
        raise BadUsageError(f"--workers {args.workers}: must be >= 1")
    spec = read_spec(args.spec)
    out = args.out or Path("results") / f"sweep-{spec.name}-{datetime.now():%Y%m%d-%H%M%S}"
    if args.resume and args.out is None:
        raise BadUsageError("--resume needs --out (the folder of the sweep to continue)")
    if not args.no_progress:
        _note(f"sweep {spec.name}: {len(spec.points)} runs of {spec.t_end:g} s, axes "
              f"{', '.join(spec.axis_names)}; results in {out}")
    result = run_sweep(spec, out, scheduler=args.scheduler, workers=args.workers, fmu_dir=args.fmu_dir,
                       resume=args.resume, progress=not args.no_progress, plots=not args.no_plots,
                       worker_timeout=args.worker_timeout)
    text = summary_text(result["rows"], spec, result)
    (Path(out) / "summary.txt").write_text(text)
    print(text, end="")
    return EXIT_OK if result["failed"] == 0 else EXIT_SOME_FAILED
