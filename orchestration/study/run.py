"""One run of a system: slaves, master, recorder, then summary and figures in a results directory.

Everything computed before a failure stays on disk: the CSV is written as the run
goes, and summary.json is written at the start ("running") and again at the end, whether the
run succeeds, fails or is interrupted.
"""

import os
import signal
import sys
from contextlib import contextmanager
from math import isfinite
from dataclasses import dataclass
from pathlib import Path

from ...components.planner import parse_waypoints
from ...components.errors import TriwheelError
from ..core.errors import RecordingError, SimulationError
from ..core.execution import Execution
from ..core.recorder import CsvRecorder
from ..core.ssp import SSD_NAME, write_ssd
from ..core.timegrid import whole_steps
from . import interrupts
from .analysis_recorder import AnalysisRecorder
from .errors import BadUsageError
from .json_files import write_json
from .metrics import summarize
from .models import KINDS, check_parameters, defaults, in_process_slave
from .plots import error_figure, noise_text, trajectory_figure
from .results_folder import owned
from .scenario import COMPENSATOR, ROLES, WAYPOINTS_COMPONENT

#: Default recording interval [s]: the controller's rate, fine enough for Fig. 6 and 7.
DEFAULT_RECORD_INTERVAL = 0.01


@dataclass
class RunResult:
    """Summary dict, results directory and exit status (0 ok, 1 simulation failed)."""

    summary: dict
    out_dir: Path
    exit_code: int


def _ticks(value, base, what):
    if not isfinite(value) or not value > 0:
        raise BadUsageError(f"{what} = {value!r} s must be a positive finite number")
    n = whole_steps(value, base)
    if n is None:
        raise BadUsageError(f"{what} = {value!r} s must be a positive whole multiple of the base step {base!r} s")
    return n


def make_slaves(system, in_process: bool, fmu_dir=None, into=None) -> dict:
    """One slave per component: in-process components or FMUs (``fmu_slave``), added to ``into``
    one by one (so a caller can free those made before a failure)."""
    slaves = {} if into is None else into
    if not in_process:
        from ..core.fmu_slave import FmuSlave
    for c in system.components:
        slaves[c.name] = in_process_slave(c) if in_process else FmuSlave.from_component(c, system, fmu_dir)
    return slaves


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


def _progress_bar(total_ticks):
    if not sys.stderr.isatty():
        return None, lambda: None
    from tqdm import tqdm
    bar = tqdm(total=total_ticks, unit="tick", unit_scale=True, leave=False, desc="simulating")

    def update(done, total):
        bar.n = done
        bar.refresh()
    return update, bar.close


#: Longest run accepted [s of simulated time]: a day. Longer is almost surely a typo (1e12), and
#: would run for weeks; the limit is a named constant so a study that needs more changes it here.
MAX_SIMULATED_S = 24 * 3600.0
#: Files a run writes into its results folder (an earlier run's are replaced or removed).
RESULT_FILES = ("results.csv", "summary.json", "parameters.json", SSD_NAME,
                "fig6_trajectory.png", "fig7_errors.png")


def check_duration(t_end, start_time) -> None:
    """Refuse a stop time that is not finite, not after the start, or beyond MAX_SIMULATED_S."""
    if t_end is None or not isfinite(t_end):
        raise BadUsageError(f"--t-end {t_end!r}: must be a finite number of seconds")
    if not t_end > start_time:
        raise BadUsageError(f"--t-end {t_end!r}: must be > {start_time!r} s (the start time)")
    if t_end - start_time > MAX_SIMULATED_S:
        raise BadUsageError(f"--t-end {t_end!r}: a run is limited to {MAX_SIMULATED_S:g} s of simulated "
                            f"time (24 h; MAX_SIMULATED_S in {__name__})")


def run_system(system, out_dir, *, t_end=None, coupling="sampled", in_process=False, fmu_dir=None,
               record_interval=DEFAULT_RECORD_INTERVAL, progress=True, coalesce=True, figures=True,
               results_csv=True) -> RunResult:
    """Run ``system`` and write results.csv (unless ``results_csv`` is False), summary.json, the
    figures (unless ``figures`` is False), parameters.json and the system that ran
    (SystemStructure.ssd, with every override as a parameter binding) to ``out_dir``.

    The run owns ``out_dir`` while it runs (a second run into it is refused). Everything is
    checked before anything in it is touched; then summary.json says "running" until the run
    ends, and says how it ended whatever the end (a failure, Ctrl-C, SIGTERM, a full disk).
    """
    t_end = system.stop_time if t_end is None else t_end
    check_duration(t_end, system.start_time)
    every = _ticks(record_interval, system.base_step, "record interval")
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise BadUsageError(f"output directory {str(out_dir)!r} cannot be written: {exc.strerror}") from None
    check_parameters(system)
    with owned(out_dir), interrupts.handled():
        return _run_owned(system, out_dir, t_end, every, coupling, in_process, fmu_dir, progress, coalesce,
                          figures, results_csv)


