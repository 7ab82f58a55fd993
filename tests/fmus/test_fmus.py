"""The built FMUs: valid, truthful model descriptions, state, errors, equal to the components."""

import math
import re

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from triwheel.components import DynamicController, KinematicCompensator, Plant
from triwheel.components.configure import PARAMETERS
from triwheel.core import Capabilities, Execution
from triwheel.fmus import front
from triwheel.fmus.build import FMUS, build_all
from triwheel.study.section_v.models import in_process_slave
from triwheel.study.section_v.scenario import section_v_system

from .fmi_driver import Driven, fmu_file

pytestmark = pytest.mark.fmu
CLASSES = {"Plant": Plant, "DynamicController": DynamicController, "KinematicCompensator": KinematicCompensator}
STEPS = {"Plant": 1e-3, "DynamicController": 1e-2, "KinematicCompensator": 1e-1}
MODELS = [s.model for s in FMUS]


@pytest.mark.parametrize("model", MODELS)
def test_fmu_is_valid(fmu_dir, model):
    assert validate_fmu(str(fmu_dir / f"{model}.fmu")) == []


@pytest.mark.parametrize("model", MODELS)
def test_model_description_tells_the_truth(fmu_dir, model):
    from fmpy import read_model_description
    md = read_model_description(str(fmu_dir / f"{model}.fmu"))
    cls = CLASSES[model]
    assert md.coSimulation.modelIdentifier == model
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert float(md.defaultExperiment.stepSize) == STEPS[model]
    outputs = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert outputs == {n: sorted(cls.dependencies[n]) for n in cls.outputs}
    assert sorted(u.variable.name for u in md.initialUnknowns) == sorted(cls.outputs)
    for v in md.modelVariables:
        assert v.description and not re.search(r"\[[^\]]+\]$", v.description), v.name     # the unit is not repeated
        assert v.type != "Real" or v.unit, v.name                                          # it is the unit attribute
        if v.causality == "parameter":
            spec = {s.name: s for s in PARAMETERS[model]}[v.name]
            assert v.variability == ("tunable" if spec.tunable else "fixed")
            if v.type == "Real":
                assert float(v.start) == spec.default           # start values round-trip exactly


@pytest.mark.parametrize("model", MODELS)
def test_the_fmu_explains_itself_to_a_tool_user(fmu_dir, model):
    """What a user holding only the .fmu needs: documentation, requirements, a default experiment
    that runs the paper's 45 s, the generation date and tool."""
    import zipfile
    from html.parser import HTMLParser

    from fmpy import read_model_description

    from triwheel.fmus.requirements import NEEDS, PACKAGES_MIN
    md = read_model_description(str(fmu_dir / f"{model}.fmu"))
    assert float(md.defaultExperiment.startTime) == 0.0 and float(md.defaultExperiment.stopTime) == 45.0
    assert float(md.defaultExperiment.stepSize) == STEPS[model]
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", md.generationDateAndTime)
    assert md.generationTool.startswith("triwheel ") and "PythonFMU 0.7.0" in md.generationTool
    with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
        page = z.read("documentation/index.html").decode()
        requirements = z.read("resources/requirements.txt").decode().split()
    assert requirements == [f"{n}>={'.'.join(map(str, PACKAGES_MIN[n]))}" for n in NEEDS[model]]

    class Cells(HTMLParser):          # the variables table: one row per variable, name and unit
        def __init__(self):
            super().__init__()
            self.rows, self._row, self._in = [], None, False

        def handle_starttag(self, tag, attrs):
            if tag == "tr":
                self._row = []
            self._in = tag == "td" or self._in

        def handle_endtag(self, tag):
            if tag == "tr" and self._row:
                self.rows.append(self._row)
            self._in = False if tag == "td" else self._in

        def handle_data(self, data):
            if self._in and self._row is not None:
                self._row.append(data)
    cells = Cells()
    cells.feed(page)
    listed = {row[0]: row[2] for row in cells.rows if len(row) >= 3}
    for v in md.modelVariables:
        if v.causality in ("input", "output", "parameter"):
            assert v.name in listed, v.name
            assert v.type != "Real" or listed[v.name] == v.unit, v.name
    assert "Communicate every 1 ms" in page and "logStatusError" in page


@pytest.mark.slow
def test_rebuild_is_byte_identical(fmu_dir, tmp_path):
    build_all(tmp_path, log=None)             # the same sources, built again into another folder
    for model in MODELS:
        assert (tmp_path / f"{model}.fmu").read_bytes() == (fmu_dir / f"{model}.fmu").read_bytes()


