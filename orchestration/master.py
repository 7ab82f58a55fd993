"""The co-simulation master: integer ticks, per-component step factors, two coupling modes.

Time is t_k = t_0 + k * h_base with an integer k. A component with step
factor n steps when k % n == 0; a value moves only when both its ends are at a
communication point.

``sampled``: at each tick the due components are visited in the system's order
(the hierarchy: compensator, controller, plant); each gets its inputs from the
latest published values (those of components visited before it at this same
instant, the end-of-step values of the others) and publishes its outputs again;
then all due components step. A direct-feedthrough sampled controller thus acts
with no added delay, and between its communication points its published (and
recorded) outputs are those it computed at the last one, the values its
consumers hold.

``jacobi``: each due component gets the values published at the end of the
other components' previous steps, then all step and publish (libcosim's
fixed-step algorithm).

The master knows only names and numbers: any slave with the interface of
:class:`~triwheel.orchestration.inprocess.InProcessSlave` runs (``set_some_inputs`` is
optional: without it every input is set whenever one moves).
"""

import itertools
import math
from math import isfinite
from dataclasses import dataclass
from operator import itemgetter
from time import perf_counter, process_time

from .errors import BadSystemError, SimulationError

COUPLINGS = ("sampled", "jacobi")


def _picker(positions):
    """A function returning the items at ``positions`` of a sequence, as a tuple (in C: itemgetter)."""
    if len(positions) == 1:
        (p,) = positions
        return lambda values: (values[p],)
    return itemgetter(*positions)


@dataclass
class RunStats:
    """What a run did: ticks reached, steps and seconds inside each component, wall time."""

    ticks: int
    steps: dict              # own steps of each component (of its declared step size)
    component_time_s: dict   # seconds spent inside each component's calls
    wall_time_s: float
    do_step_calls: dict      # doStep calls (fewer than steps where steps were coalesced)
    cpu_time_s: float        # CPU seconds of this process over the run (less noisy than wall time)


