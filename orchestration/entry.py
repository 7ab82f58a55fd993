"""The ``triwheel`` console script.

A Ctrl-C or SIGTERM while the program still loads is held until the imports are done (a library
interrupted half-imported can crash at exit), then ends the program quietly: exit 130 or 143.
Once the command has returned, the exit (temporary folders removed, the FMUs' libraries
unloaded, Python finalized) runs with both signals ignored: a signal then cannot cut the
clean-up short, and the exit code is the command's, which its summary already states.
"""

import signal
import sys

_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_held = []


def _hold(signum, frame):
    _held.append(signum)


def _set_all(handler) -> None:
    for signum in _SIGNALS:
        if signal.getsignal(signum) is not signal.SIG_IGN:     # nohup, a background job: stays ignored
            signal.signal(signum, handler)


def main(argv=None) -> int:
    _set_all(_hold)
    from .study import interrupts
    from .study.cli import interrupted, main as cli_main
    try:
        interrupts.install()              # the command line's handlers; a signal held so far ends here
        if _held:
            return interrupted(_held[0])
        return cli_main(argv)
    except KeyboardInterrupt as exc:      # between install and the command line's own handling
        return interrupted(signal.SIGTERM if isinstance(exc, interrupts.Terminated) else signal.SIGINT)
    finally:
        _set_all(signal.SIG_IGN)


if __name__ == "__main__":
    sys.exit(main())
