"""The numbers docs/sweeps.md quotes are what the shipped sweeps give (their tables are the same
bit for bit anywhere): run both and compare."""

import re
import statistics
from pathlib import Path

import numpy as np
import pytest

from triwheel.study.sweeps.engine import run_sweep
from triwheel.study.sweeps.spec import read_spec

from .quoted import cm

DOC = " ".join((Path(__file__).resolve().parents[2] / "docs" / "sweeps.md").read_text().split())
pytestmark = [pytest.mark.slow, pytest.mark.fmu]


def _rms(rows) -> list[float]:
    return [r["position_error_rms_second_half_m"] for r in rows if r["status"] == "ok"]


def test_the_montecarlo_numbers(fmu_dir, tmp_path):
    rows = run_sweep(read_spec("montecarlo"), tmp_path / "mc", workers=2, fmu_dir=fmu_dir, plots=False)["rows"]
    median, p95, worst = re.search(r"Second-half position RMS: median ([\d.]+) cm, mean [\d.]+ cm, 95th percentile "
                                   r"([\d.]+) cm, max ([\d.]+) cm", DOC).groups()
    rms = sorted(_rms(rows))
    assert len(rms) == 40 and all(r["status"] == "ok" for r in rows)
    assert float(median) == cm(statistics.median(rms)) and float(worst) == cm(rms[-1])
    assert float(p95) == cm(float(np.percentile(rms, 95)))          # as the sweep's summary computes it


def test_the_rate_grid_numbers(fmu_dir, tmp_path):
    rows = run_sweep(read_spec("rate_grid"), tmp_path / "rg", workers=2, fmu_dir=fmu_dir, plots=False)["rows"]
    for comp in (10, 5, 2, 1):
        line = re.search(rf"\| {comp} Hz \| (.*?) \| (.*?) \| (.*?) \| (.*?) \|", DOC).groups()
        for cell, ctrl in zip(line, (25, 50, 100, 200), strict=True):
            cell_rows = [r for r in rows if r["compensator_rate_hz"] == comp and r["controller_rate_hz"] == ctrl]
            failed = sum(1 for r in cell_rows if r["status"] != "ok")
            if cell.startswith("failed"):
                assert cell == f"failed {failed}/{len(cell_rows)}" and failed == len(cell_rows)
            else:
                assert failed == 0 and float(cell.split()[0]) == cm(statistics.median(_rms(cell_rows)))
