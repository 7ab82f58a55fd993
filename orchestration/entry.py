"""The ``triwheel`` console script: a Ctrl-C or SIGTERM while the program still loads ends it
quietly (exit 130 or 143), before the command line's own handling takes over."""

import signal
import sys


def _terminated(signum, frame):
    raise SystemExit(128 + signal.SIGTERM)


def main(argv=None) -> int:
    signal.signal(signal.SIGTERM, _terminated)
    try:
        from .study.cli import main as cli_main
    except KeyboardInterrupt:
        print("triwheel: interrupted", file=sys.stderr)
        return 128 + signal.SIGINT
    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main())
