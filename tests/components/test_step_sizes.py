"""Any communication step: each component stepped at 0.25x, 1x, 1.5x and 10x its period.

Inputs are held constant over the whole run, so runs with different steps see the same
inputs and differ only in how the component serves the steps. Times are accumulated as
hosts do (``t += h``, FMPy), so communication points drift off t0 + n T by rounding.
"""

import math
import subprocess
import sys

import pytest

from triwheel.components import DynamicController, KinematicCompensator, Plant
from triwheel.components.block import TIME_TOLERANCE
from triwheel.components.configure import BUILDERS
from triwheel.components.errors import InputError

INPUTS = {
    "Plant": {"tau1": 40.0, "tau2": -2.0},
    "DynamicController": {"varphi_3": 0.2, "phi": 0.1, "u1": 3.5, "u2": 0.05, "y_c1": 0.0, "y_c2": 0.3,
                          "u_c1": 4.0, "u_c2": 0.2, "u_c1_dot": 0.5, "u_c2_dot": -0.1, "t_c": 0.0},
    "KinematicCompensator": {"x_r": 9.0, "y_r": 1.0, "theta": 0.2},
}
PARAMETERS = {"Plant": {}, "DynamicController": {}, "KinematicCompensator": {"noise": True, "seed": 3}}
PERIODS = {"Plant": 1e-3, "DynamicController": 1e-2, "KinematicCompensator": 1e-1}
FACTORS = (0.25, 1.0, 1.5, 10.0)


def _run(kind, h, periods):
    """{k: outputs} at every communication point that is the k-th multiple of the period, over ``periods``."""
    comp = BUILDERS[kind](PARAMETERS[kind])
    for name, value in INPUTS[kind].items():
        setattr(comp, name, value)
    T = PERIODS[kind]
    out, t, held = {}, 0.0, {}
    while t < periods * T - 1e-9 * T:
        comp.evaluate()
        k = t / T
        if abs(k - round(k)) < 1e-6:
            out[round(k)] = [getattr(comp, n) for n in comp.outputs]
        else:
            held[k] = [getattr(comp, n) for n in comp.outputs]
        comp.do_step(t, h)
        t += h
    comp.evaluate()
    out[round(t / T)] = [getattr(comp, n) for n in comp.outputs]
    return out, held


@pytest.mark.parametrize("factor", FACTORS)
@pytest.mark.parametrize("kind", ["DynamicController", "KinematicCompensator"])
def test_sampled_block_gives_the_same_outputs_at_common_instants(kind, factor):
    reference, _ = _run(kind, PERIODS[kind], 30)
    out, held = _run(kind, factor * PERIODS[kind], 30)
    common = sorted(set(reference) & set(out))
    assert len(common) >= 3
    for k in common:
        # exact: a sample is taken at t0 + n T with the same inputs and state whatever the step,
        # and the state update (Theta_hat Euler step, y_c1 integral) is the same arithmetic
        assert out[k] == reference[k], (kind, factor, k)
    for k, values in held.items():
        # between sample instants the outputs of the last instant are held (y_c1 at t_c included)
        assert values == reference[math.floor(k + 1e-6)], (kind, factor, k)


@pytest.mark.parametrize("factor", FACTORS)
def test_plant_gives_the_same_outputs_at_common_instants(factor):
    reference, _ = _run("Plant", 1e-3, 60)
    out, _ = _run("Plant", factor * 1e-3, 60)
    common = sorted(set(reference) & set(out))
    assert len(common) >= 5
    for k in common:
        if factor in (1.0, 10.0):
            # whole multiples of the internal step integrate with the internal step itself: exact
            assert out[k] == reference[k], (factor, k)
        else:
            # substeps of 0.25 ms / 0.75 ms instead of 1 ms: RK4's global error is O(h^4), about
            # 1e-12 of the state here over 60 ms; 1e-10 relative is a hundred times that
            assert out[k] == pytest.approx(reference[k], rel=1e-10, abs=1e-12), (factor, k)


