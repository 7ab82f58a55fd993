"""A run owns its results folder: refused while another runs, untouched by an input error,
summary.json says "running" then how the run ended (SIGTERM, an interrupt inside a component,
a full disk); Ctrl-C in start-up prints no traceback; temporary folders go with the process."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from triwheel.core import files
from triwheel.core.errors import SimulationError
from triwheel.core.slave import CRITICAL
from triwheel.study import interrupts
from triwheel.study.cli.main import main
from triwheel.study.errors import BadUsageError
from triwheel.study.outputs import LOCK_NAME, results_folder
from triwheel.study.section_v import run as run_module
from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import section_v_system


def owned(out):
    return results_folder(out, overwrite=True)

#: The console script (as a user starts it); ``python -m`` adds runpy's own handling of Ctrl-C.
_SCRIPT = Path(sys.executable).with_name("triwheel")
CLI = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "triwheel"]


def test_a_second_run_into_a_busy_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("the other run's rows\n")
    with owned(out):                                    # another run holds the folder
        assert main(["run", "--in-process", "--t-end", "0.1", "--no-progress", "--out", str(out)]) == 2
    assert "is in use by another run" in capsys.readouterr().err
    assert (out / "results.csv").read_text() == "the other run's rows\n"


def test_the_lock_file_goes_with_its_owner_and_a_stale_one_is_taken_over(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text("99999")                # left by an owner that was killed: not locked
    assert main(["run", "--in-process", "--t-end", "0.1", "--no-progress", "--out", str(out)]) == 0
    assert not (out / LOCK_NAME).exists()


def test_a_lock_file_removed_as_it_was_opened_is_not_trusted(tmp_path, monkeypatch):
    """The owner before us ended between our open and our lock: we hold a file no longer in the
    folder, which a third process would not see; we must take the one in the folder."""
    out = tmp_path / "out"
    out.mkdir()
    opened = []

    def open_then_owner_ends(path, mode):
        fh = open(path, mode)
        if not opened:
            os.unlink(path)                              # the previous owner's release
        opened.append(fh)
        return fh
    monkeypatch.setattr(files, "open", open_then_owner_ends, raising=False)
    with owned(out):
        monkeypatch.undo()
        assert len(opened) == 2 and opened[0].closed and not opened[1].closed
        assert os.stat(out / LOCK_NAME).st_ino == os.fstat(opened[1].fileno()).st_ino
        with pytest.raises(BadUsageError, match="is in use by another run"):
            with owned(out):
                pass


def test_an_input_error_leaves_earlier_results_alone(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    earlier = {n: f"earlier {n}\n" for n in ("results.csv", "summary.json", "parameters.json")}
    for name, text in earlier.items():
        (out / name).write_text(text)
    for argv in (["--record-interval", "0.0015"], ["--set", "Plant.m=-1"], ["--t-end", "1e12"]):
        code = main(["run", "--in-process", "--t-end", "0.1", "--no-progress", "--out", str(out), "--overwrite"]
                    + argv)
        assert code == 2, argv
    err = capsys.readouterr().err
    assert "limited to 86400 s of simulated time" in err
    assert {n: (out / n).read_text() for n in earlier} == earlier


def test_summary_says_running_while_the_run_runs(tmp_path, monkeypatch):
    seen = []
    real_run = run_module.Execution.run

    def spy(self, *args, **kwargs):
        seen.append(json.loads((tmp_path / "summary.json").read_text())["status"])
        return real_run(self, *args, **kwargs)
    monkeypatch.setattr(run_module.Execution, "run", spy)
    result = run_system(section_v_system(), tmp_path, t_end=0.2, in_process=True, figures=False)
    assert seen == ["running"] and result.summary["status"] == "ok"
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "ok"


def test_an_interrupt_inside_a_component_is_an_interruption(tmp_path, monkeypatch):
    """pythonfmu catches a KeyboardInterrupt raised in the FMU's Python code and returns an error
    status: the run sees a failed call. With the signal received, that is an interruption."""
    real_run = run_module.Execution.run

    def interrupted_inside(self, *args, **kwargs):
        interrupts._RECEIVED.append(signal.SIGINT)          # what the handler does first
        raise SimulationError("Plant", "fmi2DoStep", 0.1, "KeyboardInterrupt()")
    monkeypatch.setattr(run_module.Execution, "run", interrupted_inside)
    with pytest.raises(KeyboardInterrupt):
        run_system(section_v_system(), tmp_path, t_end=0.2, in_process=True)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["error"] == "interrupted (SIGINT)"
    monkeypatch.setattr(run_module.Execution, "run", real_run)


def test_a_signal_held_before_the_run_began_stops_it_before_it_touches_the_folder(tmp_path):
    """Held in an FMU call made before the run (the command line reads FMUs to type --set values),
    the signal is the run's to raise: not forgotten when the run installs its handlers."""
    interrupts.forget()
    interrupts._RECEIVED.append(signal.SIGTERM)         # what the handler does during an FMU call
    with pytest.raises(interrupts.Terminated):
        run_system(section_v_system(), tmp_path / "r", t_end=0.2, in_process=True)
    assert not (tmp_path / "r" / "summary.json").exists()
    result = run_system(section_v_system(), tmp_path / "r", t_end=0.2, in_process=True,
                        figures=False)
    assert result.exit_code == 0                        # raised once: the next run is not interrupted


