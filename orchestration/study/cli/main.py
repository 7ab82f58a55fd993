"""The ``triwheel`` command line: its parser, its exit codes, and errors as one line on stderr.

The parser names every command and option here and imports nothing heavy (``triwheel --help``
loads no numpy, matplotlib, scipy or dask); a command's code is imported when it runs
(``commands``).
"""

import argparse
import io
import signal
import sys
from pathlib import Path

from ...components.errors import TriwheelError
from ...core.errors import CosimError
from .. import interrupts
from ..errors import BadUsageError
from ..report.plan import DEFAULT_SEEDS
from ..section_v.scenario import DEFAULT_RECORD_INTERVAL
from ..sweeps.cluster import WORKER_TIMEOUT_S

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

EXIT_CODES = """exit codes:
  0    ok
  1    the command failed (a simulation, a run of a sweep, a build); what was computed is on disk
  2    bad usage or bad input (one line on stderr, nothing written)
  129  hung up (SIGHUP), 130 interrupted (Ctrl-C, SIGINT), 143 terminated (SIGTERM): the rows up
       to the interruption are on disk"""

#: The engines ``compare`` knows (the bundle's runner names the last three).
ENGINES = ("sampled", "jacobi", "libcosim", "ecos", "fmpy-ssp")


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as of
    try:
        return of("triwheel")
    except PackageNotFoundError:
        return "0+unknown"


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        raise BadUsageError(message)


def _nonempty_path(text: str) -> Path:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty value")
    return Path(text)


