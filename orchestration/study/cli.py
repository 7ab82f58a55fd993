"""The ``triwheel`` command line: run, build, info, validate, export, host-env, sweep, bench, compare, report.

Exit codes: 0 ok, 1 a simulation (or a run of a sweep or bench) failed, with the results up
to the failure written; 2 bad usage or bad input; 130 interrupted (Ctrl-C), 143 terminated
(SIGTERM), with the results up to the interruption written. User errors print one
line, no traceback.
"""

import argparse
import signal
import sys
from datetime import datetime
from pathlib import Path

from fmpy.validation import validate_fmu

from ...components.errors import TriwheelError
from ...fmus.build import DEFAULT_FMU_DIR, build_all, ensure_built
from ..core.errors import BadSystemError, CosimError, RecordingError, SimulationError
from ..core.fmu_slave import describe
from ..core.fmu_slave import parameter_types as fmu_parameter_types
from ..core.sources import stands_for_built
from ..core.ssp import read_system
from ..core.validate import validate_system
from ..core.values import INTEGER_MAX, parse_assignments
from . import bench, compare, export, hostenv, report, sweep
from .errors import BadUsageError
from .models import defaults, parameter_types
from . import interrupts
from .run import DEFAULT_RECORD_INTERVAL, check_duration, run_system
from .scenario import NOISE_PARAMETER, SEED_PARAMETER, section_v_path

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
EXIT_INTERRUPTED, EXIT_TERMINATED = interrupts.EXIT_SIGINT, interrupts.EXIT_SIGTERM


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        raise BadUsageError(message)


def _build_parser():
    parser = _Parser(prog="triwheel", description="Hierarchical multi-rate tracking control of a "
                     "tri-wheeled robot (Tsai, Wang & Chang) as FMI co-simulation.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run a system (default: the Section V scenario)")
    run.add_argument("system", nargs="?", help="SSP file or folder (default: the built-in Section V system)")
    run.add_argument("--t-end", type=float, help="stop time [s] (default: the system's, 45 s for Section V)")
    run.add_argument("--noise", action="store_true", help="sensor noise on (10 cm, 5 deg)")
    run.add_argument("--seed", type=int, help="noise seed (default 0)")
    run.add_argument("--coupling", choices=("sampled", "jacobi"), default="sampled")
    run.add_argument("--set", action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                     help="override a parameter (repeatable)")
    run.add_argument("--out", type=Path, help="results directory (default: results/<system>-<time>)")
    run.add_argument("--in-process", action="store_true", help="run the components without FMI (the oracle)")
    run.add_argument("--record-interval", type=float, default=DEFAULT_RECORD_INTERVAL,
                     help=f"seconds between recorded rows (default {DEFAULT_RECORD_INTERVAL})")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-coalesce", action="store_true",
                     help="step every component at its own step size (default: merge steps nobody observes)")
    run.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR,
                     help=f"where the FMUs are (built there if missing or out of date; default {DEFAULT_FMU_DIR})")
    info = sub.add_parser("info", help="variables of an FMU, or components and connections of a system")
    info.add_argument("target", nargs="?", help="an .fmu, or an SSP file/folder (default: Section V)")
    val = sub.add_parser("validate", help="fmpy validation of the FMUs plus the system checks")
    val.add_argument("target", nargs="?", help="an .fmu, or an SSP file/folder (default: Section V)")
    val.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR, help="where to look for FMUs")
    build = sub.add_parser("build", help="build the FMUs")
    build.add_argument("--out", type=Path, default=DEFAULT_FMU_DIR, help=f"output directory (default {DEFAULT_FMU_DIR})")
    for name, module in COMMANDS.items():
        module.add_arguments(sub.add_parser(name, help=module.HELP))
    return parser


#: Subcommands defined in their own modules: each has HELP, add_arguments(parser) and run(args) -> exit code.
COMMANDS = {"export": export, "host-env": hostenv, "sweep": sweep, "bench": bench, "compare": compare,
            "report": report}


