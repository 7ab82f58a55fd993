"""Choose the gains of the two baseline kinematic laws on tuning seeds, by a rule fixed beforehand.

The baselines take the fuzzy compensator's place (``KinematicCompensator.law``), with the paper's
output scaling and eqs. (33)-(34) kept (``components/compensator.py``):

    proportional  dv = sat(k_v xi_e), dw = sat(k_w eta_e + k_th sin theta_e)
    kanayama      Kanayama et al. (1990): Delta v = v_d (cos theta_e - 1) + K_x xi_e,
                  Delta omega = v_d (K_y eta_e + K_theta sin theta_e), normalised and clipped

The rule, fixed before any run (the membership functions' rule, ``membership_search.choose``):
run every grid point on the clean Section V run and on the tuning seeds TUNING_SEEDS (the first
20 of the membership functions' tuning seeds 1-100); of the grid points meeting every target of
``membership_search.TARGETS`` (noisy median, 95th percentile and worst of the second-half RMS,
clean final error and RMS, no run setting off the wrong way), take the one with the widest
relative margin to its nearest target; if none meets them, the widest margin of all. For
Kanayama's law K_y = K_theta^2 / 4, the critical damping of the linearised lateral error that
Kanayama et al. recommend, so its grid has two axes.

No seed of ``triwheel report``'s held-out range is run here. The chosen gains are written to
``components/data/baseline_gains.toml`` (the components' defaults), every grid point's figures
to ``<out>/baseline-tuning.json``:

    python tests/research/baseline_search.py --out baseline-search

``--quick`` is a smoke check (2 grid points per law, 2 seeds) that writes no gains file.
"""

import argparse
import datetime
import itertools
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from membership_search import TARGETS, WRONG_WAY_RMS_M, WRONG_WAY_TURN_DEG, WRONG_WAY_WINDOW_S, margin, meets

from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import section_v_system

#: The tuning seeds: the first 20 of the membership functions' tuning seeds 1-100.
TUNING_SEEDS = range(1, 21)
#: The grids [1/m, 1/m, 1]: each axis doubles from a gain that barely corrects to one that saturates
#: at a few metres (dv = 1 at xi_e = 1 / k_v).
PROPORTIONAL_GRID = {"k_v": (0.05, 0.1, 0.2, 0.4), "k_w": (0.05, 0.1, 0.2, 0.4), "k_th": (0.125, 0.25, 0.5, 1.0)}
#: [1/s, 1/m]; K_y = K_theta^2 / 4 [1/m^2].
KANAYAMA_GRID = {"K_x": (0.125, 0.25, 0.5, 1.0), "K_theta": (0.5, 1.0, 2.0, 4.0)}
GAINS_FILE = Path(__file__).parents[2] / "components" / "data" / "baseline_gains.toml"
#: Interval of the recorded trajectory [s] (the compensator's samples; the start's turn is read off it).
TRACE_INTERVAL = 0.1


def grid_points(law):
    """Every grid point of a law as {gain: value}."""
    if law == "proportional":
        names = list(PROPORTIONAL_GRID)
        return [dict(zip(names, v, strict=True)) for v in itertools.product(*PROPORTIONAL_GRID.values())]
    return [{"K_x": kx, "K_y": kt * kt / 4.0, "K_theta": kt}
            for kx, kt in itertools.product(KANAYAMA_GRID["K_x"], KANAYAMA_GRID["K_theta"])]


def run_one(job):
    """One Section V run (in process) of a law with gains; seed None = no noise."""
    law, gains, seed = job
    params = {"law": law, **gains}
    if seed is not None:
        params.update(noise=True, seed=seed)
    system = section_v_system().with_parameters({"KinematicCompensator": params})
    result = run_system(system, None, in_process=True, figures=False, record_interval=TRACE_INTERVAL,
                        keep_results=True)
    s = result.summary
    if s.get("status") != "ok":
        return {"seed": seed, "rms_m": float("inf"), "final_m": float("inf"), "settle_s": None,
                "min_theta_start_deg": None, "wrong_way": True, "error": s.get("error")}
    rows = result.results
    start = rows["time"] <= WRONG_WAY_WINDOW_S + 1e-9
    min_theta = float(np.degrees(rows["Plant.theta"][start].min()))
    rms = s["position_error_rms_second_half_m"]
    return {"seed": seed, "rms_m": rms, "final_m": s["position_error_final_m"], "settle_s": s["settle_time_s"],
            "min_theta_start_deg": min_theta,
            "wrong_way": bool(min_theta < -WRONG_WAY_TURN_DEG or rms > WRONG_WAY_RMS_M)}


