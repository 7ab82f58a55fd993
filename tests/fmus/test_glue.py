"""The FMU slave classes used directly, as pythonfmu's own tests do (no FMI, no binary): the
glue moves values to and from the component and nothing else, and a tunable parameter set
during the run changes the gain from that instant on while the state carries over."""

import pytest

from triwheel.components.configure import BUILDERS
from triwheel.fmus.triwheel_dynamic_controller import DynamicController as ControllerSlave
from triwheel.fmus.triwheel_plant import Plant as PlantSlave

T = 0.01           # the controller's period
INPUTS = {"varphi_3": 0.2, "phi": 0.05, "u1": 3.0, "u2": 0.1, "y_c1": 0.1, "y_c2": 0.04, "u_c1": 3.5,
          "u_c2": 0.0, "u_c1_dot": 0.2, "u_c2_dot": 0.0, "t_c": 0.0}
OUTPUTS = ("tau1", "tau2", "theta_hat1", "theta_hat2", "theta_hat3", "theta_hat4", "s1", "s2", "tau1_demand",
           "tau2_demand")


def _refs(slave):
    return {v.name: vr for vr, v in slave.vars.items()}


def _start(slave):
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()


def _outputs(slave, refs):
    return slave.get_real([refs[n] for n in OUTPUTS])


def test_the_plant_slave_used_directly_equals_its_component():
    slave = PlantSlave(instance_name="plant")
    refs = _refs(slave)
    _start(slave)
    slave.set_real([refs["tau1"], refs["tau2"]], [20.0, 1.5])
    comp = BUILDERS["Plant"]({})
    comp.tau1, comp.tau2 = 20.0, 1.5
    for k in range(50):
        assert slave.do_step(k * 1e-3, 1e-3)
        comp.do_step(k * 1e-3, 1e-3)
    names = ("x_r", "y_r", "theta", "phi", "varphi_3", "u1", "u2")
    # the same arithmetic on the same floats: equal to the last bit
    assert slave.get_real([refs[n] for n in names]) == [getattr(comp, n) for n in names]


def test_a_tunable_gain_set_mid_run_acts_from_then_on_and_keeps_the_state():
    slave = ControllerSlave(instance_name="controller")
    refs = _refs(slave)
    _start(slave)
    slave.set_real([refs[n] for n in INPUTS], list(INPUTS.values()))
    for k in range(20):                                        # 0.2 s with the paper's K_s2 = 10
        assert slave.do_step(k * T, T)
    before = _outputs(slave, refs)
    slave.set_real([refs["K_s2"]], [5.0])                      # tunable: retuned, not refused
    assert slave.get_real([refs["K_s2"]]) == [5.0]
    after = _outputs(slave, refs)
    for k in range(20, 40):
        assert slave.do_step(k * T, T)
    end = _outputs(slave, refs)

    # the oracle: the component stepped 0.2 s with K_s2 = 10, then rebuilt with K_s2 = 5 from its state
    first = BUILDERS["DynamicController"]({})
    second = BUILDERS["DynamicController"]({"K_s2": 5.0})
    for comp in (first, second):
        for name, value in INPUTS.items():
            setattr(comp, name, value)
    for k in range(20):
        first.do_step(k * T, T)
    first.evaluate()
    assert before == [getattr(first, n) for n in OUTPUTS]
    second.set_state(first.get_state())
    second.evaluate()
    # at the same instant, the new gain changes tau2 (through K_s2 s2) and nothing of the state
    assert after == [getattr(second, n) for n in OUTPUTS]
    assert after[1] != before[1] and after[2:6] == before[2:6]
    for k in range(20, 40):
        second.do_step(k * T, T)
    second.evaluate()
    assert end == [getattr(second, n) for n in OUTPUTS]


def test_a_fixed_parameter_set_mid_run_is_refused_with_its_name():
    slave = ControllerSlave(instance_name="controller")
    refs = _refs(slave)
    _start(slave)
    # without the C front around it, the slave raises (pythonfmu makes that fmi2Fatal); the front
    # turns the same refusal into fmi2Error (tests/fmus/test_front.py)
    with pytest.raises(Exception, match=r"DynamicController: parameter sample_period is fixed"):
        slave.set_real([refs["sample_period"]], [0.02])
