"""The execution: owns the slaves, the clock and the observers, and carries out a coupling's plans.

Time is t_k = t_0 + k * h_base with an integer k. A slave with step factor n communicates when
k % n == 0 (or less often where steps are merged, see :class:`Execution`). What happens at a
tick, in which order, is the coupling's :class:`~.couplings.TickPlan`; this module only reads
outputs (lazily, when they changed), sets inputs, steps, times the calls, names failures, and
shows observers the published outputs. Observers only read.
"""

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from math import isfinite
from time import perf_counter, process_time
from typing import Any, Protocol

from .couplings import COUPLINGS, TickPlan
from .errors import BadSystemError, SimulationError, SlaveFailure
from .slave import CRITICAL
from .system import System, whole_steps
from .wiring import Wiring


class Observer(Protocol):
    """Sees the published outputs every ``every`` ticks (read only)."""

    every: int

    def observe(self, k: int, t: float, values: list[list[float]]) -> None: ...


#: progress(tick reached, stop tick)
Progress = Callable[[int, int], None]


@dataclass
class RunStats:
    """What a run did: ticks reached, steps and seconds inside each slave, wall time."""

    ticks: int
    steps: dict[str, int]              # own steps of each slave (of its declared step size)
    component_time_s: dict[str, float]  # seconds spent inside each slave's calls
    wall_time_s: float
    do_step_calls: dict[str, int]      # doStep calls (fewer than steps where steps were merged)
    cpu_time_s: float        # CPU seconds of this process over the run (less noisy than wall time)


