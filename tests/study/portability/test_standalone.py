"""Standalone FMUs (``triwheel build --standalone``) where no Python is installed.

In a view of this machine with every Python hidden (no_python_view.py: as root, a mount namespace),
the project's C host (fmi_host.c, built here) runs each standalone FMU alone and the three coupled
as the exported Section V system, with a bare environment and no host-env; the ordinary FMUs
there fail with the loader's reason. The numbers are compared, bit for bit, with triwheel's own
master running the ordinary FMUs outside the view: the same Python code on the same floats with
the same numpy (the building machine's), so no difference at all is allowed.

Building the standalone FMUs takes ~40 s: these tests are slow (CI runs them, as root).
"""

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from triwheel.study.cli.main import main
from triwheel.study.fmu_cache import ensure_built, read_stamp
from triwheel.study.portability.export import carries_python, export_bundle
from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import section_v_system, with_built_fmus

from ...system_packages import require
from . import generic_host, no_python_view

pytestmark = [pytest.mark.fmu, pytest.mark.slow]
MODELS = ("Plant", "DynamicController", "KinematicCompensator")
#: Simulated seconds of the coupled run in the view (3 000 base steps: every FMU samples 30 times).
T_SYSTEM = 3.0
#: The largest standalone FMU expected (zipped; the compensator carries scipy): MB.
LARGEST_MB = 70


@pytest.fixture(scope="module")
def standalone_dir(tmp_path_factory):
    """`triwheel build --standalone --out DIR`."""
    folder = tmp_path_factory.mktemp("standalone")
    assert main(["build", "--standalone", "--out", str(folder), "-q"]) == 0
    assert ensure_built(folder, standalone=True) == folder          # up to date: found, not built again
    return folder


def test_export_standalone_bundles_the_standalone_fmus(standalone_dir, tmp_path):
    assert main(["export", "--standalone", "--fmu-dir", str(standalone_dir), "--out", str(tmp_path / "b"), "-q"]) == 0
    fmus = sorted((tmp_path / "b" / "fmus").glob("*.fmu"))
    assert len(fmus) == 3 and all(carries_python(f) for f in fmus)
    assert "Standalone FMUs: each carries the Python interpreter" in (tmp_path / "b" / "README.md").read_text()


@pytest.fixture(scope="module")
def view():
    why = no_python_view.why_not()
    if why:
        pytest.skip(why)


@pytest.fixture(scope="module")
def host_exe(tmp_path_factory):
    require("gcc")
    return generic_host.compile_host(tmp_path_factory.mktemp("host") / "fmi_host")


def _names(fmu: Path) -> list:
    with zipfile.ZipFile(fmu) as z:
        return z.namelist()


def test_a_standalone_fmu_carries_an_interpreter_and_only_the_packages_it_imports(standalone_dir):
    assert read_stamp(standalone_dir)["standalone"] is True
    for model in MODELS:
        fmu = standalone_dir / f"{model}.fmu"
        names = _names(fmu)
        assert any(n.startswith("binaries/linux64/python/lib/libpython3.") for n in names)
        assert "binaries/linux64/python/lib/python3.11/os.py" in names or any(
            n.endswith("/os.py") and "/python/lib/python3." in n for n in names)
        packages = {n.split("/")[2] for n in names if n.startswith("resources/python3.")}
        assert {"numpy"} <= packages and ("scipy" in packages) == (model == "KinematicCompensator")
        assert not [n for n in names if "/tests/" in n or "/test/" in n or "/idlelib/" in n or "/tkinter/" in n]
        assert any(n.endswith(".pyc") for n in names)                    # compiled: nothing to write at run time
        assert fmu.stat().st_size < LARGEST_MB * 1e6


def _run_alone(exe, fmu, folder, env_run):
    parts = [generic_host.fmu_arguments(fmu, generic_host.extract(fmu, folder))]
    return env_run([str(exe), "--generic", *[a for p in parts for a in p]])


