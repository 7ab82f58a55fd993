"""The exported bundle in libcosim (libcosimpy) and Ecos (ecospy), against triwheel.

Each engine runs in its own process (the bundle's run_engine.py): a crash of an engine
or of an FMU inside it cannot take the test session down, and the engine's FMU
instances do not share pythonfmu's module cache with the ones of this process.
"""

import numpy as np
import pytest

from triwheel.core.ssp import read_system
from triwheel.study.section_v.models import in_process_slave
from triwheel.study.section_v.run import run_system

from ...system_packages import require
from .conftest import T_COMPARE, load_csv, run_engine
from .ecos_schedule import run_ecos_schedule

pytestmark = pytest.mark.fmu

#: Bit-for-bit agreement is expected (same FMU code, same order of operations); 1e-9 is the
#: bound kept in case an engine reorders a sum, and still catches any one-step shift in the schedule
#: (those are >= 1e-4).
MATCH = 1e-9
STEPS = {"KinematicCompensator": 100, "DynamicController": 1000, "Plant": 10000}   # in T_COMPARE = 10 s


@pytest.fixture(scope="module")
def triwheel_runs(soft_bundle, tmp_path_factory):
    """triwheel's master on the system read back from the exported .ssp, both couplings, 10 s."""
    system, _ = read_system(soft_bundle.ssp)
    out = {}
    for coupling in ("jacobi", "sampled"):
        result = run_system(system, tmp_path_factory.mktemp(coupling), t_end=T_COMPARE, coupling=coupling)
        assert result.exit_code == 0
        out[coupling] = load_csv(result.out_dir / "results.csv")
    return out


def _rows(ref, other):
    """Row indices of ``ref`` and ``other`` at the same times (ref starts at t = 0, the engines at 10 ms)."""
    index = {round(t, 9): i for i, t in enumerate(ref["time"])}
    pairs = [(index[round(t, 9)], j) for j, t in enumerate(other["time"]) if round(t, 9) in index]
    return np.array([i for i, _ in pairs]), np.array([j for _, j in pairs])


def _max_diff(a, b, columns, ia, ib):
    return max(float(np.max(np.abs(a[c][ia] - b[c][ib]))) for c in columns)


def _position_gap(a, b, ia, ib):
    return float(np.max(np.hypot(a["Plant.x_r"][ia] - b["Plant.x_r"][ib], a["Plant.y_r"][ia] - b["Plant.y_r"][ib])))


@pytest.mark.slow
def test_libcosim_runs_per_fmu_rates_and_equals_jacobi(soft_bundle, triwheel_runs, tmp_path):
    proc, summary = run_engine(soft_bundle, "libcosim", tmp_path / "lc", "--t-end", str(T_COMPARE))
    assert proc.returncode == 0, proc.stderr
    assert summary["status"] == "ok" and summary["t_reached_s"] == pytest.approx(T_COMPARE, abs=1e-12)
    # libcosim's own time-series observer: one sample per completed step of each FMU
    assert summary["steps"] == STEPS
    lc, tw = load_csv(tmp_path / "lc" / "results.csv"), triwheel_runs["jacobi"]
    ia, ib = _rows(tw, lc)
    assert len(ib) == round(T_COMPARE / 0.01)
    # Plant and controller: every row. Their rows are at their communication points (10 ms).
    dynamic = [c for c in lc if c.startswith(("Plant.", "DynamicController."))]
    assert len(dynamic) == 7 + 10                       # the plant's outputs, the controller's (tau demands too)
    assert _max_diff(tw, lc, dynamic, ia, ib) <= MATCH
    # All columns at the common communication points (100 ms): libcosim's observer shows the
    # compensator's outputs when its step completes, triwheel's recorder from the tick the step starts.
    common = np.isclose(np.mod(lc["time"][ib] + 1e-9, 0.1), 0.0, atol=1e-6)
    assert common.sum() == round(T_COMPARE / 0.1)
    columns = [c for c in lc if c != "time"]
    assert _max_diff(tw, lc, columns, ia[common], ib[common]) <= MATCH


@pytest.mark.slow
def test_libcosim_reads_the_osp_system_structure_too(soft_bundle, triwheel_runs, tmp_path):
    proc, summary = run_engine(soft_bundle, "libcosim", tmp_path / "osp", "--system", "OspSystemStructure.xml",
                               "--t-end", "2")
    assert proc.returncode == 0, proc.stderr
    assert summary["steps"] == {name: n // 5 for name, n in STEPS.items()}    # 2 s of the 10 s
    lc, tw = load_csv(tmp_path / "osp" / "results.csv"), triwheel_runs["jacobi"]
    ia, ib = _rows(tw, lc)
    dynamic = [c for c in lc if c.startswith(("Plant.", "DynamicController."))]
    # same tolerance and reason as the SSP run: K_s2 = 5 came from InitialValues here
    assert _max_diff(tw, lc, dynamic, ia, ib) <= MATCH


def _changes(values):
    return int(np.count_nonzero(np.diff(values)))


@pytest.mark.slow
def test_ecos_runs_per_fmu_rates_and_follows_its_documented_schedule(soft_bundle, triwheel_runs, tmp_path):
    require("libtbb12")
    proc, summary = run_engine(soft_bundle, "ecos", tmp_path / "ecos", "--t-end", str(T_COMPARE),
                               "--record-interval", "0.001")
    assert proc.returncode == 0, proc.stderr
    assert summary["status"] == "ok" and summary["parameter_set"] == "parameters"
    ec = load_csv(tmp_path / "ecos" / "results.csv")
    assert len(ec["time"]) == round(T_COMPARE / 0.001)
    # Rates, seen in outputs that change only when their FMU steps: the compensator's sample time
    # t_c, the controller's parameter estimate (state only, no feedthrough), the plant's position.
    assert _changes(ec["KinematicCompensator.t_c"]) == STEPS["KinematicCompensator"] - 1
    assert _changes(ec["DynamicController.theta_hat1"]) == STEPS["DynamicController"] - 1
    assert _changes(ec["Plant.x_r"]) == STEPS["Plant"] - 1
    # The documented semantics (docs/portability.md), run on the in-process components: bit for bit.
    system, _ = read_system(soft_bundle.ssp)
    names = {c.name: in_process_slave(c).output_names for c in system.components}
    rows = []
    run_ecos_schedule(system, round(T_COMPARE / system.base_step), 1,
                      lambda k, t, out: rows.append([v for c in system.components for v in out[c.name]]))
    ref = np.array(rows)
    columns = [f"{n}.{v}" for n, outs in names.items() for v in outs]
    worst = max(float(np.max(np.abs(ref[:, j] - ec[c]))) for j, c in enumerate(columns))
    assert worst <= MATCH
    # ... which is neither of triwheel's couplings: over 10 s the robot's path is 32 cm from the
    # jacobi run and 12 cm from the sampled one (docs/portability.md); more than 5 cm apart is far
    # beyond rounding, and below 1 m both are still the same manoeuvre.
    every = ec["time"][9::10]
    assert len(every) == round(T_COMPARE / 0.01)
    sub = {c: v[9::10] for c, v in ec.items()}
    for coupling, low, high in (("jacobi", 0.05, 1.0), ("sampled", 0.05, 1.0)):
        ia, ib = _rows(triwheel_runs[coupling], sub)
        assert low < _position_gap(triwheel_runs[coupling], sub, ia, ib) < high, coupling
