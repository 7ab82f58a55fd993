"""The master algorithm with mock slaves: when each slave steps and when each value moves.

The expected ticks below were written by hand from the rules (a slave with step
factor n steps when tick % n == 0; a value moves only when both ends are at a
communication point), not printed from the code.
"""

import pytest

from triwheel.core import Capabilities, Component, Connection, Execution, System
from triwheel.core.errors import BadSystemError, SimulationError

H = 0.5  # base step; a power of two keeps every tick time exact


class Clock:
    """Mock slave: its output y is the time it has reached, or (``feedthrough``) its input u."""

    def __init__(self, name, feedthrough=False, fail_at=None, step_invariant=True):
        self.name, self.fail_at = name, fail_at
        self.capabilities = Capabilities(step_invariant=step_invariant)
        self.feedthrough = feedthrough
        self.input_names, self.output_names = ("u",), ("y",)
        self.dependencies = {"y": ("u",) if feedthrough else ()}
        self.steps, self.seen = [], []          # tick times of do_step; (time, input) at every set

    def bind(self, inputs, outputs):
        self.bound = (tuple(inputs), tuple(outputs))

    def initialize(self, t0):
        self.t, self.u = t0, -1.0

    def set_inputs(self, values):
        self.u = values[0] if values else self.u
        self.seen.append((self.t, self.u))

    def get_outputs(self):
        return [self.u if self.feedthrough else self.t]

    def do_step(self, t, h):
        if self.fail_at is not None and t >= self.fail_at:
            raise RuntimeError("injected fault")
        self.steps.append(t)
        self.t = t + h

    def terminate(self):
        pass


def _system(steps, connections):
    comps = tuple(Component(n, f"{n}.fmu", n, s * H) for n, s in steps)
    return System("mock", comps, tuple(Connection(*c) for c in connections), H)


def _ticks(times):
    return [round(t / H) for t in times]


@pytest.mark.parametrize("coupling", ["sampled", "jacobi"])
def test_step_and_transfer_ticks_at_factors_1_2_3_10(coupling):
    system = _system([("A", 1), ("B", 2), ("C", 3), ("D", 10)],
                     [("A", "y", "B", "u"), ("B", "y", "C", "u"), ("C", "y", "D", "u"), ("D", "y", "A", "u")])
    slaves = {n: Clock(n) for n in "ABCD"}
    stats = Execution(system, slaves, coupling, coalesce=False).run(30 * H)
    # steps at every multiple of the factor below tick 30
    assert _ticks(slaves["A"].steps) == list(range(30))
    assert _ticks(slaves["B"].steps) == list(range(0, 30, 2))
    assert _ticks(slaves["C"].steps) == [0, 3, 6, 9, 12, 15, 18, 21, 24, 27]
    assert _ticks(slaves["D"].steps) == [0, 10, 20]
    assert stats.steps == {"A": 30, "B": 15, "C": 10, "D": 3}
    # what each input holds at each of its communication points (init first, then ticks 0..30)
    # B <- A (common points: every even tick): A's time at that tick
    assert [(round(t / H), round(u / H)) for t, u in slaves["B"].seen[1:]] == [(k, k) for k in range(0, 31, 2)]
    # C <- B (common points every 6 ticks): held in between
    assert [(round(t / H), round(u / H)) for t, u in slaves["C"].seen[1:]] == [
        (0, 0), (3, 0), (6, 6), (9, 6), (12, 12), (15, 12), (18, 18), (21, 18), (24, 24), (27, 24), (30, 30)]
    # D <- C (common points 0 and 30): at ticks 10 and 20 D still holds C's value of tick 0
    assert [(round(t / H), round(u / H)) for t, u in slaves["D"].seen[1:]] == [(0, 0), (10, 0), (20, 0), (30, 30)]
    # A <- D (common points every 10 ticks)
    assert [round(u / H) for _, u in slaves["A"].seen[1:]] == [0] * 10 + [10] * 10 + [20] * 10 + [30]


