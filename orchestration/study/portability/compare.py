"""``triwheel compare [SYSTEM]``: one system in every co-simulation engine installed here, side by side.

The engines: triwheel's own master in its two couplings (``sampled`` and ``jacobi``, each FMU at
its own rate), and the exported bundle (``triwheel export``) in libcosim, Ecos and FMPy's SSP
master (``fmpy.ssp.simulate_ssp``), each run by the bundle's ``run_engine.py`` in a process of
its own. Every run is scored the same way, against the reference path computed here from the
system's planner parameters (not from what an engine recorded): final and second-half RMS
position error, settle time, wall time, steps per FMU. Each row also names the delay its
coupling adds to the two loops of the hierarchy (torque: controller to plant; reference:
compensator to controller), which is what the differences come from (docs/coupling.md).
Writes ``OUT/compare.json``, ``OUT/compare.md`` (the table) and ``OUT/compare.png`` (overlaid
trajectories and position errors).
"""

import importlib.util
import json
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import BadUsageError
from ..outputs import save_figure, write_json, write_text
from ..section_v.scenario import COMPENSATOR, CONTROLLER, PLANT
from ..text import number

ENGINES = ("sampled", "jacobi", "libcosim", "ecos", "fmpy-ssp")
#: Seconds an engine may take before it counts as failed (a 45 s run takes ~10 s in Ecos here).
ENGINE_TIMEOUT_S = 900
#: Seconds between two looks at an engine's results.csv for its progress.
PROGRESS_POLL_S = 0.25


def why_unavailable(engine: str) -> str:
    """'' if the engine can run here, else why not."""
    if engine == "libcosim" and importlib.util.find_spec("libcosimpy") is None:
        return "libcosimpy is not installed (pip install libcosimpy)"
    if engine == "ecos":
        if importlib.util.find_spec("ecospy") is None:
            return "ecospy is not installed (pip install ecospy)"
        import ctypes
        try:
            ctypes.CDLL("libtbb.so.12")
        except OSError:
            return "Ecos needs libtbb.so.12 (apt-get install libtbb12)"
    return ""


def _steps(system) -> dict:
    return {c.name: c.step_size for c in system.components}


def coupling_delays(engine: str, own: dict, exported: dict, base: float) -> dict:
    """The delay each coupling adds to the torque (controller -> plant) and reference
    (compensator -> controller) loops [s]: zero for sampled; one communication step of the
    producer for the Jacobi-type engines (libcosim's fixed step, FMPy's single step, and Ecos,
    which moves values at every base step)."""
    if engine == "sampled":
        return {"torque": 0.0, "reference": 0.0}
    if engine == "jacobi":
        steps = own
    elif engine in ("ecos", "fmpy-ssp"):
        steps = {name: base for name in exported}
    else:
        steps = exported
    return {"torque": steps.get(CONTROLLER), "reference": steps.get(COMPENSATOR)}


def steering_time_constant(system) -> float:
    """I_m / K_s2 of the system [s]: the time constant of the steering loop the torque closes
    (I_m of the true plant, K_s2 of the controller)."""
    from ...fmus.documentation import steering_time_constant as of_values
    params = {c.kind: c.parameters for c in system.components}
    return of_values(params.get(PLANT), params.get(CONTROLLER))


def explanation(delay: dict, tau_steer: float) -> str:
    """What the coupling's delays predict for the loop."""
    torque, reference = delay.get("torque"), delay.get("reference")
    if torque is None:
        return ""
    if torque == 0.0 and reference == 0.0:
        return "no added delay: the paper's sampled-data loop"
    verdict = ("longer than" if torque > tau_steer else "shorter than")
    outcome = "the steering loop is unstable" if torque > tau_steer else "stable"
    late = f"reference {reference * 1e3:.3g} ms late" if reference is not None else "no compensator"
    return (f"torque {torque * 1e3:.3g} ms late, {verdict} the steering time constant I_m/K_s2 = "
            f"{tau_steer * 1e3:.3g} ms: {outcome}; {late}")


