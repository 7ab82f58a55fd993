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
:class:`~triwheel.orchestration.inprocess.InProcessSlave` runs.
"""

import itertools
import math
from math import isfinite
from dataclasses import dataclass
from time import perf_counter

from .errors import BadSystemError, SimulationError

COUPLINGS = ("sampled", "jacobi")


@dataclass
class RunStats:
    """What a run did: ticks reached, steps and seconds inside each component, wall time."""

    ticks: int
    steps: dict              # own steps of each component (of its declared step size)
    component_time_s: dict   # seconds spent inside each component's calls
    wall_time_s: float
    do_step_calls: dict      # doStep calls (fewer than steps where steps were coalesced)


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
        inputs = [[] for _ in self.slaves]
        self.transfers = [[] for _ in self.slaves]      # per end slave: (start slave, output position)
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
            inputs[e].append(conn.end_variable)
            self.transfers[e].append((s, self.outputs[s].index(conn.start_variable)))
        for slave, ins, outs in zip(self.slaves, inputs, self.outputs):
            slave.bind(ins, outs)
        self.neighbours = [set() for _ in self.slaves]
        for e, tr in enumerate(self.transfers):
            for s, _ in tr:
                self.neighbours[e].add(s)
                self.neighbours[s].add(e)
        self.values = [None] * len(self.slaves)
        self._stale = [True] * len(self.slaves)
        self._held = [[None] * len(tr) for tr in self.transfers]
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
            return fn(*args)
        except SimulationError:
            raise
        except Exception as exc:  # noqa: BLE001 - every failure of a slave is reported with its name and time
            raise SimulationError(self.names[i], what, t, str(exc)) from exc
        finally:
            self.busy[i] += perf_counter() - t0

    def _value(self, i, t):
        """Slave i's published outputs, fetched now if they changed since they were last read."""
        if self._stale[i]:
            self.values[i] = self._call(i, "get outputs", t, self.slaves[i].get_outputs)
            self._stale[i] = False
        return self.values[i]

    def _feed(self, i, k, t, comm):
        """Set slave i's inputs: values of start slaves at a communication point move, the others hold."""
        if self.transfers[i]:
            held = self._held[i]
            for j, (s, p) in enumerate(self.transfers[i]):
                if k % comm[s] == 0:
                    v = self._value(s, t)[p]
                    if not isfinite(v):          # a diverging run stops where it diverges
                        raise SimulationError(self.names[s], "get outputs", t,
                                              f"output {self.outputs[s][p]} = {v!r} is not finite")
                    held[j] = v
            self._call(i, "set inputs", t, self.slaves[i].set_inputs, list(held))

    def run(self, t_end: float, observers=(), progress=None) -> RunStats:
        """Initialise, then step until t_end (a whole number of base steps).

        Each observer has ``every`` (ticks) and ``observe(k, t, values)``; it sees the
        published outputs of every slave at the ticks that are multiples of ``every``.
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
        wall0 = perf_counter()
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
        k = 0
        try:
            for i in range(n):                               # initialisation in dependency (hierarchy) order
                self._call(i, "initialize", t0, self.slaves[i].initialize, t0)
            for i in range(n):
                self._feed(i, 0, t0, comm)
                self._stale[i] = True
            stride = math.gcd(*comm, *([record] if record else []))    # no tick in between has work
            # each slave's outputs as of its last communication point: what a row at t_k shows
            # (a slave that has stepped past t_k has no value for t_k to give)
            snap = list(self.values)
            for k in itertools.chain(range(0, K, stride), (K,)):
                t = t0 + k * h
                due = [i for i in range(n) if k % comm[i] == 0]
                if not sampled:                              # jacobi: everyone reads end-of-step values
                    for i in due:
                        for s, _ in self.transfers[i]:
                            if k % comm[s] == 0:
                                self._value(s, t)
                for i in due:
                    self._feed(i, k, t, comm)
                    if restale[i]:
                        self._stale[i] = True
                if record is not None:
                    for i in due:
                        snap[i] = self._value(i, t)
                    if k % record == 0 or k == K:
                        for obs in observers:
                            if k % obs.every == 0 or k == K:
                                obs.observe(k, t, list(snap))
                if k == K:
                    break
                for i in due:
                    self._call(i, "doStep", t, self.slaves[i].do_step, t, comm[i] * h)
                    self.steps[i] += comm[i] // self.factors[i]
                    self.calls[i] += 1
                    if end_of_step[i]:
                        self._stale[i] = True
                if progress is not None and k % every < stride:
                    progress(k + stride, K)
        finally:
            self.stats = RunStats(k, dict(zip(self.names, self.steps)), dict(zip(self.names, self.busy)),
                                  perf_counter() - wall0, dict(zip(self.names, self.calls)))
        return self.stats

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
