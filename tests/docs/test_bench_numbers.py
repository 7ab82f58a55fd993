"""docs/performance.md quotes docs/measured/bench.json, which `triwheel bench --out` wrote."""

import json
import re
from pathlib import Path

from .quoted import shown

ROOT = Path(__file__).resolve().parents[2]
BENCH = json.loads((ROOT / "docs" / "measured" / "bench.json").read_text())
DOC = " ".join((ROOT / "docs" / "performance.md").read_text().split())


def _row(label: str) -> list[float]:
    match = re.search(rf"\| {re.escape(label)} \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|", DOC)
    assert match, label
    return [float(g) for g in match.groups()]


def test_the_wall_time_table_is_the_bench_file():
    rows = {"in-process loop, sampled": BENCH["wall_time_s"]["in_process"],
            "FMU co-simulation, sampled": BENCH["wall_time_s"]["fmu_sampled"],
            "FMU co-simulation, jacobi (K_s2 = 5)": BENCH["wall_time_s"]["fmu_jacobi"],
            "in-process loop, jacobi (K_s2 = 5)": BENCH["wall_time_s"]["in_process_jacobi"],
            "libcosim, each FMU at its own rate (K_s2 = 5)": BENCH["engines"]["libcosim"],
            "Ecos, each FMU at its own rate (K_s2 = 5)": BENCH["engines"]["ecos"],
            "execution + recorder (FMU, sampled)": BENCH["master_overhead_s"],
            "of which the algorithm": BENCH["master_algorithm_s"]}
    for label, stats in rows.items():
        assert _row(label) == [shown(stats[k]) for k in ("median", "min", "max")], label


def test_the_ratios_are_the_bench_file():
    r = BENCH["ratios"]
    quoted = re.search(r"FMU / in-process: ([\d.]+) \(medians\), ([\d.]+) \(fastest runs\), ([\d.]+) \(median of "
                       r"the interleaved pairs\)", DOC).groups()
    assert [float(q) for q in quoted] == [round(r[k], 2) for k in ("fmu_sampled_over_in_process",
                                                                     "fmu_sampled_over_in_process_fastest",
                                                                     "fmu_sampled_over_in_process_pair_median")]
    assert f"{100 * r['master_overhead_fraction']:.1f} %" in DOC
    assert f"x {BENCH['sweep_throughput']['speedup']:.2f}" in DOC