def _outside(command):
    env = dict(e.split("=", 1) for e in no_python_view.environment())
    return subprocess.run(command, capture_output=True, text=True, timeout=600, env=env)


def test_each_standalone_fmu_runs_where_no_python_is_installed(standalone_dir, fmu_dir, view, host_exe, tmp_path):
    for model in MODELS:
        inside = _run_alone(host_exe, standalone_dir / f"{model}.fmu", tmp_path / "s" / model, no_python_view.run)
        assert inside.returncode == 0, inside.stderr
        ordinary = _run_alone(host_exe, fmu_dir / f"{model}.fmu", tmp_path / "o" / model, _outside)
        assert ordinary.returncode == 0, ordinary.stderr
        assert inside.stdout == ordinary.stdout and len(inside.stdout.split()) == 2     # %.17g: bit for bit


def test_the_ordinary_fmus_in_that_view_fail_with_the_loaders_reason(fmu_dir, view, host_exe, tmp_path):
    # (this is what proves the view hides every Python: the loader finds none)
    bare = _run_alone(host_exe, fmu_dir / "Plant.fmu", tmp_path / "Plant", no_python_view.run)
    assert bare.returncode == 5
    assert "no libpython of Python 3.11-3.13 found" in bare.stderr and "triwheel build --standalone" in bare.stderr


def test_the_three_run_section_v_there_with_the_numbers_of_triwheels_master(standalone_dir, fmu_dir, view, host_exe,
                                                                              tmp_path):
    exported = export_bundle(with_built_fmus(section_v_system(), standalone_dir), tmp_path / "bundle").system
    folders = {c.name: generic_host.extract(Path(c.source), tmp_path / "x" / c.name) for c in exported.components}
    every = 10
    proc = no_python_view.run([str(host_exe), *generic_host.system_arguments(exported, folders, T_SYSTEM, every)])
    assert proc.returncode == 0, proc.stderr
    rows = np.array([[float(x) for x in line.split(",")] for line in proc.stdout.split()])
    # triwheel's master, the same system with the ordinary FMUs, outside the view
    ordinary = {c.name: str(fmu_dir / Path(c.source).name) for c in exported.components}
    system = _with_sources(exported, ordinary)
    master = run_system(system, tmp_path / "master", t_end=T_SYSTEM, coupling="jacobi",
                        record_interval=every * exported.base_step, keep_results=True, figures=False).results
    columns = generic_host.system_columns(exported)
    assert len(rows) == len(master) == round(T_SYSTEM / exported.base_step / every) + 1
    compared = [c for c in columns if c in master.dtype.names]
    assert len(compared) >= 20 and "Plant.x_r" in compared and "DynamicController.tau1" in compared
    for name in compared:
        assert np.array_equal(rows[:, columns.index(name)], master[name]), name


def _with_sources(system, sources: dict):
    from dataclasses import replace
    return replace(system, components=tuple(replace(c, source=sources[c.name]) for c in system.components))


