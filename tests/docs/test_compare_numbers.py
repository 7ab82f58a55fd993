"""docs/portability.md quotes docs/measured/compare.json, the compare.json of `triwheel compare`."""

import json
import re
from pathlib import Path

from .quoted import shown

ROOT = Path(__file__).resolve().parents[2]
ROWS = {r["engine"]: r for r in json.loads((ROOT / "docs" / "measured" / "compare.json").read_text())["rows"]}
DOC = (ROOT / "docs" / "portability.md").read_text()
LABELS = {"triwheel `sampled`": "sampled", "libcosim": "libcosim", "Ecos": "ecos",
          "FMPy `simulate_ssp`, 1 ms": "fmpy-ssp"}


def test_the_engine_table_is_the_compare_file():
    for label, engine in LABELS.items():
        match = re.search(rf"^\| {re.escape(label)} \| ([\d.]+) cm \| ([\d.]+) cm \| ([\d.]+) s \| ([\d.]+) s \|", DOC,
                          flags=re.M)
        assert match, label
        final, rms, settled, wall = (float(g) for g in match.groups())
        row = ROWS[engine]
        assert row["status"] == "ok"
        assert final == shown(row["position_error_final_m"], 100) and rms == shown(
            row["position_error_rms_second_half_m"], 100), label
        assert settled == row["settle_time_s"] and wall == shown(row["wall_time_s"]), label
    jacobi = re.search(r"^\| triwheel `jacobi` \| diverges at ([\d.]+) s", DOC, flags=re.M)
    assert jacobi and ROWS["jacobi"]["status"] == "failed" and float(jacobi.group(1)) == ROWS["jacobi"]["t_reached_s"]