class Tap:
    """Wraps an in-process slave and records every input vector and output vector with the call order."""

    def __init__(self, slave):
        self.slave, self.log = slave, []
        self.input_names, self.output_names = slave.input_names, slave.output_names
        self.dependencies = slave.dependencies
        self.capabilities = Capabilities(step_invariant=True)     # every input set at each communication point

    def bind(self, inputs, outputs):
        self.inputs, self.outputs = inputs, outputs
        self.slave.bind(inputs, outputs)

    def initialize(self, t0):
        self.slave.initialize(t0)

    def set_inputs(self, values):
        self.log.append(("set", list(values)))
        self.slave.set_inputs(values)

    def get_outputs(self):
        out = self.slave.get_outputs()
        self.log.append(("get", list(out)))
        return out

    def do_step(self, t, h):
        self.log.append(("step", (t, h)))
        self.slave.do_step(t, h)

    def terminate(self):
        pass


@pytest.fixture(scope="module")
def recorded():
    """Three seconds of the Section V loop in process, with every call of every slave recorded."""
    system = section_v_system().with_parameters({"KinematicCompensator": {"noise": True, "seed": 4}})
    taps = {c.name: Tap(in_process_slave(c)) for c in system.components}
    Execution(system, taps).run(3.0)
    return system, taps


@pytest.mark.parametrize("model", MODELS)
def test_fmu_driven_alone_equals_its_component(fmu_dir, recorded, model):
    system, taps = recorded
    tap = taps[model]
    fmu = Driven(fmu_dir / f"{model}.fmu", parameters=system.component(model).parameters, init=False)
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    in_init, compared = True, 0
    for call, values in tap.log:
        if call == "set":
            fmu.set_many(tap.inputs, values)
        elif call == "get":
            assert fmu.get(tap.outputs) == values         # bit for bit
            compared += 1
        else:
            if in_init:
                fmu.fmu.exitInitializationMode()
                in_init = False
            fmu.fmu.doStep(*values)
    fmu.close()
    assert compared > 30


def test_state_save_restore_and_serialize(fmu_dir):
    fmu = Driven(fmu_dir / "DynamicController.fmu")
    inputs = ["varphi_3", "phi", "u1", "u2", "y_c1", "y_c2", "u_c1", "u_c2", "u_c1_dot", "u_c2_dot", "t_c"]
    outs = ["tau1", "tau2", "theta_hat1", "theta_hat2", "theta_hat3", "theta_hat4", "s1", "s2", "tau1_demand",
            "tau2_demand"]

    def run(k0, k1):
        for k in range(k0, k1):
            fmu.set_many(inputs, [0.1 * k, 0.2, 3.0 + 0.01 * k, 0.1, 0.0, 0.3, 4.0, 0.2, 0.5, -0.1, 0.0])
            fmu.fmu.doStep(k * 0.01, 0.01)
        return fmu.get(outs)

    run(0, 10)
    saved = fmu.fmu.getFMUstate()
    blob = fmu.fmu.serializeFMUstate(saved)
    first = run(10, 25)
    fmu.fmu.setFMUstate(saved)
    assert run(10, 25) == first                           # Theta_hat and the clock came back
    fmu.fmu.setFMUstate(fmu.fmu.deSerializeFMUstate(blob))
    assert run(10, 25) == first
    fmu.fmu.freeFMUstate(saved)
    fmu.close()


def test_two_instances_stay_independent(fmu_dir):
    a = Driven(fmu_dir / "Plant.fmu", "a", {"m_p": 20.0})
    b = Driven(fmu_dir / "Plant.fmu", "b", {"m_p": 40.0})
    for fmu in (a, b):
        fmu.set_many(["tau1", "tau2"], [50.0, 0.0])
    for k in range(100):
        a.fmu.doStep(k * 1e-3, 1e-3)
        b.fmu.doStep(k * 1e-3, 1e-3)
    ua, ub = a.get(["u1"])[0], b.get(["u1"])[0]
    assert ua > ub > 0.0                                  # the heavier robot spins up more slowly
    a.close()
    b.close()


@pytest.mark.parametrize("model,parameter,value", [
    ("Plant", "m_p", -1.0), ("Plant", "a", 0.0), ("DynamicController", "K_s2", 0.0),
    ("DynamicController", "Gamma3", -100.0), ("KinematicCompensator", "turn_gain", 0.0),
    ("KinematicCompensator", "rule_file", "/nonexistent/rules.toml"),
])
def test_invalid_parameter_fails_initialization_with_its_name(fmu_dir, model, parameter, value):
    fmu = Driven(fmu_dir / f"{model}.fmu", parameters={parameter: value}, init=False)
    fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    with pytest.raises(FMICallException) as info:
        fmu.fmu.exitInitializationMode()
    # fmi2Error with the C front, which names the parameter; pythonfmu 0.7.0 alone has no fmi2Error: fmi2Fatal
    assert info.value.status == (4 if front.why_not() else 3)
    if not front.why_not():
        assert parameter in fmu.errors()
        fmu.close()
    # (pythonfmu's instance must not be used, not even freed, after fmi2Fatal)