def test_plant_substeps_never_exceed_the_internal_step():
    plant = Plant(internal_step=1e-3)
    plant.tau1 = 40.0
    calls = []
    integrate = plant._integrate
    plant._integrate = lambda x, k, h: calls.append((k, h)) or integrate(x, k, h)
    for t, h in ((0.0, 2.5e-3), (2.5e-3, 0.25e-3), (2.75e-3, 7.25e-3)):
        plant.do_step(t, h)
    assert calls == [(3, 2.5e-3 / 3), (1, 0.25e-3), (8, 7.25e-3 / 8)]
    assert plant.clock.between is None and plant.clock.n == 10       # 10 ms: back on the 1 ms grid


@pytest.mark.parametrize("kind", ["Plant", "DynamicController", "KinematicCompensator"])
def test_state_saved_between_instants_restores_the_run(kind):
    T = PERIODS[kind]
    comp = BUILDERS[kind](PARAMETERS[kind])
    for name, value in INPUTS[kind].items():
        setattr(comp, name, value)
    comp.do_step(0.0, 1.5 * T)                          # between two instants
    saved = comp.get_state()
    comp.do_step(1.5 * T, 2.25 * T)
    comp.evaluate()
    first = [getattr(comp, n) for n in comp.outputs]
    for name in INPUTS[kind]:                            # other inputs now: the held sample must not move
        setattr(comp, name, 0.5)
    comp.set_state(saved)
    comp.evaluate()
    for name, value in INPUTS[kind].items():
        setattr(comp, name, value)
    comp.do_step(1.5 * T, 2.25 * T)
    comp.evaluate()
    assert [getattr(comp, n) for n in comp.outputs] == first


def test_held_outputs_ignore_inputs_set_between_instants():
    ctrl = DynamicController()
    for name, value in INPUTS["DynamicController"].items():
        setattr(ctrl, name, value)
    ctrl.do_step(0.0, 0.004)
    ctrl.evaluate()
    tau = (ctrl.tau1, ctrl.tau2)
    ctrl.u1 = 10.0                                       # a new input 4 ms into the 10 ms period
    ctrl.evaluate()
    assert (ctrl.tau1, ctrl.tau2) == tau                 # held until the next sample instant
    ctrl.do_step(0.004, 0.006)                           # reaches t = 10 ms: the next sample sees u1 = 10
    ctrl.evaluate()
    assert ctrl.tau1 != tau[0]


@pytest.mark.parametrize("cls", [Plant, DynamicController, KinematicCompensator])
def test_steps_that_cannot_be_served_raise_input_error_naming_the_step(cls):
    comp = cls()
    for h in (0.0, -0.01, float("nan"), float("inf")):
        with pytest.raises(InputError, match=rf"{cls.__name__}: step size {h!r} s is not allowed: "
                                             r"a step must be finite and > 0 s"):
            comp.do_step(0.0, h)
    with pytest.raises(InputError, match=rf"{cls.__name__}: step requested from t = 0.5 s but the block is at "
                                         r"t = 0.0 s: a step must start where the last one ended"):
        comp.do_step(0.5, 0.01)


def test_accumulated_host_time_stays_on_the_sample_instants():
    # FMPy adds h to its time: 10 000 steps of 1 ms end about 1e-12 s off 10 s, far inside the tolerance
    ctrl = DynamicController()
    t = 0.0
    for _ in range(10_000):
        ctrl.do_step(t, 1e-3)
        t += 1e-3
    assert t != 10.0 and abs(t - 10.0) < 1e-3 * TIME_TOLERANCE * 10.0
    assert ctrl.clock.between is None and ctrl.clock.n == 1000 and ctrl.clock.time == 10.0


@pytest.mark.parametrize("module", ["triwheel.components", "triwheel.components.plant",
                                    "triwheel.components.controller", "triwheel.components.configure"])
def test_importing_the_components_does_not_load_scipy(module):
    code = f"import sys, {module}; print('scipy' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"