def _overrides(args, system, types):
    out = parse_assignments(args.set, types)
    if args.noise:
        out.setdefault(NOISE_PARAMETER[0], {})[NOISE_PARAMETER[1]] = True
    if args.seed is not None:
        out.setdefault(SEED_PARAMETER[0], {})[SEED_PARAMETER[1]] = args.seed
    return out


def _parameter_types(system, in_process, fmu_dir):
    """{component: {parameter: type}} from the in-process models, or from the FMUs."""
    if in_process:
        return {c.name: parameter_types(c.kind) for c in system.components}
    return fmu_parameter_types(system, fmu_dir)


def _load(path):
    """(System, connectors) from a path, or the shipped Section V system."""
    return read_system(path) if path else read_system(section_v_path())


def _cmd_run(args):
    if args.seed is not None and not 0 <= args.seed <= INTEGER_MAX:     # before any FMU is built or loaded
        raise BadUsageError(f"--seed {args.seed}: must be in [0, {INTEGER_MAX}] (an FMI Integer)")
    system, connectors = _load(args.system)
    check_duration(system.stop_time if args.t_end is None else args.t_end, system.start_time)
    fmu_dir = None if args.in_process else _fmus_for(system, args.fmu_dir)
    if not args.in_process:
        for warning in validate_system(system, connectors, fmu_dir, check_fmus=False):
            _note(f"warning: {warning}")
    system = system.with_parameters(_overrides(args, system, _parameter_types(system, args.in_process, fmu_dir)))
    if args.seed is not None and not _noise_on(system):
        _note(f"warning: --seed {args.seed} has no effect: sensor noise is off (add --noise)")
    out = args.out or Path("results") / f"{system.name}-{datetime.now():%Y%m%d-%H%M%S}"
    result = run_system(system, out, t_end=args.t_end, coupling=args.coupling, in_process=args.in_process,
                        fmu_dir=fmu_dir, record_interval=args.record_interval, progress=not args.no_progress,
                        coalesce=not args.no_coalesce)
    _print_summary(result)
    return EXIT_OK if result.exit_code == 0 else EXIT_FAILED


def _noise_on(system) -> bool:
    """True if the compensator's sensor noise is on (bound in the system, or its default)."""
    comp, param = NOISE_PARAMETER
    for c in system.components:
        if c.name == comp:
            default = defaults(c.kind).get(param, False) if parameter_types(c.kind) else False
            return bool(c.parameters.get(param, default))
    return False


def _note(text):
    print(f"triwheel: {text}", file=sys.stderr)


def _fmus_for(system, fmu_dir):
    """The FMU folder; triwheel's own FMUs are built there if the system needs them and they are stale."""
    if any(stands_for_built(c.source) for c in system.components):
        return ensure_built(fmu_dir, log=_note)
    return Path(fmu_dir)


def _cmd_info(args):
    target = Path(args.target) if args.target else None
    if target and target.suffix.lower() == ".fmu":
        md = describe(target)
        print(f"{target.name}: {md.modelName} (FMI {md.fmiVersion}, co-simulation, "
              f"default step {md.defaultExperiment.stepSize if md.defaultExperiment else '?'} s)")
        print(f"  {md.description or ''}")
        for causality in ("parameter", "input", "output"):
            vars_ = [v for v in md.modelVariables if v.causality == causality]
            print(f"{causality}s ({len(vars_)}):")
            for v in vars_:
                start = f" = {v.start}" if v.start is not None else ""
                print(f"  {v.name:<20} {v.type:<8}{start:<28} {v.description or ''}")
        return EXIT_OK
    system, _ = _load(target)
    print(f"system {system.name} ({system.origin}): base step {system.base_step} s, "
          f"start {system.start_time} s, stop {system.stop_time} s")
    factors = system.step_factors()
    for c in system.components:
        params = ", ".join(f"{k}={v!r}" for k, v in c.parameters.items()) or "defaults"
        print(f"  {c.name:<22} step {c.step_size} s (x{factors[c.name]})  {Path(c.source).name}  [{params}]")
    print(f"connections ({len(system.connections)}):")
    for conn in system.connections:
        print(f"  {conn}")
    return EXIT_OK


