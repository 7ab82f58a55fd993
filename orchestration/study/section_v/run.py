"""One run of a system: checked, then slaves, execution and recorders, then summary and figures.

Everything is checked before anything is written (:func:`check_run`). With a results folder
everything computed before a failure stays on disk: the CSV is written as the run goes, and
summary.json is written at the start ("running") and again at the end, whether the run
succeeds, fails or is interrupted. Without one (``out_dir=None``) nothing is written and the
rows come back in memory.
"""

import os
import shutil
import signal
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from math import isfinite
from pathlib import Path
from typing import Any

import numpy as np

from ...components.configure import SIGNALS
from ...components.errors import TriwheelError
from ...components.planner import parse_waypoints
from ...core.errors import BadSystemError, RecordingError, SimulationError
from ...core.execution import Execution
from ...core.fmi import FmuLibrary, FmuSlave, load_fmus, validate_system
from ...core.recorder import ArrayRecorder, CsvRecorder
from ...core.slave import CRITICAL
from ...core.ssp import SSD_NAME, declared_connectors, write_ssd
from ...core.system import whole_steps
from .. import interrupts
from ..errors import BadUsageError
from ..fmu_cache import ensure_built
from ..outputs import write_json, write_text
from ..progress import SILENT, Progress
from .analysis_recorder import AnalysisRecorder
from .figures import error_figure, noise_text, trajectory_figure
from .metrics import summarize
from .models import KINDS, check_parameters, defaults, in_process_slave
from .scenario import (
    BUILT_FMUS,
    COMPENSATOR,
    DEFAULT_RECORD_INTERVAL,
    MAX_SIMULATED_S,
    ROLES,
    WAYPOINTS_COMPONENT,
    needs_built_fmus,
    with_built_fmus,
)

#: Files a run writes into its results folder (an earlier run's are replaced or removed).
RESULT_FILES = ("results.csv", "columns.csv", "summary.json", "parameters.json", SSD_NAME,
                "fig6_trajectory.png", "fig7_errors.png")


@dataclass
class RunResult:
    """What a run gives: its summary (the keys of summary.json), its folder (None when nothing was
    written), its exit status (0 ok, 1 failed) and, when kept in memory, its rows."""

    summary: dict
    out_dir: Path | None
    exit_code: int
    results: Any = None

    @property
    def ok(self) -> bool:
        """True if the run reached its stop time."""
        return self.summary.get("status") == "ok"


def fmu_library() -> FmuLibrary:
    """An FMU library that treats pythonfmu FMUs as they need (``triwheel.fmus.hosting``)."""
    from ...fmus.hosting import hooks_for
    return FmuLibrary(hooks=hooks_for)


def with_fmus(system, fmu_dir=None, log=None, standalone: bool = False):
    """``system`` with triwheel's own FMUs, where it names them and they are not there, pointed at
    the FMU cache (built first if need be; ``fmu_dir`` for a folder of the user's; ``standalone``:
    the FMUs that carry their Python)."""
    if not needs_built_fmus(system):
        return system
    return with_built_fmus(system, ensure_built(fmu_dir, log=log, standalone=standalone))


def check_duration(t_end, start_time, option: str = "--t-end") -> float:
    """``t_end`` if it is finite, after the start and within MAX_SIMULATED_S of it."""
    if t_end is None or isinstance(t_end, bool) or not isinstance(t_end, (int, float)) or not isfinite(t_end):
        raise BadUsageError(f"{option} {t_end!r}: must be a finite number of seconds")
    if not t_end > start_time:
        raise BadUsageError(f"{option} {t_end!r}: must be > {start_time!r} s (the start time)")
    if t_end - start_time > MAX_SIMULATED_S:
        raise BadUsageError(f"{option} {t_end!r}: a run is limited to {MAX_SIMULATED_S:g} s of simulated "
                            "time (24 h; MAX_SIMULATED_S in triwheel.study.section_v.scenario)")
    return float(t_end)