class Master:
    """Couples the slaves of a :class:`~triwheel.orchestration.system.System`.

    ``coalesce`` (default on) lets a component whose inputs are held and whose outputs
    nobody reads for several of its steps take them as one longer FMI step: its step is
    the greatest common divisor of lcm(own step, other's step) over every component it
    exchanges values with, and of lcm(own step, recording interval) when recorded. Only
    slaves with ``step_invariant`` set (triwheel's FMUs declare it in a vendor annotation:
    the plant integrates at its own internal step, the sampled blocks loop over their
    periods) are merged, so results stay bit-identical; any other FMU steps at its own size.
    """

    def __init__(self, system, slaves: dict, coupling: str = "sampled", coalesce: bool = True):
        if coupling not in COUPLINGS:
            raise BadSystemError(f"coupling {coupling!r} is not one of {', '.join(COUPLINGS)}")
        self.system, self.coupling, self.coalesce = system, coupling, coalesce
        self.names = [c.name for c in system.components]
        self.slaves = [slaves[n] for n in self.names]
        factors = system.step_factors()
        self.factors = [factors[n] for n in self.names]
        index = {n: i for i, n in enumerate(self.names)}
        # every output of every slave is published (observers may record any of them)
        self.outputs = [list(s.output_names) for s in self.slaves]
        links = [[] for _ in self.slaves]              # per end slave: (start slave, output position, input)
        fed = {}
        for conn in system.connections:
            for comp, var, known, what in ((conn.start_component, conn.start_variable, "output_names", "output"),
                                           (conn.end_component, conn.end_variable, "input_names", "input")):
                if comp not in index:
                    raise BadSystemError(f"{system.origin}: connection {conn}: no component {comp!r}")
                if var not in getattr(self.slaves[index[comp]], known):
                    raise BadSystemError(f"{system.origin}: connection {conn}: {comp} has no {what} {var!r}")
            key = (conn.end_component, conn.end_variable)
            if key in fed:
                raise BadSystemError(f"{system.origin}: input {key[0]}.{key[1]} is fed twice: by {fed[key]} and {conn}")
            fed[key] = conn
            s, e = index[conn.start_component], index[conn.end_component]
            links[e].append((s, self.outputs[s].index(conn.start_variable), conn.end_variable))
        # inputs are bound grouped by start slave: the values of one start slave move together
        links = [sorted(ln, key=lambda x: x[0]) for ln in links]
        self.transfers = [[(s, p) for s, p, _ in ln] for ln in links]
        self.groups = []                                   # per end slave: [(start slave, picker, positions)]
        for e, ln in enumerate(links):
            self.slaves[e].bind([name for _, _, name in ln], self.outputs[e])
            groups = []
            for s in sorted({s for s, _, _ in ln}):
                positions = tuple(j for j, (src, _, _) in enumerate(ln) if src == s)
                groups.append((s, _picker([ln[j][1] for j in positions]), positions))
            self.groups.append(groups)
        # outputs that feed an input are checked for NaN / inf when read: a diverging run stops there
        self._connected = [tuple(sorted({p for tr in self.transfers for s, p in tr if s == i}))
                           for i in range(len(self.slaves))]
        self.neighbours = [set() for _ in self.slaves]
        for e, tr in enumerate(self.transfers):
            for s, _ in tr:
                self.neighbours[e].add(s)
                self.neighbours[s].add(e)
        self.values = [None] * len(self.slaves)
        self._stale = [True] * len(self.slaves)
        self._held = [[()] * len(g) for g in self.groups]   # per end slave: the values of each group
        self.steps = [0] * len(self.slaves)
        self.calls = [0] * len(self.slaves)
        self.busy = [0.0] * len(self.slaves)

    def communication_factors(self, record_every=None, total=None) -> list:
        """Each slave's step in base ticks: its own factor, or the coalesced one (see the class docstring)."""
        if not self.coalesce:
            return list(self.factors)
        out = []
        for i, n in enumerate(self.factors):
            if not getattr(self.slaves[i], "step_invariant", False):
                out.append(n)
                continue
            periods = [math.lcm(n, self.factors[j]) for j in self.neighbours[i] if j != i]
            if record_every is not None:
                periods.append(math.lcm(n, record_every))
            g = math.gcd(*periods) if periods else max(n, total or n)
            out.append(max(n, g))
        return out

    # -- one slave call, timed and with errors named ---------------------------
    def _call(self, i, what, t, fn, *args):
        t0 = perf_counter()
        try:
            out = fn(*args)
        except SimulationError:
            raise
        except Exception as exc:  # noqa: BLE001 - every failure of a slave is reported with its name and time
            raise SimulationError(self.names[i], what, t, str(exc)) from exc
        self.busy[i] += perf_counter() - t0
        return out

    def _fetcher(self):
        """fetch(i, t): get slave i's outputs (they changed since last read), timed, checked and
        published. A closure over the loop's lists: it runs twice per tick."""
        getters = [s.get_outputs for s in self.slaves]
        busy, values, stale, names, clock = self.busy, self.values, self._stale, self.names, perf_counter

        def fetch(i, t):
            c0 = clock()
            try:
                vals = getters[i]()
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

    def _check_finite(self, i, vals, t) -> None:
        """Raise naming the first connected output that is NaN or infinite (unconnected ones may be anything)."""
        for p in self._connected[i]:
            if not isfinite(vals[p]):
                raise SimulationError(self.names[i], "get outputs", t,
                                      f"output {self.outputs[i][p]} = {vals[p]!r} is not finite")

    def _feed_plan(self, i, k, comm):
        """What feeding slave i at tick k does: (groups that move, setter, input positions or None
        for all, the groups whose values are sent, the one group sent alone or None).

        A slave with ``set_some_inputs(positions, values)`` is sent only the values that moved
        (none: no call); FMI inputs keep their values until set again, so nothing else changes.
        """
        groups = self.groups[i]
        moves = tuple((g, s, pick) for g, (s, pick, _) in enumerate(groups) if k % comm[s] == 0)
        slave = self.slaves[i]
        if not groups:
            return (), None, None, (), None
        if len(moves) == len(groups) or not hasattr(slave, "set_some_inputs"):
            setter, positions, sent = slave.set_inputs, None, tuple(range(len(groups)))
        elif not moves:
            return (), None, None, (), None
        else:
            setter, sent = slave.set_some_inputs, tuple(g for g, _, _ in moves)
            positions = tuple(itertools.chain.from_iterable(groups[g][2] for g in sent))
        return moves, setter, positions, sent, sent[0] if len(sent) == 1 else None

    def _schedule(self, k, comm):
        """The work of tick k, the same at every tick of the same phase: ([(due slave, its feed
        plan)], the due slaves)."""
        plans = [(i, self._feed_plan(i, k, comm)) for i in range(len(self.slaves)) if k % comm[i] == 0]
        return plans, tuple(i for i, _ in plans)

    def run(self, t_end: float, observers=(), progress=None) -> RunStats:
        """Initialise, then step until t_end (a whole number of base steps).

        Each observer has ``every`` (ticks) and ``observe(k, t, values)``; it sees the
        published outputs of every slave at the ticks that are multiples of ``every``
        (``values`` is the master's own list, changed at the next tick: copy what you keep).
        """
        h = self.system.base_step
        t0 = self.system.start_time
        if not isfinite(t_end) or not t_end > t0:
            raise BadSystemError(f"stop time {t_end!r} s must be finite and after the start time {t0!r} s")
        K = round((t_end - t0) / h)
        if K < 1 or abs(K * h - (t_end - t0)) > 1e-9 * max(1.0, abs(t_end)):
            raise BadSystemError(f"stop time {t_end!r} s is not a positive whole number of base steps "
                                 f"{h!r} s after the start time {t0!r} s")
        for i, n in enumerate(self.factors):
            if K % n:
                raise BadSystemError(f"stop time {t_end!r} s is not a whole number of steps of component "
                                     f"{self.names[i]} (step {n * h!r} s)")
        record = math.gcd(*[o.every for o in observers]) if observers else None
        comm = [math.gcd(c, K) for c in self.communication_factors(record, K)]   # no step past t_end
        self.comm = comm
        wall0, cpu0 = perf_counter(), process_time()
        self._k = 0                                         # the tick reached (set by _loop)
        try:
            for i in range(len(self.slaves)):               # initialisation in dependency (hierarchy) order
                self._call(i, "initialize", t0, self.slaves[i].initialize, t0)
            self._loop(K, comm, record, list(observers), progress)
        finally:
            self.stats = RunStats(self._k, dict(zip(self.names, self.steps)), dict(zip(self.names, self.busy)),
                                  perf_counter() - wall0, dict(zip(self.names, self.calls)), process_time() - cpu0)
        return self.stats

    def _loop(self, K, comm, record, observers, progress) -> None:
        """The ticks 0 .. K: feed, record, step. The hot loop: slave calls are timed inline, and an
        error is named after the call it came from (``doing``)."""
        h, t0 = self.system.base_step, self.system.start_time
        n = len(self.slaves)
        sampled = self.coupling == "sampled"
        # in sampled mode new inputs change a direct-feedthrough slave's outputs at once ...
        feedthrough = [bool(self.transfers[i]) and getattr(self.slaves[i], "feedthrough", True) for i in range(n)]
        restale = [sampled and feedthrough[i] for i in range(n)]
        # ... and its end-of-step outputs matter only to consumers visited before it; otherwise
        # the values published at its communication point stay (and are what observers see)
        consumers = [{e for e in range(n) for s, _ in self.transfers[e] if s == i} for i in range(n)]
        end_of_step = [not sampled or not feedthrough[i] or any(e < i for e in consumers[i]) for i in range(n)]
        every = max(1, K // 200)
        stride = math.gcd(*comm, *([record] if record else []))    # no tick in between has work
        period = math.lcm(*comm, *([record] if record else []))    # the schedule repeats after it
        schedules = {}
        stale, values, held_all, busy = self._stale, self.values, self._held, self.busy
        steps, calls = self.steps, self.calls
        calls_before = list(calls)
        step_size = [c * h for c in comm]                             # of each doStep call
        own_steps = [c // f for c, f in zip(comm, self.factors)]       # own steps in each call
        fetch = self._fetcher()
        steppers = [s.do_step for s in self.slaves]
        clock, chain = perf_counter, itertools.chain.from_iterable
        # each slave's outputs as of its last communication point: what a row at t_k shows
        # (a slave that has stepped past t_k has no value for t_k to give)
        snap = None
        doing, t, k = None, t0, 0                             # (slave, call) under way, for the error
        setting = [(i, "set inputs") for i in range(n)]
        watching = [(obs.every, obs.observe) for obs in observers]
        stepping = [(i, "doStep") for i in range(n)]
        try:
            for k in itertools.chain((0,), range(0, K, stride), (K,)):
                initial = snap is None      # tick 0 is visited twice: first to set every input, then as a tick
                t = t0 + k * h
                if initial:
                    schedule, due = [(i, self._feed_plan(i, 0, comm)) for i in range(n)], range(n)
                else:
                    entry = schedules.get(k % period)
                    if entry is None:
                        entry = schedules[k % period] = self._schedule(k, comm)
                    schedule, due = entry
                if not sampled and not initial:               # jacobi: everyone reads end-of-step values
                    for _, (moves, _, _, _, _) in schedule:
                        for _, src, _ in moves:
                            if stale[src]:
                                fetch(src, t)
                for i, (moves, setter, positions, sent, alone) in schedule:
                    held = held_all[i]
                    for g, src, pick in moves:
                        held[g] = pick(fetch(src, t) if stale[src] else values[src])
                    if setter is not None:
                        vals = held[alone] if alone is not None else list(chain([held[g] for g in sent]))
                        doing = setting[i]
                        c0 = clock()
                        if positions is None:
                            setter(vals)
                        else:
                            setter(positions, vals)
                        busy[i] += clock() - c0
                        doing = None
                    if initial or restale[i]:
                        stale[i] = True
                if initial:
                    snap = list(values)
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
                    if end_of_step[i]:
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
        """Terminate and free every slave; the first failure is raised after all were tried."""
        first = None
        for i, slave in enumerate(self.slaves):
            try:
                self._call(i, "terminate", self.system.start_time, slave.terminate)
            except SimulationError as exc:
                first = first or exc
        if first is not None:
            raise first
