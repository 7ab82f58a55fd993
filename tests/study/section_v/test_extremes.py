"""Extreme values and write failures end with a clear message and a summary that says what happened."""

import json
import os
import subprocess
import sys

import numpy as np

from triwheel.core import recorder as recorder_module
from triwheel.study.cli.main import main
from triwheel.study.outputs import write_json
from triwheel.study.section_v import analysis_recorder
from triwheel.study.section_v.analysis_recorder import AnalysisRecorder
from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import section_v_system
from triwheel.study.sweeps.spec import MAX_RUNS

RUN = ["run", "--in-process", "--t-end", "0.5", "--no-progress"]


def test_a_huge_start_position_notes_the_figures_and_keeps_the_status(tmp_path, capsys):
    assert main(RUN + ["--out", str(tmp_path), "--set", "Plant.x_r0=1e308"]) == 0
    assert "Traceback" not in capsys.readouterr().err
    summary = _strict_json((tmp_path / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["analysis_error"].startswith("figures: OverflowError")
    assert summary["position_error_rms_second_half_m"] is None       # the RMS of 1e308 overflows: null, not Infinity


def _strict_json(text):
    """json.loads that refuses NaN and Infinity, as RFC 8259 parsers (jq, JavaScript) do."""
    def refuse(constant):
        raise AssertionError(f"not strict JSON: {constant}")
    return json.loads(text, parse_constant=refuse)


def test_json_files_write_non_finite_numbers_as_null(tmp_path):
    data = {"inf": float("inf"), "nan": np.float64("nan"), "array": np.array([1.5, -np.inf]), "n": np.int64(3),
            "nested": [{"x": (float("-inf"), 2.0)}], "text": "NaN"}
    write_json(tmp_path / "s.json", data)
    assert _strict_json((tmp_path / "s.json").read_text()) == {
        "inf": None, "nan": None, "array": [1.5, None], "n": 3, "nested": [{"x": [None, 2.0]}], "text": "NaN"}
    assert [p.name for p in tmp_path.iterdir()] == ["s.json"]     # no temporary file left


def test_huge_waypoints_are_a_clear_input_error(tmp_path, capsys):
    assert main(RUN + ["--out", str(tmp_path), "--set", "KinematicCompensator.waypoints=0,0; 1e308,1e308; 5,5"]) == 2
    err = capsys.readouterr().err
    assert "component KinematicCompensator: Planner: waypoint 2 = (1e+308, 1e+308) must be finite and within" in err
    assert "Traceback" not in err
    assert not (tmp_path / "results.csv").exists()


def test_a_rule_file_path_that_is_not_utf8_is_a_clear_input_error(tmp_path, capsys):
    name = (tmp_path / "r\udcff.toml").as_posix()            # how Python holds a non-UTF-8 argv byte
    assert main(RUN + ["--out", str(tmp_path / "o"), "--set", f"KinematicCompensator.rule_file={name}"]) == 2
    err = capsys.readouterr().err
    assert "is not valid UTF-8" in err and "Traceback" not in err


def test_seeds_outside_the_fmi_integer_range_are_refused_in_both_modes(tmp_path, capsys):
    for mode in ([], ["--in-process"]):
        code = main(["run", "--t-end", "0.1", "--no-progress", "--noise", "--out", str(tmp_path), "--seed",
                     str(2 ** 32)] + mode)
        assert code == 2
    assert capsys.readouterr().err.count("must be in [0, 2147483647]") == 2


def test_seed_without_noise_says_it_has_no_effect(tmp_path, capsys):
    assert main(RUN + ["--out", str(tmp_path), "--seed", "3"]) == 0
    assert "--seed 3 has no effect: sensor noise is off" in capsys.readouterr().err


def test_a_killed_csv_writer_is_exit_1_with_the_summary_saying_so(tmp_path, monkeypatch, capsys):
    def dying_writer(path, columns):     # a writer process that dies at once (as if killed)
        return subprocess.Popen([sys.executable, "-c", "import sys; sys.stderr.write('killed'); sys.exit(9)"],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    monkeypatch.setattr(recorder_module, "_start_writer", dying_writer)
    assert main(["run", "--in-process", "--t-end", "3", "--no-progress", "--out", str(tmp_path)]) == 1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "the CSV writer failed (killed)" in summary["error"]


def test_a_full_disk_under_the_inline_writer_is_exit_1(tmp_path, monkeypatch):
    monkeypatch.setattr(recorder_module, "WRITER_PROCESS", False)
    real_format = recorder_module.csv_writer.format_rows

    def full(values, columns):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(recorder_module.csv_writer, "format_rows", full)
    result = run_system(section_v_system(), tmp_path, t_end=3.0, in_process=True, figures=False)
    monkeypatch.setattr(recorder_module.csv_writer, "format_rows", real_format)
    assert result.exit_code == 1
    assert "cannot write: No space left on device" in json.loads((tmp_path / "summary.json").read_text())["error"]


def test_the_analysis_rows_stay_bounded_and_keep_the_last_row():
    rec = AnalysisRecorder(["Plant"], [["x_r", "unused"]], every=1, roles={"x": "Plant.x_r"}, max_rows=100)
    for k in range(10_001):
        rec.observe(k, k * 0.01, [[float(k), 0.0]])
    data = rec.data()
    assert rec.rows < 100 and list(data) == ["time", "Plant.x_r"]        # the unused column is not kept
    assert data["Plant.x_r"][-1] == 10_000.0                              # the stop time's row is there
    step = rec.stride
    assert list(data["Plant.x_r"][:-1]) == [float(k) for k in range(0, 10_001, step)][:rec.rows]


def test_a_45_s_run_keeps_every_row_for_its_summary(section_v_clean):
    # 4 501 rows at 10 ms: well under the cap, so its summary is that of every recorded row
    assert 4501 < analysis_recorder.MAX_ROWS and section_v_clean.summary["analysis_interval_s"] == 0.01


def test_a_sweep_larger_than_the_cap_is_refused(tmp_path, capsys):
    spec = tmp_path / "huge.toml"
    spec.write_text('[sweep]\nname = "huge"\nt_end = 1.0\n[axes]\n'
                    '"KinematicCompensator.seed" = { range = { start = 0, stop = 2000000000 } }\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"more than the limit of {MAX_RUNS} runs" in err and "Traceback" not in err
    product = tmp_path / "product.toml"               # each axis fits, their product does not
    product.write_text('[sweep]\nname = "product"\nt_end = 1.0\n[axes]\n'
                       '"KinematicCompensator.seed" = { range = { start = 1, stop = 1000 } }\n'
                       '"DynamicController.K_s1" = { range = { start = 1.0, stop = 1000.0, step = 1.0 } }\n')
    assert main(["sweep", str(product), "--out", str(tmp_path / "p")]) == 2
    assert "1000000 runs: more than the limit" in capsys.readouterr().err


def test_a_system_and_results_folder_named_with_non_utf8_bytes(fmu_dir, tmp_path):
    import shutil

    from triwheel.study.section_v.scenario import section_v_path
    system = tmp_path / os.fsdecode(b"system-\xff")              # how Python holds a non-UTF-8 file name
    shutil.copytree(section_v_path(), system)
    out = tmp_path / os.fsdecode(b"out-\xfe")
    env = {**os.environ, "LC_ALL": "C.UTF-8", "PYTHONUTF8": "0"}   # a UTF-8 locale: strict stdout by default
    for attempt in range(2):               # the second time into the same folder: --overwrite, no traceback
        proc = subprocess.run([sys.executable, "-m", "triwheel", "run", os.fsencode(system), "--fmu-dir",
                               str(fmu_dir), "--t-end", "0.1", "--out", os.fsencode(out)]
                              + (["--overwrite"] if attempt else []), capture_output=True, env=env, timeout=120)
        assert proc.returncode == 0 and b"Traceback" not in proc.stderr, proc.stderr
        assert os.fsencode(out) + b"\n" in proc.stdout          # the path printed as its own bytes
        (out / "results.csv").unlink()
    summary = _strict_json((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["t_reached_s"] == 0.1
