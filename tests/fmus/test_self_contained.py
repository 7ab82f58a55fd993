"""An FMU runs in a Python that has only numpy, scipy and fmpy: no triwheel, no pythonfmu."""

import json
import subprocess
import venv

import pytest

pytestmark = pytest.mark.fmu

SCRIPT = r"""
import json, sys
try:
    import triwheel
    sys.exit("triwheel is importable in the bare environment")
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


@pytest.fixture(scope="module")
def bare_python(tmp_path_factory):
    """A fresh virtual environment with numpy, scipy and fmpy only (installed from the package index)."""
    env = tmp_path_factory.mktemp("bare-venv")
    venv.create(env, with_pip=True, clear=True)
    python = env / "bin" / "python"
    subprocess.run([python, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
                    "numpy", "scipy", "fmpy"], check=True, timeout=540)
    return python


def test_fmus_run_without_triwheel(bare_python, fmu_dir, tmp_path):
    script = tmp_path / "drive.py"
    script.write_text(SCRIPT)
    proc = subprocess.run([bare_python, "-I", script, str(fmu_dir)], capture_output=True, text=True, timeout=120,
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
    # The bare environment may hold other numpy/scipy releases than this one; libm-level
    # differences would show in the last bits, so compare to 1e-12 relative.
    for model, values in expected.items():
        assert got[model] == pytest.approx(values, rel=1e-12, abs=1e-12), model
