"""The FMUs co-simulated by the master: equal to the in-process loop; jacobi coupling; system files."""

import json
import zipfile

import pytest

from triwheel.study.cli.main import main
from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import section_v_system, with_built_fmus

pytestmark = pytest.mark.fmu


def test_fmu_cosimulation_equals_the_in_process_loop_bit_for_bit(section_v_fmus, tmp_path, section_v_clean):
    result = run_system(section_v_fmus, tmp_path)
    assert result.exit_code == 0
    assert (tmp_path / "results.csv").read_bytes() == (section_v_clean.out_dir / "results.csv").read_bytes()
    assert result.summary["steps"] == {"KinematicCompensator": 450, "DynamicController": 4500, "Plant": 45000}


@pytest.mark.slow
def test_jacobi_tracks_with_a_softer_steering_gain(fmu_dir, tmp_path):
    # docs/coupling.md: jacobi adds one controller step (10 ms) of delay; the steering loop's time
    # constant I_m / K_s2 is 9 ms at the paper's K_s2 = 10, and the delayed loop diverges. At K_s2 = 5
    # (18 ms) it tracks; the 100 ms compensator delay costs accuracy (13 cm RMS vs 2 cm sampled).
    system = section_v_system().with_parameters({"DynamicController": {"K_s2": 5.0}})
    result = run_system(with_built_fmus(system, fmu_dir), tmp_path / "fmu", coupling="jacobi")
    assert result.exit_code == 0
    assert result.summary["position_error_rms_second_half_m"] < 0.2        # on the path, within 20 cm
    assert result.summary["settle_time_s"] is not None
    # the FMUs in this coupling equal the in-process loop in it, bit for bit, as in the sampled one
    oracle = run_system(system, tmp_path / "in_process", in_process=True, coupling="jacobi",
                        figures=False)
    assert (tmp_path / "fmu" / "results.csv").read_bytes() == (tmp_path / "in_process" / "results.csv").read_bytes()
    assert oracle.summary["steps"] == result.summary["steps"]


def test_jacobi_with_the_paper_gains_fails_cleanly(section_v_fmus, tmp_path):
    result = run_system(section_v_fmus, tmp_path, coupling="jacobi")
    assert result.exit_code == 1 and result.summary["status"] == "failed"
    assert result.summary["error"].startswith("Plant: fmi2DoStep failed at t = ")
    assert (tmp_path / "results.csv").read_text().count("\n") > 10     # rows before the failure are kept


def test_run_default_builds_and_runs_through_fmus(fmu_dir, tmp_path, capsys):
    code = main(["run", "--t-end", "1", "--out", str(tmp_path / "r"), "--fmu-dir", str(fmu_dir), "--no-progress"])
    assert code == 0
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["in_process"] is False and summary["steps"]["Plant"] == 1000
    assert set(summary["fmu_time_s"]) == {"Plant", "DynamicController", "KinematicCompensator"}
    assert (tmp_path / "r" / "SystemStructure.ssd").is_file()


def _ssp_copy(tmp_path, fmu_dir, edit=None, name="system.ssp"):
    src = (section_v_system().origin)
    ssd = (tmp_path / "SystemStructure.ssd")
    text = open(f"{src}/SystemStructure.ssd").read()
    ssd.write_text(edit(text) if edit else text)
    path = tmp_path / name
    with zipfile.ZipFile(path, "w") as zf:
        zf.write(ssd, "SystemStructure.ssd")
        for fmu in fmu_dir.glob("*.fmu"):
            zf.write(fmu, f"resources/{fmu.name}")
    return path


def test_run_an_ssp_archive(fmu_dir, tmp_path):
    path = _ssp_copy(tmp_path, fmu_dir, lambda t: t.replace('stopTime="45.0"', 'stopTime="0.5"'))
    code = main(["run", str(path), "--out", str(tmp_path / "r"), "--fmu-dir", str(fmu_dir), "--no-progress"])
    assert code == 0
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["t_end_s"] == 0.5


@pytest.mark.parametrize("edit,message", [
    (lambda t: t.replace('endConnector="x_r"', 'endConnector="x_q"'), "declares no connector 'x_q'"),
    (lambda t: t.replace('<ssd:Connector name="x_r" kind="input">\n            <ssc:Real />',
                         '<ssd:Connector name="x_r" kind="input">\n            <ssc:Integer />', 1),
     "type mismatch"),
    (lambda t: t.replace('endElement="KinematicCompensator" endConnector="y_r"',
                         'endElement="KinematicCompensator" endConnector="x_r"'), "fed twice"),
    (lambda t: t.replace('<osp:StepSizeHint value="0.01" />', '<osp:StepSizeHint value="0.0105" />'),
     "not a positive integer multiple of the base step"),
    (lambda t: t.replace('<osp:StepSizeHint value="0.1" />', '<osp:StepSizeHint value="-0.1" />'), "must be > 0"),
    (lambda t: t.replace("<ssd:System ", "<ssd:Sys "), "malformed XML"),
    (lambda t: t.replace('baseStepSize="0.001"', 'baseStep="0.001"'), "baseStepSize"),
])
def test_bad_system_files_exit_2_and_name_the_problem(fmu_dir, tmp_path, capsys, edit, message):
    path = _ssp_copy(tmp_path, fmu_dir, edit)
    code = main(["run", str(path), "--out", str(tmp_path / "r"), "--fmu-dir", str(fmu_dir), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and message in err and str(path) in err and "Traceback" not in err


def test_missing_fmu_and_not_a_zip(fmu_dir, tmp_path, capsys):
    folder = tmp_path / "sys"
    folder.mkdir()
    text = open(f"{section_v_system().origin}/SystemStructure.ssd").read()
    (folder / "SystemStructure.ssd").write_text(text.replace("resources/Plant.fmu", "resources/Nope.fmu"))
    assert main(["run", str(folder), "--out", str(tmp_path / "r"), "--fmu-dir", str(fmu_dir), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "component Plant: FMU" in err and "Nope.fmu' not found" in err
    (tmp_path / "bad.ssp").write_text("not a zip")
    assert main(["run", str(tmp_path / "bad.ssp"), "--no-progress"]) == 2
    assert "not an SSP archive" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "nothing.ssp"), "--no-progress"]) == 2
    assert "system file not found" in capsys.readouterr().err


def test_info_and_validate(fmu_dir, capsys):
    assert main(["info", str(fmu_dir / "Plant.fmu")]) == 0
    out = capsys.readouterr().out
    assert "tau1" in out and "x_r" in out and "m_p" in out
    assert main(["info"]) == 0
    assert "Plant.x_r -> KinematicCompensator.x_r" in capsys.readouterr().out
    assert main(["validate", str(fmu_dir / "Plant.fmu")]) == 0
    assert main(["validate", "--fmu-dir", str(fmu_dir)]) == 0
    assert "valid (3 components, 16 connections)" in capsys.readouterr().out
