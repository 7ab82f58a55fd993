"""What a sweep's task does on a Dask worker: the FMU files written once per process, one run in a
temporary folder, its summary (and the columns asked for) sent back.

The client turns its system into a *bundle* (:func:`fmu_bundle`): the FMU files as bytes and the
system with each source reduced to its file name, so a worker needs no shared filesystem. A
worker process keeps, for its lifetime, the folders it wrote bundles to and one FMU library (each
FMU loaded once, however many runs use it); its temporary files go to its Dask folder, which Dask
removes with the worker, even one that was killed.
"""

import hashlib
import os
import shutil
import tempfile
import threading
from dataclasses import replace
from pathlib import Path

from ...components.errors import TriwheelError
from ...core.errors import CosimError
from ...core.recorder import read_results
from ...core.ssp import SSD_NAME, write_ssd
from ..errors import BadUsageError
from ..section_v.run import fmu_library, run_system
from ..section_v.scenario import BUILT_FMUS

#: Files of a run's folder that travel back from the worker with its summary (a few kB; results.csv,
#: about 3 MB for 45 s, does not: ``triwheel run OUT/runs/NNNN`` redoes a run in full).
KEPT_FILES = ("parameters.json", SSD_NAME)
#: Where a sweep's folder keeps the FMUs that are not triwheel's own (the runs' systems name them).
FOREIGN_FMUS = "fmus"

#: One run at a time per worker process: the FMUs (pythonfmu) embed this interpreter.
_RUN_LOCK = threading.Lock()


class _WorkerState:
    """What one worker process keeps between tasks: bundle folders by digest, one FMU library."""

    def __init__(self):
        self.folders: dict = {}
        self.library = None


_STATE = _WorkerState()


def fmu_bundle(system) -> tuple:
    """(bundle, system): the FMU files ``system`` names (sources that are files) as
    {"digest", "files": {file name: bytes}, "sources": {component: source for a run's folder}},
    and the system with each source reduced to its file name."""
    files: dict[str, bytes] = {}
    comps, sources = [], {}
    for c in system.components:
        path = Path(c.source)
        data = path.read_bytes()
        if files.get(path.name, data) != data:
            raise BadUsageError(f"{system.origin}: two components use different FMU files named {path.name!r}")
        files[path.name] = data
        comps.append(replace(c, source=path.name))
        # a run's SystemStructure.ssd (OUT/runs/NNNN/) names triwheel's FMUs as a run does, the
        # others in the sweep folder's fmus/
        sources[c.name] = f"resources/{path.name}" if path.name in BUILT_FMUS else f"../../{FOREIGN_FMUS}/{path.name}"
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + hashlib.sha256(files[name]).digest())
    return {"digest": h.hexdigest(), "files": files, "sources": sources}, replace(system, components=tuple(comps))


def keep_foreign_fmus(bundle: dict, out_dir: Path) -> None:
    """The bundle's FMUs that are not triwheel's own, in the sweep folder (its runs name them)."""
    for name, data in bundle["files"].items():
        if name not in BUILT_FMUS:
            (out_dir / FOREIGN_FMUS).mkdir(exist_ok=True)
            (out_dir / FOREIGN_FMUS / name).write_bytes(data)


def _use_worker_folder() -> None:
    """Temporary files in this Dask worker's own folder (outside a worker: the temp folder)."""
    try:
        from distributed import get_worker
        tempfile.tempdir = get_worker().local_directory
    except (ImportError, ValueError):           # not in a worker's task
        pass


def materialize(bundle: dict) -> Path:
    """The bundle's FMUs as files on this worker (written once per process and digest)."""
    digest = bundle["digest"]
    known = _STATE.folders.get(digest)
    if known is not None and known.is_dir():
        return known
    final = Path(tempfile.gettempdir()) / f"triwheel-fmus-{digest[:16]}"
    if not final.is_dir():
        tmp = Path(tempfile.mkdtemp(prefix="triwheel-fmus-", dir=final.parent))
        for name, data in bundle["files"].items():
            (tmp / name).write_bytes(data)
        try:
            os.rename(tmp, final)           # atomic: another process of the same host may race us
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
    _STATE.folders[digest] = final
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
        _use_worker_folder()
        if _STATE.library is None:
            _STATE.library = fmu_library()
        fmu_dir = materialize(bundle)
        system = task["system"]     # sources are bare file names: point them into this worker's folder
        system = replace(system, components=tuple(
            replace(c, source=str(fmu_dir / Path(c.source).name)) for c in system.components))
        tmp = Path(tempfile.mkdtemp(prefix=f"triwheel-run{task['index']}-"))
        try:
            try:
                overrides: dict = {}
                for comp, param, name, text in task.get("attachments", ()):
                    (tmp / name).write_text(text)
                    overrides.setdefault(comp, {})[param] = str(tmp / name)
                system = system.with_parameters(overrides) if overrides else system
                # no Fig. 6 and 7 and no results.csv unless a series is asked for: the run folder is
                # temporary (KEPT_FILES come back), drawing costs ~1.2 s a run and the CSV's text as
                # much as a third of the run
                summary = run_system(system, tmp, t_end=task["t_end"], coupling=task["coupling"],
                                     library=_STATE.library, record_interval=task["record_interval"],
                                     figures=False, results_csv=bool(task.get("series"))).summary
            except (TriwheelError, CosimError) as exc:
                summary = {"status": "failed", "error": str(exc)}
            except Exception as exc:            # noqa: BLE001 - any failure of one run is that run's row
                summary = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
            if task.get("series") and (tmp / "results.csv").is_file():
                try:
                    table = read_results(tmp / "results.csv", task["series"])
                    series = {c: table[c].copy() for c in task["series"]}
                except (OSError, ValueError, TriwheelError, CosimError) as exc:     # the run's row stays
                    summary["series_error"] = f"{type(exc).__name__}: {exc}"
            if (tmp / SSD_NAME).is_file():
                write_ssd(system, tmp / SSD_NAME, sources=bundle["sources"])
            files = {n: (tmp / n).read_text() for n in KEPT_FILES if (tmp / n).is_file()}
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    result = {"index": task["index"], "summary": summary, "files": files,
              "worker": f"{os.uname().nodename}:{os.getpid()}"}
    if series is not None:
        result["series"] = series
    return result
