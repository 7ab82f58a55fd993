"""``triwheel bench --quick`` runs and writes well-formed JSON (timing claims live in the benchmark, not here)."""

import json

import pytest

from triwheel.orchestration.cli import main

pytestmark = pytest.mark.fmu


def test_bench_quick_writes_json(fmu_dir, tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--fmu-dir", str(fmu_dir), "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    for name in ("in_process", "fmu_sampled", "fmu_jacobi"):
        v = report["wall_time_s"][name]
        assert len(v["runs"]) == 3 and v["min"] <= v["median"] <= v["max"] and v["min"] > 0
    assert set(report["per_fmu_step"]) == {"Plant", "DynamicController", "KinematicCompensator"}
    assert report["per_fmu_step"]["Plant"]["do_step_calls"] == 200          # 2 s coalesced to 10 ms steps
    assert set(report["targets"]) >= {"fmu_sampled_over_in_process", "master_overhead_fraction"}
    assert all(isinstance(t["met"], bool) for t in report["targets"].values())
    assert report["machine"]["cores"] >= 1 and report["scenario"]["t_end_s"] == 2.0
    assert "fmu_sampled_over_in_process" in capsys.readouterr().out


def test_bench_refuses_fewer_than_three_runs(capsys):
    assert main(["bench", "--quick", "--repeat", "2"]) == 2
    assert "at least 3 runs" in capsys.readouterr().err
