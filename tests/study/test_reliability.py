"""Bad input gets a clear error (exit 2); faults mid-run lose nothing (exit 1); Ctrl-C exits 130."""

import json
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from triwheel.core import Component, Connection, System
from triwheel.core.fmi import slave as fmu_slave
from triwheel.core.ssp import write_ssd
from triwheel.study.cli.main import main
from triwheel.study.section_v.run import run_system

pytestmark = pytest.mark.fmu
HERE = Path(__file__).parent


def _two_faults(tmp_path, fault_fmu, **params):
    comps = (Component("A", str(fault_fmu), "Fault", 0.01, params), Component("B", str(fault_fmu), "Fault", 0.01, {}))
    return System("faults", comps, (Connection("A", "y", "B", "u"),), 0.01, 0.0, 3.0, str(tmp_path / "x.ssd"))


def test_fmu_error_status_stops_the_run_and_keeps_the_rows(tmp_path, fault_fmu):
    result = run_system(_two_faults(tmp_path, fault_fmu, fail_time=1.5), tmp_path / "r")
    s = result.summary
    assert result.exit_code == 1 and s["status"] == "failed"
    assert s["error"] == "A: fmi2DoStep failed at t = 1.5 s: injected fault at t = 1.5"
    rows = (tmp_path / "r" / "results.csv").read_text().splitlines()
    assert rows[0] == "time,A.y,B.y"
    assert float(rows[-1].split(",")[0]) == pytest.approx(1.5)     # up to the last completed tick
    assert s["t_reached_s"] == pytest.approx(1.5)


def test_divergence_is_caught_where_it_appears(tmp_path, fault_fmu):
    result = run_system(_two_faults(tmp_path, fault_fmu, nan_time=0.5), tmp_path / "r")
    assert result.exit_code == 1
    assert result.summary["error"] == "A: get outputs failed at t = 0.5 s: output y = nan is not finite"
    text = (tmp_path / "r" / "results.csv").read_text()
    assert "nan" not in text.splitlines()[-2]                    # no stream of NaN rows


def test_a_signal_during_an_fmu_call_is_held_until_the_call_returns(tmp_path, fault_fmu, monkeypatch):
    """Raised inside the FMU's Python code, the interrupt would end the call as fmi2Fatal, after
    which the FMU may not even be freed (and pythonfmu's library corrupted the heap at exit).
    Held, the step completes, the run stops after its row, and every instance is freed."""
    freed = []
    real_free = fmu_slave.FmuSlave._free

    def counting_free(self):
        freed.append(self.name)
        real_free(self)
    monkeypatch.setattr(fmu_slave.FmuSlave, "_free", counting_free)
    with pytest.raises(KeyboardInterrupt):
        run_system(_two_faults(tmp_path, fault_fmu, signal_time=1.0), tmp_path / "r")
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["error"] == "interrupted (SIGINT)"
    assert sorted(freed) == ["A", "B"]                          # neither was left fatal
    rows = (tmp_path / "r" / "results.csv").read_text().splitlines()
    assert float(rows[-1].split(",")[0]) == summary["t_last_row_s"] == pytest.approx(1.0)   # the row after it


def _fake_fmu(path, model_description=None, entries=None):
    with zipfile.ZipFile(path, "w") as zf:
        if model_description is not None:
            zf.writestr("modelDescription.xml", model_description)
        for name in entries or ():
            zf.writestr(name, "x")
    return path


ME_ONLY = ('<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" modelName="M" guid="{1}">'
           '<ModelExchange modelIdentifier="M"/><ModelVariables/><ModelStructure/></fmiModelDescription>')
FMI1 = ('<?xml version="1.0"?><fmiModelDescription fmiVersion="1.0" modelName="M" modelIdentifier="M" guid="{1}">'
        '<ModelVariables/></fmiModelDescription>')