def record_ticks(value, base, option: str = "--record-interval") -> int:
    """The record interval as a whole number of base steps."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not isfinite(value) or not value > 0:
        raise BadUsageError(f"{option} {value!r}: must be a positive finite number of seconds")
    n = whole_steps(value, base)
    if n is None:
        raise BadUsageError(f"{option} {value!r}: must be a positive whole multiple of the base step {base!r} s")
    return n


@dataclass(frozen=True)
class CheckedRun:
    """A run that passed :func:`check_run`: its stop time, record interval in ticks, its FMU files
    ({component: FmuFile}, empty in process) and the warnings the checks gave."""

    t_end: float
    every: int
    fmus: dict
    warnings: tuple


def check_options(system, t_end=None, record_interval=DEFAULT_RECORD_INTERVAL, coupling="sampled") -> tuple:
    """(stop time, record interval in ticks) after the checks that need no FMU: stop time, record
    interval, coupling, the system's step sizes, the parameters of the components triwheel knows
    (from their declarations)."""
    t_end = check_duration(system.stop_time if t_end is None else t_end, system.start_time)
    every = record_ticks(record_interval, system.base_step)
    from ...core.couplings import COUPLINGS
    if coupling not in COUPLINGS:
        raise BadUsageError(f"--coupling {coupling!r}: expected one of {', '.join(COUPLINGS)}")
    system.step_factors()
    check_parameters(system)
    return t_end, every


def check_run(system, t_end=None, record_interval=DEFAULT_RECORD_INTERVAL, in_process=False,
              library: FmuLibrary | None = None, coupling="sampled", check_fmus=False) -> CheckedRun:
    """Every check of a run, none of which writes anything: :func:`check_options` and, for an FMU
    run, the FMUs against the system (each loaded once through ``library``), its connectors and
    ``coupling``; ``check_fmus``: fmpy's validation of each FMU file too."""
    t_end, every = check_options(system, t_end, record_interval, coupling)
    if in_process:
        unknown = [c for c in system.components if c.kind not in KINDS]
        if unknown:
            raise BadSystemError(f"{system.origin}: component {unknown[0].name}: no in-process model "
                                 f"{unknown[0].kind!r} (known: {', '.join(KINDS)})")
        return CheckedRun(t_end, every, {}, ())
    fmus = load_fmus(system, library or fmu_library())
    warnings = validate_system(system, declared_connectors(system), fmus, check_fmus=check_fmus, coupling=coupling)
    return CheckedRun(t_end, every, fmus, tuple(warnings))


def make_slaves(system, fmus: dict, into: dict) -> dict:
    """One slave per component (an FMU instance, or the model in process when ``fmus`` is empty),
    added to ``into`` one by one (so a caller can free those made before a failure)."""
    for c in system.components:
        into[c.name] = FmuSlave(c.name, fmus[c.name], c.parameters) if fmus else in_process_slave(c)
    return into


def parameter_values(system, slaves) -> dict:
    """Every parameter value a run used, per component (defaults merged with the system's bindings)."""
    out = {}
    for c in system.components:
        slave = slaves.get(c.name)
        if hasattr(slave, "parameter_values"):
            out[c.name] = slave.parameter_values()
        elif c.kind in KINDS:
            out[c.name] = {**defaults(c.kind), **c.parameters}
        else:
            out[c.name] = dict(c.parameters)
    return out


def column_table(system, execution, fmus: dict) -> str:
    """columns.csv: the unit and meaning of every column of results.csv."""
    def quoted(text):
        text = str(text or "")
        return '"' + text.replace('"', '""') + '"' if any(ch in text for ch in ',"\n') else text
    lines = ["column,unit,description", "time,s,simulated time"]
    kinds = {c.name: c.kind for c in system.components}
    for name, outputs in zip(execution.names, execution.outputs, strict=True):
        for var in outputs:
            if fmus:
                v = fmus[name].variables.get(var)
                unit, text = (v.unit or "", v.description or "") if v is not None else ("", "")
            else:
                unit, text = SIGNALS.get(kinds[name], {}).get(var, ("", ""))
            lines.append(",".join(quoted(x) for x in (f"{name}.{var}", unit, text)))
    return "\n".join(lines) + "\n"


def relative_sources(system, out_dir: Path) -> dict:
    """The FMU sources the results folder's SystemStructure.ssd names: triwheel's own FMUs as
    ``resources/<name>`` (a later run builds them where they are missing), any other FMU copied
    into the folder's ``resources/``: the folder runs again on another machine."""
    sources = {}
    for c in system.components:
        name = Path(c.source).name
        if name not in BUILT_FMUS and Path(c.source).is_file():
            (out_dir / "resources").mkdir(exist_ok=True)
            shutil.copyfile(c.source, out_dir / "resources" / name)
        sources[c.name] = f"resources/{name}"
    return sources