def _nonempty_text(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a value, got an empty one")
    return text


def _common(parser, out_help=None, overwrite=True) -> None:
    group = parser.add_argument_group("output")
    group.add_argument("-q", "--quiet", action="store_true", help="print only errors and the result")
    group.add_argument("-v", "--verbose", action="store_true",
                       help="progress lines also when stderr is not a terminal, and more notes")
    if out_help:
        group.add_argument("--out", type=_nonempty_path, help=out_help)
    if overwrite:
        group.add_argument("--overwrite", action="store_true",
                           help="use an --out folder that already holds files (what triwheel writes there is "
                                "replaced; nothing else is touched)")


def _fmu_dir(parser) -> None:
    parser.add_argument("--fmu-dir", type=_nonempty_path, metavar="DIR",
                        help="folder of triwheel's FMUs, built there if it holds none or an older build "
                             "(default: the user's cache folder, ~/.cache/triwheel/fmus)")


def _system(parser) -> None:
    parser.add_argument("system", nargs="?", help="SSP file (.ssd, .ssp) or folder (default: the shipped "
                                                  "Section V system)")


def _sets(parser, what="override a parameter") -> None:
    parser.add_argument("--set", action="append", default=[], metavar="COMPONENT.PARAMETER=VALUE",
                        help=f"{what} (repeatable)")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="triwheel", formatter_class=argparse.RawDescriptionHelpFormatter,
                     description="Hierarchical multi-rate tracking control of a tri-wheeled robot "
                                 "(Tsai, Wang & Chang) as FMI co-simulation.", epilog=EXIT_CODES)
    parser.add_argument("--version", action="version", version=f"triwheel {version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")

    def command(name, text):
        return sub.add_parser(name, help=text, description=text, epilog=EXIT_CODES,
                              formatter_class=argparse.RawDescriptionHelpFormatter)

    run = command("run", "run a system through its FMUs (default: the Section V scenario)")
    _system(run)
    run.add_argument("--t-end", type=float, metavar="S",
                     help="stop time [s] (default: the system's, 45 s for Section V)")
    run.add_argument("--noise", action="store_true", help="sensor noise on (10 cm, 5 deg)")
    run.add_argument("--seed", type=int, help="noise seed (default 0)")
    run.add_argument("--coupling", choices=("sampled", "jacobi"), default="sampled")
    _sets(run)
    run.add_argument("--in-process", action="store_true", help="run the components without FMI (the oracle)")
    run.add_argument("--record-interval", type=float, default=DEFAULT_RECORD_INTERVAL, metavar="S",
                     help=f"seconds between recorded rows (default {DEFAULT_RECORD_INTERVAL})")
    run.add_argument("--no-coalesce", action="store_true",
                     help="step every component at its own step size (default: merge steps nobody observes)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar (as -q, but the summary is printed)")
    _fmu_dir(run)
    _common(run, "results folder (default: a new results/<system>-<time>)")

    build = command("build", "build the three FMUs")
    build.add_argument("--out", type=_nonempty_path, metavar="DIR",
                       help="folder to build into (default: the user's cache folder)")
    build.add_argument("--standalone", action="store_true",
                       help="FMUs that carry this Python's interpreter and the packages they import: they run "
                            "where no Python is installed (28-54 MB each; docs/fmus.md)")
    _common(build, overwrite=False)

    info = command("info", "variables of an FMU, or components and connections of a system")
    info.add_argument("target", nargs="?", help="an .fmu, or an SSP file or folder (default: Section V)")
    _fmu_dir(info)
    _common(info, overwrite=False)

    val = command("validate", "fmpy's validation of the FMUs plus every check of the system")
    val.add_argument("target", nargs="?", help="an .fmu, or an SSP file or folder (default: Section V)")
    val.add_argument("--coupling", choices=("sampled", "jacobi"), default="sampled",
                     help="the coupling the system must have an order for (default: sampled, as run)")
    _fmu_dir(val)
    _common(val, overwrite=False)

    export = command("export", "write a portable bundle: the FMUs, the system as .ssp and OspSystemStructure.xml, "
                               "a runner and a README")
    _system(export)
    _sets(export, "parameter binding written into the exported system")
    export.add_argument("--exact-rates", action="store_true",
                        help="each FMU communicates at its own step size (default: at the base step, sampling "
                             "at its own period; docs/portability.md says what exact rates cost)")
    export.add_argument("--parameter-files", action="store_true",
                        help="each component's parameter bindings as an .ssv file in the .ssp (default: inline)")
    export.add_argument("--standalone", action="store_true",
                        help="bundle the standalone FMUs (triwheel build --standalone): no Python needed to run them")
    _fmu_dir(export)
    _common(export, "bundle folder (default: a new results/bundle-<system>-<time>)")

    compare = command("compare", "run one system in every installed engine (triwheel, libcosim, Ecos, fmpy.ssp) "
                                 "and compare")
    _system(compare)
    compare.add_argument("--t-end", type=float, metavar="S", help="stop time [s] (default: the system's)")
    compare.add_argument("--engines", default=",".join(ENGINES),
                         help=f"comma-separated subset of {', '.join(ENGINES)} (default: all installed)")
    _fmu_dir(compare)
    _common(compare, "output folder (default: a new results/compare-<system>-<time>)")

    host = command("host-env", "print the environment lines a C/C++ FMI host needs to load the FMUs "
                               "(libpython, PYTHONPATH)")
    host.add_argument("--format", choices=("sh", "env"), default="sh",
                      help="sh: 'export NAME=value' lines to source (default); env: NAME=value lines for "
                           "env(1), docker --env-file or systemd")

    sweep = command("sweep", "run a sweep (Monte-Carlo, gains, rates) of FMU co-simulations on Dask")
    sweep.add_argument("spec", help="sweep file (TOML), or the name of a shipped one (montecarlo, rate_grid)")
    _cluster(sweep)
    sweep.add_argument("--resume", action="store_true",
                       help="continue an interrupted sweep in --out: run only the runs not in its journal")
    sweep.add_argument("--no-plots", action="store_true", help="no figures")
    sweep.add_argument("--no-progress", action="store_true", help="no progress output")
    sweep.add_argument("--dry-run", action="store_true", help="list the runs and estimate the time; run nothing")
    _fmu_dir(sweep)
    _common(sweep, "output folder (default: a new results/sweep-<name>-<time>)")

    report = command("report", "run the Section V study (claims, ablations, baselines, Monte-Carlo, sensitivities) "
                               "and write an HTML report")
    report.add_argument("--seeds", type=int, default=DEFAULT_SEEDS, metavar="N",
                        help=f"held-out noise seeds per kinematic law (default {DEFAULT_SEEDS}, at least 6)")
    report.add_argument("--t-end", type=float, metavar="S", help="run length [s] (default: the system's, 45 s)")
    _cluster(report)
    report.add_argument("--no-progress", action="store_true", help="no progress output")
    report.add_argument("--dry-run", action="store_true", help="list the runs and estimate the time; run nothing")
    _fmu_dir(report)
    _common(report, "output folder (default: a new results/report-<time>)")

    bench = command("bench", "measure the in-process loop, the FMU co-simulation and the master's overhead")
    bench.add_argument("--quick", action="store_true", help="2 simulated seconds instead of 45")
    bench.add_argument("--repeat", type=int, default=5, help="runs per measurement (default 5, at least 3)")
    bench.add_argument("--out", type=_nonempty_path, metavar="FILE", help="write the results as JSON here")
    _fmu_dir(bench)
    return parser


