"""The FMUs in a generic C host (fmi_host --generic: no finalizePythonInterpreter): a clean exit, any folder name.

tests/stress/hosts.py runs the same with 50 runs per FMU on every Python >= 3.11 here.
"""

import os
import sys

import pytest

from . import generic_host

pytestmark = pytest.mark.fmu
#: Runs per FMU: without the C front's exit handler about 2 runs in 3 crashed at exit, so 3 clean
#: runs of each of the 3 FMUs would happen by chance with probability (1/3)^9 < 1e-4.
RUNS = 3
MODELS = ("Plant", "DynamicController", "KinematicCompensator")


def _missing(what: str):
    """Skip where a system package is missing, unless CI requires them (then fail)."""
    if os.environ.get(generic_host.REQUIRE_VARIABLE, "") not in ("", "0"):
        pytest.fail(f"{what} ({generic_host.REQUIRE_VARIABLE} is set)")
    pytest.skip(what)


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    """(fmi_host compiled, the host environment of this Python)."""
    if not generic_host.compiler():
        _missing("no C compiler (gcc): the C host cannot be built")
    try:
        env = generic_host.host_env(sys.executable)
    except RuntimeError as exc:
        _missing(f"no shared libpython for a C host: {exc}")
    return generic_host.compile_host(tmp_path_factory.mktemp("host") / "fmi_host"), env


@pytest.fixture(scope="module")
def parts(fmu_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp("extracted")
    return {m: generic_host.fmu_arguments(fmu_dir / f"{m}.fmu", generic_host.extract(fmu_dir / f"{m}.fmu", folder / m))
            for m in MODELS}


@pytest.fixture(scope="module")
def alone(host, parts):
    """{model: RUNS finished host processes running that FMU alone}."""
    exe, env = host
    return {m: [generic_host.run_host(exe, [parts[m]], env) for _ in range(RUNS)] for m in MODELS}


def test_every_fmu_exits_cleanly_in_a_host_that_never_finalizes_python(alone):
    outcomes = {m: [generic_host.outcome(p) for p in runs] for m, runs in alone.items()}
    assert outcomes == {m: ["ok"] * RUNS for m in MODELS}, alone["Plant"][0].stderr
    for runs in alone.values():
        assert all(len(p.stdout.split()) == 2 for p in runs)          # each printed its 2 outputs


def test_three_fmus_in_one_process_freed_in_reverse_and_unloaded(host, parts, alone):
    exe, env = host
    flags = ("--generic", "--reverse-free", "--dlclose")
    runs = [generic_host.run_host(exe, [parts[m] for m in MODELS], env, flags) for _ in range(2)]
    assert [generic_host.outcome(p) for p in runs] == ["ok"] * 2, runs[0].stderr
    # the same values as each alone (%.17g: bit for bit)
    assert runs[0].stdout.split() == [v for m in MODELS for v in alone[m][0].stdout.split()]


@pytest.mark.parametrize("name", ["Pl%ä nt #1", "x%20y"])
def test_a_folder_named_with_percent_space_hash_and_umlaut(host, fmu_dir, tmp_path, alone, name):
    exe, env = host
    folder = generic_host.extract(fmu_dir / "Plant.fmu", tmp_path / name / "Plant")
    odd = generic_host.run_host(exe, [generic_host.fmu_arguments(fmu_dir / "Plant.fmu", folder)], env)
    assert generic_host.outcome(odd) == "ok", odd.stderr               # pythonfmu alone: SIGSEGV
    assert odd.stdout == alone["Plant"][0].stdout                      # the same run, bit for bit (%.17g)


def test_a_host_that_finalizes_python_itself_still_exits_cleanly(host, parts):
    exe, env = host
    runs = [generic_host.run_host(exe, [parts["KinematicCompensator"]], env, flags=()) for _ in range(2)]
    assert [generic_host.outcome(p) for p in runs] == ["ok"] * 2, runs[0].stderr


def test_the_host_measures_a_call_with_and_without_a_thread_state(host, parts):
    """fmi_host --bench (tests/stress/call_cost.py times with it): a row per round, two positive costs.
    (Timings themselves are not asserted: this machine is shared.)"""
    exe, _ = host
    proc = generic_host.run_host(exe, [parts["DynamicController"]], {}, flags=("--generic", "--bench", "3", "50"))
    assert generic_host.outcome(proc) == "ok", proc.stderr
    rows = [tuple(map(float, line.split())) for line in proc.stdout.splitlines()[:3]]
    assert len(rows) == 3 and all(len(r) == 2 and r[0] > 0 and r[1] > 0 for r in rows)


def test_call_cost_script_writes_its_report(fmu_dir, tmp_path):
    import importlib.util
    path = os.path.join(os.path.dirname(__file__), "..", "..", "stress", "call_cost.py")
    spec = importlib.util.spec_from_file_location("call_cost", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--fmu-dir", str(fmu_dir), "--rounds", "2", "--calls", "20", "--out",
                        str(tmp_path / "cost.json")]) == 0
    import json
    report = json.loads((tmp_path / "cost.json").read_text())
    row = report["with the loader and the front (no host-env)"]
    assert row["rounds"] == 2 and row["held_thread_state_ns"] > 0 and row["without_thread_state_ns"] > 0