def _pythons() -> list:
    """Every other Python here to be a host (pyenv's versions, Debian's), with its version."""
    found = sorted(Path(sys.base_prefix).parent.glob("3.*/bin/python3")) + [Path("/usr/bin/python3")]
    out = []
    for python in found:
        probe = subprocess.run([str(python), "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                               capture_output=True, text=True)
        if probe.returncode == 0 and python.resolve() != Path(sys.executable).resolve():
            out.append((probe.stdout.strip(), str(python)))
    return out


@pytest.mark.parametrize("model", ["Plant", "KinematicCompensator"])
def test_a_standalone_fmu_runs_in_a_python_host_of_any_version_with_the_same_numbers(standalone_dir, fmu_dir,
                                                                                      host_exe, tmp_path, model):
    """Hosts of Python 3.9 to 3.13 (a ctypes host, as FMPy's FMU2Slave calls an FMU), with or without
    numpy: another version than the carried 3.11 runs the FMU out of process, Debian's 3.11 without
    numpy in process with the packages the FMU carries. The numbers are the ordinary FMU's in the C
    host (%.17g: bit for bit)."""
    hosts = [(v, py) for v, py in _pythons() if v.startswith("3.") and int(v.split(".")[1]) >= 9]
    if len({v for v, _ in hosts}) < 2:
        pytest.skip("fewer than two other Python versions here (pyenv) to be hosts")
    expected = _run_alone(host_exe, fmu_dir / f"{model}.fmu", tmp_path / "o", _outside)
    assert expected.returncode == 0, expected.stderr
    fmu = standalone_dir / f"{model}.fmu"
    args = generic_host.fmu_arguments(fmu, generic_host.extract(fmu, tmp_path / "s"))
    runs = {}
    for version, python in hosts:
        proc = subprocess.run([python, str(CTYPES_HOST), *args], capture_output=True, text=True, timeout=300,
                              env=dict(e.split("=", 1) for e in no_python_view.environment()))
        runs[f"{version} {python}"] = proc.returncode, proc.stdout, proc.stderr[-300:]
    assert {k: v[:2] for k, v in runs.items()} == {k: (0, expected.stdout) for k in runs}, runs


def test_out_of_process_the_fmus_messages_reach_the_host(standalone_dir, tmp_path):
    """A wrong GUID, in a Python 3.12/3.13 host: the refusal, logged in the server process, is in the host's log."""
    others = [py for v, py in _pythons() if v in ("3.12", "3.13")]
    if not others:
        pytest.skip("no Python 3.12 or 3.13 here (pyenv) to be the host")
    fmu = standalone_dir / "Plant.fmu"
    args = generic_host.fmu_arguments(fmu, generic_host.extract(fmu, tmp_path / "Plant"))
    args[1] = "{00000000-0000-0000-0000-000000000000}"
    proc = subprocess.run([others[0], str(CTYPES_HOST), *args], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 5
    assert "fmi2Instantiate was given the GUID {00000000-0000-0000-0000-000000000000}" in proc.stderr


CTYPES_HOST = Path(__file__).with_name("ctypes_host.py")


#: FMU states out of process (a Python 3.12/3.13 host): get, set, free (then NULL), the state itself refused.
_STATES = r'''
import ctypes, sys
sys.path.insert(0, sys.argv[1])
import ctypes_host as h
lib = ctypes.CDLL(sys.argv[2])
cb = h.Callbacks(h.LOGGER(h._log), None, None, None, None)
lib.fmi2Instantiate.restype = ctypes.c_void_p
c = ctypes.c_void_p(lib.fmi2Instantiate(b"s", 1, sys.argv[3].encode(), sys.argv[4].encode(), ctypes.byref(cb), 0, 0))
lib.fmi2SetupExperiment.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_int,
                                    ctypes.c_double]
assert lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
assert lib.fmi2EnterInitializationMode(c) == 0 and lib.fmi2ExitInitializationMode(c) == 0
state = ctypes.c_void_p()
assert lib.fmi2GetFMUstate(c, ctypes.byref(state)) == 0 and state.value
assert lib.fmi2SetFMUstate(c, state) == 0
by_value = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)(("fmi2FreeFMUstate", lib))
print("itself", by_value(c, state.value))
print("free", lib.fmi2FreeFMUstate(c, ctypes.byref(state)), state.value)
lib.fmi2FreeInstance(c)
'''


def test_fmu_states_out_of_process(standalone_dir, tmp_path):
    others = [py for v, py in _pythons() if v in ("3.12", "3.13")]
    if not others:
        pytest.skip("no Python 3.12 or 3.13 here (pyenv) to be the host")
    fmu = standalone_dir / "Plant.fmu"
    args = generic_host.fmu_arguments(fmu, generic_host.extract(fmu, tmp_path / "Plant"))
    proc = subprocess.run([others[0], "-c", _STATES, str(CTYPES_HOST.parent), args[0], args[1], args[2]],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split("\n")[:2] == ["itself 3", "free 0 None"]      # fmi2Error, then fmi2OK and NULL
    assert "was given NULL or the state itself" in proc.stderr
