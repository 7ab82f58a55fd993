"""The sweep's table: one row per run, journalled as runs finish, kept sorted by run index.

``journal.jsonl`` gets one JSON line per finished run, appended and flushed the moment
the run's result arrives (in completion order); ``sweep.csv`` (and ``sweep.parquet`` when
pyarrow is installed) is the same rows sorted by run index, rewritten from the journal
as runs finish. An interrupted sweep leaves every finished row in both; ``--resume``
reads the journal back and runs only what is missing.
"""

import csv
import io
import json
import os
import time
from pathlib import Path
from typing import Any

from ...core.files import read_bounded, write_atomically
from ..errors import BadUsageError

JOURNAL, CSV_NAME, PARQUET_NAME = "journal.jsonl", "sweep.csv", "sweep.parquet"
#: Columns that measure the machine, not the model (they differ from one execution to the next):
#: these, and every other summary key ending in "_time_s" (fmu_time_s, recorder_time_s ...).
TIMING_KEYS = ("wall_time_s", "realtime_factor")
#: Summary keys ending in "_time_s" that are model results, not timings.
MODEL_TIME_KEYS = ("settle_time_s",)
#: Seconds between rewrites of the sorted CSV while runs finish (the journal is written at once).
REWRITE_INTERVAL_S = 1.0
#: Largest journal --resume reads (1 GiB: about two million runs).
MAX_JOURNAL_BYTES = 1 << 30


def is_timing(column: str) -> bool:
    """True for a column that measures the machine (wall time, seconds inside the FMUs ...)."""
    key = column.split(".")[0]
    return key in TIMING_KEYS or (key.endswith("_time_s") and key not in MODEL_TIME_KEYS)


def flatten(summary: dict) -> dict:
    """summary.json as flat columns: lists become name_1, name_2...; dicts name.key."""
    out = {}
    for key, value in summary.items():
        if isinstance(value, dict):
            for k, v in value.items():
                out[f"{key}.{k}"] = v
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value, 1):
                out[f"{key}_{i}"] = v
        else:
            out[key] = value
    return out


def make_row(index: int, axis_values: dict, summary: dict, run_dir: str) -> dict:
    """A table row: run index, axis values, status and error, every summary metric, the run folder."""
    flat = flatten(summary)
    row = {"run": index, **axis_values, "status": flat.pop("status", "failed"), "error": flat.pop("error", None)}
    row.update(flat)
    row["run_dir"] = run_dir
    return row


def columns(rows) -> list:
    """Every column of ``rows`` (taken in run order, so the order does not depend on completion),
    with the timing columns last and the run folder at the very end."""
    seen: dict[str, None] = {}
    for row in sorted(rows, key=lambda r: r["run"]):
        for key in row:
            seen.setdefault(key, None)
    cols = [c for c in seen if c != "run_dir" and not is_timing(c)]
    return cols + [c for c in seen if is_timing(c)] + (["run_dir"] if "run_dir" in seen else [])


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)          # shortest text that reads back to the same double
    return str(value)


def csv_text(rows) -> str:
    rows = sorted(rows, key=lambda r: r["run"])
    cols = columns(rows)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(cols)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in cols])
    return buf.getvalue()


def write_parquet(rows, path: Path) -> Path | None:
    """The table as Parquet, or None when pyarrow is not installed."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    rows = sorted(rows, key=lambda r: r["run"])
    data = {}
    for c in columns(rows):
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds == {int, float}:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else _cell(v) for v in values]
        data[c] = values
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(pa.table(data), tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


class Table:
    """Rows of one sweep in ``out_dir``: the journal, the sorted CSV, the Parquet file. With ``rows``
    (those :func:`resumed` read back) the journal is continued, else it is started afresh."""

    def __init__(self, out_dir: Path, header: dict, rows: dict[int, dict[str, Any]] | None = None):
        self.out_dir = Path(out_dir)
        self.path = self.out_dir / JOURNAL
        self.rows = dict(rows or {})
        self._last_write = 0.0
        if rows is not None and self.path.exists():
            self._file = self.path.open("a")
        else:
            self._file = self.path.open("w")
            self._append({"header": header})
        self.write_csv()

    def _append(self, obj):
        self._file.write(json.dumps(obj, allow_nan=True) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def add(self, row: dict):
        """Journal a finished run at once; rewrite the sorted CSV at most every REWRITE_INTERVAL_S."""
        self.rows[row["run"]] = row
        self._append({"row": row})
        if time.monotonic() - self._last_write >= REWRITE_INTERVAL_S:
            self.write_csv()

    def write_csv(self) -> Path:
        path = self.out_dir / CSV_NAME
        write_atomically(path, csv_text(self.rows.values()).encode())
        self._last_write = time.monotonic()
        return path

    def close(self) -> list:
        """Final CSV and Parquet; the files written."""
        self._file.close()
        written = [self.write_csv()]
        parquet = write_parquet(self.rows.values(), self.out_dir / PARQUET_NAME) if self.rows else None
        return written + ([parquet] if parquet else [])


def read_journal(path: Path) -> tuple[dict[str, Any], dict[int, dict[str, Any]]]:
    """(header, {run index: row}) from a journal. A line that is not a journal entry (a last line cut
    short by a kill, damage, text that is not UTF-8) is skipped: its run is simply run again."""
    header: dict[str, Any] = {}
    rows: dict[int, dict[str, Any]] = {}
    data = read_bounded(path, MAX_JOURNAL_BYTES, what="sweep journal", error=BadUsageError)
    for line in data.decode("utf-8", "replace").splitlines():
        try:
            obj = json.loads(line)
        except (ValueError, RecursionError):
            continue
        if not isinstance(obj, dict):
            continue
        if isinstance(obj.get("header"), dict):
            header = obj["header"]
        elif isinstance(obj.get("row"), dict) and type(obj["row"].get("run")) is int:
            rows[obj["row"]["run"]] = obj["row"]
    return header, rows


def resumed(path: Path, digest: str, runs: int) -> dict[int, dict[str, Any]]:
    """The finished rows a journal holds for the sweep of spec ``digest`` with ``runs`` runs: rows of
    another index, or without a status, are not taken (they are run again); a journal of another
    sweep is refused."""
    header, rows = read_journal(path)
    if header.get("digest") != digest:
        raise BadUsageError(f"--out {Path(path).parent}: holds a different sweep (spec digest "
                            f"{str(header.get('digest', '?'))[:12]}, this spec {digest[:12]}); use another --out")
    return {i: r for i, r in rows.items() if 0 <= i < runs and isinstance(r.get("status"), str)}


def read_csv(path: Path) -> list:
    """The table back as a list of {column: text} (for tests and plots of a finished sweep)."""
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
