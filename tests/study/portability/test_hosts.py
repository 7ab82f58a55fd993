"""The FMUs outside triwheel: a C importer with `triwheel host-env`'s environment, and FMPy's simulate_fmu."""

import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from triwheel.core import Component
from triwheel.study.cli.main import main
from triwheel.study.portability import hostenv
from triwheel.study.section_v.models import in_process_slave

from ...system_packages import require

TORQUES = (5.0, 0.5)
STEPS = 1000           # of 1 ms: 1 s
OUTPUTS = ("x_r", "y_r", "theta")


def _in_process_plant():
    """The oracle: the plant component driven directly, constant torques, 1 ms steps."""
    p = in_process_slave(Component("Plant", "Plant.fmu", "Plant", 0.001))
    p.bind(["tau1", "tau2"], list(OUTPUTS))
    p.initialize(0.0)
    p.set_inputs(list(TORQUES))
    for k in range(STEPS):
        p.do_step(k * 0.001, 0.001)
    return p.get_outputs()


def test_host_env_prints_the_interpreters_libpython_and_site_packages(capsys):
    assert main(["host-env", "--format", "env"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    env = dict(line.split("=", 1) for line in lines)
    assert list(env) == ["LD_PRELOAD", "PYTHONHOME", "PYTHONPATH"]
    lib = Path(env["LD_PRELOAD"])
    assert lib.is_file() and lib.name.startswith("libpython3.11")
    import numpy
    import scipy
    for module in (numpy, scipy):
        assert str(Path(module.__file__).resolve().parent.parent) in env["PYTHONPATH"].split(os.pathsep)


def test_host_env_says_when_there_is_no_shared_libpython(monkeypatch, capsys):
    monkeypatch.setattr(hostenv, "find_libpython", lambda version=None: None)
    assert main(["host-env"]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "has no shared libpython" in captured.err and len(captured.err.strip().splitlines()) == 1


def _plant_in_c_host(fmu_dir, tmp_path):
    """(fmi_host's command line running the Plant FMU 1 s at constant torques, the printed outputs' names)."""
    require("gcc")
    cc = shutil.which("gcc") or shutil.which("cc")
    import fmpy
    from fmpy import read_model_description
    exe = tmp_path / "fmi_host"
    subprocess.run([cc, "-O1", "-o", str(exe), f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    str(Path(__file__).with_name("fmi_host.c")), "-ldl"], check=True, capture_output=True)
    fmu = fmu_dir / "Plant.fmu"
    unzipped = tmp_path / "Plant"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return [str(exe), str(unzipped / "binaries" / "linux64" / "Plant.so"), md.guid,
            (unzipped / "resources").as_uri(), "0.001", str(STEPS),
            "2", str(vr["tau1"]), repr(TORQUES[0]), str(vr["tau2"]), repr(TORQUES[1]),
            str(len(OUTPUTS)), *[str(vr[n]) for n in OUTPUTS]]


@pytest.mark.fmu
def test_a_c_host_loads_the_fmu_without_host_env_and_with_it(fmu_dir, tmp_path):
    args = _plant_in_c_host(fmu_dir, tmp_path)
    clean = {"PATH": os.environ.get("PATH", "/usr/bin:/bin")}     # nothing of this Python's environment
    bare = subprocess.run(args, env=clean, capture_output=True, text=True, timeout=120)
    assert bare.returncode == 0, bare.stderr         # the FMU's loader found this Python's libpython itself
    env = dict(hostenv.host_environment().variables())
    run = subprocess.run(args, env={**clean, **env}, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    values = [float(x) for x in run.stdout.split()]
    # the same Python code on the same inputs: bit for bit; 1e-12 m leaves room for nothing but rounding
    assert np.max(np.abs(np.array(values) - _in_process_plant())) <= 1e-12
    assert bare.stdout == run.stdout


@pytest.mark.fmu
def test_a_c_host_is_told_why_at_instantiate_with_logging_off(fmu_dir, tmp_path):
    """A libpython whose Python lacks numpy (chosen with TRIWHEEL_LIBPYTHON): fmi2Instantiate fails
    and the log, with loggingOn false, says what is missing and in which Python."""
    candidates = sorted(Path(hostenv.sys.base_prefix).parent.glob("3.1[23]*/lib/libpython3.1[23].so.1.0"))
    probe = [(lib, subprocess.run([str(lib.parent.parent / "bin" / "python3"), "-c", "import numpy"],
                                  capture_output=True).returncode) for lib in candidates]
    without = [lib for lib, rc in probe if rc != 0]
    if not without:
        pytest.skip("no shared libpython of Python 3.12/3.13 without numpy beside this one (pyenv)")
    args = _plant_in_c_host(fmu_dir, tmp_path)
    env = {"PATH": "/usr/bin:/bin", "TRIWHEEL_LIBPYTHON": str(without[0])}
    bare = subprocess.run(args, env=env, capture_output=True, text=True, timeout=120)
    assert bare.returncode == 5, bare.stderr                         # fmi_host: instantiate failed
    assert re.search(r"the Plant FMU needs numpy >= 2\.0, which Python 3\.1[23]\.\d+ .* cannot import", bare.stderr)


@pytest.mark.fmu
def test_fmpy_simulate_fmu_needs_output_interval(fmu_dir):
    from fmpy import simulate_fmu
    inputs = np.array([(0.0, *TORQUES), (1.0, *TORQUES)], dtype=[("time", float), ("tau1", float), ("tau2", float)])
    result = simulate_fmu(str(fmu_dir / "Plant.fmu"), stop_time=STEPS * 0.001, output_interval=0.001,
                          input=inputs, output=list(OUTPUTS))
    assert len(result) == STEPS + 1
    # bit for bit with the in-process plant (same reason and bound as the C host)
    assert np.max(np.abs(np.array([result[-1][n] for n in OUTPUTS]) - _in_process_plant())) <= 1e-12
    # without output_interval FMPy doubles the communication step until there are <= 1000 intervals:
    # 2 s of a 1 ms FMU then runs at 2 ms
    coarse = simulate_fmu(str(fmu_dir / "Plant.fmu"), stop_time=2.0, input=inputs, output=["x_r"])
    assert coarse["time"][1] == pytest.approx(0.002, abs=1e-12)
