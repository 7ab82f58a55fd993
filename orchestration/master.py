"""The co-simulation master: integer ticks, per-component step factors, two coupling modes.

Time is t_k = t_0 + k * h_base with an integer k. A component with step
factor n steps when k % n == 0; a value moves only when both its ends are at a
communication point.

``sampled``: at each tick the due components are visited in the system's order
(the hierarchy: compensator, controller, plant); each gets its inputs from the
latest published values (those of components visited before it at this same
instant, the end-of-step values of the others) and publishes its outputs again;
then all due components step and publish their end-of-step outputs. A
direct-feedthrough sampled controller thus acts with no added delay.

``jacobi``: each due component gets the values published at the end of the
other components' previous steps, then all step and publish (libcosim's
fixed-step algorithm).

The master knows only names and numbers: any slave with the interface of
:class:`~triwheel.orchestration.inprocess.InProcessSlave` runs.
"""

from dataclasses import dataclass
from time import perf_counter

from .errors import BadSystemError, SimulationError

COUPLINGS = ("sampled", "jacobi")


@dataclass
class RunStats:
    """What a run did: ticks reached, steps and seconds inside each component, wall time."""

    ticks: int
    steps: dict
    component_time_s: dict
    wall_time_s: float


class Master:
    """Couples the slaves of a :class:`~triwheel.orchestration.system.System`."""

    def __init__(self, system, slaves: dict, coupling: str = "sampled"):
        if coupling not in COUPLINGS:
            raise BadSystemError(f"coupling {coupling!r} is not one of {', '.join(COUPLINGS)}")
        self.system, self.coupling = system, coupling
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
        self.values = [None] * len(self.slaves)
        self._held = [[None] * len(tr) for tr in self.transfers]
        self.steps = [0] * len(self.slaves)
        self.busy = [0.0] * len(self.slaves)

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

    def _feed(self, i, k, t):
        """Set slave i's inputs: values of start slaves at a communication point move, the others hold."""
        if self.transfers[i]:
            held, vals, fac = self._held[i], self.values, self.factors
            for j, (s, p) in enumerate(self.transfers[i]):
                if k % fac[s] == 0:
                    held[j] = vals[s][p]
            self._call(i, "set inputs", t, self.slaves[i].set_inputs, list(held))

    def _publish(self, i, t):
        self.values[i] = self._call(i, "get outputs", t, self.slaves[i].get_outputs)

    def _time(self, k):
        return self.system.start_time + k * self.system.base_step

    def run(self, t_end: float, observers=(), progress=None) -> RunStats:
        """Initialise, then step until t_end (a whole number of base steps); observers see every tick."""
        h = self.system.base_step
        t0 = self.system.start_time
        K = round((t_end - t0) / h)
        if K < 1 or abs(K * h - (t_end - t0)) > 1e-9 * max(1.0, abs(t_end)):
            raise BadSystemError(f"stop time {t_end!r} s is not a positive whole number of base steps "
                                 f"{h!r} s after the start time {t0!r} s")
        wall0 = perf_counter()
        n = len(self.slaves)
        sampled = self.coupling == "sampled"
        every = max(1, K // 200)
        k = 0
        try:
            for i in range(n):                               # initialisation in dependency (hierarchy) order
                self._call(i, "initialize", t0, self.slaves[i].initialize, t0)
            for i in range(n):
                self._publish(i, t0)
            self._held = [[None] * len(tr) for tr in self.transfers]
            for i in range(n):
                self._feed(i, 0, t0)
                self._publish(i, t0)
            for k in range(K + 1):
                t = t0 + k * h
                due = [i for i in range(n) if k % self.factors[i] == 0]
                for i in due:
                    self._feed(i, k, t)
                    if sampled:
                        self._publish(i, t)
                for obs in observers:
                    obs.observe(k, t, self.values)
                if k == K:
                    break
                for i in due:
                    self._call(i, "doStep", t, self.slaves[i].do_step, t, self.factors[i] * h)
                    self.steps[i] += 1
                    self._publish(i, t + self.factors[i] * h)
                if progress is not None and (k + 1) % every == 0:
                    progress(k + 1, K)
        finally:
            self.stats = RunStats(k, dict(zip(self.names, self.steps)), dict(zip(self.names, self.busy)),
                                  perf_counter() - wall0)
        return self.stats

    def terminate(self) -> None:
        for i, slave in enumerate(self.slaves):
            self._call(i, "terminate", self._time(0), slave.terminate)
