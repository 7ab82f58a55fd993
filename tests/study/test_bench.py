"""``triwheel bench --quick`` runs and writes well-formed JSON (timing claims live in the benchmark, not here)."""

import json

import pytest

from triwheel.study.bench import DEFAULT_REPEAT, LOOP_RUNS_PER_REPEAT
from triwheel.study.cli.main import main

pytestmark = pytest.mark.fmu


@pytest.mark.slow
def test_bench_quick_writes_json(fmu_dir, tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--fmu-dir", str(fmu_dir), "--out", str(out)]) == 0
    report = json.loads(out.read_text())
    for name in ("in_process", "fmu_sampled", "fmu_jacobi"):
        v = report["wall_time_s"][name]
        assert len(v["runs"]) == DEFAULT_REPEAT * LOOP_RUNS_PER_REPEAT and v["min"] <= v["median"] <= v["max"] > 0
    assert set(report["per_fmu_step"]) == {"Plant", "DynamicController", "KinematicCompensator"}
    assert report["per_fmu_step"]["Plant"]["do_step_calls"] == 200          # 2 s coalesced to 10 ms steps
    assert set(report["targets"]) >= {"fmu_sampled_over_in_process", "master_overhead_fraction"}
    assert len(report["pair_ratios"]["fmu_sampled_over_in_process"]) == DEFAULT_REPEAT * LOOP_RUNS_PER_REPEAT
    assert len(report["engines"]["libcosim"]["runs"]) == DEFAULT_REPEAT
    ratios, walls = report["ratios"], report["wall_time_s"]
    assert ratios["fmu_sampled_over_in_process_fastest"] == walls["fmu_sampled"]["min"] / walls["in_process"]["min"]
    pairs = sorted(report["pair_ratios"]["fmu_sampled_over_in_process"])
    assert ratios["fmu_sampled_over_in_process_pair_median"] == pairs[len(pairs) // 2]     # an odd count
    sweep = report["sweep_throughput"]
    one, two = sweep["1_workers"]["runs_per_s"], sweep["2_workers"]["runs_per_s"]
    assert len(one["runs"]) == len(two["runs"]) == len(sweep["pair_speedups"]) == DEFAULT_REPEAT
    assert sweep["speedup"] == two["median"] / one["median"] and one["min"] <= one["median"] <= one["max"]
    assert sweep["pair_speedups"] == [b / a for a, b in zip(one["runs"], two["runs"], strict=True)]
    ceiling = sweep["two_plain_processes"]
    assert ceiling["seconds_per_run_alone"] > 0 and ceiling["speedup"] == pytest.approx(
        2 * ceiling["seconds_per_run_alone"] / ceiling["seconds_per_run_two_at_once"])
    assert all(isinstance(t["met"], bool) for t in report["targets"].values())
    assert report["machine"]["cores"] >= 1 and report["scenario"]["t_end_s"] == 2.0
    assert "fmu_sampled_over_in_process" in capsys.readouterr().out


def test_bench_refuses_fewer_than_three_runs(capsys):
    assert main(["bench", "--quick", "--repeat", "2"]) == 2
    assert "at least 3 runs" in capsys.readouterr().err


@pytest.mark.slow
def test_a_failed_run_exits_1_and_keeps_what_was_measured(fmu_dir, tmp_path, monkeypatch, capsys):
    from triwheel.core.fmi.slave import FmuSlave
    real = FmuSlave.do_step

    def failing(self, t, h):                  # an FMU that fails 1 s into every run
        if t >= 1.0:
            raise RuntimeError("injected fault")
        real(self, t, h)
    monkeypatch.setattr(FmuSlave, "do_step", failing)
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--fmu-dir", str(fmu_dir), "--out", str(out)]) == 1    # not 2: no usage error
    err = capsys.readouterr().err
    assert "sampled FMU run failed" in err and "injected fault" in err and str(out) in err
    report = json.loads(out.read_text())
    assert "injected fault" in report["error"] and "targets" not in report
    # the in-process run before the failed FMU run is kept
    assert list(report["completed_runs_wall_time_s"]) == ["in_process"]
    assert len(report["completed_runs_wall_time_s"]["in_process"]) == 1


def test_a_run_refused_before_it_starts_is_a_failed_measurement_exit_1(fmu_dir, tmp_path, monkeypatch, capsys):
    from triwheel.core.errors import BadSystemError
    from triwheel.study.section_v import run as run_module

    def refused(*args, **kwargs):              # e.g. an FMU that cannot be loaded on this machine
        raise BadSystemError("component Plant: Plant.fmu cannot be loaded: injected")
    monkeypatch.setattr(run_module, "run_system", refused)
    assert main(["bench", "--quick", "--fmu-dir", str(fmu_dir)]) == 1
    assert "sampled in-process run failed: component Plant: Plant.fmu cannot be loaded" in capsys.readouterr().err
