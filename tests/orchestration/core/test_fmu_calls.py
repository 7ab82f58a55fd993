"""The per-step FMI calls: the C extension (_fmi2call) and the ctypes fallback agree."""

import shutil
import sysconfig
from pathlib import Path

import pytest

from triwheel.orchestration.core import fmu_calls
from triwheel.orchestration import run_system, section_v_system
from triwheel.orchestration.core.fmu_slave import FmuSlave

pytestmark = pytest.mark.fmu


@pytest.fixture
def native():
    if fmu_calls._fmi2call is None:
        headers = (Path(sysconfig.get_paths()["include"]) / "Python.h").is_file()
        if headers and (shutil.which("gcc") or shutil.which("cc")):
            pytest.fail("a C compiler and Python.h are here but triwheel.orchestration.core._fmi2call was not built")
        pytest.skip("no C compiler or no Python headers: the master calls FMUs through ctypes")
    return fmu_calls._fmi2call


@pytest.mark.slow
def test_section_v_through_ctypes_equals_the_native_calls_bit_for_bit(fmu_dir, tmp_path, section_v_clean,
                                                                      monkeypatch, native):
    monkeypatch.setenv(fmu_calls.CTYPES_VARIABLE, "1")
    result = run_system(section_v_system(), tmp_path, fmu_dir=fmu_dir, progress=False)
    assert result.exit_code == 0
    # section_v_clean is the in-process run, which the native FMU run equals (test_cosimulation)
    assert (tmp_path / "results.csv").read_bytes() == (section_v_clean.out_dir / "results.csv").read_bytes()


@pytest.mark.parametrize("ctypes_calls", ["0", "1"])
def test_both_ways_name_the_failing_call(fmu_dir, monkeypatch, ctypes_calls):
    from triwheel.orchestration.core.errors import SimulationError
    monkeypatch.setenv(fmu_calls.CTYPES_VARIABLE, ctypes_calls)
    slave = FmuSlave("Plant", fmu_dir / "Plant.fmu", {})
    slave.bind(["tau1", "tau2"], ["x_r", "y_r"])
    native = ctypes_calls == "0" and fmu_calls._fmi2call is not None
    assert isinstance(slave._calls, fmu_calls.NativeCalls if native else fmu_calls.CtypesCalls)
    slave.initialize(0.0)
    slave.set_inputs([10.0, 0.0])
    slave.do_step(0.0, 1e-3)
    assert slave.get_outputs()[0] > 0.0                    # it drove forwards
    slave.set_some_inputs((1,), [float("nan")])
    with pytest.raises(SimulationError, match=r"Plant: fmi2DoStep failed at t = 0.001 s: .*tau2 = nan"):
        slave.do_step(1e-3, 1e-3)           # fmi2Error (fmi2Discard without the C front), with its message
    slave.terminate()


def test_the_extension_checks_its_arguments(fmu_dir, native, monkeypatch):
    monkeypatch.delenv(fmu_calls.CTYPES_VARIABLE, raising=False)       # the extension, even where ctypes is forced
    slave = FmuSlave("Plant", fmu_dir / "Plant.fmu", {})
    slave.bind(["tau1", "tau2"], ["x_r"])
    slave.initialize(0.0)
    calls = slave._calls._calls
    with pytest.raises(ValueError, match="3 values for 2 value references"):
        calls.set_real(slave._calls._all, [1.0, 2.0, 3.0])
    with pytest.raises(TypeError):
        calls.set_real(slave._calls._all, [1.0, "two"])
    with pytest.raises(IndexError, match="unknown value-reference handle"):
        calls.get_real(99, None)
    with pytest.raises(RuntimeError, match="not initialised"):
        native.Calls.__new__(native.Calls).do_step(0.0, 1e-3)
    slave.terminate()


@pytest.mark.parametrize("ctypes_calls", ["0", "1"])
def test_a_call_after_terminate_raises_naming_the_call(fmu_dir, monkeypatch, ctypes_calls):
    from triwheel.orchestration.core.errors import SimulationError
    monkeypatch.setenv(fmu_calls.CTYPES_VARIABLE, ctypes_calls)
    slave = FmuSlave("Plant", fmu_dir / "Plant.fmu", {})
    slave.bind(["tau1", "tau2"], ["x_r"])
    slave.initialize(0.0)
    slave.do_step(0.0, 1e-3)
    native = slave._calls._calls if isinstance(slave._calls, fmu_calls.NativeCalls) else None
    slave.terminate()                       # the instance is freed and its library unloaded
    for call, make in (("fmi2DoStep", lambda: slave.do_step(1e-3, 1e-3)),
                       ("fmi2SetReal", lambda: slave.set_inputs([1.0, 2.0])),
                       ("fmi2GetReal", slave.get_outputs)):
        with pytest.raises(SimulationError, match=rf"{call} failed .*after the FMU instance was freed"):
            make()                          # before: a call through a dangling pointer (SIGSEGV)
    if native is not None:                  # the extension itself refuses, whoever holds it
        with pytest.raises(RuntimeError, match="fmi2DoStep called after the FMU instance was freed"):
            native.do_step(0.0, 1e-3)
