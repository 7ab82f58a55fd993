"""The cost of one FMI call from a C host's thread, with and without a Python thread state, side by side.

Not a test (timings): the project's C host (tests/study/portability/fmi_host.c, --bench) calls
fmi2GetReal of the DynamicController's 8 outputs CALLS times in a row, ROUNDS times, alternating a
fresh thread that never had a Python thread state with a fresh thread that holds one the host made
(the floor). Prints and writes (--out) the median nanoseconds per call of both and the median of
the round-by-round ratios, for the FMU as built (the loader and the front) and, with --without-front,
for one built with pythonfmu's library alone (run with `triwheel host-env`'s libpython preloaded).

    python3 tests/stress/call_cost.py --fmu-dir DIR [--rounds 30] [--calls 2000] [--without-front] [--out FILE]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.study.portability import generic_host  # noqa: E402

MODEL = "DynamicController"


def measure(exe: Path, fmu: Path, folder: Path, rounds: int, calls: int, env: dict) -> dict:
    args = generic_host.fmu_arguments(fmu, generic_host.extract(fmu, folder))
    proc = subprocess.run([str(exe), "--generic", "--bench", str(rounds), str(calls), *args], capture_output=True,
                          text=True, env={"PATH": os.environ.get("PATH", "/usr/bin:/bin"), **env}, timeout=600)
    pairs = [tuple(map(float, line.split())) for line in proc.stdout.splitlines() if line.count(" ") == 1]
    if len(pairs) != rounds:
        raise SystemExit(f"fmi_host --bench gave {len(pairs)} rounds (exit {proc.returncode}): {proc.stderr[-300:]}")
    return {"without_thread_state_ns": statistics.median(p[0] for p in pairs),
            "held_thread_state_ns": statistics.median(p[1] for p in pairs),
            "ratio_median": statistics.median(p[0] / p[1] for p in pairs), "rounds": rounds, "calls": calls,
            "exit": proc.returncode}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu-dir", type=Path, required=True)
    parser.add_argument("--rounds", type=int, default=30)
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--without-front", action="store_true", help="also an FMU of pythonfmu's library alone")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args(argv)
    report = {}
    with tempfile.TemporaryDirectory(prefix="triwheel_call_cost_") as tmp:
        tmp = Path(tmp)
        exe = generic_host.compile_host(tmp / "fmi_host")
        report["with the loader and the front (no host-env)"] = measure(
            exe, args.fmu_dir / f"{MODEL}.fmu", tmp / "front", args.rounds, args.calls, {})
        if args.without_front:
            from triwheel.fmus import front
            from triwheel.fmus.build import FMUS, build_fmu
            os.environ[front.DISABLE_VARIABLE] = "1"
            try:
                path, _ = build_fmu(next(s for s in FMUS if s.model == MODEL), tmp / "alone")
            finally:
                del os.environ[front.DISABLE_VARIABLE]
            report["pythonfmu's library alone (host-env)"] = measure(
                exe, path, tmp / "alone_x", args.rounds, args.calls, generic_host.host_env(sys.executable))
    text = json.dumps(report, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
