"""triwheel's C front in the FMUs (fmus/front): present, equal to pythonfmu alone, messages as data,
the FMI state machine, the host's arguments checked."""

import math
import os
import re
import shutil
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from triwheel.fmus import front, front_contract
from triwheel.fmus.build import FMUS, build_digest, build_fmu
from triwheel.fmus.front_contract import HANDOVER_MODULE
from triwheel.study.fmu_cache import up_to_date

from .fmi_driver import Driven, _collecting_callbacks

pytestmark = pytest.mark.fmu
PLANT = next(s for s in FMUS if s.model == "Plant")
FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED = 2, 3          # fmi2StatusKind
FMI2_DISCARD, FMI2_ERROR, FMI2_FATAL = 2, 3, 4             # fmi2Status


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
                                                            f"binaries/linux64/{spec.model}{front.FRONT_SUFFIX}",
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


def test_a_refused_step_is_fmi2error_with_front_and_discard_without(fmu_dir, plant_without_front, needs_front):
    statuses = {}
    for label, path in (("front", fmu_dir / "Plant.fmu"), ("alone", plant_without_front)):
        fmu = Driven(path, "status")
        for k in range(3):
            fmu.fmu.doStep(k * 1e-3, 1e-3)
        assert fmu.fmu.getRealStatus(FMI2_LAST_SUCCESSFUL_TIME) == 3e-3
        assert fmu.fmu.getBooleanStatus(FMI2_TERMINATED) == 0
        fmu.set_many(["tau1"], [math.nan])
        fmu.errors()
        with pytest.raises(FMICallException) as info:
            fmu.fmu.doStep(3e-3, 1e-3)
        statuses[label] = info.value.status
        assert fmu.errors() == "Plant: input tau1 = nan is not finite"    # the reason, logged once either way
        assert fmu.fmu.getRealStatus(FMI2_LAST_SUCCESSFUL_TIME) == 3e-3
        if label == "alone":                   # pythonfmu: fmi2Discard, and the FMU "wants to terminate"
            assert fmu.fmu.getBooleanStatus(FMI2_TERMINATED) == 1
        fmu.close()
    assert statuses == {"front": FMI2_ERROR, "alone": FMI2_DISCARD}


def test_an_unknown_value_reference_or_a_set_output_is_fmi2error_naming_it(fmu_dir, needs_front):
    fmu = Driven(fmu_dir / "Plant.fmu", "unknown")
    fmu.errors()
    with pytest.raises(FMICallException) as info:
        fmu.fmu.setReal([987654], [1.0])
    assert info.value.status == FMI2_ERROR                  # pythonfmu alone: fmi2Fatal with KeyError(987654)
    assert "fmi2SetReal: value reference 987654 is no variable, not a Real variable of this FMU" in fmu.errors()
    fmu.fmu.reset()
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    fmu.fmu.exitInitializationMode()
    with pytest.raises(FMICallException) as info:
        fmu.set_many(["x_r"], [3.0])
    assert info.value.status == FMI2_ERROR
    assert "fmi2SetReal: x_r is an output: only inputs and parameters can be set" in fmu.errors()
    fmu.fmu.reset()
    with pytest.raises(FMICallException):
        fmu.fmu.getInteger([fmu.vars["m_p"].valueReference])
    assert f"fmi2GetInteger: value reference {fmu.vars['m_p'].valueReference} is m_p, a Real, not an Integer " \
           "variable of this FMU" in fmu.errors()
    fmu.close()


def test_a_percent_in_a_message_is_data_not_a_format(fmu_dir, needs_front):
    """FMI 2.0's logger is printf-like: a value with '%s%n' in it, passed as the format, makes the
    host read and write memory it does not own (SIGSEGV in FMPy's logger proxy)."""
    fmu = Driven(fmu_dir / "KinematicCompensator.fmu", "percent")
    fmu.fmu.setDebugLogging(True, [])
    value = "%s%s%s%s%s%n%d%x%p"
    with pytest.raises(FMICallException):
        fmu.set("rule_file", value)          # a fixed parameter during the run: refused, the value quoted
    assert value in fmu.errors()             # the text itself reached the logger
    fmu.fmu.reset()
    fmu.set("waypoints", value)
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        fmu.fmu.exitInitializationMode()     # the component refuses the waypoints, quoting them
    assert value in fmu.errors()
    fmu.close()


def test_pythonfmus_own_messages_reach_the_host_as_data(fault_fmu_with_front, tmp_path):
    """The fault FMU logs its ``message`` through pythonfmu's own logger (its log queue), which the
    front gives pythonfmu in place of the host's."""
    value = "%s%s%n%s"
    fmu = Driven(fault_fmu_with_front, "fault", parameters={"message": value, "fail_time": 0.0})
    fmu.errors()
    with pytest.raises(FMICallException):
        fmu.fmu.doStep(0.0, 0.01)
    assert f"{value} at t = 0.0" in "\n".join(m for _, m in fmu.messages)
    fmu.close()