def test_invalid_parameter_message_reaches_the_master(fmu_dir, tmp_path):
    from triwheel.core.errors import SimulationError
    from triwheel.core.fmi.slave import FmuSlave
    slave = FmuSlave("Plant", fmu_file(fmu_dir / "Plant.fmu"), {"m_p": -1.0})
    slave.bind([], ["x_r"])
    slave.initialize(0.0)
    with pytest.raises(SimulationError, match=r"Plant: .*m_p = -1.0 must be > 0"):
        slave.get_outputs()
    slave.terminate()


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_input_makes_dostep_fail_with_a_message(fmu_dir, value):
    from triwheel.core.errors import SimulationError
    from triwheel.core.fmi.slave import FmuSlave
    slave = FmuSlave("Plant", fmu_file(fmu_dir / "Plant.fmu"), {})
    slave.bind(["tau1", "tau2"], ["x_r"])
    slave.initialize(0.0)
    slave.set_inputs([value, 0.0])
    with pytest.raises(SimulationError, match=rf"Plant: fmi2DoStep failed at t = 0 s: .*input tau1 = {value!r}"):
        slave.do_step(0.0, 1e-3)
    slave.terminate()


@pytest.mark.parametrize("model,inputs,step", [
    ("Plant", {"tau1": 40.0, "tau2": -2.0}, 1e-3),
    ("KinematicCompensator", {"x_r": 9.0, "y_r": 1.0, "theta": 0.2}, 0.1),
    ("DynamicController", {"u_c1": 4.0, "y_c2": 0.3, "u1": 3.5, "phi": 0.1}, 0.01),
])
def test_state_restores_inputs_and_internal_state(fmu_dir, model, inputs, step):
    # inputs are set once, before the save: after a restore they must come back with the state
    fmu = Driven(fmu_dir / f"{model}.fmu", parameters={"noise": True, "seed": 3} if model == "KinematicCompensator"
                 else None)
    outs = list(CLASSES[model].outputs)
    fmu.set_many(list(inputs), list(inputs.values()))
    for k in range(5):
        fmu.fmu.doStep(k * step, step)
    saved = fmu.fmu.getFMUstate()
    for k in range(5, 12):
        fmu.fmu.doStep(k * step, step)
    first = fmu.get(outs)
    fmu.set_many(list(inputs), [0.0] * len(inputs))        # disturb the inputs, then restore
    fmu.fmu.setFMUstate(saved)
    for k in range(5, 12):
        fmu.fmu.doStep(k * step, step)
    assert fmu.get(outs) == first
    fmu.fmu.freeFMUstate(saved)
    fmu.close()


def test_a_fixed_parameter_cannot_change_during_the_run(fmu_dir):
    from triwheel.core.fmi.slave import FmuSlave
    slave = FmuSlave("Plant", fmu_file(fmu_dir / "Plant.fmu"), {})
    slave.bind(["tau1"], ["x_r"])
    slave.initialize(0.0)
    slave.do_step(0.0, 0.001)
    vr = slave.variables["m_p"].valueReference
    with pytest.raises(FMICallException) as info:
        slave.fmu.setReal([vr], [40.0])
    # fmi2Error with the C front; pythonfmu 0.7.0 alone has no fmi2Error: fmi2Fatal
    assert info.value.status == (4 if front.why_not() else 3)
    assert any("parameter m_p is fixed: it can only be set before initialization ends (got 40.0" in m
               for _, m in slave.messages), slave.messages
    slave._fatal = bool(front.why_not())                   # pythonfmu alone: not to be freed after fmi2Fatal
    slave.terminate()


@pytest.mark.parametrize("model", ["Plant", "DynamicController", "KinematicCompensator"])
def test_one_step_is_bounded_with_a_message(fmu_dir, model):
    """A host that asks for one huge step (h = 1e6 s) gets fmi2Error at once, not hours of work."""
    from triwheel.components.block import MAX_STEP
    from triwheel.core.errors import SimulationError
    from triwheel.core.fmi.slave import FmuSlave
    slave = FmuSlave(model, fmu_file(fmu_dir / f"{model}.fmu"), {})
    slave.bind([], [])
    slave.initialize(0.0)
    with pytest.raises(SimulationError, match=rf"{model}: fmi2DoStep failed at t = 0 s: .*step size 1000000.0 s "
                                              rf"is longer than one step may be \({MAX_STEP:g} s\)"):
        slave.do_step(0.0, 1e6)
    slave.terminate()
