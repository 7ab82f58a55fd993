"""The Dask side of sweeps and the report: connect to a cluster (a local one by default), check its
workers, show progress, shut it down."""

import os
import signal
import sys
import threading
import time

from ..errors import BadUsageError
from ..progress import Progress

#: Seconds to wait for an existing cluster's scheduler to answer, and (default of --worker-timeout)
#: for its workers: at the start, and after the cluster lost them. A local cluster's nannies bring
#: killed workers back with triwheel imported in 2.2-3.3 s on a 2-core machine (measured
#: 2026-11); a remote or adaptive cluster that starts machines on demand may need more.
CONNECT_TIMEOUT_S, WORKER_TIMEOUT_S = 20.0, 60.0

#: Dask settings of the local cluster: the workers' statistical profiler samples every thread's
#: stack every 10 ms while the pure-Python co-simulation holds the GIL (an external cluster sets
#: it with DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False, docs/sweeps.md). The periodic
#: housekeeping (event-loop tick every 20 ms, memory monitor every 100 ms, system monitor every
#: 500 ms) runs at 1-5 s: less CPU taken from the workers on a machine whose cores they share.
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False,
                        "distributed.admin.tick.interval": "1s",
                        "distributed.worker.memory.monitor-interval": "1s",
                        "distributed.admin.system-monitor.interval": "5s"}


def note(text) -> None:
    print(f"triwheel: {text}", file=sys.stderr)


def check_worker_options(workers, worker_timeout) -> None:
    """Refuse a worker count below 1 and a timeout that is not a positive finite number."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise BadUsageError(f"--workers {workers}: must be a whole number >= 1")
    if not (isinstance(worker_timeout, (int, float)) and 0 < worker_timeout < float("inf")):
        raise BadUsageError(f"--worker-timeout {worker_timeout:g}: must be a positive number of seconds")


def connect(scheduler, workers, n_tasks: int, worker_timeout: float = WORKER_TIMEOUT_S):
    """(client, local cluster or None, worker count): an existing cluster at ``scheduler`` (waiting
    for ``workers`` of its workers, default 1), or a local cluster of ``workers`` processes
    (default: the CPU count, at most ``n_tasks``)."""
    import logging

    from dask.distributed import Client
    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise BadUsageError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        wanted = workers or 1
        try:
            client.wait_for_workers(wanted, timeout=worker_timeout)
        except (TimeoutError, OSError):
            client.close()
            raise BadUsageError(f"--scheduler {scheduler}: fewer than {wanted} worker(s) connected "
                                f"after {worker_timeout:g} s (--worker-timeout)") from None
        return client, None, len(client.scheduler_info(n_workers=-1)["workers"])
    n = max(1, min(workers or os.cpu_count() or 1, n_tasks))
    # Ctrl-C in a terminal signals the whole process group: the workers would die with tracebacks
    # while the client is still saving the table. Started with the signals ignored, they inherit
    # that (and Python keeps it), so only the client handles them and then closes the cluster.
    main = threading.current_thread() is threading.main_thread()     # only there can signals be set
    caught = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    previous = {s: signal.getsignal(s) for s in caught} if main else {}
    for s in previous:
        signal.signal(s, signal.SIG_IGN)
    try:
        cluster = local_cluster(n, silence_logs=logging.ERROR)
    finally:
        for s, h in previous.items():
            signal.signal(s, signal.SIG_DFL if h is None else h)
    return Client(cluster), cluster, n


def local_cluster(n_workers: int, **kwargs):
    """A LocalCluster of ``n_workers`` single-threaded worker processes, without the profiler and
    without a dashboard. The scheduler's HTTP server (health routes) always starts: on a free
    port of this host only, so that two clusters on one machine do not compete for 8787 (and warn)."""
    import dask
    from dask.distributed import LocalCluster
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"}, **kwargs)


def worker_probe() -> dict:
    """What a worker runs: checked once per worker before the work starts."""
    from importlib.metadata import version
    return {"python": sys.version.split()[0], "triwheel": version("triwheel")}


def check_workers(client) -> None:
    """Refuse workers that cannot run triwheel; warn about workers of another triwheel version."""
    try:
        info = client.run(worker_probe)
    except Exception as exc:            # noqa: BLE001 - whatever the worker raised (triwheel missing...)
        raise BadUsageError(f"the workers cannot run triwheel: {type(exc).__name__}: {exc}") from None
    from importlib.metadata import version
    mine = version("triwheel")
    for addr, probe in info.items():
        if probe["triwheel"] != mine:
            note(f"warning: worker {addr} has triwheel {probe['triwheel']}, this client {mine}")


class RunProgress:
    """Runs done of a total: a bar on a terminal, a line every few seconds with ``verbose``."""

    def __init__(self, total, done=0, failed=0, enabled=True, verbose=False, what="sweep"):
        self.total, self.done, self.failed = total, done, failed
        self._progress = Progress(enabled, verbose, unit="run", desc=what)
        self._started = time.monotonic()
        self._progress.update(done, total)

    def update(self, ok: bool) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        self._progress.desc = f"{self._progress.desc.split(' (')[0]} ({self.failed} failed)" if self.failed \
            else self._progress.desc
        self._progress.update(self.done, self.total)

    def close(self) -> None:
        self._progress.close()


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
