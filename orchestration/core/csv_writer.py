"""Turns rows of float64 into CSV text: in the recorder's own process, or as a separate writer process.

Run as a script (``python -I -S csv_writer.py RESULTS.csv COLUMNS``) it reads from stdin
one header line, then rows of ``COLUMNS`` native float64 values, and writes the CSV as the
rows arrive, flushing after every chunk. At end of input it writes what is left, closes the
file, writes :data:`DONE` to stdout and exits 0.
It needs only the standard library (no package import, no site), so it starts in ~15 ms,
and it formats on a core of its own while the co-simulation runs. It ignores SIGINT, SIGTERM
and SIGHUP (it has a session of its own, but a service manager signals every process of the
service): it ends when its input does, so the recorder, or the end of the recorder's process,
decides when the file is complete.
"""

import os
import signal
import sys
from array import array
from typing import IO, Sequence

#: Written to stdout once the file is complete and closed: the recorder waits for this, not for
#: the process to exit (~0.6 ms later).
DONE = b"done\n"
#: Bytes read from the pipe at a time (a multiple of 8; the recorder sends ~30 kB per flush).
READ_CHUNK = 1 << 16


def format_rows(values: "array[float]", columns: int) -> str:
    """CSV lines of ``values`` (a flat sequence of floats, ``columns`` per row), shortest round-trip repr.

    ``str`` of a list of floats is their shortest round-trip repr in one C call; a row equal
    to the previous one in some columns pays for the repr again (cheaper than comparing).
    """
    lines = []
    for start in range(0, len(values), columns):
        lines.append(str(values[start:start + columns].tolist())[1:-1].replace(", ", ","))
    return "\n".join(lines) + "\n" if lines else ""


def serve(source: IO[bytes], sink: IO[str], columns: int) -> None:
    """Copy the header line, then format every complete row read from ``source`` into ``sink``."""
    sink.write(source.readline().decode("utf-8"))
    sink.flush()
    row_bytes = 8 * columns
    pending = b""
    while True:
        chunk = source.read1(READ_CHUNK) if hasattr(source, "read1") else source.read(READ_CHUNK)
        if not chunk:
            break
        pending += chunk
        whole = len(pending) - len(pending) % row_bytes
        if whole:
            sink.write(format_rows(array("d", pending[:whole]), columns))
            sink.flush()
            pending = pending[whole:]
    if pending:
        raise SystemExit(f"csv_writer: input ended inside a row ({len(pending)} of {row_bytes} bytes)")


def main(argv: Sequence[str]) -> int:
    for signum in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)):
        if signum is not None:
            signal.signal(signum, signal.SIG_IGN)
    path, columns = argv[1], int(argv[2])
    with open(path, "w", newline="\n") as sink:
        serve(sys.stdin.buffer, sink, columns)
    sys.stdout.buffer.write(DONE)
    sys.stdout.buffer.flush()
    return 0


if __name__ == "__main__":
    code = main(sys.argv)
    sys.stderr.flush()
    os._exit(code)        # the file is closed: no interpreter teardown for the recorder to wait for
