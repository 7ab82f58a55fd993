"""One run of a system: slaves, master, recorder, then summary and figures in a results directory.

Everything computed before a failure stays on disk: the CSV is written as the run
goes, and summary.json is written whether the run succeeds or fails.
"""

import json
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
from .errors import BadUsageError
from .metrics import summarize
from .models import KINDS, check_parameters, defaults, in_process_slave
from .plots import error_figure, noise_text, trajectory_figure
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


def run_system(system, out_dir, *, t_end=None, coupling="sampled", in_process=False, fmu_dir=None,
               record_interval=DEFAULT_RECORD_INTERVAL, progress=True, coalesce=True, figures=True,
               results_csv=True) -> RunResult:
    """Run ``system`` and write results.csv (unless ``results_csv`` is False), summary.json, the
    figures (unless ``figures`` is False), parameters.json and the system that ran
    (SystemStructure.ssd, with every override as a parameter binding) to ``out_dir``."""
    t_end = system.stop_time if t_end is None else t_end
    if t_end is None or not isfinite(t_end) or not t_end > system.start_time:
        raise BadUsageError(f"--t-end = {t_end!r} s must be finite and > the start time {system.start_time!r} s")
    every = _ticks(record_interval, system.base_step, "record interval")
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise BadUsageError(f"output directory {str(out_dir)!r} cannot be written: {exc.strerror}") from None
    check_parameters(system)
    slaves = {}
    try:
        make_slaves(system, in_process, fmu_dir, into=slaves)
        execution = Execution(system, slaves, coupling, coalesce)
    except BaseException:
        for slave in slaves.values():          # free what was instantiated before the failure
            slave.terminate()
        raise
    try:
        params = parameter_values(system, slaves)
        (out_dir / "parameters.json").write_text(json.dumps(params, indent=2, sort_keys=True) + "\n")
        write_ssd(system, out_dir / SSD_NAME)
        stop_tick = execution.stop_tick(t_end)
        recorder = CsvRecorder(out_dir / "results.csv" if results_csv else None, execution.names,
                               execution.outputs, every, system.base_step, stop_tick=stop_tick)
    except BaseException:
        execution.terminate()
        raise
    update, close_bar = _progress_bar(stop_tick) if progress else (None, lambda: None)
    outcome = _Outcome()
    with outcome.stage():
        execution.run(t_end, [recorder], update)
    close_bar()
    for finish in (recorder.close, execution.terminate):     # each one whatever the others did
        with outcome.stage():
            finish()
    stats = execution.stats
    summary = {}
    if figures and recorder.rows and outcome.status != "interrupted":
        with outcome.analysis():
            _figures(recorder, params, out_dir)
    if recorder.rows:
        with outcome.analysis():
            summary = summarize(recorder.data(), ROLES, system.start_time, t_end)
    simulated = stats.ticks * system.base_step
    summary.update({
        "t_end_s": t_end, "t_reached_s": system.start_time + simulated, "coupling": coupling,
        "in_process": in_process, "wall_time_s": stats.wall_time_s, "cpu_time_s": stats.cpu_time_s,
        "realtime_factor": simulated / stats.wall_time_s if stats.wall_time_s > 0 else None,
        "steps": stats.steps, "do_step_calls": stats.do_step_calls, "fmu_time_s": stats.component_time_s,
        "recorder_time_s": recorder.busy, "recorder_wait_time_s": recorder.wait,
        "status": outcome.status, "error": outcome.error, "analysis_error": outcome.analysis_error,
    })
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if outcome.status == "interrupted":
        raise KeyboardInterrupt
    return RunResult(summary, out_dir, 0 if outcome.status == "ok" else 1)


class _Outcome:
    """How a run ended. Each stage runs in ``stage()`` or ``analysis()``, which record its failure
    instead of raising, so every later stage (recorder, terminate, summary) still runs; the first
    failure is the run's error."""

    def __init__(self):
        self.status, self.error, self.analysis_error = "ok", None, None

    @contextmanager
    def stage(self):
        try:
            yield
        except KeyboardInterrupt:
            self.status, self.error = "interrupted", self.error or "interrupted (SIGINT)"
        except (SimulationError, RecordingError) as exc:
            if self.status == "ok":
                self.status, self.error = "failed", str(exc)

    @contextmanager
    def analysis(self):
        """A stage after the run (figures, metrics): its failure is noted, the run's status stays."""
        try:
            yield
        except (ArithmeticError, ValueError) as exc:
            self.analysis_error = self.analysis_error or f"{type(exc).__name__}: {exc}"


def _figures(recorder, params, out_dir) -> None:
    """Fig. 6 and 7 of a run that recorded the Section V roles."""
    if not all(c in recorder.columns for c in (ROLES["x"], ROLES["x_d"], ROLES["t_sample"])):
        return
    data = recorder.data()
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
