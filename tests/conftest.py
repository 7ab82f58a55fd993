"""Shared fixtures."""

import pytest

from triwheel.orchestration import run_system, section_v_system

@pytest.fixture(scope="session")
def section_v_clean(tmp_path_factory):
    """The full Section V run in process, no noise (about 1.5 s)."""
    out = tmp_path_factory.mktemp("clean")
    return run_system(section_v_system(), out, in_process=True, progress=False)


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """The three FMUs, built once per test session (about 3 s)."""
    from triwheel.fmus.build import build_all
    out = tmp_path_factory.mktemp("fmus")
    build_all(out, log=None)
    return out