def test_sampled_has_no_delay_through_a_feedthrough_slave_jacobi_has_one_step():
    # Src (every 10 ticks) -> F (feedthrough, every 10 ticks) -> Sink (every tick)
    conns = [("Src", "y", "F", "u"), ("F", "y", "Sink", "u")]
    seen = {}
    for coupling in ("sampled", "jacobi"):
        system = _system([("Src", 10), ("F", 10), ("Sink", 1)], conns)
        slaves = {"Src": Clock("Src"), "F": Clock("F", feedthrough=True), "Sink": Clock("Sink")}
        Execution(system, slaves, coupling, coalesce=False).run(30 * H)
        seen[coupling] = [round(u / H) for _, u in slaves["Sink"].seen[1:]]
    # sampled: at tick 10 F passes Src's value of tick 10 on at once
    assert seen["sampled"] == [0] * 10 + [10] * 10 + [20] * 10 + [30]
    # jacobi: the sink gets what F published at the end of its previous step (its input of 10 ticks before)
    assert seen["jacobi"] == [0] * 10 + [0] * 10 + [10] * 10 + [20]


def test_sampled_order_comes_from_the_dependencies_not_the_file_order():
    # the same loop with the sink listed first: F's outputs depend on its inputs, so F is still
    # fed before the sink at each tick and passes Src's value on with no delay
    system = _system([("Sink", 1), ("Src", 10), ("F", 10)], [("Src", "y", "F", "u"), ("F", "y", "Sink", "u")])
    slaves = {"Src": Clock("Src"), "F": Clock("F", feedthrough=True), "Sink": Clock("Sink")}
    execution = Execution(system, slaves, "sampled", coalesce=False)
    assert [execution.names[i] for i in execution.coupling.order] == ["Src", "F", "Sink"]
    execution.run(30 * H)
    assert [round(u / H) for _, u in slaves["Sink"].seen[1:]][10:21] == [10] * 10 + [20]


def test_an_algebraic_loop_is_refused_by_the_sampled_coupling_only():
    # F and G feed each other and both outputs depend directly on the inputs: no order exists
    system = _system([("F", 1), ("G", 1)], [("F", "y", "G", "u"), ("G", "y", "F", "u")])
    with pytest.raises(BadSystemError, match=r"algebraic loop: F -> G -> F"):
        Execution(system, {"F": Clock("F", feedthrough=True), "G": Clock("G", feedthrough=True)}, "sampled")
    # jacobi delays every value by a step: the loop is no problem there
    Execution(system, {"F": Clock("F", feedthrough=True), "G": Clock("G", feedthrough=True)}, "jacobi").run(4 * H)


def test_the_plan_of_a_tick_is_named_data():
    # Src -> F -> Sink as above, at tick 10 (everyone due): sampled feeds in dependency order and
    # reads nothing first; jacobi reads both sources' end-of-step values before feeding anyone
    system = _system([("Sink", 1), ("Src", 10), ("F", 10)], [("Src", "y", "F", "u"), ("F", "y", "Sink", "u")])
    plans = {}
    for coupling in ("sampled", "jacobi"):
        slaves = {"Src": Clock("Src"), "F": Clock("F", feedthrough=True), "Sink": Clock("Sink")}
        execution = Execution(system, slaves, coupling, coalesce=False)
        plan = execution.coupling.plan(10, execution.factors)
        plans[coupling] = ([execution.names[i] for i in plan.due], [execution.names[i] for i in plan.read_first],
                           [(execution.names[f.slave], f.setter) for f in plan.feeds])
    assert plans["sampled"] == (["Src", "F", "Sink"], [], [("Src", None), ("F", "all"), ("Sink", "all")])
    # jacobi visits in file order; the values read first are those the feeds take, in feed order
    assert plans["jacobi"] == (["Sink", "Src", "F"], ["F", "Src"], [("Sink", "all"), ("Src", None), ("F", "all")])


