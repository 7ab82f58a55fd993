"""The CSV recorder: the writer process and the in-process formatter give the same bytes; failures are named."""

import io
import math
import random
from array import array

import pytest

from triwheel.core import csv_writer
from triwheel.core.errors import RecordingError
from triwheel.core.recorder import CsvRecorder

NAMES, OUTPUTS = ["A", "B"], [["x", "y"], ["z"]]


def _record(path, writer_process, rows):
    rec = CsvRecorder(path, NAMES, OUTPUTS, every=1, base_step=0.01, writer_process=writer_process)
    for k, (a, b) in enumerate(rows):
        rec.observe(k, k * 0.01, [a, b])
    rec.close()
    return rec


def _rows(n, seed=3):
    rng = random.Random(seed)
    special = [0.0, -0.0, 1e-300, -1e300, 0.1, 1 / 3, math.nan, math.inf, -math.inf, 5e-324]
    out = []
    for k in range(n):
        a = [rng.uniform(-20, 20), special[k % len(special)]]
        b = [float(k)]
        out.append((a, b))
    return out


def test_writer_process_and_inline_write_the_same_bytes_round_trip_exact(tmp_path):
    # 250 rows cross several flushes (every 100 rows at 10 ms) and the end of input
    rows = _rows(250)
    proc = _record(tmp_path / "p.csv", True, rows)
    inline = _record(tmp_path / "i.csv", False, rows)
    assert proc._proc is not None, "the writer process did not start"
    data = (tmp_path / "p.csv").read_bytes()
    assert data == (tmp_path / "i.csv").read_bytes()
    lines = data.decode().splitlines()
    assert lines[0] == "time,A.x,A.y,B.z" and len(lines) == 251
    # every value reads back to the same float, bit for bit (repr is shortest round-trip)
    for line, (k, (a, b)) in zip(lines[1:], enumerate(rows), strict=True):
        got = [float(v) for v in line.split(",")]
        want = [k * 0.01, *a, *b]
        assert [array("d", [v]).tobytes() for v in got] == [array("d", [v]).tobytes() for v in want]
    assert proc.rows == inline.rows == 250
    assert proc._flat == inline._flat == []                 # nothing kept once written


def test_without_a_path_nothing_is_written_or_kept(tmp_path):
    rec = _record(None, True, _rows(5))
    assert rec.rows == 5 and rec._flat == []
    assert list(tmp_path.iterdir()) == []


def test_a_writer_that_cannot_write_is_a_named_error(tmp_path):
    target = tmp_path / "missing-folder" / "results.csv"       # the writer cannot open it
    rec = CsvRecorder(target, NAMES, OUTPUTS, every=1, base_step=0.01, writer_process=True)
    rec.observe(0, 0.0, [[1.0, 2.0], [3.0]])
    with pytest.raises(RecordingError, match=r"results.csv: the CSV writer failed \(.*No such file"):
        rec.close()


def test_input_ending_inside_a_row_is_refused():
    source = io.BufferedReader(io.BytesIO(b"time,a\n" + array("d", [1.0, 2.0, 3.0]).tobytes()))
    sink = io.StringIO()
    with pytest.raises(SystemExit, match="inside a row"):
        csv_writer.serve(source, sink, 2)
    assert sink.getvalue() == "time,a\n1.0,2.0\n"          # the whole row before it is written


def _lines(path):
    return path.read_text().count("\n") - 1             # rows on disk (less the header)


def test_the_last_second_reaches_the_file_in_tenths_when_the_stop_tick_is_known(tmp_path):
    # base step 10 ms, a row every tick: flushes every 100 ticks (1 s), in the last second
    # (from tick 150 of 250) every 10 ticks; the in-process formatter writes at each flush
    rows = _rows(246)
    known = CsvRecorder(tmp_path / "k.csv", NAMES, OUTPUTS, every=1, base_step=0.01, writer_process=False,
                        stop_tick=250)
    unknown = CsvRecorder(tmp_path / "u.csv", NAMES, OUTPUTS, every=1, base_step=0.01, writer_process=False)
    for k, (a, b) in enumerate(rows):
        known.observe(k, k * 0.01, [a, b])
        unknown.observe(k, k * 0.01, [a, b])
    # rows 0..200 after the flush at tick 200, then 210, 220, 230, 240 with the stop tick known
    assert (_lines(tmp_path / "k.csv"), _lines(tmp_path / "u.csv")) == (241, 201)
    known.close()
    unknown.close()
    assert (tmp_path / "k.csv").read_bytes() == (tmp_path / "u.csv").read_bytes()
    assert _lines(tmp_path / "k.csv") == 246


def test_the_writer_reports_the_file_complete_on_stdout(tmp_path):
    import subprocess
    import sys
    target = tmp_path / "w.csv"
    body = array("d", [0.5, 1.5, 2.5, 3.5]).tobytes()
    proc = subprocess.run([sys.executable, "-I", "-S", csv_writer.__file__, str(target), "2"],
                          input=b"t,a\n" + body, capture_output=True, timeout=60)
    assert (proc.returncode, proc.stdout) == (0, csv_writer.DONE)
    assert target.read_text() == "t,a\n0.5,1.5\n2.5,3.5\n"
