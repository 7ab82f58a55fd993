"""FMUs as slaves: each file loaded once, the step calls, and what a failing call reports."""

import zipfile

import pytest

from triwheel.core.errors import BadSystemError, SimulationError
from triwheel.core.fmi import FmuLibrary, FmuSlave
from triwheel.core.fmi import file as fmi_file
from triwheel.fmus.hosting import hooks_for

pytestmark = pytest.mark.fmu


@pytest.fixture
def plant(fmu_dir):
    return FmuLibrary(hooks_for).load(fmu_dir / "Plant.fmu")   # pythonfmu's hooks, as runs have them


def test_a_library_loads_each_file_once_and_again_when_it_changed(fmu_dir, tmp_path, monkeypatch):
    reads = []
    real = zipfile.ZipFile.open

    def counting(self, name, *a, **k):
        reads.append(name if isinstance(name, str) else name.filename)
        return real(self, name, *a, **k)
    monkeypatch.setattr(zipfile.ZipFile, "open", counting)
    copy = tmp_path / "Plant.fmu"
    copy.write_bytes((fmu_dir / "Plant.fmu").read_bytes())
    library = FmuLibrary()
    first = library.load(copy)
    assert reads.count("modelDescription.xml") == 1          # the extraction reads every entry once
    assert library.load(copy) is first and reads.count("modelDescription.xml") == 1
    copy.write_bytes(copy.read_bytes())                        # same bytes, a new file: the same FmuFile
    assert library.load(copy) is first
    assert first.model_identifier == "Plant" and first.step_invariant
    assert first.parameter_types()["m_p"] == "Real" and first.parameter_types()["internal_step"] == "Real"


def test_the_model_description_is_parsed_twice_at_most(fmu_dir, tmp_path, monkeypatch):
    import fmpy
    parses = []
    real = fmpy.read_model_description
    monkeypatch.setattr(fmpy, "read_model_description", lambda *a, **k: parses.append(a) or real(*a, **k))
    FmuLibrary().load(fmu_dir / "Plant.fmu")
    assert len(parses) == 1          # fmpy's; the vendor annotation is read from the same bytes


def test_an_encrypted_entry_or_a_missing_model_description_is_refused(fmu_dir, tmp_path):
    empty = tmp_path / "Empty.fmu"
    with zipfile.ZipFile(empty, "w") as zf:
        zf.writestr("binaries/readme.txt", "no model description")
    with pytest.raises(BadSystemError, match="has no modelDescription.xml"):
        FmuLibrary().load(empty)
    locked = tmp_path / "Locked.fmu"
    data = bytearray((fmu_dir / "Plant.fmu").read_bytes())
    for signature, flags in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):   # local and central headers
        at = data.find(signature)
        while at >= 0:
            data[at + flags] |= 0x1                              # "encrypted"
            at = data.find(signature, at + 4)
    locked.write_bytes(bytes(data))
    with pytest.raises(BadSystemError, match="is encrypted"):
        FmuLibrary().load(locked)


def test_a_file_larger_than_the_limit_is_not_copied(fmu_dir, tmp_path, monkeypatch):
    monkeypatch.setattr(fmi_file, "MAX_FMU_BYTES", 1000)
    with pytest.raises(BadSystemError, match="more than the limit of 1000 bytes"):
        FmuLibrary().load(fmu_dir / "Plant.fmu")


def test_the_step_calls_name_the_failing_call(plant):
    slave = FmuSlave("Plant", plant, {})
    slave.bind(["tau1", "tau2"], ["x_r", "y_r"])
    slave.initialize(0.0)
    slave.set_inputs([10.0, 0.0])
    slave.do_step(0.0, 1e-3)
    assert slave.get_outputs()[0] > 0.0                    # it drove forwards
    slave.set_some_inputs((1,), [float("nan")])
    with pytest.raises(SimulationError, match=r"Plant: fmi2DoStep failed at t = 0.001 s: .*tau2 = nan"):
        slave.do_step(1e-3, 1e-3)           # fmi2Error (fmi2Discard without the C front), with its message
    slave.terminate()


def test_a_call_after_terminate_raises_naming_the_call(plant):
    slave = FmuSlave("Plant", plant, {})
    slave.bind(["tau1", "tau2"], ["x_r"])
    slave.initialize(0.0)
    slave.do_step(0.0, 1e-3)
    slave.terminate()                       # the instance is freed and its library unloaded
    for call, make in (("fmi2DoStep", lambda: slave.do_step(1e-3, 1e-3)),
                       ("fmi2SetReal", lambda: slave.set_inputs([1.0, 2.0])),
                       ("fmi2GetReal", slave.get_outputs)):
        with pytest.raises(SimulationError, match=rf"{call} failed .*after the FMU instance was freed"):
            make()                          # before: a call through a dangling pointer (SIGSEGV)


def test_an_unknown_parameter_is_refused_before_instantiation(plant):
    with pytest.raises(BadSystemError, match="has no parameter 'mass'"):
        FmuSlave("Plant", plant, {"mass": 3.0})