def statistics(runs):
    rms = np.array([r["rms_m"] for r in runs])
    return {"seeds": len(runs), "median_m": float(np.median(rms)), "p95_m": float(np.percentile(rms, 95)),
            "worst_m": float(rms.max()), "wrong_way": [r["seed"] for r in runs if r["wrong_way"]]}


def choose(entries):
    """The rule: of the points meeting every target, the widest margin; else the widest margin of all."""
    ok = [e for e in entries if meets(e["statistics"], e["clean"])]
    return max(ok or entries, key=lambda e: margin(e["statistics"], e["clean"]))


def gains_text(chosen, seeds, started):
    lines = ["# Gains of the baseline kinematic laws (components/compensator.py: law = proportional, kanayama).",
             "# Written by tests/research/baseline_search.py: chosen on the clean Section V run and noise seeds "
             f"{seeds[0]}-{seeds[-1]}",
             "# (tuning seeds only) by the rule in its docstring and docs/baselines.md; "
             f"run {started}.", ""]
    for law, entry in chosen.items():
        st, cl = entry["statistics"], entry["clean"]
        lines += [f"[{law}]", f"meets_targets = {'true' if entry['meets'] else 'false'}",
                  f"margin = {entry['margin']!r}",
                  f"tuning_median_m = {st['median_m']!r}", f"tuning_p95_m = {st['p95_m']!r}",
                  f"tuning_worst_m = {st['worst_m']!r}", f"clean_final_m = {cl['final_m']!r}",
                  f"clean_rms_m = {cl['rms_m']!r}", "", f"[{law}.gains]"]
        lines += [f"{k} = {v!r}" for k, v in entry["gains"].items()] + [""]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("baseline-search"), help="directory of the JSON record")
    ap.add_argument("--quick", action="store_true", help="2 grid points per law and 2 seeds; no gains file")
    ap.add_argument("--processes", type=int, default=2, help="worker processes (default 2)")
    args = ap.parse_args(argv)
    seeds = list(TUNING_SEEDS)[:2] if args.quick else list(TUNING_SEEDS)
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    record, chosen = {"seeds": [seeds[0], seeds[-1]], "targets": TARGETS, "started_utc": started}, {}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.processes) as pool:
        for law in ("proportional", "kanayama"):
            points = grid_points(law)[:2] if args.quick else grid_points(law)
            jobs = [(law, g, seed) for g in points for seed in [None, *seeds]]
            results = list(pool.map(run_one, jobs, chunksize=4))
            entries = []
            for i, gains in enumerate(points):
                runs = results[i * (len(seeds) + 1):(i + 1) * (len(seeds) + 1)]
                entry = {"gains": gains, "clean": runs[0], "runs": runs[1:], "statistics": statistics(runs[1:])}
                entry["meets"] = meets(entry["statistics"], entry["clean"])
                entry["margin"] = margin(entry["statistics"], entry["clean"])
                entries.append(entry)
            chosen[law] = choose(entries)
            record[law] = entries
            print(f"{law}: {len(points)} grid points, chosen {chosen[law]['gains']} (meets the targets: "
                  f"{chosen[law]['meets']}, margin {chosen[law]['margin']:.3f}); {time.perf_counter() - t0:.0f} s",
                  file=sys.stderr, flush=True)
    record["chosen"] = {law: e["gains"] for law, e in chosen.items()}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{'quick-' if args.quick else ''}baseline-tuning.json").write_text(json.dumps(record, indent=1) + "\n")
    if not args.quick:
        GAINS_FILE.write_text(gains_text(chosen, seeds, started))
    return 0


if __name__ == "__main__":
    sys.exit(main())