def test_a_signal_in_a_finalizer_is_held_not_dropped(monkeypatch):
    """Raised inside __del__, the interrupt would be printed ("Exception ignored") and dropped."""
    dropped = []
    monkeypatch.setattr(sys, "unraisablehook", dropped.append)     # where Python sends it
    class Finalized:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10000):                    # the handler runs in here, inside __del__
                pass
    interrupts.forget()
    with pytest.raises(KeyboardInterrupt):
        with interrupts.handled():
            Finalized()                               # collected at once
            interrupts.check()
    assert dropped == []
    assert interrupts.received() is None              # reported by the exception: forgotten


def test_a_signal_inside_the_critical_section_is_held_until_the_next_check():
    """The core runs calls into slaves (and the execution's loop) in its critical section."""
    interrupts.forget()
    with pytest.raises(KeyboardInterrupt):
        with interrupts.handled():
            with CRITICAL:
                os.kill(os.getpid(), signal.SIGINT)
                for _ in range(10000):                # the handler runs in here, and only records it
                    pass
                held = interrupts.received()
            assert held == signal.SIGINT
            interrupts.check()                        # ... raised here
    assert interrupts.received() is None


def test_a_failed_summary_write_is_exit_1_with_a_message(tmp_path, monkeypatch, capsys):
    real_write = run_module.write_json

    def full_disk(path, data, sort_keys=False):
        if path.name == "summary.json" and data.get("status") != "running":
            raise OSError(28, "No space left on device")
        real_write(path, data, sort_keys)
    monkeypatch.setattr(run_module, "write_json", full_disk)
    result = run_system(section_v_system(), tmp_path, t_end=0.2, in_process=True, figures=False)
    assert result.exit_code == 1 and result.summary["status"] == "failed"
    assert "summary.json: cannot write the summary: No space left on device" in result.summary["error"]


def _wait_running(out, proc, timeout=120):
    deadline = time.time() + timeout
    while True:
        try:
            if json.loads((out / "summary.json").read_text())["status"] == "running" and \
                    (out / "results.csv").stat().st_size > 70_000:         # a flush or two written
                return
        except (OSError, ValueError, KeyError):
            pass
        assert time.time() < deadline and proc.poll() is None, proc.communicate()[1].decode()
        time.sleep(0.05)


