"""Section V closed in process without noise: convergence, a stored reference, the results directory.

The noisy runs are tested as statistics over seeds in test_section_v_statistics.py.
"""

import json
from pathlib import Path

import numpy as np

from triwheel.study.section_v.metrics import tracking_errors
from triwheel.study.section_v.scenario import ROLES

#: The clean run every 100 ms, written by tests/data/make_section_v_reference.py.
REFERENCE = Path(__file__).parents[2] / "data" / "section_v_clean_reference.csv"
#: The reference's columns and the deviation allowed in each (in the column's unit: m, rad, rad/s,
#: m/s, Nm, and the estimates' kg m^2). Same code and inputs give the same bits; the bands admit
#: floating-point reassociation only (a formula rewritten in another order, another numpy or libm:
#: differences near 1e-12 that the closed loop carries along) and sit far below the effect of a
#: physical change (a plant mass off by 0.1 % moves x_r by about 1e-4 m).
REFERENCE_COLUMNS = {
    "Plant.x_r": 1e-6, "Plant.y_r": 1e-6, "Plant.theta": 1e-6, "Plant.phi": 1e-6,
    "Plant.u1": 1e-5, "Plant.u2": 1e-5,
    "KinematicCompensator.x_rd": 1e-6, "KinematicCompensator.y_rd": 1e-6,
    "KinematicCompensator.delta_v": 1e-5, "KinematicCompensator.delta_omega": 1e-5,
    "DynamicController.tau1": 1e-4, "DynamicController.tau2": 1e-4,
    **{f"DynamicController.theta_hat{i}": 1e-6 for i in range(1, 5)},
}


def read_columns(csv_path, names=None):
    """Columns of a results.csv (all, or those named), as float arrays by header name."""
    table = np.genfromtxt(csv_path, delimiter=",", names=True, deletechars="", usecols=names)
    return {name: table[name] for name in table.dtype.names}


def _data(result):
    return read_columns(result.out_dir / "results.csv")


def test_clean_run_converges(section_v_clean):
    s = section_v_clean.summary
    assert section_v_clean.exit_code == 0 and s["status"] == "ok"
    assert s["position_error_final_m"] < 0.005         # target: final position error < 5 mm
    assert s["position_error_rms_second_half_m"] < 0.02            # and RMS over the second half < 2 cm
    err = tracking_errors(_data(section_v_clean), ROLES)
    last = err["time"] >= 40.0
    # all four system variables of Fig. 7 go to zero: the last 5 s stay within 5 cm and 1 deg
    assert np.abs(err["x"][last]).max() < 0.05 and np.abs(err["y"][last]).max() < 0.05
    assert np.degrees(np.abs(err["theta"][last])).max() < 1.0
    assert np.degrees(np.abs(err["phi"][last])).max() < 1.0
    assert err["position"][0] == 10.0                 # it started 10 m away (Sec. V)


def test_clean_run_equals_the_stored_reference(section_v_clean):
    ref = read_columns(REFERENCE)
    assert sorted(ref) == sorted(("time", *REFERENCE_COLUMNS))
    run = _data(section_v_clean)
    rows = np.searchsorted(run["time"], ref["time"] - 1e-9)
    assert len(ref["time"]) == 451 and np.abs(run["time"][rows] - ref["time"]).max() < 1e-9   # 0, 0.1, ..., 45 s
    for name, band in REFERENCE_COLUMNS.items():
        deviation = np.abs(run[name][rows] - ref[name])
        worst = int(deviation.argmax())
        assert deviation[worst] <= band, (f"{name} at t = {ref['time'][worst]} s: {run[name][rows][worst]!r}, "
                                          f"reference {ref[name][worst]!r} (band {band})")


def test_results_directory_is_complete(section_v_clean):
    out = section_v_clean.out_dir
    for name in ("results.csv", "summary.json", "parameters.json", "SystemStructure.ssd",
                 "fig6_trajectory.png", "fig7_errors.png"):
        assert (out / name).stat().st_size > 0, name
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "Plant.x_r" in header and "KinematicCompensator.x_rd" in header
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == {"KinematicCompensator": 450, "DynamicController": 4500, "Plant": 45000}
