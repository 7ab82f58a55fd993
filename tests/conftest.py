"""Shared fixtures."""

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import section_v_system, with_built_fmus


@pytest.fixture(scope="session", autouse=True)
def signals_as_in_a_terminal():
    """The signal tests send SIGINT, SIGTERM and SIGHUP to this process and its children. A test run
    started with them ignored (``nohup``, ``&`` in a script: triwheel rightly keeps an ignored signal
    ignored) gets the handling of a run started in a terminal for its duration, then its own back."""
    ignored = [s for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP) if signal.getsignal(s) is signal.SIG_IGN]
    for signum in ignored:
        signal.signal(signum, signal.default_int_handler if signum == signal.SIGINT else signal.SIG_DFL)
    yield
    for signum in ignored:
        signal.signal(signum, signal.SIG_IGN)


@pytest.fixture(scope="session")
def section_v_clean(tmp_path_factory):
    """The full Section V run in process, no noise (about 1.5 s)."""
    out = tmp_path_factory.mktemp("clean")
    return run_system(section_v_system(), out, in_process=True)


@pytest.fixture(scope="session", autouse=True)
def fmu_cache_of_the_session(tmp_path_factory):
    """The FMU cache of this test session, in its temporary folder: no test reads or writes the
    user's cache (~/.cache/triwheel), and every command that builds finds the session's build."""
    from triwheel.study.fmu_cache import CACHE_VARIABLE
    mp = pytest.MonkeyPatch()
    mp.setenv(CACHE_VARIABLE, str(tmp_path_factory.mktemp("fmu-cache")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def fmu_dir(fmu_cache_of_the_session):
    """The three FMUs, built once per test session into the session's cache (about 15 s)."""
    from triwheel.study.fmu_cache import ensure_built
    return ensure_built()


@pytest.fixture(scope="session")
def section_v_fmus(fmu_dir):
    """The Section V system with its FMU sources pointed at the session's FMUs."""
    return with_built_fmus(section_v_system(), fmu_dir)


@pytest.fixture(scope="session")
def fault_fmu(tmp_path_factory):
    """The fault-injection FMU (``fault/``), pythonfmu alone, built in a child process (pythonfmu
    imports the script)."""
    out = tmp_path_factory.mktemp("fault")
    code = ("import sys; from pythonfmu import FmuBuilder; "
            "FmuBuilder.build_FMU(sys.argv[1], dest=sys.argv[2])")
    subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent / "fault" / "triwheel_test_fault.py"),
                    str(out)], check=True, capture_output=True)
    return out / "Fault.fmu"


@pytest.fixture(scope="session")
def fault_fmu_with_front(fault_fmu, tmp_path_factory):
    """The fault-injection FMU with triwheel's C front before pythonfmu's library (skipped where no
    front can be built here)."""
    import shutil

    from triwheel.fmus import front
    reason = front.why_not()
    if reason:
        pytest.skip(f"no C front on this machine: {reason}")
    path = tmp_path_factory.mktemp("fault-front") / "Fault.fmu"
    shutil.copy(fault_fmu, path)
    assert front.attach(path, "Fault") == ""
    return path
