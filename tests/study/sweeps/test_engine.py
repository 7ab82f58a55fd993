"""Sweeps on Dask, end to end through FMUs: a LocalCluster, a separately started scheduler and
worker, a failing run, Ctrl-C and --resume.

The sweep is 4 runs of 1 s (noise seeds 1, 2 x controller 100, 200 Hz), about 1 s of work each.
Equality is exact: the same FMUs on the same machine compute the same doubles, and the CSV
writes floats with repr, which reads back bit for bit. Only the timing columns (wall time,
seconds inside the FMUs) differ between executions and are left out of the comparisons.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from triwheel.study.cli.main import main
from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import with_built_fmus
from triwheel.study.sweeps.engine import run_sweep
from triwheel.study.sweeps.spec import read_spec
from triwheel.study.sweeps.table import flatten, is_timing, read_csv, read_journal

pytestmark = pytest.mark.fmu

SPEC = """
[sweep]
name = "small"
t_end = 1.0
[fixed]
"KinematicCompensator.noise" = true
[axes]
"KinematicCompensator.seed" = [1, 2]
controller_rate_hz = [100, 200]
"""
AXES = ["KinematicCompensator.seed", "controller_rate_hz"]


def _model_columns(rows):
    """Rows without the timing columns (which measure the machine, not the model)."""
    return [{k: v for k, v in r.items() if not is_timing(k)} for r in rows]


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("spec") / "small.toml"
    path.write_text(SPEC)
    return path


@pytest.fixture(scope="module")
def local_sweep(spec_file, fmu_dir, tmp_path_factory):
    """The small sweep on a 2-worker LocalCluster (about 8 s with the cluster's start)."""
    out = tmp_path_factory.mktemp("local")
    result = run_sweep(read_spec(spec_file), out, workers=2, fmu_dir=fmu_dir)
    return out, result


def test_local_cluster_table_is_complete_ordered_and_equals_serial_runs(local_sweep, spec_file, fmu_dir, tmp_path):
    out, result = local_sweep
    assert result["workers"] == 2 and result["failed"] == 0
    rows = read_csv(out / "sweep.csv")
    # complete and in run order, with the axis values of each run (product: seed slowest)
    assert [r["run"] for r in rows] == ["0", "1", "2", "3"]
    assert [(r[AXES[0]], r[AXES[1]]) for r in rows] == [("1", "100.0"), ("1", "200.0"), ("2", "100.0"), ("2", "200.0")]
    assert all(r["status"] == "ok" and r["error"] == "" for r in rows)
    # the same runs done one after the other in this process, without Dask: equal, to the last bit
    spec = read_spec(spec_file)
    for point, row in zip(spec.points, rows, strict=True):
        serial = run_system(with_built_fmus(spec.system_for(point), fmu_dir), tmp_path / str(point.index),
                            t_end=spec.t_end).summary
        for key, value in flatten(serial).items():
            if not is_timing(key) and key not in ("status", "error"):
                text = "" if value is None else ("true" if value is True else "false" if value is False
                                                 else repr(value) if isinstance(value, float) else str(value))
                assert row[key] == text, (point.index, key)
    # the runs differ (seed and rate do act), so equal tables are not trivially equal
    assert len({r["position_error_rms_second_half_m"] for r in rows}) == 4
    # each run keeps its summary, parameters and system file; the controller's period matches the axis
    params = json.loads((out / rows[1]["run_dir"] / "parameters.json").read_text())
    assert params["DynamicController"]["sample_period"] == 0.005
    assert json.loads((out / "runs/0003/summary.json").read_text())["steps"]["DynamicController"] == 200
    assert {p.name for p in result["plots"]} >= {"rms_grid.png", "rms_by_controller_rate_hz.png"}
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in result["plots"])


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def existing_cluster(tmp_path_factory):
    """A `dask scheduler` and a `dask worker` (2 processes, 1 thread each) started as separate
    processes on 127.0.0.1, as on a real cluster; the address of the scheduler."""
    tmp = tmp_path_factory.mktemp("cluster")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]          # the `dask` command, run by this interpreter
    log = open(tmp / "dask.log", "w")
    procs = [subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              cwd=tmp, stdout=log, stderr=log)]
    procs.append(subprocess.Popen(dask + ["worker", addr, "--nthreads", "1", "--nworkers", "2", "--host", "127.0.0.1",
                                          "--no-dashboard"], cwd=tmp, stdout=log, stderr=log))
    yield addr
    try:                                     # the quick way down: the scheduler stops its workers
        from dask.distributed import Client
        with Client(addr, timeout="10s") as client:
            client.shutdown()
    except Exception:                        # noqa: BLE001 - then terminate them below
        pass
    for p in reversed(procs):
        if p.poll() is None:
            p.terminate()
    for p in reversed(procs):
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    log.close()


@pytest.mark.slow
def test_existing_scheduler_and_worker_give_the_same_table(local_sweep, spec_file, fmu_dir, existing_cluster,
                                                           tmp_path, capsys):
    code = main(["sweep", str(spec_file), "--scheduler", existing_cluster, "--workers", "2",
                 "--out", str(tmp_path / "remote"), "--fmu-dir", str(fmu_dir), "--no-progress", "--no-plots"])
    assert code == 0
    assert "4 of 4 runs, 4 ok, 0 failed; 2 workers" in capsys.readouterr().out
    local = read_csv(local_sweep[0] / "sweep.csv")
    remote = read_csv(tmp_path / "remote" / "sweep.csv")
    # other processes, another completion order, FMUs shipped as bytes: the same table
    assert _model_columns(remote) == _model_columns(local)