class Execution:
    """Runs the slaves of a :class:`~.system.System` with a coupling (``"sampled"`` or ``"jacobi"``).

    ``coalesce`` (default on) lets a slave whose inputs are held and whose outputs nobody reads
    for several of its steps take them as one longer step: its step is the greatest common
    divisor of lcm(own step, other's step) over every slave it exchanges values with, and of
    lcm(own step, recording interval) when recorded. Only slaves that declare
    ``capabilities.step_invariant`` are merged, so results stay bit-identical.
    """

    def __init__(self, system: System, slaves: Mapping[str, Any], coupling: str = "sampled", coalesce: bool = True):
        if coupling not in COUPLINGS:
            raise BadSystemError(f"coupling {coupling!r} is not one of {', '.join(COUPLINGS)}")
        self.system, self.coalesce = system, coalesce
        factors = system.step_factors()
        self.wiring = Wiring(system, slaves)
        self.coupling = COUPLINGS[coupling](self.wiring)
        self.names, self.slaves, self.outputs = self.wiring.names, self.wiring.slaves, self.wiring.outputs
        self.factors = [factors[n] for n in self.names]
        n = len(self.slaves)
        self.values: list[list[float]] = [[] for _ in range(n)]
        self._stale = [True] * n
        # per end slave: the values of each group
        self._held: list[list[tuple[float, ...]]] = [[()] * len(g) for g in self.wiring.groups]
        self.steps, self.calls, self.busy = [0] * n, [0] * n, [0.0] * n
        self.stats: RunStats | None = None
        self.comm: list[int] = []
        self._k = 0

    def communication_factors(self, record_every: int | None = None, total: int | None = None) -> list[int]:
        """Each slave's step in base ticks: its own factor, or the merged one (see the class docstring)."""
        if not self.coalesce:
            return list(self.factors)
        out = []
        for i, n in enumerate(self.factors):
            if not self.slaves[i].capabilities.step_invariant:
                out.append(n)
                continue
            periods = [math.lcm(n, self.factors[j]) for j in self.wiring.neighbours[i] if j != i]
            if record_every is not None:
                periods.append(math.lcm(n, record_every))
            g = math.gcd(*periods) if periods else max(n, total or n)
            out.append(max(n, g))
        return out

    # -- one slave call, timed and with errors named ---------------------------
    def _call(self, i: int, what: str, t: float, fn: Callable[..., Any], *args: Any) -> Any:
        t0 = perf_counter()
        try:
            out = fn(*args)
        except SimulationError:
            raise
        except Exception as exc:  # noqa: BLE001 - every failure of a slave is reported with its name and time
            raise SimulationError(self.names[i], what, t, str(exc)) from exc
        self.busy[i] += perf_counter() - t0
        return out

    def _fetcher(self) -> Callable[[int, float], list[float]]:
        """fetch(i, t): get slave i's outputs (they changed since last read), timed, checked and
        published. A closure over the loop's lists: it runs twice per tick."""
        getters = [s.get_outputs for s in self.slaves]
        busy, values, stale, names, clock = self.busy, self.values, self._stale, self.names, perf_counter

        def fetch(i: int, t: float) -> list[float]:
            c0 = clock()
            try:
                vals: list[float] = getters[i]()
            except SimulationError:
                raise
            except Exception as exc:  # noqa: BLE001 - every failure of a slave is reported with its name and time
                raise SimulationError(names[i], "get outputs", t, str(exc)) from exc
            busy[i] += clock() - c0
            if not isfinite(sum(vals)):                  # one C call; NaN and inf propagate through a sum
                self._check_finite(i, vals, t)
            values[i] = vals
            stale[i] = False
            return vals
        return fetch

    def _check_finite(self, i: int, vals: Sequence[float], t: float) -> None:
        """Raise naming the first connected output that is NaN or infinite (unconnected ones may be anything)."""
        for p in self.wiring.connected[i]:
            if not isfinite(vals[p]):
                raise SimulationError(self.names[i], "get outputs", t,
                                      f"output {self.outputs[i][p]} = {vals[p]!r} is not finite")

    def stop_tick(self, t_end: float) -> int:
        """The tick of ``t_end``; raise if it is not a whole number of steps of every slave."""
        h, t0 = self.system.base_step, self.system.start_time
        if not isfinite(t_end) or not t_end > t0:
            raise BadSystemError(f"stop time {t_end!r} s must be finite and after the start time {t0!r} s")
        K = whole_steps(t_end - t0, h)
        if K is None:
            raise BadSystemError(f"stop time {t_end!r} s is not a positive whole number of base steps "
                                 f"{h!r} s after the start time {t0!r} s")
        for i, n in enumerate(self.factors):
            if K % n:
                raise BadSystemError(f"stop time {t_end!r} s is not a whole number of steps of component "
                                     f"{self.names[i]} (step {n * h!r} s)")
        return K

    def run(self, t_end: float, observers: Sequence[Observer] = (), progress: Progress | None = None) -> RunStats:
        """Initialise, then step until t_end (a whole number of base steps).

        Each observer has ``every`` (ticks) and ``observe(k, t, values)``; it sees the
        published outputs of every slave at the ticks that are multiples of ``every``
        (``values`` is the execution's own list, changed at the next tick: copy what you keep).
        The run is one critical section (``core.slave``): a signal is raised by an observer
        (a checkpoint of the application's), not inside a slave's call.
        """
        t0 = self.system.start_time
        K = self.stop_tick(t_end)
        record = math.gcd(*[o.every for o in observers]) if observers else None
        comm = [math.gcd(c, K) for c in self.communication_factors(record, K)]   # no step past t_end
        self.comm = comm
        wall0, cpu0 = perf_counter(), process_time()
        self._k = 0                                         # the tick reached (set by _loop)
        try:
            with CRITICAL:
                for i in self.coupling.order:               # initialisation in visiting order
                    self._call(i, "initialize", t0, self.slaves[i].initialize, t0)
                self._loop(K, comm, record, list(observers), progress)
        finally:
            names = self.names
            self.stats = RunStats(self._k, dict(zip(names, self.steps, strict=True)),
                                  dict(zip(names, self.busy, strict=True)), perf_counter() - wall0,
                                  dict(zip(names, self.calls, strict=True)), process_time() - cpu0)
        return self.stats

    def _loop(self, K: int, comm: list[int], record: int | None, observers: list[Observer],
              progress: Progress | None) -> None:
        """The ticks 0 .. K: read, feed, record, step. The hot loop: slave calls are timed inline,
        and an error is named after the call it came from (``doing``)."""
        h, t0 = self.system.base_step, self.system.start_time
        n = len(self.slaves)
        coupling = self.coupling
        refeed, restep = coupling.refresh_after_feed, coupling.refresh_after_step
        every = max(1, K // 200)
        stride = math.gcd(*comm, *([record] if record else []))    # no tick in between has work
        period = math.lcm(*comm, *([record] if record else []))    # the plans repeat after it
        plans: dict[int, TickPlan] = {}
        stale, values, held_all, busy = self._stale, self.values, self._held, self.busy
        steps, calls = self.steps, self.calls
        calls_before = list(calls)
        step_size = [c * h for c in comm]                             # of each doStep call
        own_steps = [c // f for c, f in zip(comm, self.factors, strict=True)]       # own steps in each call
        fetch = self._fetcher()
        steppers = [s.do_step for s in self.slaves]
        set_all = [s.set_inputs for s in self.slaves]
        set_some = [getattr(s, "set_some_inputs", _all_inputs_only) for s in self.slaves]
        clock, chain = perf_counter, itertools.chain.from_iterable
        # each slave's outputs as of its last communication point: what a row at t_k shows
        # (a slave that has stepped past t_k has no value for t_k to give)
        snap: list[list[float]] = []
        snapped = False
        doing: tuple[int, str] | None = None
        t, k = t0, 0                             # (slave, call) under way, for the error
        setting = [(i, "set inputs") for i in range(n)]
        watching = [(obs.every, obs.observe) for obs in observers]
        stepping = [(i, "doStep") for i in range(n)]
        try:
            for k in itertools.chain((0,), range(0, K, stride), (K,)):
                initial = not snapped       # tick 0 is visited twice: first to set every input, then as a tick
                t = t0 + k * h
                if initial:
                    due, first, feeds = coupling.initial_plan(comm)
                else:
                    plan = plans.get(k % period)
                    if plan is None:
                        plan = plans[k % period] = coupling.plan(k, comm)
                    due, first, feeds = plan
                for src in first:                             # end-of-step values, before anyone is fed
                    if stale[src]:
                        fetch(src, t)
                for i, moves, setter, positions, sent, alone in feeds:
                    held = held_all[i]
                    for g, src, pick in moves:
                        held[g] = pick(fetch(src, t) if stale[src] else values[src])
                    if setter is not None:
                        vals = held[alone] if alone is not None else list(chain([held[g] for g in sent]))
                        doing = setting[i]
                        c0 = clock()
                        if positions is None:
                            set_all[i](vals)
                        else:
                            set_some[i](positions, vals)
                        busy[i] += clock() - c0
                        doing = None
                    if initial or refeed[i]:
                        stale[i] = True
                if initial:
                    snap, snapped = list(values), True
                    continue
                if record is not None:
                    for i in due:
                        snap[i] = fetch(i, t) if stale[i] else values[i]
                    if k % record == 0 or k == K:
                        for obs_every, observe in watching:
                            if k % obs_every == 0 or k == K:
                                observe(k, t, snap)
                if k == K:
                    break
                for i in due:
                    doing = stepping[i]
                    c0 = clock()
                    steppers[i](t, step_size[i])
                    busy[i] += clock() - c0
                    doing = None
                    calls[i] += 1
                    if restep[i]:
                        stale[i] = True
                if progress is not None and k % every < stride:
                    progress(k + stride, K)
        except SimulationError:
            raise
        except Exception as exc:  # noqa: BLE001 - every failure of a slave is reported with its name and time
            if doing is None:
                raise
            raise SimulationError(self.names[doing[0]], doing[1], t, str(exc)) from exc
        finally:
            self._k = k                                       # the tick reached (RunStats.ticks)
            for i in range(n):                                # own steps: own_steps[i] in each call
                steps[i] += (calls[i] - calls_before[i]) * own_steps[i]

    def terminate(self) -> None:
        """Terminate and free every slave; every failure is reported together, after all were tried."""
        failures: list[SlaveFailure] = []
        with CRITICAL:
            for i, slave in enumerate(self.slaves):
                try:
                    self._call(i, "terminate", self.system.start_time, slave.terminate)
                except SimulationError as exc:
                    failures.extend(exc.failures)
        if failures:
            raise SimulationError.of(failures)


def _all_inputs_only(positions: tuple[int, ...], values: Sequence[float]) -> None:
    """Stands for set_some_inputs of a slave without partial inputs (the couplings never call it)."""
    raise BadSystemError("this slave sets all its inputs at once (capabilities.partial_inputs is False)")
