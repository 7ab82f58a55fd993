"""Observers of a run: a CSV recorder that writes as the run goes and keeps nothing it has written.

Formatting floats as text is the recorder's whole cost (~0.5 us a value, 36 values a row).
So the run only appends the values to a list and, once per :data:`FLUSH_INTERVAL_S` of
simulated time (:data:`FINAL_FLUSH_INTERVAL_S` in the last one), sends them as raw float64
to a writer process (``csv_writer.py``) that formats them on another core; at close the run
waits for the writer's word that the file is complete. If that process cannot be started
the recorder formats in this process instead (:data:`WRITER_PROCESS` = False forces it); the
CSV is the same, byte for byte, either way. What was handed over is dropped: the recorder's
memory stays flat however long the run (an analysis that needs columns keeps its own, with
an observer of its own).
"""

import os
import struct
import subprocess
import sys
from array import array
from collections.abc import Sequence
from pathlib import Path
from time import perf_counter
from typing import IO, Any

from . import csv_writer
from .errors import RecordingError
from .files import StrPath

#: Results are handed to the writer (and so reach the disk) at least this often, in simulated seconds.
FLUSH_INTERVAL_S = 1.0
#: ... and this often in the last FLUSH_INTERVAL_S before the stop time (when the recorder knows it):
#: what the writer still has to format when the run ends is what the run waits for at close.
FINAL_FLUSH_INTERVAL_S = 0.1
#: Format the CSV in a separate process (True) or in this one (False).
WRITER_PROCESS = True


class CsvRecorder:
    """Writes ``time, component.variable, ...`` every ``every`` ticks; floats as shortest round-trip repr.

    With ``path`` None nothing is written (and nothing kept). ``stop_tick``: the run's last tick, if
    known (then the last second is handed over in tenths).
    """

    def __init__(self, path: StrPath | None, names: Sequence[str], outputs: Sequence[Sequence[str]], every: int,
                 base_step: float, writer_process: bool | None = None, stop_tick: int | None = None):
        self.path = None if path is None else Path(path)
        self.every = every
        self.columns = ["time"] + [f"{n}.{v}" for n, outs in zip(names, outputs, strict=True) for v in outs]
        self._flat: list[float] = []                      # values not yet handed to the writer, row after row
        self._rows = 0                                    # rows recorded so far
        self.last_time: float | None = None               # time of the last row
        self._flush_every = max(1, round(FLUSH_INTERVAL_S / base_step))
        self._final_every = max(1, round(FINAL_FLUSH_INTERVAL_S / base_step))
        self._final_from = None if stop_tick is None else stop_tick - self._flush_every
        self._flushed = 0
        self._pack: struct.Struct | None = None           # struct packing the last block's size
        self.busy = 0.0                                   # seconds spent recording in the run (an observer's cost)
        self.wait = 0.0                                   # seconds spent at close, waiting for the file
        header = (",".join(self.columns) + "\n").encode("utf-8")
        use_process = WRITER_PROCESS if writer_process is None else writer_process
        self._proc = _start_writer(self.path, len(self.columns)) if use_process and self.path else None
        self._file: IO[str] | None = None
        if self._proc is not None and self._proc.stdin is not None:
            self._proc.stdin.write(header)
            self._proc.stdin.flush()
        elif self.path is not None:
            self._file = self.path.open("w", newline="\n")
            self._file.write(header.decode("utf-8"))
            self._file.flush()

    @property
    def rows(self) -> int:
        return self._rows

    def observe(self, k: int, t: float, values: Sequence[Sequence[float]]) -> None:
        t0 = perf_counter()
        self._rows += 1
        self.last_time = t
        flat = self._flat
        flat.append(t)
        for vals in values:
            flat.extend(vals)
        if k - self._flushed >= self._flush_every:
            self._flush()
            self._flushed = k
            if self._final_from is not None and k >= self._final_from:
                self._flush_every = self._final_every
        self.busy += perf_counter() - t0

    def _flush(self) -> None:
        block = self._flat
        self._flat = []                                   # handed over: not kept
        if not block or (self._proc is None and self._file is None):
            return
        if self._pack is None or self._pack.size != 8 * len(block):
            self._pack = struct.Struct(f"@{len(block)}d")
        raw = self._pack.pack(*block)                     # native float64: 3 x faster than array("d", list)
        proc = self._proc
        if proc is not None and proc.stdin is not None:
            try:
                proc.stdin.write(raw)
                proc.stdin.flush()
            except OSError:                               # the writer died
                proc.stdin = None
                raise RecordingError(self._writer_failure()) from None
        elif self._file is not None:
            try:
                self._file.write(csv_writer.format_rows(array("d", raw), len(self.columns)))
                self._file.flush()
            except OSError as exc:                        # a full disk, a removed folder ...
                raise RecordingError(f"{self.path}: cannot write: {exc.strerror or exc}") from None

    def close(self) -> None:
        """Write what is left and wait until the file is complete."""
        t0 = perf_counter()
        done = False
        proc = self._proc
        try:
            if proc is not None and proc.stdin is not None and proc.stdout is not None:
                self._flush()
                proc.stdin.close()
                proc.stdin = None
                done = proc.stdout.readline() == csv_writer.DONE     # the file is complete
            elif self._file is not None and not self._file.closed:
                self._flush()
                self._file.close()
            else:
                self._flat = []
        finally:
            self.wait += perf_counter() - t0
        if proc is not None and proc.returncode is None:      # not yet reaped
            if proc.wait() != 0 or not done:
                raise RecordingError(self._writer_failure())
            for stream in (proc.stdout, proc.stderr):
                if stream is not None:
                    stream.close()

    def _writer_failure(self) -> str:
        """Why the writer process failed; ``last_time`` becomes the time of the last complete row the
        file holds (the rows handed to a writer that died are not all in it)."""
        proc = self._proc
        if proc is None:
            return f"{self.path}: the CSV writer failed"
        proc.wait()
        detail = (proc.stderr.read().decode("utf-8", "replace").strip().splitlines() if proc.stderr else [])
        self.last_time = last_row_time(self.path) if self.path is not None else None
        return f"{self.path}: the CSV writer failed ({detail[-1] if detail else f'exit {proc.returncode}'})"


