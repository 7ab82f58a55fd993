"""An FMU runs where neither triwheel nor pythonfmu is installed (numpy, scipy and fmpy only).

The driver runs in a separate interpreter without its site-packages (``-I -S``), on a copy of
them made of links to every installed distribution except triwheel and pythonfmu: whatever the
FMU needs of either must travel inside it. No package index is needed.
"""

import json
import os
import site
import subprocess
import sys

import pytest

pytestmark = pytest.mark.fmu

#: Entries of site-packages left out of the bare copy: triwheel (installed or editable) and pythonfmu.
LEFT_OUT = ("triwheel", "__editable__", "pythonfmu", "_triwheel")

SCRIPT = r"""
import json, sys
sys.path.append(sys.argv[2])          # the bare site-packages
try:
    import triwheel
    sys.exit("triwheel is importable in the bare environment")
except ImportError:
    pass
try:
    import pythonfmu
    sys.exit("pythonfmu is importable in the bare environment")
except ImportError:
    pass
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
out = {}
for model, inputs, step in [("Plant", {"tau1": 40.0, "tau2": 3.0}, 1e-3),
                            ("DynamicController", {"u_c1": 4.0, "y_c2": 0.2}, 1e-2),
                            ("KinematicCompensator", {"x_r": 10.0}, 1e-1)]:
    path = sys.argv[1] + "/" + model + ".fmu"
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=model, instanceName=model)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr[k] for k in inputs], list(inputs.values()))
    for k in range(10):
        fmu.doStep(k * step, step)
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    out[model] = dict(zip(outs, fmu.getReal([vr[n] for n in outs])))
    fmu.terminate()
    fmu.fmi2FreeInstance(fmu.component)
    fmu.dll.finalizePythonInterpreter()
print(json.dumps(out))
"""


@pytest.fixture
def bare_site(tmp_path):
    """A folder of links to this interpreter's site-packages, without triwheel and pythonfmu."""
    bare = tmp_path / "bare-site-packages"
    bare.mkdir()
    for folder in site.getsitepackages():
        for entry in os.scandir(folder):
            name = entry.name.lower()
            if name.startswith(LEFT_OUT) or name.endswith(".pth") or (bare / entry.name).exists():
                continue
            (bare / entry.name).symlink_to(entry.path)
    return bare


def test_fmus_run_without_triwheel(fmu_dir, tmp_path, bare_site):
    script = tmp_path / "drive.py"
    script.write_text(SCRIPT)
    proc = subprocess.run([sys.executable, "-I", "-S", script, str(fmu_dir), str(bare_site)], capture_output=True,
                          text=True, timeout=120,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    # the same ten steps in process, in this interpreter
    from triwheel.components.configure import BUILDERS
    expected = {}
    for model, inputs, step in [("Plant", {"tau1": 40.0, "tau2": 3.0}, 1e-3),
                                ("DynamicController", {"u_c1": 4.0, "y_c2": 0.2}, 1e-2),
                                ("KinematicCompensator", {"x_r": 10.0}, 1e-1)]:
        comp = BUILDERS[model]({})
        for k, v in inputs.items():
            setattr(comp, k, v)
        for k in range(10):
            comp.do_step(k * step, step)
        comp.evaluate()
        expected[model] = {n: getattr(comp, n) for n in comp.outputs}
    # Another process of the same interpreter and libraries: the same arithmetic, but the
    # comparison allows 1e-12 relative so that it also holds in an environment with other
    # numpy/scipy releases (libm-level differences show in the last bits only).
    for model, values in expected.items():
        assert got[model] == pytest.approx(values, rel=1e-12, abs=1e-12), model


MISSING_SCIPY = r"""
import ctypes, json, sys
sys.path.append(sys.argv[2])
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, defaultCallbacks
from fmpy.logging import addLoggerProxy
messages = []
def log(env, name, status, category, message):
    messages.append(message.decode())
callbacks = fmi2CallbackFunctions()
callbacks.logger = fmi2CallbackLoggerTYPE(log)
callbacks.allocateMemory, callbacks.freeMemory = defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory
addLoggerProxy(ctypes.byref(callbacks))
path = sys.argv[1] + "/KinematicCompensator.fmu"
md = read_model_description(path)
fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="k")
try:
    fmu.instantiate(callbacks=callbacks, loggingOn=True)
    print(json.dumps({"instantiated": True, "messages": messages}))
except Exception:
    print(json.dumps({"instantiated": False, "messages": messages}))
"""


def test_an_fmu_names_the_package_its_python_lacks(fmu_dir, tmp_path, bare_site):
    # the same bare environment without scipy: the compensator cannot run, and its log says why
    for entry in bare_site.iterdir():
        if entry.name.lower().startswith("scipy"):
            entry.unlink()
    script = tmp_path / "drive.py"
    script.write_text(MISSING_SCIPY)
    proc = subprocess.run([sys.executable, "-I", "-S", script, str(fmu_dir), str(bare_site)], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not result["instantiated"]
    text = " ".join(result["messages"])
    assert "the KinematicCompensator FMU needs scipy >= 1.13" in text and "cannot import" in text, text


def test_the_requirements_name_an_old_python_and_old_packages():
    from triwheel.fmus.requirements import missing
    old = missing("Plant", python=(3, 10, 13))
    assert len(old) == 1 and "needs Python >= 3.11; this host runs Python 3.10.13" in old[0]
    stale = missing("KinematicCompensator", python=(3, 12, 1), find=lambda name: object(),
                    version=lambda name: (1, 26) if name == "numpy" else (1, 14))
    assert stale == [stale[0]] and "needs numpy >= 2.0" in stale[0] and "has 1.26" in stale[0]
    assert missing("Plant", python=(3, 13, 0), find=lambda name: object(), version=lambda name: (9, 9)) == []