def score(data, planner, sample_period: float, t_start: float, t_end: float) -> dict:
    """Position errors of a run against the reference path, at the compensator's sample instants
    (the rows whose time is t_start + k * sample_period) and scored as every run is
    (``metrics.position_figures``); also the error at every row, for the figure."""
    import numpy as np

    from ..section_v.metrics import position_figures
    t = data["time"]
    ref = np.array([_xy(planner, float(x)) for x in t])
    err = np.hypot(data[f"{PLANT}.x_r"] - ref[:, 0], data[f"{PLANT}.y_r"] - ref[:, 1])
    k = (t - t_start) / sample_period
    at_samples = np.abs(k - np.round(k)) <= 1e-6
    return {**position_figures(t[at_samples], err[at_samples], t_start, t_end), "error_series": err}


def _xy(planner, t):
    ref = planner.reference(t)
    return ref.x_rd, ref.y_rd


def _run_triwheel(system, coupling, out, t_end, library, progress) -> dict:
    from ..section_v.run import run_system
    result = run_system(system, out, t_end=t_end, coupling=coupling, library=library, figures=False,
                        progress=progress)
    s = result.summary
    return {"status": s["status"], "error": s.get("error"), "wall_time_s": s["wall_time_s"],
            "t_reached_s": s["t_reached_s"], "steps": s["steps"]}