def last_row_time(path: StrPath, columns: int | None = None) -> float | None:
    """The time of the last complete row of a results CSV (None if it holds none): its last line
    that has every column and ends in a newline."""
    try:
        with open(path, "rb") as fh:
            header = fh.readline()
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            fh.seek(max(len(header), size - TAIL_BYTES))
            tail = fh.read()
    except OSError:
        return None
    width = columns or header.count(b",") + 1
    for line in reversed(tail.split(b"\n")[:-1]):        # the part after the last newline is cut short
        cells = line.split(b",")
        if len(cells) == width:
            try:
                return float(cells[0])
            except ValueError:
                return None
    return None


#: Bytes read from the end of a results CSV to find its last complete row (rows are ~700 bytes).
TAIL_BYTES = 1 << 16


class ArrayRecorder:
    """Keeps every ``every``-th row of every output in memory, as :func:`results_array` gives them
    (``time``, then ``component.variable``): a run's results without a file. At most
    :data:`MAX_KEPT_VALUES` values (a longer record interval, or a CSV, for more)."""

    def __init__(self, names: Sequence[str], outputs: Sequence[Sequence[str]], every: int,
                 stop_tick: int | None = None):
        self.every = every
        self.columns = ["time"] + [f"{n}.{v}" for n, outs in zip(names, outputs, strict=True) for v in outs]
        if stop_tick is not None and (stop_tick // every + 1) * len(self.columns) > MAX_KEPT_VALUES:
            raise RecordingError(f"{stop_tick // every + 1} rows of {len(self.columns)} columns would be "
                                 f"more than {MAX_KEPT_VALUES} values in memory: record less often, or to a file")
        self._flat = array("d")
        self.busy = 0.0

    @property
    def rows(self) -> int:
        return len(self._flat) // len(self.columns)

    def observe(self, k: int, t: float, values: Sequence[Sequence[float]]) -> None:
        t0 = perf_counter()
        flat = self._flat
        flat.append(t)
        for vals in values:
            flat.extend(vals)
        self.busy += perf_counter() - t0

    def results(self) -> Any:
        """The rows as a NumPy structured array, one float field per column."""
        import numpy as np
        table = np.frombuffer(self._flat, dtype=float).reshape(-1, len(self.columns))
        out = np.empty(len(table), dtype=[(c, "f8") for c in self.columns])
        for j, c in enumerate(self.columns):
            out[c] = table[:, j]
        return out


#: The most values an :class:`ArrayRecorder` keeps (800 MB of float64).
MAX_KEPT_VALUES = 100_000_000


def _start_writer(path: Path, columns: int) -> "subprocess.Popen[bytes] | None":
    """The writer process, or None if it cannot be started (then the recorder formats itself)."""
    session: dict[str, Any] = {"start_new_session": True} if os.name == "posix" else \
        {"creationflags": getattr(subprocess, "CREATE_NEW_PROCESS_GROUP", 0)}
    try:
        return subprocess.Popen([sys.executable, "-I", "-S", csv_writer.__file__, str(path), str(columns)],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **session)
    except OSError:
        return None


def read_results(path: StrPath, columns: Sequence[str] | None = None) -> Any:
    """A CSV written by :class:`CsvRecorder` as a NumPy structured array (one field per column,
    ``time`` first; ``columns``: only those, in that order). Floats are read back bit for bit
    (the file holds their shortest round-trip repr)."""
    import numpy as np
    path = Path(path)
    with path.open() as f:
        header = f.readline().rstrip("\n").split(",")
    if header == [""]:
        raise RecordingError(f"{path}: empty results file (no header line)")
    wanted = header if columns is None else list(columns)
    missing = [c for c in wanted if c not in header]
    if missing:
        raise RecordingError(f"{path}: no column {missing[0]!r} (columns: {', '.join(header[:8])}...)")
    index = [header.index(c) for c in wanted]
    table = np.loadtxt(path, delimiter=",", skiprows=1, usecols=index, ndmin=2)
    out = np.empty(len(table), dtype=[(c, "f8") for c in wanted])
    for j, c in enumerate(wanted):
        out[c] = table[:, j]
    return out