def _cmd_validate(args):
    target = Path(args.target) if args.target else None
    if target and target.suffix.lower() == ".fmu":
        describe(target)
        problems = validate_fmu(str(target))
        if problems:
            raise BadSystemError(f"{target}: " + "; ".join(problems))
        print(f"{target}: valid")
        return EXIT_OK
    system, connectors = _load(target)
    fmu_dir = ensure_built(args.fmu_dir, log=_note) if not target else args.fmu_dir
    for warning in validate_system(system, connectors, fmu_dir):
        _note(f"warning: {warning}")
    print(f"{system.origin}: valid ({len(system.components)} components, {len(system.connections)} connections)")
    return EXIT_OK


def _cmd_build(args):
    build_all(args.out, log=_note)
    return EXIT_OK


def _print_summary(result):
    s = result.summary
    rows = [("status", s.get("status")), ("error", s.get("error")),
            ("simulated [s]", s.get("t_reached_s")), ("wall time [s]", s.get("wall_time_s")),
            ("real-time factor", s.get("realtime_factor")),
            ("position error final [m]", s.get("position_error_final_m")),
            ("position error RMS 2nd half [m]", s.get("position_error_rms_m")),
            ("heading error RMS 2nd half [deg]", s.get("heading_error_rms_deg")),
            ("steering error RMS 2nd half [deg]", s.get("steering_error_rms_deg")),
            ("settle time (< 0.2 m) [s]", s.get("settle_time_s")),
            ("results", str(result.out_dir))]
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        if value is None and key == "error":
            continue
        text = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {text}")


def main(argv=None) -> int:
    """Entry point of the ``triwheel`` console script; returns the exit code."""
    try:
        return _main(argv)
    except Exception:
        if interrupts.received() is None:
            raise
        # an error caused by the interrupt (it landed inside an FMU's code): the interruption
        return interrupted(interrupts.received())
    except KeyboardInterrupt as exc:        # in the clean-up after an error
        return interrupted(signal.SIGTERM if isinstance(exc, interrupts.Terminated) else signal.SIGINT)


def interrupted(signum) -> int:
    """Say that the program was interrupted by ``signum``; its exit code (130 or 143)."""
    if signum == signal.SIGTERM:
        print("triwheel: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    print("triwheel: interrupted", file=sys.stderr)
    return EXIT_INTERRUPTED


def _main(argv) -> int:
    try:
        interrupts.forget()
        interrupts.install()            # SIGTERM too: rows flushed, summary written, temp folders removed
        parser = _build_parser()
        args = parser.parse_args(argv)
        builtin = {"run": _cmd_run, "build": _cmd_build, "info": _cmd_info, "validate": _cmd_validate}
        command = builtin.get(args.command) or COMMANDS[args.command].run
        code = command(args)
        if interrupts.received() is not None:      # held during an FMU call the command made last
            return interrupted(interrupts.received())
        return code
    except BrokenPipeError:     # output piped into e.g. head
        return EXIT_OK
    except interrupts.Terminated:
        return interrupted(signal.SIGTERM)
    except KeyboardInterrupt:
        return interrupted(signal.SIGINT)
    except (SimulationError, RecordingError) as exc:    # a run failed (not the user's input)
        if interrupts.received() is not None:
            return interrupted(interrupts.received())
        print(f"triwheel: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except (TriwheelError, CosimError) as exc:
        if interrupts.received() is not None:
            return interrupted(interrupts.received())
        print(f"triwheel: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:              # the machine, not the input: a full disk, a vanished folder
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"triwheel: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAILED
    except SystemExit as exc:   # --help
        return int(exc.code or 0)


if __name__ == "__main__":
    sys.exit(main())
