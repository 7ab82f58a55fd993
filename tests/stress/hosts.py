"""Stress: the FMUs in a generic C host (fmi_host --generic), N runs per FMU per Python; count abnormal exits.

Not part of the default test run (minutes). Usage:

    python3 tests/stress/hosts.py [--runs 50] [--fmu-dir DIR] [--python 3.12 ...] [--together]

Each run is one process of tests/study/portability/fmi_host.c in generic mode (it never calls
finalizePythonInterpreter, as no third-party host does) with the environment `triwheel host-env`
gives for that Python: 0.2 s of one FMU at its own step (generic_host.RUN_TIME). ``--together`` adds runs
of all three FMUs
in one process, freed in reverse order, each library dlclosed before exit. Abnormal = killed by a
signal or a non-zero exit code. Prints a JSON table {python: {fmu: {outcome: count}}}.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tests.study.portability import generic_host  # noqa: E402

MODELS = ("Plant", "DynamicController", "KinematicCompensator")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50, help="runs per FMU per Python")
    ap.add_argument("--fmu-dir", type=Path, help="built FMUs (default: build them into a temporary folder)")
    ap.add_argument("--python", action="append", help="only these versions (e.g. 3.12); default: all >= 3.11")
    ap.add_argument("--together", action="store_true", help="also all three FMUs in one process")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="triwheel-hosts-"))
    fmus = args.fmu_dir
    if fmus is None:
        fmus = work / "fmus"
        subprocess.run([sys.executable, "-m", "triwheel", "build", "--out", str(fmus)],
                       check=True, capture_output=True)
    exe = generic_host.compile_host(work / "fmi_host")
    parts = {m: generic_host.fmu_arguments(fmus / f"{m}.fmu", generic_host.extract(fmus / f"{m}.fmu", work / m))
             for m in MODELS}
    cases = {m: ([parts[m]], ("--generic",)) for m in MODELS}
    if args.together:
        cases["all three"] = ([parts[m] for m in MODELS], ("--generic", "--reverse-free", "--dlclose"))
    report, abnormal = {}, 0
    for version, python in generic_host.runtime_pythons():
        if args.python and version not in args.python:
            continue
        env = generic_host.host_env(python)
        report[version] = {}
        for case, (fmu_parts, flags) in cases.items():
            counts = Counter()
            for _ in range(args.runs):
                counts[generic_host.outcome(generic_host.run_host(exe, fmu_parts, env, flags))] += 1
            report[version][case] = dict(counts)
            abnormal += sum(n for k, n in counts.items() if k != "ok")
            print(f"{version} {case}: {dict(counts)}", file=sys.stderr, flush=True)
    print(json.dumps(report, indent=2))
    return 1 if abnormal else 0


if __name__ == "__main__":
    sys.exit(main())