def run_system(system, out_dir=None, *, t_end=None, coupling="sampled", in_process=False,
               library: FmuLibrary | None = None, record_interval=DEFAULT_RECORD_INTERVAL,
               progress: Progress = SILENT, coalesce=True, figures=True, results_csv=True,
               keep_results=False, checked: CheckedRun | None = None) -> RunResult:
    """Run ``system``, whose FMU sources are files (:func:`with_fmus`), or its models in process.

    With ``out_dir`` (a folder the caller owns: ``outputs.results_folder``) the run writes
    results.csv (unless ``results_csv`` is False) and columns.csv, summary.json, the figures
    (unless ``figures`` is False), parameters.json and the system that ran (SystemStructure.ssd,
    with every override as a parameter binding). ``keep_results``: the rows also come back as a
    NumPy structured array (``RunResult.results``). ``checked``: the run's :func:`check_run`, if
    the caller made it already (else it is made here, before anything is written).
    """
    checked = checked or check_run(system, t_end, record_interval, in_process, library, coupling)
    out_dir = None if out_dir is None else Path(out_dir)
    with interrupts.handled():
        return _run_checked(system, out_dir, checked, coupling, progress, coalesce, figures and out_dir is not None,
                            results_csv and out_dir is not None, keep_results)


def _start(system, checked, coupling, coalesce):
    """The slaves and the execution, and the parameter values; whatever was instantiated is
    freed if anything fails (or a signal comes) before the run."""
    slaves: dict = {}
    execution = None
    try:
        make_slaves(system, checked.fmus, into=slaves)
        execution = Execution(system, slaves, coupling, coalesce)
        stop_tick = execution.stop_tick(checked.t_end)
        params = parameter_values(system, slaves)
        interrupts.check()                      # a signal held while the FMUs were instantiated
    except BaseException as exc:
        with CRITICAL:
            for slave in slaves.values():          # free what was instantiated before the failure
                slave.terminate()
        if not isinstance(exc, KeyboardInterrupt) and interrupts.received() is not None:
            interrupts.raise_received()         # an interrupt inside an FMU's instantiation
        raise
    return execution, stop_tick, params


def _run_checked(system, out_dir, checked, coupling, progress, coalesce, figures, results_csv,
                 keep_results) -> RunResult:
    t_end, every = checked.t_end, checked.every
    progress.stage("loading the FMUs" if checked.fmus else "building the models")
    execution, stop_tick, params = _start(system, checked, coupling, coalesce)
    outcome = _Outcome()
    summary_file = out_dir / "summary.json" if out_dir is not None else None
    recorder = None
    analysis = AnalysisRecorder(execution.names, execution.outputs, every, ROLES)
    kept = ArrayRecorder(execution.names, execution.outputs, every, stop_tick) if keep_results else None
    summary: dict = {}
    pending = ["recorder", "execution"]    # what is still to close
    h = system.base_step
    progress.stage("simulating")

    def finish():
        """Close the recorder and terminate the slaves (each once, whatever the other did)."""
        while pending:
            what = pending.pop(0)
            with outcome.stage():
                if what == "recorder" and recorder is not None:
                    with CRITICAL:
                        recorder.close()
                elif what == "execution":
                    execution.terminate()
    try:
        try:
            if out_dir is not None:
                out_dir.mkdir(parents=True, exist_ok=True)
                for name in RESULT_FILES:
                    (out_dir / name).unlink(missing_ok=True)
                write_json(summary_file, {"status": "running", "t_end_s": t_end, "coupling": coupling,
                                          "in_process": not checked.fmus, "pid": os.getpid()})
                write_json(out_dir / "parameters.json", params, sort_keys=True)
                write_ssd(system, out_dir / SSD_NAME, sources=relative_sources(system, out_dir))
                write_text(out_dir / "columns.csv", column_table(system, execution, checked.fmus))
            if results_csv:
                recorder = CsvRecorder(out_dir / "results.csv", execution.names, execution.outputs, every,
                                       system.base_step, stop_tick=stop_tick)
        except OSError as exc:
            outcome.fail(f"{out_dir}: cannot write the results: {exc.strerror or exc}")
        if outcome.status == "ok":
            with outcome.stage():
                # the checkpoint last: a signal held during a tick's calls ends the run after its row
                observers = [analysis] + [r for r in (recorder, kept) if r is not None]
                execution.run(t_end, observers + [interrupts.Checkpoint(every)],
                              lambda k, K: progress.update(k * h, K * h))
        progress.close()
        finish()
        if outcome.status != "interrupted":
            interrupts.check()               # a signal held while the FMUs were terminated
        if analysis.rows and outcome.status != "interrupted":
            data = analysis.data()
            with outcome.analysis("summary"):
                summary = summarize(data, ROLES, system.start_time, t_end)
            if figures:
                with outcome.analysis("figures"):
                    _figures(analysis.columns, data, params, out_dir)
    except KeyboardInterrupt:                # between the stages: while setting up, summing up or drawing
        outcome.interrupted()
        finish()
    except Exception as exc:                 # not a run's failure (a bug, a bad system): said, then raised
        outcome.fail(f"{type(exc).__name__}: {exc}")
        finish()
        raise
    finally:
        progress.close()
        summary.update(_run_figures(execution, system, t_end, coupling, checked, analysis, recorder, kept, outcome))
        if summary_file is not None:
            try:
                write_json(summary_file, summary)
            except OSError as exc:
                outcome.status = "failed" if outcome.status == "ok" else outcome.status
                summary.update(status=outcome.status, error=summary.get("error") or
                               f"{summary_file}: cannot write the summary: {exc.strerror or exc}")
    if outcome.status == "interrupted":
        raise interrupts.exception_of(outcome.signal)
    return RunResult(summary, out_dir, 0 if outcome.status == "ok" else 1,
                     kept.results() if kept is not None else None)


