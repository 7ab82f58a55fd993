"""Choose the membership functions of Fig. 5: tune on seeds 1-100, evaluate once on 10101-10200.

Fig. 5 (the membership functions of the kinematic compensator) did not survive in the
paper's text. This script closes the loop on Section V (10 cm / 5 deg sensor noise) for a
short list of named candidate readings that share Table I's rules (the ``[inference]`` and
``[rules]`` sections of the packaged ``components/data/table1.toml``) and differ only in
the membership functions of the inputs:

    tune      runs every candidate on the tuning seeds 1-100 and on the clean run
    evaluate  runs the candidates named by --candidates on the evaluation seeds 10101-10200,
              once: it refuses to run again over an existing evaluation record
    no-hysteresis  runs the candidates on the tuning seeds with the line of sight's hysteresis
              at the start switched off (plain atan2), to show which seeds then set off the
              wrong way

The numbers in docs/reconstruction.md come from (about 2 min per candidate and seed set,
one process):

    python orchestration/study/membership_search.py tune --out study-out
    python orchestration/study/membership_search.py evaluate --out study-out --candidates all

``--quick`` is a smoke check: 3 tuning seeds, and for ``evaluate`` 3 seeds that belong to
neither set (9001-9003), recorded under ``quick-*.json``. Results land in ``<out>/tuning.json`` and
``<out>/evaluation.json``
(per seed, plus the summary statistics printed as a table).
"""

import argparse
import datetime
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from triwheel.study.report.candidates import CANDIDATES, SIMPLICITY, rule_file_text
from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import section_v_system

TUNING_SEEDS = range(1, 101)
EVALUATION_SEEDS = range(10101, 10201)
#: --quick runs this many seeds of the tuning set, and for its evaluate step seeds of this
#: range, which belongs to neither set (a smoke check never sees an evaluation seed).
QUICK_SEEDS = 3
QUICK_EVALUATION_SEEDS = range(9001, 9001 + QUICK_SEEDS)
#: Targets on the evaluation seeds (second-half position RMS, noise on) and on the clean run.
TARGETS = {"median_m": 0.085, "p95_m": 0.13, "worst_m": 0.20, "clean_final_m": 0.005, "clean_rms_m": 0.02}
#: A run "sets off the wrong way" if, in the first WRONG_WAY_WINDOW_S seconds, the robot turns
#: clockwise (theta below -WRONG_WAY_TURN_DEG): the target starts straight behind it and the path
#: leaves the start towards +y, so the way round is anticlockwise; or if it never joins the path
#: (second-half RMS above WRONG_WAY_RMS_M).
WRONG_WAY_WINDOW_S = 5.0
WRONG_WAY_TURN_DEG = 10.0
WRONG_WAY_RMS_M = 0.5
#: Interval of the trajectory read for the wrong-way check [s] (the compensator's period).
TRACE_INTERVAL = 0.1


def _trace(csv_path, window):
    """time, theta of the first ``window`` seconds from a results.csv."""
    with open(csv_path) as f:
        header = f.readline().strip().split(",")
        it, ith = header.index("time"), header.index("Plant.theta")
        t, theta = [], []
        for line in f:
            row = line.split(",")
            if float(row[it]) > window + 1e-9:
                break
            t.append(float(row[it]))
            theta.append(float(row[ith]))
    return np.array(t), np.array(theta)


def run_one(rule_file, seed, work_dir) -> dict:
    """One Section V run: seed None = no noise. Returns the summary figures and the start's turn."""
    params = {"rule_file": str(rule_file)}
    if seed is not None:
        params.update(noise=True, seed=seed)
    system = section_v_system().with_parameters({"KinematicCompensator": params})
    result = run_system(system, work_dir, in_process=True, figures=False,
                        results_csv=True, record_interval=TRACE_INTERVAL)
    s = result.summary
    if s.get("status") != "ok":
        raise RuntimeError(f"{rule_file}, seed {seed}: run {s.get('status')}: {s.get('error')}")
    _, theta = _trace(Path(work_dir) / "results.csv", WRONG_WAY_WINDOW_S)
    min_theta = float(np.degrees(theta.min()))
    rms = s["position_error_rms_second_half_m"]
    return {"seed": seed, "rms_m": rms, "final_m": s["position_error_final_m"],
            "settle_s": s["settle_time_s"], "min_theta_start_deg": min_theta,
            "wrong_way": bool(min_theta < -WRONG_WAY_TURN_DEG or rms > WRONG_WAY_RMS_M)}


