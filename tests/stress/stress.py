"""Stress: many short runs and many processes that load all FMUs together; count abnormal exits.

Not part of the default test run (it takes minutes). Usage:

    python3 tests/stress/stress.py [--runs 100] [--loads 100] [--unpatched]

``--unpatched`` first rewrites the built FMUs without triwheel's fix for pythonfmu's
namespace reference count and loads them without ``finalizePythonInterpreter``, to
show the failure the fixes remove (docs/fmus.md). Abnormal = killed by a signal or a
non-zero exit code.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections import Counter
from pathlib import Path

LOADER = r"""
import sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
finalize = sys.argv[2] == "1"
fmus = []
for model in ("KinematicCompensator", "DynamicController", "Plant"):
    path = f"{sys.argv[1]}/{model}.fmu"
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=model, instanceName=model)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    step = float(md.defaultExperiment.stepSize)
    for k in range(20):
        fmu.doStep(k * step, step)
    fmus.append(fmu)
for fmu in fmus:
    fmu.terminate()
    fmu.fmi2FreeInstance(fmu.component)
    if finalize:
        fmu.dll.finalizePythonInterpreter()
    fmu.freeLibrary()
"""


def unpatch(src: Path, dst: Path) -> None:
    """Copy the FMUs, removing the namespace-reference line from each slave script."""
    dst.mkdir(parents=True, exist_ok=True)
    for fmu in src.glob("*.fmu"):
        with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(dst / fmu.name, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                data = zin.read(item)
                if item.filename.count("/") == 1 and item.filename.endswith(".py") and b"_NAMESPACE_REFS" in data:
                    data = b"\n".join(line for line in data.split(b"\n") if b"_NAMESPACE_REFS" not in line)
                zout.writestr(item, data)
    stamp = src / "build-stamp.json"
    if stamp.exists():
        (dst / stamp.name).write_text(stamp.read_text())


def outcome(proc) -> str:
    return "ok" if proc.returncode == 0 else (f"signal {-proc.returncode}" if proc.returncode < 0
                                             else f"exit {proc.returncode}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="short `triwheel run` processes")
    ap.add_argument("--loads", type=int, default=100, help="processes loading all three FMUs")
    ap.add_argument("--unpatched", action="store_true", help="without the pythonfmu workarounds")
    ap.add_argument("--without", choices=("namespace", "finalize"),
                    help="remove only one workaround: the namespace reference, or the finalize call")
    args = ap.parse_args()
    drop_namespace = args.unpatched or args.without == "namespace"
    drop_finalize = args.unpatched or args.without == "finalize"
    work = Path(tempfile.mkdtemp(prefix="triwheel-stress-"))
    fmus = work / "fmus"
    subprocess.run([sys.executable, "-m", "triwheel", "build", "--out", str(fmus)],
                   check=True, capture_output=True)
    if drop_namespace:
        unpatch(fmus, work / "unpatched")
        fmus = work / "unpatched"
    env = dict(os.environ)
    runs, loads = Counter(), Counter()
    for i in range(args.runs):
        proc = subprocess.run([sys.executable, "-m", "triwheel", "run", "--t-end", "0.5",
                               "--fmu-dir", str(fmus), "--out", str(work / f"run{i}"), "--no-progress"],
                              capture_output=True, env=env)
        runs[outcome(proc)] += 1
    for _ in range(args.loads):
        proc = subprocess.run([sys.executable, "-c", LOADER, str(fmus), "0" if drop_finalize else "1"],
                              capture_output=True, env=env)
        loads[outcome(proc)] += 1
    report = {"namespace_fix": not drop_namespace, "finalize": not drop_finalize,
              "triwheel_run": dict(runs), "load_all_fmus": dict(loads)}
    print(json.dumps(report, indent=2))
    abnormal = sum(v for k, v in runs.items() if k != "ok") + sum(v for k, v in loads.items() if k != "ok")
    if abnormal:
        print(f"runs and FMUs kept for inspection in {work}", file=sys.stderr)
    else:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if abnormal else 0


if __name__ == "__main__":
    sys.exit(main())