def _run_figures(execution, system, t_end, coupling, checked, analysis, recorder, kept, outcome) -> dict:
    """The summary's account of the run itself: how far, how long, where the time went, how it ended."""
    stats = getattr(execution, "stats", None)
    simulated = stats.ticks * system.base_step if stats else 0.0
    return {
        "t_end_s": t_end, "t_reached_s": system.start_time + simulated, "coupling": coupling,
        "in_process": not checked.fmus, "wall_time_s": stats.wall_time_s if stats else 0.0,
        "cpu_time_s": stats.cpu_time_s if stats else 0.0,
        "realtime_factor": simulated / stats.wall_time_s if stats and stats.wall_time_s > 0 else None,
        "steps": stats.steps if stats else {}, "do_step_calls": stats.do_step_calls if stats else {},
        "fmu_time_s": stats.component_time_s if stats else {},
        "recorder_time_s": analysis.busy + sum(r.busy for r in (recorder, kept) if r is not None),
        "recorder_wait_time_s": recorder.wait if recorder else 0.0,
        # the last recorded row's time (results.csv ends there)
        "t_last_row_s": recorder.last_time if recorder else analysis.last_time,
        "analysis_interval_s": analysis.interval_ticks * system.base_step,
        "status": outcome.status, "error": outcome.error, "analysis_error": outcome.analysis_error,
    }


class _Outcome:
    """How a run ended. Each stage runs in ``stage()`` or ``analysis()``, which record its failure
    instead of raising, so every later stage (recorder, terminate, summary) still runs; the first
    failure is the run's error. A failure while a signal was received is an interruption (the
    interrupt landed inside an FMU's code and came back as a failed call)."""

    def __init__(self):
        self.status, self.error, self.analysis_error, self.signal = "ok", None, None, None

    def interrupted(self):
        self.signal = interrupts.received() or signal.SIGINT
        self.status, self.error = "interrupted", interrupts.description(self.signal)

    def fail(self, error):
        if self.status == "ok":
            self.status, self.error = "failed", error

    @contextmanager
    def stage(self):
        try:
            yield
        except KeyboardInterrupt:
            self.interrupted()
        except (SimulationError, RecordingError) as exc:
            if interrupts.received() is not None:
                self.interrupted()
            else:
                self.fail(str(exc))

    @contextmanager
    def analysis(self, what):
        """A stage after the run (summary, figures): its failure is noted, the run's status stays; numpy's and
        matplotlib's overflow warnings on extreme values are not printed (the failure, if any, is noted)."""
        try:
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                yield
        except KeyboardInterrupt:
            raise
        except Exception as exc:  # noqa: BLE001 - matplotlib and numpy fail in many ways on extreme values
            self.analysis_error = self.analysis_error or f"{what}: {type(exc).__name__}: {exc}"


def _figures(columns, data, params, out_dir) -> None:
    """Fig. 6 and 7 of a run that recorded the Section V roles."""
    if not all(c in columns for c in (ROLES["x"], ROLES["x_d"], ROLES["t_sample"])):
        return
    noise = noise_text(params.get(COMPENSATOR))
    trajectory_figure(data, ROLES, _waypoints(params), out_dir / "fig6_trajectory.png",
                      f"Fig. 6: B-spline tracking trajectory ({noise})")
    error_figure(data, ROLES, out_dir / "fig7_errors.png",
                 f"Fig. 7: tracking errors, desired - actual (eq. 35)\n{noise}")


def _waypoints(params):
    try:
        return parse_waypoints(params[WAYPOINTS_COMPONENT]["waypoints"])
    except (KeyError, TriwheelError):
        return None