def test_sigterm_is_an_interruption_with_rows_flushed_and_exit_143(tmp_path):
    out = tmp_path / "run"
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    proc = subprocess.Popen(CLI + ["run", "--in-process", "--t-end", "900", "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    _wait_running(out, proc)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    assert "Traceback" not in proc.stderr.read().decode()
    lines = (out / "results.csv").read_text().splitlines()
    assert len(lines[-1].split(",")) == len(lines[0].split(","))               # complete rows only
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["error"] == "interrupted (SIGTERM)"
    assert float(lines[-1].split(",")[0]) == summary["t_last_row_s"]           # the summary says where it ends
    assert 0 < summary["t_last_row_s"] <= summary["t_reached_s"] < 900


@pytest.mark.fmu
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_to_the_whole_process_group_is_an_interruption(tmp_path, fmu_dir, signum):
    """A service manager's stop, or a terminal's hang-up, signals every process of the run, the CSV
    writer included: the summary still names the signal and the rows the CSV holds."""
    out = tmp_path / "run"
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    proc = subprocess.Popen(CLI + ["run", "--fmu-dir", str(fmu_dir), "--t-end", "900", "--out", str(out),
                                   "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "TMPDIR": str(scratch)}, start_new_session=True)
    _wait_running(out, proc)
    time.sleep(0.5)
    os.killpg(proc.pid, signum)
    assert proc.wait(timeout=60) == 128 + signum
    assert "Traceback" not in proc.stderr.read().decode()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["error"] == f"interrupted ({signal.Signals(signum).name})"
    lines = (out / "results.csv").read_text().splitlines()
    assert len(lines[-1].split(",")) == len(lines[0].split(","))
    assert float(lines[-1].split(",")[0]) == summary["t_last_row_s"] > 0
    assert list(scratch.iterdir()) == []                        # the FMUs' extractions went with it
    deadline = time.time() + 10
    while time.time() < deadline:                               # and no process of the group is left
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        pytest.fail("a process of the run's group is still alive")


@pytest.mark.parametrize("delay,signum", [(0.4, signal.SIGINT), (1.0, signal.SIGTERM),
                                          pytest.param(2.0, signal.SIGINT, marks=pytest.mark.slow)])
def test_a_signal_during_start_up_prints_no_traceback(tmp_path, delay, signum):
    """From 0.4 s on: after Python's own start-up, while triwheel imports (held until the imports
    are done) or already runs."""
    proc = subprocess.Popen(CLI + ["run", "--in-process", "--t-end", "1", "--out", str(tmp_path / "o"),
                                   "--no-progress"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(delay)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (0, 128 + signum), err.decode()        # 0: it finished before the signal
    assert "Traceback" not in err.decode() and "Exception ignored" not in err.decode()


def test_a_signal_after_the_command_returned_leaves_its_exit_code():
    """The exit (temporary folders removed, libraries unloaded) runs with SIGINT and SIGTERM
    ignored: a signal then neither cuts the clean-up short nor changes the exit code."""
    code = ("import os, signal, sys\n"
            "from triwheel.study.cli.entry import main\n"
            "code = main(['--help'])\n"
            "os.kill(os.getpid(), signal.SIGTERM)\n"
            "os.kill(os.getpid(), signal.SIGINT)\n"
            "sys.exit(code)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr


@pytest.mark.fmu
def test_temp_folders_go_with_an_fmu_run_ended_by_sigterm(tmp_path, fmu_dir):
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    out = tmp_path / "run"
    proc = subprocess.Popen(CLI + ["run", "--t-end", "900", "--out", str(out), "--no-progress",
                                   "--fmu-dir", str(fmu_dir)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env={**os.environ, "TMPDIR": str(scratch)})
    _wait_running(out, proc)
    assert any(p.name.startswith("triwheel_") for p in scratch.iterdir())      # the extractions exist ...
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    assert list(scratch.iterdir()) == []                                        # ... and are gone


def test_the_signal_tests_pass_in_a_test_run_started_with_the_signals_ignored():
    """nohup, or ``&`` in a script, starts the test command with SIGINT (and SIGHUP) ignored."""
    def ignore():
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(signum, signal.SIG_IGN)
    selected = "finalizer or critical_section or sigterm_is_an_interruption or signal_during_start_up"
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", __file__, "-k", selected],
                          capture_output=True, text=True, timeout=600, preexec_fn=ignore,
                          cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert " passed" in proc.stdout and "failed" not in proc.stdout