def _cluster(parser) -> None:
    parser.add_argument("--scheduler", metavar="ADDR", type=_nonempty_text,
                        help="address of an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 "
                             "(default: a local cluster of process workers)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="local cluster: number of worker processes (default: CPU count); "
                             "with --scheduler: wait until N workers are connected (default 1)")
    parser.add_argument("--worker-timeout", type=float, default=WORKER_TIMEOUT_S, metavar="S",
                        help="seconds to wait for workers, at the start and after the cluster lost them "
                             f"(default {WORKER_TIMEOUT_S:.0f})")


def interrupted(signum) -> int:
    """Say that the program was ended by ``signum``; its exit code (129, 130 or 143)."""
    name = signal.Signals(signum).name
    text = {"SIGINT": "interrupted", "SIGTERM": "terminated (SIGTERM)", "SIGHUP": "hung up (SIGHUP)"}.get(name, name)
    print(f"triwheel: {text}", file=sys.stderr)
    return interrupts.exit_code(signum)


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
        return interrupted(interrupts.received() or interrupts.signal_of(exc))


def _error(exc) -> str:
    return f"triwheel: error: {exc}"


def _tolerant_output() -> None:
    """Paths that are not UTF-8 (Python holds their bytes as surrogates) print as their own bytes
    on stdout (a script can use them) and escaped on stderr, in any locale, instead of failing."""
    for stream, errors in ((sys.stdout, "surrogateescape"), (sys.stderr, "backslashreplace")):
        if isinstance(stream, io.TextIOWrapper):
            stream.reconfigure(errors=errors)


def _main(argv) -> int:
    try:
        _tolerant_output()
        interrupts.forget()
        interrupts.install()            # SIGTERM too: rows flushed, summary written, temp folders removed
        args = build_parser().parse_args(argv)
        from . import commands
        code = commands.COMMANDS[args.command](args)
        if interrupts.received() is not None:      # held during an FMU call the command made last
            return interrupted(interrupts.received())
        return code
    except BrokenPipeError:     # output piped into e.g. head
        return EXIT_OK
    except KeyboardInterrupt as exc:
        return interrupted(interrupts.received() or interrupts.signal_of(exc))
    except (TriwheelError, CosimError) as exc:
        if interrupts.received() is not None:
            return interrupted(interrupts.received())
        print(_error(exc), file=sys.stderr)
        # a RuntimeError is the command's failure (a simulation, a build, a measurement), an OSError
        # the machine's (a full disk), any other error the input's
        return EXIT_FAILED if isinstance(exc, (RuntimeError, OSError)) else EXIT_USAGE
    except OSError as exc:              # the machine, not the input: a full disk, a vanished folder
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"triwheel: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAILED
    except SystemExit as exc:   # --help, --version
        return int(exc.code or 0)