def _run_owned(system, out_dir, t_end, every, coupling, in_process, fmu_dir, progress, coalesce, figures,
               results_csv) -> RunResult:
    slaves = {}
    try:
        make_slaves(system, in_process, fmu_dir, into=slaves)
        execution = Execution(system, slaves, coupling, coalesce)
        interrupts.check()                      # a signal held while the FMUs were instantiated
    except BaseException as exc:
        for slave in slaves.values():          # free what was instantiated before the failure
            slave.terminate()
        if not isinstance(exc, KeyboardInterrupt) and interrupts.received() is not None:
            interrupts.raise_received()         # an interrupt inside an FMU's instantiation
        raise
    try:
        stop_tick = execution.stop_tick(t_end)
        params = parameter_values(system, slaves)
        interrupts.check()
    except BaseException as exc:
        execution.terminate()
        if not isinstance(exc, KeyboardInterrupt) and interrupts.received() is not None:
            interrupts.raise_received()
        raise
    # every input is checked: from here on the folder is this run's
    outcome = _Outcome()
    summary_file = out_dir / "summary.json"
    recorder = None
    analysis = AnalysisRecorder(execution.names, execution.outputs, every, ROLES)
    update, close_bar = _progress_bar(stop_tick) if progress else (None, lambda: None)
    summary, pending = {}, ["recorder", "execution"]    # what is still to close

    def finish():
        """Close the recorder and terminate the slaves (each once, whatever the other did)."""
        while pending:
            what = pending.pop(0)
            with outcome.stage():
                if what == "recorder" and recorder is not None:
                    recorder.close()
                elif what == "execution":
                    execution.terminate()
    try:
        try:
            for name in RESULT_FILES:
                (out_dir / name).unlink(missing_ok=True)
            write_json(summary_file, {"status": "running", "t_end_s": t_end, "coupling": coupling,
                                      "in_process": in_process, "pid": os.getpid()})
            write_json(out_dir / "parameters.json", params, sort_keys=True)
            write_ssd(system, out_dir / SSD_NAME)
            if results_csv:
                recorder = CsvRecorder(out_dir / "results.csv", execution.names, execution.outputs, every,
                                       system.base_step, stop_tick=stop_tick)
        except OSError as exc:
            outcome.fail(f"{out_dir}: cannot write the results: {exc.strerror or exc}")
        if outcome.status == "ok":
            with outcome.stage():
                # the checkpoint last: a signal held during a tick's FMU calls ends the run after its row
                execution.run(t_end, [analysis] + ([recorder] if recorder is not None else [])
                              + [interrupts.Checkpoint(every)], update)
        close_bar()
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
        stats = getattr(execution, "stats", None)
        simulated = stats.ticks * system.base_step if stats else 0.0
        summary.update({
            "t_end_s": t_end, "t_reached_s": system.start_time + simulated, "coupling": coupling,
            "in_process": in_process, "wall_time_s": stats.wall_time_s if stats else 0.0,
            "cpu_time_s": stats.cpu_time_s if stats else 0.0,
            "realtime_factor": simulated / stats.wall_time_s if stats and stats.wall_time_s > 0 else None,
            "steps": stats.steps if stats else {}, "do_step_calls": stats.do_step_calls if stats else {},
            "fmu_time_s": stats.component_time_s if stats else {},
            "recorder_time_s": analysis.busy + (recorder.busy if recorder else 0.0),
            "recorder_wait_time_s": recorder.wait if recorder else 0.0,
            # the last recorded row's time (results.csv ends there)
            "t_last_row_s": recorder.last_time if recorder else analysis.last_time,
            "analysis_interval_s": analysis.interval_ticks * system.base_step,
            "status": outcome.status, "error": outcome.error, "analysis_error": outcome.analysis_error,
        })
        try:
            write_json(summary_file, summary)
        except OSError as exc:
            outcome.status = "failed" if outcome.status == "ok" else outcome.status
            print(f"triwheel: error: {summary_file}: cannot write the summary: {exc.strerror or exc}",
                  file=sys.stderr)
    if outcome.status == "interrupted":
        raise interrupts.Terminated() if outcome.signal == signal.SIGTERM else KeyboardInterrupt()
    return RunResult(summary, out_dir, 0 if outcome.status == "ok" else 1)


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
        """A stage after the run (summary, figures): its failure is noted, the run's status stays."""
        try:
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
