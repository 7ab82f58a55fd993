"""An FMU is extracted once per process; each instance still loads its own copy of the binary."""

import os
import shutil
from pathlib import Path

import pytest

from triwheel.core.fmi import FmuLibrary, FmuSlave
from triwheel.fmus.hosting import hooks_for

pytestmark = pytest.mark.fmu


def _run_briefly(slave):
    slave.bind(list(slave.input_names), list(slave.output_names))
    slave.initialize(0.0)
    slave.do_step(0.0, 0.001)
    return slave.get_outputs()


def test_instances_share_one_extraction_but_not_the_binary(fmu_dir):
    plant = FmuLibrary(hooks_for).load(fmu_dir / "Plant.fmu")
    a = FmuSlave("a", plant, {})
    b = FmuSlave("b", plant, {})
    folders = [Path(s._unzipdir) for s in (a, b)]
    (shared,) = {os.path.realpath(f / "resources") for f in folders}   # one extraction ...
    assert not any(shared.startswith(os.path.realpath(f)) for f in folders)   # ... outside both instances
    binaries = [next((f / "binaries").rglob("Plant.*")) for f in folders]
    assert binaries[0].stat().st_ino != binaries[1].stat().st_ino      # two files: two loaded libraries
    assert _run_briefly(a) == _run_briefly(b)
    for s in (a, b):
        s.terminate()
    assert not any(f.exists() for f in folders)                          # instance folders go with them
    assert Path(shared).is_dir()                                         # the extraction stays for the next


def test_a_changed_fmu_file_is_extracted_again(fmu_dir, tmp_path):
    path = tmp_path / "Plant.fmu"
    shutil.copy(fmu_dir / "Plant.fmu", path)
    library = FmuLibrary(hooks_for)
    first = FmuSlave("p", library.load(path), {})
    old = os.path.realpath(Path(first._unzipdir) / "modelDescription.xml")
    first.terminate()
    shutil.copy(fmu_dir / "DynamicController.fmu", path)                 # same path, other content
    second = FmuSlave("p", library.load(path), {})
    assert "tau1" in second.output_names
    assert os.path.realpath(Path(second._unzipdir) / "modelDescription.xml") != old
    second.terminate()
