"""The baselines' tuning script (tests/research/baseline_search.py): its rule and, slow, its smoke run."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

RESEARCH = Path(__file__).parents[2] / "research"
GAINS = Path(__file__).parents[3] / "components" / "data" / "baseline_gains.toml"


@pytest.fixture(scope="module")
def search():
    sys.path.insert(0, str(RESEARCH))
    try:
        import baseline_search
        yield baseline_search
    finally:
        sys.path.remove(str(RESEARCH))


def _entry(gains, median, final=0.002, rms=0.01, wrong=()):
    return {"gains": gains, "statistics": {"median_m": median, "p95_m": 1.5 * median, "worst_m": 2 * median,
                                           "wrong_way": list(wrong)},
            "clean": {"final_m": final, "rms_m": rms, "wrong_way": False}}


def test_the_rule_takes_the_widest_margin_among_the_points_meeting_every_target(search):
    entries = [_entry("a", 0.06), _entry("b", 0.04), _entry("c", 0.03, wrong=[7]), _entry("d", 0.02, final=0.01)]
    assert search.choose(entries)["gains"] == "b"         # c sets off the wrong way, d misses the clean final
    assert search.choose([_entry("x", 0.2), _entry("y", 0.1)])["gains"] == "y"   # none meets: the widest margin
    # the shipped gains are grid points, and the tuning seeds are tuning seeds
    grid = {tuple(sorted(g.items())) for law in ("proportional", "kanayama") for g in search.grid_points(law)}
    from triwheel.components.compensator import baseline_gains
    assert all(tuple(sorted(g.items())) in grid for g in baseline_gains().values())
    assert max(search.TUNING_SEEDS) <= 100


@pytest.mark.slow
def test_quick_search_runs_and_leaves_the_shipped_gains_alone(tmp_path):
    before = GAINS.read_bytes()
    subprocess.run([sys.executable, str(RESEARCH / "baseline_search.py"), "--quick", "--out", str(tmp_path)],
                   check=True, capture_output=True, text=True, timeout=600)
    record = json.loads((tmp_path / "quick-baseline-tuning.json").read_text())
    assert set(record["chosen"]) == {"proportional", "kanayama"} and record["seeds"] == [1, 2]
    assert GAINS.read_bytes() == before
