"""Stress under faults: signals at random moments, concurrent first runs, Dask workers killed.

Not part of the default test run (it takes many minutes). Usage:

    python3 tests/stress/faults.py [--signals 100] [--group-signals 100] [--rounds 20] [--sweeps 2] [--seed 0]

- signals: FMU runs (``--t-end 900``: a loop of about 5 s here) sent SIGINT, SIGTERM or SIGHUP at
  a random moment: a quarter in the first 3 s of start-up, the others within 3 s of the run taking
  its folder, so that every signal comes before the run's end (a signal after the command has
  returned is ignored: the exit code is the command's). Each must end 130, 143 or 129 with no
  traceback; once the run has taken its folder, summary.json says "interrupted" with the signal and
  results.csv ends in a complete row at ``t_last_row_s``; no temporary folder is left (checked
  after each run), nor a lock file in the run's folder.
- group signals: the same, with SIGTERM or SIGHUP sent to the run's whole process group (as a
  service manager stops a service, or a terminal hangs up), the CSV writer process included.
- rounds: three first runs started together into a fresh FMU folder: all exit 0 and write
  the same CSV.
- sweeps: an 8-run sweep on 2 local workers whose worker processes are all killed twice
  mid-way: every run ok, the same table as an undisturbed sweep.
Prints a JSON report; exit 1 if any case broke its rule.
"""

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

SCRIPT = Path(sys.executable).with_name("triwheel")
CLI = [str(SCRIPT)] if SCRIPT.is_file() else [sys.executable, "-m", "triwheel"]
#: The exit code each signal must end a run with.
EXIT_OF = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}


def _check_interrupted(out: Path, code: int, err: str) -> str:
    """'' if the run's folder says what its exit code says, else what is wrong."""
    if "Traceback" in err or "Exception ignored" in err:
        return "traceback: " + err[-300:]
    if (out / ".triwheel.lock").exists():
        return "the lock file is left in the results folder"
    if code not in EXIT_OF.values():
        return f"exit {code}: {err[-300:]}"
    summary_file = out / "summary.json"
    if not summary_file.exists():
        return ""                                  # before the run took the folder: nothing written
    summary = json.loads(summary_file.read_text())
    want = f"interrupted ({next(s.name for s, c in EXIT_OF.items() if c == code)})"
    if summary.get("status") != "interrupted" or summary.get("error") != want:
        return f"summary says {summary.get('status')!r} / {summary.get('error')!r}, exit {code}"
    lines = (out / "results.csv").read_text().splitlines() if (out / "results.csv").exists() else []
    if lines and len(lines) > 1:
        if len(lines[-1].split(",")) != len(lines[0].split(",")):
            return "results.csv ends inside a row"
        if float(lines[-1].split(",")[0]) != summary.get("t_last_row_s"):
            return f"results.csv ends at {lines[-1].split(',')[0]}, summary says {summary.get('t_last_row_s')}"
    return ""


def _as_from_a_terminal() -> None:
    """A run's signal handling as started from a terminal, whatever this script was started with
    (nohup and ``&`` leave SIGHUP or SIGINT ignored, and triwheel keeps an ignored signal ignored)."""
    for signum in EXIT_OF:
        signal.signal(signum, signal.SIG_DFL)


def _group_alive(pgid: int, wait_s: float = 2.0) -> bool:
    """True if a process of group ``pgid`` is still alive ``wait_s`` after its leader ended."""
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return False
        time.sleep(0.05)
    return True


