"""How long many runs take on this machine: measured now, for a dry run's estimate."""

import os

#: Simulated seconds of the in-process run of Section V that measures this machine's speed.
PROBE_T_END = 2.0
#: An FMU run's step loop over the in-process loop's: the median of five interleaved pairs of
#: 45 s runs, measured 2026-12-20 on 2 shared cores (load average 3): 1.40.
FMU_OVER_IN_PROCESS = 1.4
#: Seconds a sweep's worker spends on one run besides its step loop (instantiating three FMUs,
#: the summary), measured 2026-12-20 on 2 cores at 0.3-0.6 s; the upper end.
START_UP_S = 0.6


def seconds_per_simulated_second() -> float:
    """Wall seconds the in-process Section V loop takes per simulated second here, now (the
    loop's own time: the imports and the set-up of the probe are not a run's)."""
    from ..section_v.run import run_system
    from ..section_v.scenario import section_v_system
    result = run_system(section_v_system(), None, t_end=PROBE_T_END, in_process=True)
    return float(result.summary["wall_time_s"]) / PROBE_T_END


def estimate_text(runs: int, t_end: float, workers: int | None = None) -> str:
    """'about N minutes on W workers' for ``runs`` runs of ``t_end`` simulated seconds, and how."""
    workers = max(1, min(workers or os.cpu_count() or 1, runs))
    rate = seconds_per_simulated_second()
    per_run = t_end * rate * FMU_OVER_IN_PROCESS + START_UP_S
    total = runs * per_run / workers
    shown = f"{total / 60:.1f} min" if total >= 120 else f"{total:.0f} s"
    return (f"estimate: about {shown} on {workers} worker(s): {per_run:.1f} s a run ({t_end:g} s simulated; this "
            f"machine runs the loop at {1 / rate:.0f} x real time, measured now in process over {PROBE_T_END:g} s, "
            f"x {FMU_OVER_IN_PROCESS} through the FMUs, plus {START_UP_S} s of start-up a run)")