def test_a_wrong_guid_is_refused_at_instantiate(fmu_dir, needs_front, tmp_path):
    folder = extract(str(fmu_dir / "Plant.fmu"), str(tmp_path / "plant"))
    other = read_model_description(str(fmu_dir / "DynamicController.fmu")).guid
    fmu = FMU2Slave(guid=other, unzipDirectory=folder, modelIdentifier="Plant", instanceName="guid")
    messages = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(callbacks=_collecting_callbacks(messages), loggingOn=True)
    errors = [m for m in messages if m[0] != "ok"]         # (with logging on the loader first says which Python)
    assert errors and f"fmi2Instantiate was given the GUID {other}" in errors[0][1]
    fmu.freeLibrary()


def test_fmu_states_the_instance_did_not_hand_out_are_fmi2error(fmu_dir, needs_front):
    import ctypes
    fmu = Driven(fmu_dir / "Plant.fmu", "states")
    lib = fmu.fmu.dll
    by_value = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)     # (component, a state)
    set_state, free_state = by_value(("fmi2SetFMUstate", lib)), by_value(("fmi2FreeFMUstate", lib))
    state = ctypes.c_void_p()
    assert lib.fmi2GetFMUstate(fmu.fmu.component, ctypes.byref(state)) == 0 and state.value
    assert set_state(fmu.fmu.component, 0xdeadbeef) == FMI2_ERROR           # pythonfmu alone: SIGSEGV
    assert "is not an FMU state of this instance" in fmu.errors()
    fmu.fmu.reset()
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    fmu.fmu.exitInitializationMode()
    # the state itself where its address belongs (fmusim 0.0.39 does this): refused, not a crash
    assert free_state(fmu.fmu.component, state.value) == FMI2_ERROR
    assert "was given the state itself" in fmu.errors()
    assert lib.fmi2FreeFMUstate(fmu.fmu.component, ctypes.byref(state)) == 0
    assert state.value is None                                                    # FMI 2.0: set to NULL
    assert lib.fmi2FreeFMUstate(fmu.fmu.component, ctypes.byref(state)) == 0      # freeing NULL: nothing
    fmu.close()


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


def test_calls_in_the_wrong_fmi_state_are_fmi2error_with_a_message(fmu_dir, needs_front):
    fmu = Driven(fmu_dir / "Plant.fmu", "states", init=False)
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    fmu.errors()
    with pytest.raises(FMICallException) as info:
        fmu.fmu.doStep(0.0, 1e-3)                    # before fmi2ExitInitializationMode
    assert info.value.status == FMI2_ERROR
    assert "fmi2DoStep is not allowed in the state initialization mode" in fmu.errors()
    with pytest.raises(FMICallException):            # fmi2Error leads to the error state (FMI 2.0) ...
        fmu.fmu.exitInitializationMode()
    assert "fmi2ExitInitializationMode is not allowed in the state error" in fmu.errors()
    fmu.fmu.reset()                                  # ... which fmi2Reset leaves
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    fmu.fmu.exitInitializationMode()
    fmu.fmu.doStep(0.0, 1e-3)
    fmu.fmu.terminate()
    with pytest.raises(FMICallException) as info:
        fmu.set_many(["tau1"], [1.0])                # after fmi2Terminate
    assert info.value.status == FMI2_ERROR
    assert "fmi2SetReal is not allowed in the state terminated" in fmu.errors()
    assert fmu.get(["x_r"])[0] > -1.0                # reading stays allowed
    fmu.fmu.fmi2FreeInstance(fmu.fmu.component)       # and freeing: no crash
    fmu.fmu.dll.finalizePythonInterpreter()
    fmu.fmu.freeLibrary()


def test_a_fixed_parameter_set_during_the_run_is_refused(fmu_dir, plant_without_front, needs_front):
    fmu = Driven(fmu_dir / "Plant.fmu", "fixed")
    fmu.errors()
    with pytest.raises(FMICallException) as info:
        fmu.set("m_p", 12.0)
    assert info.value.status == FMI2_ERROR
    assert "parameter m_p is fixed: it can only be set before initialization ends" in fmu.errors()
    fmu.close()
    alone = Driven(plant_without_front, "fixed")     # pythonfmu alone has no fmi2Error: a raise is fmi2Fatal
    with pytest.raises(FMICallException) as info:
        alone.set("m_p", 12.0)
    assert info.value.status == FMI2_FATAL
    alone.fmu.freeLibrary()                          # pythonfmu's instance must not be freed after fmi2Fatal