@pytest.mark.parametrize("kind,message", [
    ("not-a-zip", "not an FMU (not a zip archive)"),
    ("escaping", "escapes the FMU; refusing to extract"),
    ("absolute", "escapes the FMU; refusing to extract"),
    ("me-only", "not a co-simulation FMU (model exchange only)"),
    ("fmi1", "FMI version 1.0 is not supported (expected 2.0)"),
])
def test_bad_fmu_files_exit_2(tmp_path, capsys, kind, message):
    fmu = tmp_path / "Bad.fmu"
    if kind == "not-a-zip":
        fmu.write_text("hello")
    elif kind == "escaping":
        _fake_fmu(fmu, ME_ONLY, ["../../evil.txt"])
    elif kind == "absolute":
        _fake_fmu(fmu, ME_ONLY, ["/tmp/evil.txt"])
    elif kind == "me-only":
        _fake_fmu(fmu, ME_ONLY)
    else:
        _fake_fmu(fmu, FMI1)
    system = System("bad", (Component("Bad", str(fmu), "Bad", 0.01),), (), 0.01, 0.0, 1.0, str(tmp_path / "s.ssd"))
    write_ssd(system, tmp_path / "s.ssd")
    assert main(["run", str(tmp_path / "s.ssd"), "--fmu-dir", str(tmp_path / "nofmus"), "--no-progress",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path.parent / "evil.txt").exists()


@pytest.mark.parametrize("setting,message", [
    ("Plant.m_p=-1", "m_p = -1.0 must be > 0"), ("Plant.b=0", "b = 0.0 must be > 0"),
    ("DynamicController.K_s1=-10", r"K_s1 = -10.0 must be > 0"),
    ("KinematicCompensator.turn_gain=0", "turn_gain = 0.0 must be > 0"),
])
def test_physically_invalid_parameter_exits_2_before_any_fmu_loads(fmu_dir, tmp_path, capsys, setting, message):
    code = main(["run", "--set", setting, "--fmu-dir", str(fmu_dir), "--no-progress", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err


def test_malformed_rule_file_exits_2(fmu_dir, tmp_path, capsys):
    bad = tmp_path / "rules.toml"
    bad.write_text("[inputs\n")
    code = main(["run", "--set", f"KinematicCompensator.rule_file={bad}", "--fmu-dir", str(fmu_dir),
                 "--no-progress", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "not a valid TOML rule file" in err and str(bad) in err


def test_sigint_flushes_results_and_exits_130(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "triwheel", "run", "--in-process",
                             "--t-end", "900", "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    # rows are flushed every simulated second (100 rows, about 65 kB): wait for two flushes
    while not (out / "results.csv").exists() or (out / "results.csv").stat().st_size < 130_000:
        assert time.time() < deadline and proc.poll() is None, proc.stderr.read().decode() if proc.poll() else ""
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    lines = (out / "results.csv").read_text().splitlines()
    assert len(lines) > 100 and len(lines[-1].split(",")) == len(lines[0].split(","))   # complete rows only
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and 0 < summary["t_reached_s"] < 900


def test_repeated_instantiation_keeps_memory_bounded(fmu_dir):
    from triwheel.core.fmi.slave import FmuSlave
    from triwheel.study.section_v.run import fmu_library
    library = fmu_library()

    def rss_kb():
        return int(next(line for line in open("/proc/self/status") if line.startswith("VmRSS")).split()[1])

    def cycle():
        for model in ("Plant", "DynamicController", "KinematicCompensator"):
            s = FmuSlave(model, library.load(fmu_dir / f"{model}.fmu"), {})
            s.bind([], list(s.output_names))
            s.initialize(0.0)
            s.get_outputs()
            s.terminate()

    for _ in range(5):
        cycle()                                  # warm up: first loads, caches
    before = rss_kb()
    for _ in range(30):
        cycle()
    growth_mb = (rss_kb() - before) / 1024
    # pythonfmu leaks a copy of the slave class per instantiation (~25 KB, docs/fmus.md): 90 cycles
    # are about 2-3 MB; 15 MB would mean something else grows
    assert growth_mb < 15.0, growth_mb