def test_failures_of_several_slaves_at_terminate_are_reported_together():
    class Stubborn(Clock):
        def terminate(self):
            raise RuntimeError(f"{self.name} cannot let go")
    system = _system([("A", 1), ("B", 1)], [("A", "y", "B", "u")])
    execution = Execution(system, {"A": Stubborn("A"), "B": Stubborn("B")})
    execution.run(2 * H)
    with pytest.raises(SimulationError) as info:
        execution.terminate()
    assert [f.component for f in info.value.failures] == ["A", "B"]
    assert str(info.value) == "A: terminate failed at t = 0 s: A cannot let go; B: terminate failed at t = 0 s: " \
                              "B cannot let go"


def test_step_size_not_a_multiple_of_the_base_step_names_both():
    system = System("mock", (Component("A", "A.fmu", "A", 0.75),), (), 0.5)
    with pytest.raises(BadSystemError, match=r"component A: step size 0.75 s is not a positive integer multiple "
                                             r"of the base step 0.5 s"):
        Execution(system, {"A": Clock("A")})


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_non_positive_step_size(bad):
    system = System("mock", (Component("A", "A.fmu", "A", bad),), (), 0.5)
    with pytest.raises(BadSystemError, match=f"component A: step size {bad!r} s must be > 0"):
        Execution(system, {"A": Clock("A")})


def test_input_fed_twice_is_rejected():
    system = _system([("A", 1), ("B", 1)], [("A", "y", "B", "u"), ("B", "y", "B", "u")])
    with pytest.raises(BadSystemError, match=r"input B.u is fed twice"):
        Execution(system, {"A": Clock("A"), "B": Clock("B")})


def test_failing_slave_is_named_with_call_and_time():
    system = _system([("A", 1), ("B", 2)], [("A", "y", "B", "u")])
    master = Execution(system, {"A": Clock("A"), "B": Clock("B", fail_at=3.0)})
    with pytest.raises(SimulationError, match=r"B: doStep failed at t = 3 s: injected fault"):
        master.run(10 * H)
    assert master.stats.ticks == 6                     # stopped at the tick of the fault


@pytest.mark.parametrize("coupling", ["sampled", "jacobi"])
def test_time_is_integer_ticks(coupling):
    system = System("mock", (Component("A", "A.fmu", "A", 0.1),), (), 0.1)
    slave = Clock("A")
    Execution(system, {"A": slave}, coupling, coalesce=False).run(1000 * 0.1)
    assert slave.steps == [k * 0.1 for k in range(1000)]    # k * h exactly, never 0.1 added up


@pytest.mark.parametrize("coupling", ["sampled", "jacobi"])
def test_coalesced_steps_change_nothing_observable(coupling):
    # A (factor 1) exchanges with B (2) and D (10): its inputs change and its outputs are read only at
    # even ticks, so it may step 2 ticks at a time; C (3) talks to B (2) and D (10): gcd(6, 30) = 6.
    conns = [("A", "y", "B", "u"), ("B", "y", "C", "u"), ("C", "y", "D", "u"), ("D", "y", "A", "u")]
    seen = {}
    for coalesce in (False, True):
        system = _system([("A", 1), ("B", 2), ("C", 3), ("D", 10)], conns)
        slaves = {n: Clock(n) for n in "ABCD"}
        master = Execution(system, slaves, coupling, coalesce=coalesce)
        stats = master.run(60 * H)
        seen[coalesce] = {n: [u for _, u in s.seen[1:] if round(_ / H) % 30 == 0] for n, s in slaves.items()}
        if coalesce:
            assert master.comm == [2, 2, 6, 10]
            assert stats.do_step_calls == {"A": 30, "B": 30, "C": 10, "D": 6}
        assert stats.steps == {"A": 60, "B": 30, "C": 20, "D": 6}     # own steps either way
    assert seen[True] == seen[False]


def test_slaves_that_do_not_declare_step_invariance_are_never_merged():
    system = _system([("A", 1), ("B", 10)], [("A", "y", "B", "u"), ("B", "y", "A", "u")])
    slaves = {"A": Clock("A", step_invariant=False), "B": Clock("B")}   # e.g. an FMU with its own solver step
    master = Execution(system, slaves)
    stats = master.run(20 * H)
    assert master.comm == [1, 10] and stats.do_step_calls == {"A": 20, "B": 2}