def signals(n, fmus, work, rng, group=False):
    """``n`` runs, each sent one signal (to its process group with ``group``)."""
    counts, problems = Counter(), []
    scratch = work / ("group-scratch" if group else "scratch")
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    for i in range(n):
        out = work / f"sig{i}"
        sig = rng.choice((signal.SIGTERM, signal.SIGHUP) if group else tuple(EXIT_OF))
        in_start_up = i % 4 == 0                   # a quarter in start-up, the rest while the run runs
        delay = rng.uniform(0.2, 3.0) if in_start_up else rng.uniform(0.0, 3.0)
        proc = subprocess.Popen(CLI + ["run", "--t-end", "900", "--fmu-dir", str(fmus), "--out", str(out),
                                       "--no-progress"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                                start_new_session=group, preexec_fn=_as_from_a_terminal)
        if not in_start_up:                        # from the moment the run has taken its folder
            while proc.poll() is None and not (out / "summary.json").exists():
                time.sleep(0.01)
        time.sleep(delay)
        if proc.poll() is None:
            if group:
                os.killpg(proc.pid, sig)           # the run leads its own group: every process of it
            else:
                proc.send_signal(sig)
        err = proc.communicate(timeout=300)[1].decode("utf-8", "replace")
        started = (out / "summary.json").exists()
        counts[f"exit {proc.returncode}" + ("" if started or proc.returncode == 0 else " (before the run)")] += 1
        problem = _check_interrupted(out, proc.returncode, err)
        if group and _group_alive(proc.pid):
            problem = (problem + "; " if problem else "") + "a process of the run's group is still alive"
        # checked after each run: the next run's first temporary folder would remove what a killed
        # process left, and hide it
        left = sorted(p.name for p in scratch.iterdir())
        if left:
            problem = (problem + "; " if problem else "") + f"temporary folders left: {left[:3]} ({len(left)})"
            for p in scratch.iterdir():
                shutil.rmtree(p, ignore_errors=True)
        if problem:
            problems.append(f"run {i} ({sig.name} after {delay:.2f} s): {problem}")
        shutil.rmtree(out, ignore_errors=True)
    return {"runs": n, "outcomes": dict(counts), "problems": problems}


def first_runs(rounds, work):
    problems = []
    for r in range(rounds):
        fmus = work / f"fresh{r}" / "fmus"          # a fresh checkout: nothing built yet
        procs = [subprocess.Popen(CLI + ["run", "--t-end", "1", "--fmu-dir", str(fmus), "--out",
                                         str(work / f"fresh{r}" / f"out{j}"), "--no-progress"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for j in range(3)]
        codes = [(p.wait(timeout=900), p.stderr.read().decode("utf-8", "replace")) for p in procs]
        if any(c != 0 for c, _ in codes):
            problems.append(f"round {r}: exits {[c for c, _ in codes]}: " +
                            " | ".join(e.strip().splitlines()[-1] for c, e in codes if c and e.strip()))
            continue
        csvs = {(work / f"fresh{r}" / f"out{j}" / "results.csv").read_bytes() for j in range(3)}
        if len(csvs) != 1:
            problems.append(f"round {r}: the three CSVs differ")
        shutil.rmtree(work / f"fresh{r}", ignore_errors=True)
    return {"rounds": rounds, "problems": problems}


def _worker_processes():
    import psutil
    return [p for p in psutil.Process().children(recursive=True)
            if "multiprocessing" in " ".join(p.cmdline()) and "resource_tracker" not in " ".join(p.cmdline())]


def sweep_kills(n, fmus, work):
    from triwheel.study.sweeps.engine import run_sweep
    from triwheel.study.sweeps.spec import read_spec
    from triwheel.study.sweeps.table import is_timing, read_csv, read_journal
    spec = work / "eight.toml"
    spec.write_text('[sweep]\nt_end = 1.0\n[fixed]\n"KinematicCompensator.noise" = true\n'
                    '[axes]\n"KinematicCompensator.seed" = { range = { start = 1, stop = 8 } }\n')
    model = lambda rows: [{k: v for k, v in r.items() if not is_timing(k)} for r in rows]    # noqa: E731
    calm_out = work / "calm"
    run_sweep(read_spec(spec), calm_out, workers=2, fmu_dir=fmus)
    calm = model(read_csv(calm_out / "sweep.csv"))
    problems, kills = [], []
    for s in range(n):
        out = work / f"killed{s}"

        def killer(out=out):
            for after in (1, 4):
                deadline = time.monotonic() + 300
                while time.monotonic() < deadline and not (
                        (out / "journal.jsonl").exists() and len(read_journal(out / "journal.jsonl")[1]) >= after):
                    time.sleep(0.05)
                victims = _worker_processes()
                for p in victims:
                    p.kill()
                kills.append(len(victims))
                time.sleep(2.0)
        thread = threading.Thread(target=killer, daemon=True)
        thread.start()
        result = run_sweep(read_spec(spec), out, workers=2, fmu_dir=fmus)
        thread.join(timeout=60)
        rows = read_csv(out / "sweep.csv")
        if result["unfinished"] or [r["status"] for r in rows] != ["ok"] * 8:
            problems.append(f"sweep {s}: statuses {[r['status'] for r in rows]}, unfinished {result['unfinished']}")
        elif model(rows) != calm:
            problems.append(f"sweep {s}: the table differs from the undisturbed one")
    return {"sweeps": n, "workers_killed_per_round": kills, "problems": problems}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--signals", type=int, default=100)
    ap.add_argument("--group-signals", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--sweeps", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    work = Path(tempfile.mkdtemp(prefix="triwheel-faults-"))
    fmus = work / "fmus"
    subprocess.run(CLI + ["build", "--out", str(fmus)], check=True, capture_output=True)
    report = {}
    t0 = time.monotonic()
    for name, count, part in (("signals", args.signals, lambda: signals(args.signals, fmus, work, rng)),
                              ("group_signals", args.group_signals,
                               lambda: signals(args.group_signals, fmus, work, rng, group=True)),
                              ("first_runs", args.rounds, lambda: first_runs(args.rounds, work)),
                              ("sweep_kills", args.sweeps, lambda: sweep_kills(args.sweeps, fmus, work))):
        if count:
            report[name] = part()
            print(json.dumps({name: report[name]}), file=sys.stderr, flush=True)     # as each part ends
    report["wall_time_s"] = round(time.monotonic() - t0, 1)
    print(json.dumps(report, indent=2))
    bad = sum(len(v["problems"]) for v in report.values() if isinstance(v, dict))
    if bad:
        print(f"kept for inspection: {work}", file=sys.stderr)
    else:
        shutil.rmtree(work, ignore_errors=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
