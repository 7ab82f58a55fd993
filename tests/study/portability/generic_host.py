"""Run the FMUs in the project's C host (fmi_host.c) as a generic FMI host would, under any Python.

Shared by the CI test (test_generic_host.py) and the stress script (tests/stress/hosts.py).
"""

import os
import shutil
import subprocess
import zipfile
from pathlib import Path

HOST_SOURCE = Path(__file__).with_name("fmi_host.c")
#: Environment variable with which CI turns "skip: system package missing" into a failure.
REQUIRE_VARIABLE = "TRIWHEEL_REQUIRE_SYSTEM_PACKAGES"
#: Simulated time of one host run, per FMU (seconds), at the FMU's own step: two compensator
#: samples; the exit crash does not depend on it (it happens after the results).
RUN_TIME = 0.2
#: Constant inputs of one host run (the others stay at their start values).
INPUTS = {"Plant": {"tau1": 5.0, "tau2": 0.5}, "DynamicController": {}, "KinematicCompensator": {}}


def compiler():
    return shutil.which(os.environ.get("CC", "gcc")) or shutil.which("gcc") or shutil.which("cc")


def compile_host(out: Path) -> Path:
    """fmi_host compiled into ``out`` (a file path); raises CalledProcessError with the compiler's message."""
    import fmpy
    subprocess.run([compiler(), "-O1", "-o", str(out), f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    str(HOST_SOURCE), "-ldl"], check=True, capture_output=True, text=True)
    return out


def host_env(python: str) -> dict:
    """`triwheel host-env`'s variables for the interpreter ``python`` (which need not have triwheel)."""
    from triwheel.study.portability import hostenv
    code = ("import runpy, json, sys; ns = runpy.run_path(sys.argv[1]); "
            "print(json.dumps(ns['host_environment']().variables()))")
    proc = subprocess.run([python, "-c", code, hostenv.__file__], capture_output=True, text=True, check=True)
    import json
    env = json.loads(proc.stdout)
    if "LD_PRELOAD" not in env:
        raise RuntimeError(f"{python} has no shared libpython")
    return env


def extract(fmu: Path, folder: Path) -> Path:
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    return folder


def fmu_arguments(fmu: Path, folder: Path) -> list:
    """One FMU's part of fmi_host's command line: RUN_TIME at its own step, first two outputs printed."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu))
    model = md.coSimulation.modelIdentifier
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output"][:2]
    step = float(md.defaultExperiment.stepSize)
    inputs = INPUTS.get(model, {})
    args = [str(folder / "binaries" / "linux64" / f"{model}.so"), md.guid, (folder / "resources").as_uri(),
            repr(step), str(round(RUN_TIME / step)), str(len(inputs))]
    for name, value in inputs.items():
        args += [str(vr[name]), repr(value)]
    return args + [str(len(outputs)), *[str(vr[n]) for n in outputs]]


def outcome(proc) -> str:
    """'ok', 'signal N' or 'exit N' of a finished host process."""
    if proc.returncode == 0:
        return "ok"
    return f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit {proc.returncode}"


def run_host(exe: Path, parts: list, env: dict, flags=("--generic",), timeout=120):
    """fmi_host with the FMU parts ``parts`` (lists from fmu_arguments) in a clean environment."""
    clean = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), **env}
    args = [str(exe), *flags] + [a for part in parts for a in part]
    return subprocess.run(args, env=clean, capture_output=True, text=True, timeout=timeout)


def runtime_pythons() -> list:
    """The interpreters >= 3.11 on this machine with a shared libpython, numpy, scipy (pyenv's and this one)."""
    import sys
    found = [sys.executable]
    root = Path(os.environ.get("PYENV_ROOT", str(Path.home() / ".pyenv"))) / "versions"
    for folder in sorted(root.glob("3.*")) if root.is_dir() else ():
        parts = folder.name.split(".")
        if len(parts) >= 2 and parts[1].isdigit() and int(parts[1]) >= 11 and (folder / "bin" / "python3").is_file():
            found.append(str(folder / "bin" / "python3"))
    out, seen = [], set()
    for python in found:
        probe = subprocess.run([python, "-c", "import sys, numpy, scipy; print('%d.%d' % sys.version_info[:2])"],
                               capture_output=True, text=True)
        version = probe.stdout.strip()
        if probe.returncode == 0 and version not in seen:
            seen.add(version)
            out.append((version, python))
    return out



def system_arguments(system, folders: dict, t_end: float, every: int = 1) -> list:
    """fmi_host's command line (without the executable) running ``system`` (a triwheel System whose
    components' FMUs are extracted in ``folders``: component -> folder) coupled, the jacobi way, for
    ``t_end`` s, a row every ``every`` base steps; each FMU prints all its outputs, in the order
    of its model description (:func:`system_columns`)."""
    from fmpy import read_model_description
    names = [c.name for c in system.components]
    mds = {c.name: read_model_description(str(c.source)) for c in system.components}
    vr = {n: {v.name: v.valueReference for v in md.modelVariables} for n, md in mds.items()}
    ticks = round((t_end - system.start_time) / system.base_step)
    args = ["--generic", "--system", str(ticks), repr(system.base_step), str(every)]
    for conn in system.connections:
        start, end = conn.start_component, conn.end_component
        args += ["--connect", str(names.index(start)), str(vr[start][conn.start_variable]),
                 str(names.index(end)), str(vr[end][conn.end_variable])]
    for c in system.components:
        md, folder = mds[c.name], folders[c.name]
        params = [(vr[c.name][k], float(v)) for k, v in c.parameters.items()]
        outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        args += [str(folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"), md.guid,
                 (folder / "resources").as_uri(), repr(c.step_size), "0", str(len(params))]
        for ref, value in params:
            args += [str(ref), repr(value)]
        args += [str(len(outputs)), *map(str, outputs)]
    return args


def system_columns(system) -> list:
    """The columns of fmi_host's --system rows: time, then "<component>.<output>" of every FMU."""
    from fmpy import read_model_description
    cols = ["time"]
    for c in system.components:
        md = read_model_description(str(c.source))
        cols += [f"{c.name}.{v.name}" for v in md.modelVariables if v.causality == "output"]
    return cols