def test_stop_time_must_be_whole_steps_of_every_component():
    system = _system([("A", 1), ("D", 10)], [("A", "y", "D", "u")])
    with pytest.raises(BadSystemError, match=r"stop time 6.0 s is not a whole number of steps of component D"):
        Execution(system, {"A": Clock("A"), "D": Clock("D")}).run(12 * H)


class Recorder:
    every = 2

    def __init__(self):
        self.rows = []

    def observe(self, k, t, values):
        self.rows.append((k, [v[0] for v in values]))


@pytest.mark.parametrize("coalesce", [False, True])
def test_rows_show_each_slave_as_of_its_last_communication_point(coalesce):
    # B steps every 3 ticks, rows every 2: a row never shows B's time beyond the row's time
    system = _system([("A", 1), ("B", 3)], [("A", "y", "B", "u")])
    rec = Recorder()
    Execution(system, {"A": Clock("A"), "B": Clock("B")}, coalesce=coalesce).run(12 * H)
    Execution(system, {"A": Clock("A"), "B": Clock("B")}, coalesce=coalesce).run(12 * H, [rec])
    assert [(k, round(a / H), round(b / H)) for k, (a, b) in rec.rows] == [
        (0, 0, 0), (2, 2, 0), (4, 4, 3), (6, 6, 6), (8, 8, 6), (10, 10, 9), (12, 12, 12)]


class FullSetsOnly:
    """An in-process slave that does not declare partial input setting: every input is set."""

    capabilities = Capabilities(step_invariant=True, partial_inputs=False)

    def __init__(self, slave):
        self._slave, self.sets = slave, []

    def __getattr__(self, name):
        if name == "set_some_inputs":
            raise AttributeError(name)
        return getattr(self._slave, name)

    def set_inputs(self, values):
        self.sets.append(len(values))
        self._slave.set_inputs(values)


class CountingSets(FullSetsOnly):
    """Passes partial sets through, counting how many values each call carries."""

    capabilities = Capabilities(step_invariant=True, partial_inputs=True)

    def __getattr__(self, name):
        return getattr(self._slave, name)

    def set_some_inputs(self, positions, values):
        assert len(positions) == len(values)
        self.sets.append(len(values))
        self._slave.set_some_inputs(positions, values)


@pytest.mark.parametrize("coupling", ["sampled", "jacobi"])
def test_only_moved_inputs_are_set_and_that_changes_nothing(coupling):
    # Section V's controller takes 4 encoder values from the plant every 10 ms and 7 reference
    # values from the compensator every 100 ms: sent only when they move, results stay equal
    from triwheel.study.section_v.models import in_process_slave
    from triwheel.study.section_v.scenario import section_v_system
    system = section_v_system().with_parameters({"DynamicController": {"K_s2": 5.0}})
    rows = {}
    for wrapper in (FullSetsOnly, CountingSets):
        slaves = {c.name: wrapper(in_process_slave(c)) for c in system.components}
        seen = []

        class Rows:
            every = 10

            def __init__(self, seen):
                self.seen = seen

            def observe(self, k, t, values):
                self.seen.append((k, [list(v) for v in values]))
        Execution(system, slaves, coupling).run(1.0, [Rows(seen)])
        rows[wrapper] = seen
        controller = slaves["DynamicController"].sets
        if wrapper is FullSetsOnly:
            # the initial exchange, then ticks 0, 10 ms, ... 1 s
            assert set(controller) == {11} and len(controller) == 1 + 101
        else:
            # the initial exchange and ticks 0, 100 ms ... 1 s: all 11 values; the 90 others: the 4 encoders
            assert sorted(controller) == [4] * 90 + [11] * (1 + 11)
    assert rows[FullSetsOnly] == rows[CountingSets]


def test_a_slave_message_that_names_the_slave_is_not_prefixed_twice():
    err = SimulationError("Plant", "doStep", 1.0, "Plant: the state diverged")
    assert str(err) == "Plant: doStep failed at t = 1 s: the state diverged"
    assert err.detail == "the state diverged"
    assert str(SimulationError("A", "doStep", 0.5, "B: upstream")) == "A: doStep failed at t = 0.5 s: B: upstream"
