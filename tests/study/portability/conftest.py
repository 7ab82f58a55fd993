"""Fixtures of the portability tests: an exported bundle, and running its engines in subprocesses."""

import json
import subprocess
import sys

import pytest

from triwheel.core.recorder import read_results
from triwheel.study.portability.export import export_bundle
from triwheel.study.section_v.scenario import section_v_system, with_built_fmus

#: The steering gain with which the jacobi loop (libcosim's algorithm) tracks (docs/coupling.md).
SOFT_STEERING = {"DynamicController": {"K_s2": 5.0}}
#: Simulated seconds of the engine comparisons (long enough for 100 compensator samples).
T_COMPARE = 10.0


def load_csv(path) -> dict:
    """results.csv as {column: array}."""
    table = read_results(path)
    return {name: table[name] for name in table.dtype.names}


def run_engine(bundle, engine, out, *args, timeout=600):
    """The bundle's run_engine.py in its own process (a crash in an engine or an FMU stays there)."""
    proc = subprocess.run([sys.executable, str(bundle.runner), engine, "--out", str(out), *args],
                          capture_output=True, text=True, timeout=timeout, cwd=bundle.out_dir)
    summary_path = out / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
    return proc, summary


@pytest.fixture(scope="session")
def soft_bundle(fmu_dir, tmp_path_factory):
    """Section V with K_s2 = 5 as an inline parameter binding, exported as a portable bundle in
    which each FMU communicates at its own rate."""
    return export_bundle(with_built_fmus(section_v_system(), fmu_dir).with_parameters(SOFT_STEERING),
                         tmp_path_factory.mktemp("bundle"), exact_rates=True)
