"""Section V closed in process: the acceptance figures of the components issue."""

import json

import numpy as np

from triwheel.orchestration import run_system, section_v_system
from triwheel.orchestration.study.metrics import tracking_errors
from triwheel.orchestration.study.scenario import ROLES


def _data(result):
    table = np.genfromtxt(result.out_dir / "results.csv", delimiter=",", names=True, deletechars="")
    return {name: table[name] for name in table.dtype.names}


def test_clean_run_converges(section_v_clean):
    s = section_v_clean.summary
    assert section_v_clean.exit_code == 0 and s["status"] == "ok"
    assert s["position_error_final_m"] < 0.05          # issue 2 acceptance: final position error < 5 cm
    assert s["position_error_rms_m"] < 0.04            # and RMS over the second half < 4 cm
    err = tracking_errors(_data(section_v_clean), ROLES)
    last = err["time"] >= 40.0
    # all four system variables of Fig. 7 go to zero: the last 5 s stay within 5 cm and 1 deg
    assert np.abs(err["x"][last]).max() < 0.05 and np.abs(err["y"][last]).max() < 0.05
    assert np.degrees(np.abs(err["theta"][last])).max() < 1.0
    assert np.degrees(np.abs(err["phi"][last])).max() < 1.0
    assert err["position"][0] == 10.0                 # it started 10 m away (Sec. V)


def test_noisy_run_stays_on_the_path(section_v_noisy):
    s = section_v_noisy.summary
    assert s["status"] == "ok"
    assert s["position_error_rms_m"] < 0.17            # issue 2 acceptance with 10 cm / 5 deg noise


def test_results_directory_is_complete(section_v_clean):
    out = section_v_clean.out_dir
    for name in ("results.csv", "summary.json", "parameters.json", "SystemStructure.ssd",
                 "fig6_trajectory.png", "fig7_errors.png"):
        assert (out / name).stat().st_size > 0, name
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "Plant.x_r" in header and "KinematicCompensator.x_rd" in header
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == {"KinematicCompensator": 450, "DynamicController": 4500, "Plant": 45000}


def test_same_inputs_same_bits(tmp_path, section_v_noisy):
    again = run_system(section_v_system().with_parameters({"KinematicCompensator": {"noise": True, "seed": 1}}),
                       tmp_path, in_process=True, progress=False)
    assert (again.out_dir / "results.csv").read_bytes() == (section_v_noisy.out_dir / "results.csv").read_bytes()
