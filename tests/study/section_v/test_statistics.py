"""Section V with sensor noise: statistics over seeds the membership functions were not chosen on.

The membership functions (components/data/table1.toml) were chosen on noise seeds 1-100
and evaluated on seeds 10101-10200 (docs/reconstruction.md). This file runs the first 20
evaluation seeds (about 1.5 s each).
"""

import numpy as np
import pytest

from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import section_v_system

from .test_in_process import read_columns

#: Evaluation-set seeds: never used to choose the membership functions.
SEEDS = range(10101, 10121)
#: Targets on the whole evaluation set (100 seeds): median and 95th percentile of the second-half RMS.
MEDIAN_TARGET_M, P95_TARGET_M = 0.085, 0.13
#: A run that never joins the path has an RMS of metres; one on the path a few cm (10 cm GPS noise).
OFF_THE_PATH_M = 0.5
#: Section V starts with the desired position straight behind the robot (line of sight 180 deg)
#: and the path leaving the start towards +y: the way round is anticlockwise. A robot that sets
#: off clockwise reaches theta = -80 deg within the first seconds; one turning the right way never
#: goes below 0 by more than the steering's first wobble.
START_WINDOW_S, WRONG_WAY_THETA_DEG = 5.0, -10.0


def _noisy(seed):
    return section_v_system().with_parameters({"KinematicCompensator": {"noise": True, "seed": seed}})


@pytest.fixture(scope="module")
def noisy_runs(tmp_path_factory):
    """One run per seed, recorded every 100 ms (the compensator's samples; the summary reads only those)."""
    return [run_system(_noisy(seed), tmp_path_factory.mktemp(f"noisy{seed}"), in_process=True,
                       figures=False, record_interval=0.1) for seed in SEEDS]


def test_noisy_runs_track_within_the_targets(noisy_runs):
    assert all(r.summary["status"] == "ok" for r in noisy_runs)
    rms = np.array([r.summary["position_error_rms_second_half_m"] for r in noisy_runs])
    # The targets are set for the 100 evaluation seeds (measured: median 8.2 cm, p95 10.8 cm). These
    # 20 give median 8.1 cm, p95 10.4 cm: a subset's statistics differ from the set's by a few mm.
    # The runs are deterministic (same seed, same bits), so the margin is against legitimate
    # changes of the results, not against chance; a change that moves the median past the
    # target should re-run the study (docs/reconstruction.md).
    assert np.median(rms) <= MEDIAN_TARGET_M
    assert np.percentile(rms, 95) <= P95_TARGET_M
    # the noise acts: 10 cm / 5 deg noise cannot leave the clean run's 1.9 cm
    assert np.median(rms) > 0.04
    assert rms.max() < OFF_THE_PATH_M, f"seed {SEEDS[int(rms.argmax())]} left the path"


def test_no_seed_sets_off_the_wrong_way(noisy_runs):
    for seed, run in zip(SEEDS, noisy_runs, strict=True):
        data = read_columns(run.out_dir / "results.csv", ("time", "Plant.theta"))
        start = data["time"] <= START_WINDOW_S
        assert np.degrees(data["Plant.theta"][start]).min() > WRONG_WAY_THETA_DEG, f"seed {seed} turned clockwise"


def test_same_inputs_same_bits(tmp_path, noisy_runs):
    first = noisy_runs[0]
    again = run_system(_noisy(SEEDS[0]), tmp_path, in_process=True, figures=False,
                       record_interval=0.1)
    assert (again.out_dir / "results.csv").read_bytes() == (first.out_dir / "results.csv").read_bytes()
