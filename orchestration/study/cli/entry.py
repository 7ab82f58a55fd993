"""The ``triwheel`` console script (also ``python -m triwheel``).

A Ctrl-C, SIGTERM or SIGHUP while the program still loads is held until the imports are done (a
library interrupted half-imported can crash at exit), then ends the program quietly: exit 130,
143 or 129. Once the command has returned, the exit (temporary folders removed, the FMUs'
libraries unloaded, Python finalized) runs with the signals ignored: a signal then cannot cut
the clean-up short, and the exit code is the command's, which its summary already states.
"""

import signal
import sys

_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_held: list = []


def _hold(signum, frame):
    _held.append(signum)


def _set_all(handler) -> None:
    for signum in _SIGNALS:
        if signal.getsignal(signum) is not signal.SIG_IGN:     # nohup, a background job: stays ignored
            signal.signal(signum, handler)


def main(argv=None) -> int:
    _set_all(_hold)
    from .. import interrupts
    from .main import interrupted
    from .main import main as cli_main
    try:
        interrupts.install()              # the command line's handlers; a signal held so far ends here
        if _held:
            return interrupted(_held[0])
        return cli_main(argv)
    except KeyboardInterrupt as exc:      # between install and the command line's own handling
        return interrupted(interrupts.received() or interrupts.signal_of(exc))
    finally:
        _set_all(signal.SIG_IGN)


if __name__ == "__main__":
    sys.exit(main())