def statistics(runs: list) -> dict:
    """Median, 95th percentile and worst of the second-half RMS, and the wrong-way count."""
    rms = np.array([r["rms_m"] for r in runs])
    return {"seeds": len(runs), "median_m": float(np.median(rms)), "p95_m": float(np.percentile(rms, 95)),
            "worst_m": float(rms.max()), "worst_seed": runs[int(rms.argmax())]["seed"],
            "wrong_way": [r["seed"] for r in runs if r["wrong_way"]]}


def meets(noisy: dict, clean: dict) -> bool:
    """Whether a candidate meets every target."""
    return (noisy["median_m"] <= TARGETS["median_m"] and noisy["p95_m"] <= TARGETS["p95_m"]
            and noisy["worst_m"] <= TARGETS["worst_m"] and clean["final_m"] < TARGETS["clean_final_m"]
            and clean["rms_m"] < TARGETS["clean_rms_m"] and not noisy["wrong_way"] and not clean["wrong_way"])


def margin(noisy: dict, clean: dict) -> float:
    """The smallest relative margin to a target: (target - value) / target over all five."""
    values = {**{k: noisy[k] for k in ("median_m", "p95_m", "worst_m")},
              "clean_final_m": clean["final_m"], "clean_rms_m": clean["rms_m"]}
    return min((TARGETS[k] - v) / TARGETS[k] for k, v in values.items())


def choose(tuning: dict) -> str:
    """On the tuning seeds: of the simplest class that has candidates meeting the targets, the one
    with the widest margin (the likeliest to meet them on other seeds); if none meets them, the
    widest margin of all."""
    ok = [n for n in tuning if meets(tuning[n]["statistics"], tuning[n]["clean"])]
    pool = [n for n in ok if SIMPLICITY[n] == min(SIMPLICITY[m] for m in ok)] if ok else list(tuning)
    return max(pool, key=lambda n: margin(tuning[n]["statistics"], tuning[n]["clean"]))