def test_any_number_of_log_categories_filters_the_fronts_messages(fmu_dir, needs_front):
    fmu = Driven(fmu_dir / "Plant.fmu", "categories")
    # 40 categories, the one of the front's errors last (the front kept only the first 16 before)
    many = [f"category{i}" for i in range(39)] + ["logStatusError"]
    fmu.fmu.setDebugLogging(True, many)
    with pytest.raises(FMICallException):
        fmu.set("m_p", 1.0)
    assert "parameter m_p is fixed" in fmu.errors()
    fmu.fmu.reset()
    fmu.fmu.setDebugLogging(True, ["logAll"])       # a filter that keeps only another category
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    fmu.fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        fmu.set("m_p", 1.0)
    assert fmu.errors() == ""
    fmu.close()


def test_a_missing_resources_folder_is_an_error_at_instantiate(fmu_dir, needs_front, tmp_path):
    folder = extract(str(fmu_dir / "Plant.fmu"), str(tmp_path / "plant"))
    shutil.rmtree(Path(folder) / "resources")
    guid = read_model_description(str(fmu_dir / "Plant.fmu")).guid
    fmu = FMU2Slave(guid=guid, unzipDirectory=folder, modelIdentifier="Plant", instanceName="nores")
    messages = []
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(callbacks=_collecting_callbacks(messages), loggingOn=True)   # pythonfmu alone: SIGSEGV
    assert [m[0] for m in messages] == ["ok", "error"]      # which Python serves the FMU, then why it failed
    assert messages[0][1].startswith("the host's Python 3.")
    assert re.fullmatch(r"the resource folder .*/plant/resources \(from file://.*\) does not exist or has no "
                        r"slavemodule.txt", messages[1][1])
    fmu.freeLibrary()


def test_fmus_with_and_without_the_front_differ_in_guid_and_digest(fmu_dir, plant_without_front, needs_front,
                                                                   monkeypatch):
    guids = {read_model_description(str(p)).guid for p in (fmu_dir / "Plant.fmu", plant_without_front)}
    assert len(guids) == 2
    assert build_digest(True) != build_digest(False)
    assert up_to_date(fmu_dir)
    monkeypatch.setenv(front.DISABLE_VARIABLE, "1")
    assert not up_to_date(fmu_dir)                   # the cache tells the two builds apart


def test_the_c_front_repeats_the_contracts_names():
    source = front.SOURCE.read_text()
    for name, value in (("HANDOVER_MODULE", f'"{front_contract.HANDOVER_MODULE}"'),
                        ("PROTOCOL_ATTRIBUTE", f'"{front_contract.PROTOCOL_ATTRIBUTE}"'),
                        ("PROTOCOL", f"{front_contract.PROTOCOL}L"),
                        ("REFUSALS_ATTRIBUTE", f'"{front_contract.REFUSALS_ATTRIBUTE}"'),
                        ("ERROR_CATEGORY", f'"{front_contract.ERROR_CATEGORY}"'),
                        ("FINALIZE_SYMBOL", f'"{front_contract.FINALIZE_SYMBOL}"')):
        assert re.search(rf"^#define {name} {re.escape(value)}$", source, re.M), name


def test_the_build_checks_pythonfmus_version(monkeypatch):
    import pythonfmu
    assert front_contract.check() == ""
    monkeypatch.setattr(pythonfmu, "__version__", "0.8.0")
    assert front_contract.check() == "the C front is written for pythonfmu 0.7.0; this is pythonfmu 0.8.0"
    assert front.why_not() == front_contract.check()    # so the FMU is built without the front, saying why


def test_a_python_host_runs_the_fmu_from_a_folder_named_with_percent_hash_and_umlaut(fmu_dir, needs_front,
                                                                                    tmp_path):
    md = read_model_description(str(fmu_dir / "Plant.fmu"))
    vr = {v.name: v.valueReference for v in md.modelVariables}

    def drive(folder):
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu_dir / "Plant.fmu"), str(folder)),
                        modelIdentifier="Plant", instanceName="odd")
        fmu.instantiate()                           # pythonfmu alone: SIGSEGV (it decodes only %20)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setReal([vr["tau1"], vr["tau2"]], [5.0, 0.5])
        for k in range(50):
            fmu.doStep(k * 1e-3, 1e-3)
        values = fmu.getReal([vr["x_r"], vr["y_r"]])
        fmu.terminate()
        fmu.freeInstance()
        return values

    assert drive(tmp_path / "Pl%ä nt #1") == drive(tmp_path / "plain")     # the same run, bit for bit


def test_validation_knows_the_front_checks_the_guid(fmu_dir, plant_without_front, needs_front):
    """With the front the GUID is checked at fmi2Instantiate (above), so validation does not warn
    that it cannot check it; pythonfmu's library alone states no GUID, and validation says so."""
    from triwheel.core.fmi import FmuLibrary
    from triwheel.fmus.hosting import hooks_for
    library = FmuLibrary(hooks_for)
    assert library.load(fmu_dir / "Plant.fmu").guid_note() == ""
    assert "the GUID is not checked" in library.load(plant_without_front).guid_note()