def _run_bundle(bundle, engine, out, t_start, t_end, progress) -> dict:
    """The bundle's runner for ``engine`` in its own process; its progress from the rows it has written."""
    from ...core.recorder import last_row_time
    cmd = [sys.executable, str(bundle.runner), engine, "--out", str(out), "--t-end", repr(t_end)]
    with tempfile.TemporaryFile() as stderr:            # a file: a chatty engine cannot fill a pipe and stall
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=stderr, cwd=bundle.out_dir)
        deadline = time.monotonic() + ENGINE_TIMEOUT_S
        try:
            while proc.poll() is None:
                if time.monotonic() > deadline:
                    proc.kill()
                    proc.wait()
                    return {"status": "failed", "error": f"no result after {ENGINE_TIMEOUT_S} s"}
                reached = last_row_time(out / "results.csv")
                if reached is not None:
                    progress.update(reached - t_start, t_end - t_start)
                time.sleep(PROGRESS_POLL_S)
        finally:
            if proc.poll() is None:                     # interrupted: the engine goes too
                proc.kill()
                proc.wait()
        stderr.seek(0)
        err = stderr.read().decode("utf-8", "replace")
    path = out / "summary.json"
    if not path.is_file():
        last = (err.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
        return {"status": "failed", "error": f"{engine} ended without a result ({last})"}
    s = json.loads(path.read_text())
    if proc.returncode < 0:
        s["exit"] = f"signal {-proc.returncode} after the results were written"
    return s


def compare(system, out_dir: Path, engines=ENGINES, t_end=None, log=print, library=None,
            progress: Callable[[str], Any] | None = None) -> dict:
    """Run ``system`` (FMU sources that are files) in each of ``engines`` (those installed) and write
    the comparison into ``out_dir``, a folder the caller owns; each engine's folder in it is
    emptied before the engine runs, so no earlier run's files can stand for this one's.
    ``progress(engine)``: a progress display for that engine's run (default: none)."""
    from ...components.compensator import KinematicCompensator
    from ...components.configure import BUILDERS
    from ...core.recorder import read_results
    from ...core.ssp import read_system
    from ..progress import SILENT
    from ..section_v.metrics import SETTLE_THRESHOLD_M
    from ..section_v.run import fmu_library
    from .export import export_bundle
    out_dir = Path(out_dir).absolute()       # the engines run in the bundle's folder
    t_end = t_end or system.stop_time
    comp = next((c for c in system.components if c.kind == COMPENSATOR), None)
    if comp is None:
        raise BadUsageError(f"{system.origin}: compare scores against the compensator's reference path, "
                            f"and the system has no {COMPENSATOR}")
    compensator = BUILDERS[COMPENSATOR](dict(comp.parameters))
    assert isinstance(compensator, KinematicCompensator)
    planner, sample_period = compensator.planner, compensator.params.sample_period
    library = library or fmu_library()
    bundle_dir = _emptied(out_dir / "bundle")
    bundle = export_bundle(system, bundle_dir, library)
    exported, _ = read_system(bundle.ssp)
    rows, series = [], {}
    tau_steer = steering_time_constant(system)
    for engine in engines:
        why = why_unavailable(engine)
        row = {"engine": engine}
        if why:
            row.update(status="not run", error=why)
            rows.append(row)
            log(f"{engine}: not run ({why})")
            continue
        log(f"{engine}: running ...")
        run_out = _emptied(out_dir / engine)
        shown = progress(engine) if progress is not None else SILENT
        try:
            if engine in ("sampled", "jacobi"):
                row.update(_run_triwheel(system, engine, run_out, t_end, library, shown))
            else:
                row.update(_run_bundle(bundle, engine, run_out, system.start_time, t_end, shown))
        finally:
            shown.close()
            if "steps" not in row and row.get("t_reached_s") is not None:    # one step per communication step
                span = row["t_reached_s"] - system.start_time
                row["steps"] = {n: round(span / row.get("step_s", h)) for n, h in _steps(exported).items()}
        row["delay_s"] = coupling_delays(engine, _steps(system), _steps(exported), system.base_step)
        row["explanation"] = explanation(row["delay_s"], tau_steer)
        csv = run_out / "results.csv"
        if csv.is_file() and csv.stat().st_size:
            data = read_results(csv)
            if len(data):
                scored = score(data, planner, sample_period, system.start_time, t_end)
                ended = row.get("t_reached_s") if row["status"] != "ok" else None
                series[engine] = (data["time"], data[f"{PLANT}.x_r"], data[f"{PLANT}.y_r"], scored.pop("error_series"),
                                  ended)
                row.update(scored)
        rows.append(row)
    report = {"system": system.origin, "t_end_s": t_end, "settle_threshold_m": SETTLE_THRESHOLD_M,
              "exported_step_sizes_s": _steps(exported), "own_step_sizes_s": _steps(system), "rows": rows}
    write_json(out_dir / "compare.json", report)
    write_text(out_dir / "compare.md", table(rows) + "\n")
    if series:
        figure(series, planner, t_end, out_dir / "compare.png")
    return report


def _emptied(folder: Path) -> Path:
    """``folder``, made anew (empty) inside the compare's own folder."""
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    return folder


def _initials(name: str) -> str:
    return "".join(ch for ch in name if ch.isupper()) or name


def table(rows) -> str:
    """The comparison as a Markdown table."""
    lines = ["| engine | status | final [cm] | RMS 2nd half [cm] | settle [s] | wall [s] | steps per FMU | "
             "what the coupling predicts |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        steps = ", ".join(f"{_initials(n)} {v}" for n, v in (r.get("steps") or {}).items()) or "-"
        why = " ".join(str(r.get("error") or "").split()).replace("|", "\\|")     # a "|" would end the cell
        status = r["status"] if r["status"] == "ok" else f"{r['status']}: {why}"[:90]
        lines.append(f"| {r['engine']} | {status} | {number(r.get('position_error_final_m'), 3, scale=100)} | "
                     f"{number(r.get('position_error_rms_second_half_m'), 3, scale=100)} | "
                     f"{number(r.get('settle_time_s'), 3)} | {number(r.get('wall_time_s'), 3)} | {steps} | "
                     f"{r.get('explanation', '')} |")
    return "\n".join(lines)


def figure(series: dict, planner, t_end: float, path: Path) -> None:
    """Trajectories over the reference path, and the position error against time (log scale). A run
    that ended early is drawn dashed and on top, with a cross where it ended (a short diverging
    run would otherwise hide under the others)."""
    import matplotlib
    import numpy as np
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..log_ticks import readable_log_axis
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12.5, 5.5))
    ts = np.linspace(0.0, t_end, 901)
    ref = np.array([_xy(planner, float(t)) for t in ts])
    ax.plot(ref[:, 0], ref[:, 1], "k-", lw=1.4, label="reference path")
    for engine, (t, x, y, err, ended) in series.items():
        ok = np.isfinite(x) & np.isfinite(y) & (np.abs(x) < 1e3) & (np.abs(y) < 1e3)
        label = engine if ended is None else f"{engine} (ended at {number(ended, 3)} s)"
        style = {"lw": 1.2, "alpha": 0.8} if ended is None else {"lw": 2.0, "ls": "--", "zorder": 5}
        line, = ax.plot(x[ok], y[ok], label=label, **style)
        ax2.semilogy(t, np.clip(err, 1e-4, None), label=label, color=line.get_color(), **style)
        if ended is not None and ok.any():
            last = np.nonzero(ok)[0][-1]
            ax.plot(x[last], y[last], "x", ms=9, mew=2, color=line.get_color(), zorder=6)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8)
    ax.set_title("trajectories")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("position error [m] (log)")
    ax2.set_title("distance to the reference position")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(fontsize=8)
    readable_log_axis(ax2)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
