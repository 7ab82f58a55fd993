"""The numbers the README quotes are those the commands write: the clean run's (bit for bit the
same in process as through the FMUs) and the held-out statistics of docs/report.json."""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _quoted(pattern: str) -> list[float]:
    text = " ".join((ROOT / "README.md").read_text().split())
    match = re.search(pattern, text)
    assert match, pattern
    return [float(g) for g in match.groups()]


def _shown(value: float, digits: int = 3) -> float:
    """``value`` as the README shows it: three significant digits."""
    return float(f"{value:.{digits}g}")


def test_the_clean_run_numbers(section_v_clean):
    final, rms, settled = _quoted(r"the position error ends at ([\d.]+) cm, its RMS over the second half is "
                                  r"([\d.]+) cm and it stays below 20 cm from ([\d.]+) s on")
    s = section_v_clean.summary
    assert final == _shown(100 * s["position_error_final_m"])
    assert rms == _shown(100 * s["position_error_rms_second_half_m"])
    assert settled == s["settle_time_s"]


def test_the_noise_statistics_are_the_reports():
    heldout = json.loads((ROOT / "docs" / "report.json").read_text())["heldout"]
    n, first, last, median, p95, worst = _quoted(
        r"over (\d+) noise seeds that no choice was tuned on \((\d+)-(\d+)\), the second-half RMS has a median of "
        r"([\d.]+) cm, a 95th percentile of ([\d.]+) cm and a worst case of ([\d.]+) cm")
    assert (n, first, last) == (heldout["n"], heldout["first_seed"], heldout["last_seed"])
    assert (median, p95, worst) == pytest.approx((_shown(heldout["median_cm"]), _shown(heldout["p95_cm"]),
                                                  _shown(heldout["worst_cm"])), abs=0)
