"""triwheel's C front in the FMUs (fmus/front): present, on the fast path, and equal to pythonfmu alone."""

import math
import os
import sys
import zipfile

import pytest
from fmpy.fmi1 import FMICallException

from triwheel.fmus import front
from triwheel.fmus.build import FMUS, build_fmu
from triwheel.fmus.glue import HANDOVER_MODULE
from triwheel.orchestration.core.fmu_calls import NativeCalls, _input_part

from .fmi_driver import Driven

pytestmark = pytest.mark.fmu
PLANT = next(s for s in FMUS if s.model == "Plant")
FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED = 2, 3          # fmi2StatusKind


@pytest.fixture(scope="module")
def needs_front():
    reason = front.why_not()
    if reason:
        pytest.skip(f"no C front on this machine: {reason}")


@pytest.fixture(scope="module")
def plant_without_front(tmp_path_factory):
    """The Plant FMU built with pythonfmu's library alone (TRIWHEEL_NO_FMI_FRONT=1)."""
    os.environ[front.DISABLE_VARIABLE] = "1"
    try:
        path, reason = build_fmu(PLANT, tmp_path_factory.mktemp("no_front"))
    finally:
        del os.environ[front.DISABLE_VARIABLE]
    assert reason == f"{front.DISABLE_VARIABLE} is set"
    return path


def _binaries(fmu):
    with zipfile.ZipFile(fmu) as z:
        return sorted(n for n in z.namelist() if n.startswith("binaries/linux64/"))


def _taken_by_front() -> bool:
    """True if the last slave the glue handed over was taken (the front sets ``last`` to None)."""
    return sys.modules[HANDOVER_MODULE].last is None


def test_built_fmus_carry_the_front_beside_pythonfmus_library(fmu_dir, needs_front):
    for spec in FMUS:
        assert _binaries(fmu_dir / f"{spec.model}.fmu") == [f"binaries/linux64/{spec.model}.so",
                                                            f"binaries/linux64/{spec.model}{front.REAL_SUFFIX}"]
    assert '"without_fmi_front": {}' in (fmu_dir / "build-stamp.json").read_text()


def test_the_front_takes_the_slave_and_pythonfmu_alone_does_not(fmu_dir, plant_without_front, needs_front):
    assert _binaries(plant_without_front) == ["binaries/linux64/Plant.so"]
    with_front = Driven(fmu_dir / "Plant.fmu", "with")
    assert _taken_by_front()
    alone = Driven(plant_without_front, "alone")
    assert not _taken_by_front() and sys.modules[HANDOVER_MODULE].last() is not None
    with_front.close()
    alone.close()


def test_the_front_gives_the_same_values_as_pythonfmu_alone(fmu_dir, plant_without_front, needs_front):
    outputs = ["x_r", "y_r", "theta", "phi", "u1", "u2"]
    runs = []
    for path in (fmu_dir / "Plant.fmu", plant_without_front):
        fmu = Driven(path, "plant")
        rows = []
        for k in range(300):
            fmu.set_many(["tau1", "tau2"], [40.0 * math.sin(k / 50), 3.0 * math.cos(k / 30)])
            fmu.fmu.doStep(k * 1e-3, 1e-3)
            rows.append(fmu.get(outputs))
        runs.append(rows)
        fmu.close()
    assert runs[0] == runs[1]          # the same Python code on the same floats: bit for bit


def test_the_front_reports_step_status_as_pythonfmu_does(fmu_dir, needs_front):
    fmu = Driven(fmu_dir / "Plant.fmu", "status")
    for k in range(3):
        fmu.fmu.doStep(k * 1e-3, 1e-3)
    assert fmu.fmu.getRealStatus(FMI2_LAST_SUCCESSFUL_TIME) == 3e-3
    assert fmu.fmu.getBooleanStatus(FMI2_TERMINATED) == 0
    fmu.set_many(["tau1"], [math.nan])
    with pytest.raises(FMICallException) as info:
        fmu.fmu.doStep(3e-3, 1e-3)
    assert info.value.status == 2                                  # fmi2Discard
    assert fmu.fmu.getRealStatus(FMI2_LAST_SUCCESSFUL_TIME) == 3e-3
    assert fmu.fmu.getBooleanStatus(FMI2_TERMINATED) == 1
    fmu.close()


def test_a_python_error_on_the_fast_path_is_fatal_with_its_message(fmu_dir, needs_front):
    from triwheel.orchestration.core.errors import SimulationError
    from triwheel.orchestration.core.fmu_slave import FmuSlave
    slave = FmuSlave("Plant", fmu_dir / "Plant.fmu", {})
    slave.bind(["tau1", "tau2"], ["x_r"])
    slave.initialize(0.0)
    slave.do_step(0.0, 1e-3)
    # the inputs at position 0 point to a value reference the FMU does not have
    calls = slave._calls
    calls._some[(0,)] = calls._calls.refs([987654]) if isinstance(calls, NativeCalls) else _input_part([987654])
    fatal = r"(?s)fmi2SetReal .*Fatal py exception encountered: \[setReal\].*KeyError\(987654\)"
    with pytest.raises(SimulationError, match=fatal):
        slave.set_some_inputs((0,), [1.0])
    assert slave._fatal                                            # fmi2Fatal, as pythonfmu reports a raise
    with pytest.raises(SimulationError, match="fmi2DoStep"):      # and the instance stays dead
        slave.do_step(1e-3, 1e-3)
    slave.terminate()


def test_after_fmi2reset_the_front_serves_the_new_slave(fmu_dir, needs_front):
    def drive(fmu):
        fmu.set_many(["tau1", "tau2"], [30.0, 1.0])
        for k in range(50):
            fmu.fmu.doStep(k * 1e-3, 1e-3)
        return fmu.get(["x_r", "u1"])

    fresh = Driven(fmu_dir / "Plant.fmu", "fresh")
    expected = drive(fresh)
    fresh.close()
    fmu = Driven(fmu_dir / "Plant.fmu", "reset")
    drive(fmu)
    fmu.fmu.reset()                                    # pythonfmu makes a new Python slave
    assert _taken_by_front()                           # ... and the front took it
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    fmu.fmu.exitInitializationMode()
    assert drive(fmu) == expected                      # from the start again: the same values
    fmu.close()
