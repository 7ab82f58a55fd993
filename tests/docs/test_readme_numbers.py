"""The numbers the README quotes are those the commands write: the clean run's (bit for bit the
same in process as through the FMUs) and the held-out statistics of docs/report.json."""

import json
import re
from pathlib import Path

import pytest

from .quoted import shown

ROOT = Path(__file__).resolve().parents[2]


def _quoted(pattern: str) -> list[float]:
    text = " ".join((ROOT / "README.md").read_text().split())
    match = re.search(pattern, text)
    assert match, pattern
    return [float(g) for g in match.groups()]


def test_the_clean_run_numbers(section_v_clean):
    final, rms, settled = _quoted(r"the position error ends at ([\d.]+) cm, its RMS over the second half is "
                                  r"([\d.]+) cm and it stays below 20 cm from ([\d.]+) s on")
    s = section_v_clean.summary
    assert final == shown(100 * s["position_error_final_m"])
    assert rms == shown(100 * s["position_error_rms_second_half_m"])
    assert settled == s["settle_time_s"]


def test_the_noise_statistics_are_the_reports():
    heldout = json.loads((ROOT / "docs" / "report.json").read_text())["heldout"]
    n, first, last, median, p95, worst = _quoted(
        r"over (\d+) noise seeds that no choice was tuned on \((\d+)-(\d+)\), the second-half RMS has a median of "
        r"([\d.]+) cm, a 95th percentile of ([\d.]+) cm and a worst case of ([\d.]+) cm")
    assert (n, first, last) == (heldout["n"], heldout["first_seed"], heldout["last_seed"])
    assert (median, p95, worst) == pytest.approx((shown(heldout["median_cm"]), shown(heldout["p95_cm"]),
                                                  shown(heldout["worst_cm"])), abs=0)