@pytest.mark.slow
def test_a_failing_run_is_a_row_and_the_others_go_on(fmu_dir, existing_cluster, tmp_path, capsys):
    spec = tmp_path / "fail.toml"
    spec.write_text('[sweep]\nt_end = 1.0\n[axes]\n"Plant.m_p" = [24.0, -5.0, 30.0]\n')
    code = main(["sweep", str(spec), "--scheduler", existing_cluster, "--out", str(tmp_path / "out"),
                 "--fmu-dir", str(fmu_dir), "--no-progress", "--no-plots"])
    out = capsys.readouterr().out
    assert code == 1                         # some runs failed
    rows = read_csv(tmp_path / "out" / "sweep.csv")
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    # the component's own message, through the FMU, names the parameter and the value
    assert "m_p = -5.0 must be > 0" in rows[1]["error"] and rows[1]["position_error_rms_second_half_m"] == ""
    # the runs around it completed normally (1 s: still about 10 m from the path, as in the clean run)
    assert all(9.0 < float(rows[i]["position_error_rms_second_half_m"]) < 11.0 for i in (0, 2))
    assert "1 failed" in out and "m_p = -5.0 must be > 0" in out
    assert json.loads((tmp_path / "out/runs/0001/summary.json").read_text())["status"] == "failed"


@pytest.mark.slow
def test_ctrl_c_keeps_finished_rows_and_resume_completes_the_same_table(fmu_dir, existing_cluster, tmp_path):
    spec = tmp_path / "twelve.toml"        # 12 runs of 2 s: some are still to run when the signal lands
    spec.write_text('[sweep]\nt_end = 2.0\n[fixed]\n"KinematicCompensator.noise" = true\n'
                    '[axes]\n"KinematicCompensator.seed" = { range = { start = 1, stop = 12 } }\n')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "triwheel", "sweep", str(spec), "--workers", "1",
           "--out", str(out), "--fmu-dir", str(fmu_dir), "--no-progress", "--no-plots"]
    # its own process group, as a terminal's foreground job; a process started from a
    # non-interactive shell may inherit SIGINT ignored, so restore the default
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "journal.jsonl").exists() and read_journal(out / "journal.jsonl")[1]:
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT)       # Ctrl-C: the whole group, client and local workers
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    # one line from the client, no tracebacks from the workers (they ignore SIGINT; the client closes them)
    assert "interrupted" in err and "Traceback" not in err, err
    journalled = read_journal(out / "journal.jsonl")[1]
    rows = read_csv(out / "sweep.csv")
    # every finished run is on disk, in the CSV as in the journal, in run order; not all runs finished
    assert 1 <= len(rows) < 12 and [int(r["run"]) for r in rows] == sorted(journalled)
    code = main(["sweep", str(spec), "--scheduler", existing_cluster, "--out", str(out), "--resume",
                 "--fmu-dir", str(fmu_dir), "--no-progress", "--no-plots"])
    assert code == 0
    assert len(read_journal(out / "journal.jsonl")[1]) == 12
    # the resumed table equals the table of an uninterrupted sweep of the same spec
    code = main(["sweep", str(spec), "--scheduler", existing_cluster, "--out", str(tmp_path / "whole"),
                 "--fmu-dir", str(fmu_dir), "--no-progress", "--no-plots"])
    assert code == 0
    assert _model_columns(read_csv(out / "sweep.csv")) == _model_columns(read_csv(tmp_path / "whole" / "sweep.csv"))
    assert main(["sweep", str(spec), "--out", str(out), "--no-progress"]) == 2     # no silent overwrite


def _worker_processes():
    """The local cluster's worker processes: this process's children that multiprocessing spawned."""
    import psutil
    return [p for p in psutil.Process().children(recursive=True)
            if "multiprocessing" in " ".join(p.cmdline()) and "resource_tracker" not in " ".join(p.cmdline())]


@pytest.mark.slow
def test_killing_every_worker_mid_sweep_loses_no_run(fmu_dir, tmp_path):
    """Every worker process killed twice (their nannies restart them, without the scattered FMU
    data): the runs they held are submitted again, none is journaled as failed, and the table is
    that of an undisturbed sweep."""
    import threading
    spec = tmp_path / "eight.toml"
    spec.write_text('[sweep]\nt_end = 1.0\n[fixed]\n"KinematicCompensator.noise" = true\n'
                    '[axes]\n"KinematicCompensator.seed" = { range = { start = 1, stop = 8 } }\n')
    out, kills = tmp_path / "killed", []

    def killer():
        for after in (1, 4):                       # rows journaled before each kill
            deadline = time.monotonic() + 300
            while time.monotonic() < deadline:
                if (out / "journal.jsonl").exists() and len(read_journal(out / "journal.jsonl")[1]) >= after:
                    break
                time.sleep(0.05)
            victims = _worker_processes()
            for p in victims:
                p.kill()
            kills.append(len(victims))
            time.sleep(2.0)                        # let the nannies notice before the next round
    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    result = run_sweep(read_spec(spec), out, workers=2, fmu_dir=fmu_dir)
    thread.join(timeout=60)
    assert kills and all(n >= 1 for n in kills), kills
    rows = read_csv(out / "sweep.csv")
    assert [r["status"] for r in rows] == ["ok"] * 8 and result["unfinished"] == []
    calm = run_sweep(read_spec(spec), tmp_path / "calm", workers=2, fmu_dir=fmu_dir)
    assert calm["failed"] == 0
    assert _model_columns(rows) == _model_columns(read_csv(tmp_path / "calm" / "sweep.csv"))