def run_candidates(names, seeds, rule_dir, work_dir, with_clean, partial=None) -> dict:
    """Every candidate on every seed (one process, one run at a time); what is done so far is
    written to ``partial`` after each candidate."""
    out = {}
    for name in names:
        path = Path(rule_dir) / f"{name}.toml"
        path.write_text(rule_file_text(name))
        start = time.perf_counter()
        entry = {"description": CANDIDATES[name]["doc"]}
        if with_clean:
            entry["clean"] = run_one(path, None, work_dir)
        entry["runs"] = [run_one(path, seed, work_dir) for seed in seeds]
        entry["statistics"] = statistics(entry["runs"])
        out[name] = entry
        if partial is not None:
            partial.write_text(json.dumps(out, indent=1) + "\n")
        print(f"{name}: {len(seeds)} seeds in {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
    return out


def table(tuning: dict, evaluation: dict | None = None) -> str:
    """A Markdown table: both seed sets' statistics [cm], and the clean run."""
    head = "| candidate | tuning median / p95 / worst [cm] |"
    if evaluation:
        head += " evaluation median / p95 / worst [cm] |"
    head += " clean final [mm] | clean RMS [cm] | settle [s] |"
    rows = [head, "| " + " | ".join("---" for _ in range(head.count("|") - 1)) + " |"]

    def cells(st):
        return f"{100 * st['median_m']:.1f} / {100 * st['p95_m']:.1f} / {100 * st['worst_m']:.1f}"
    for name, entry in tuning.items():
        c = entry["clean"]
        row = f"| {name} | {cells(entry['statistics'])} |"
        if evaluation:
            row += f" {cells(evaluation[name]['statistics'])} |" if name in evaluation else " |"
        row += f" {1000 * c['final_m']:.1f} | {100 * c['rms_m']:.2f} | {c['settle_s']} |"
        rows.append(row)
    return "\n".join(rows)


def _git_commit():
    import subprocess
    try:
        return subprocess.run(["git", "-C", str(Path(__file__).parent), "rev-parse", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("step", choices=("tune", "evaluate", "no-hysteresis"))
    ap.add_argument("--out", type=Path, default=Path("membership-search"), help="directory of the JSON records")
    ap.add_argument("--candidates", default="all", help="comma-separated names, or all (default)")
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_SEEDS} seeds per set, a smoke check")
    args = ap.parse_args(argv)
    names = list(CANDIDATES) if args.candidates == "all" else args.candidates.split(",")
    unknown = [n for n in names if n not in CANDIDATES]
    if unknown:
        ap.error(f"unknown candidate {unknown[0]!r}: expected one of {', '.join(CANDIDATES)}")
    args.out.mkdir(parents=True, exist_ok=True)
    prefix = "quick-" if args.quick else ""
    tuning_path, evaluation_path = args.out / f"{prefix}tuning.json", args.out / f"{prefix}evaluation.json"
    with tempfile.TemporaryDirectory() as tmp:
        if args.step == "tune":
            seeds = list(TUNING_SEEDS)[:QUICK_SEEDS] if args.quick else list(TUNING_SEEDS)
            tuning = json.loads(tuning_path.read_text()) if tuning_path.exists() else {}
            tuning.update(run_candidates(names, seeds, tmp, Path(tmp) / "run", with_clean=True))
            tuning = {n: tuning[n] for n in CANDIDATES if n in tuning}      # the order of CANDIDATES
            tuning_path.write_text(json.dumps(tuning, indent=1) + "\n")
            print(table(tuning))
            print(f"\nchosen on the tuning seeds: {choose(tuning)}")
            return 0
        if args.step == "no-hysteresis":
            from triwheel.components import compensator
            compensator.LOS_BEHIND_BAND = 0.0               # |atan2| <= pi always: plain atan2
            seeds = list(TUNING_SEEDS)[:QUICK_SEEDS] if args.quick else list(TUNING_SEEDS)
            plain = run_candidates(names, seeds, tmp, Path(tmp) / "run", with_clean=True)
            (args.out / f"{prefix}no-hysteresis.json").write_text(json.dumps(plain, indent=1) + "\n")
            for name, entry in plain.items():
                turned = [r["seed"] for r in entry["runs"] if r["min_theta_start_deg"] < -WRONG_WAY_TURN_DEG]
                print(f"{name}, plain atan2: wrong way {entry['statistics']['wrong_way']}, turned clockwise "
                      f"{turned}, clean {entry['clean']['wrong_way']}")
            return 0
        if not tuning_path.exists():
            ap.error(f"{tuning_path} is missing: run the tune step first")
        if evaluation_path.exists():
            ap.error(f"{evaluation_path} exists: the evaluation seeds are run once (delete it to run them again)")
        tuning = json.loads(tuning_path.read_text())
        chosen = choose(tuning)                     # fixed before any evaluation seed runs
        seeds = list(QUICK_EVALUATION_SEEDS) if args.quick else list(EVALUATION_SEEDS)
        started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        print(f"chosen on the tuning seeds: {chosen}; now the evaluation seeds {seeds[0]}-{seeds[-1]}",
              file=sys.stderr, flush=True)
        evaluation = run_candidates([n for n in names if n in tuning], seeds, tmp, Path(tmp) / "run",
                                    with_clean=False, partial=args.out / f"{prefix}evaluation.partial.json")
    record = {"chosen_on_tuning_seeds": chosen, "started_utc": started, "git_commit": _git_commit(),
              "seeds": [seeds[0], seeds[-1]], "candidates": evaluation,
              "chosen_meets_targets": meets(evaluation[chosen]["statistics"], tuning[chosen]["clean"])}
    evaluation_path.write_text(json.dumps(record, indent=1) + "\n")
    print(table(tuning, evaluation))
    print(f"\nchosen on the tuning seeds: {chosen}; meets the targets on the evaluation seeds: "
          f"{record['chosen_meets_targets']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
