"""The compensator's baseline laws, Delta omega from a second rule file, uniform sensor noise and the
controller's torque limits (all off or fuzzy by default)."""

import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from triwheel.components import (
    CompensatorParameters,
    ControllerParameters,
    DynamicController,
    KinematicCompensator,
    PostureSensor,
    SensorParameters,
)
from triwheel.components.compensator import LAWS, baseline_gains, kanayama_law, proportional_law, saturate
from triwheel.components.configure import check, defaults
from triwheel.components.errors import ParameterError, RuleBaseError


def test_proportional_law_is_saturated_proportional():
    assert proportional_law(1.0, 2.0, 0.3, 0.2, 0.1, 0.25) == (0.2, 0.2 + 0.25 * math.sin(0.3))
    assert proportional_law(-10.0, 30.0, 0.0, 0.2, 0.1, 0.25) == (-1.0, 1.0)       # sat clips to [-1, 1]
    assert saturate(-3.0) == -1.0 and saturate(0.5) == 0.5


def test_kanayama_law_gives_kanayama_velocities_through_the_output_scaling():
    xi, eta, th, v_d, K_x, K_y, K_t, sg, tg = 0.3, -0.2, 0.1, 1.3, 0.5, 0.25, 1.0, 0.6, 5.0
    dv, dw = kanayama_law(xi, eta, th, v_d, K_x, K_y, K_t, sg, tg)
    # Kanayama et al. (1990): v = v_r cos theta_e + K_x x_e, omega = omega_r + v_r (K_y y_e + K_theta sin theta_e)
    assert v_d + sg * v_d * dv == pytest.approx(v_d * math.cos(th) + K_x * xi, rel=1e-12)
    assert tg * dw / v_d == pytest.approx(v_d * (K_y * eta + K_t * math.sin(th)), rel=1e-12)
    # at the 10 m start error the speed compensation is bounded as the fuzzy law's is
    assert kanayama_law(-10.0, 0.0, 0.8, v_d, K_x, K_y, K_t, sg, tg)[0] == -1.0


@pytest.mark.parametrize("law", LAWS)
def test_each_law_corrects_towards_a_target_ahead_and_left(law):
    comp = KinematicCompensator(CompensatorParameters(law=law))
    ref = comp.planner.reference(10.0)
    # the robot 1 m behind its reference and 0.5 m to the right of it, heading along the path
    c, s = math.cos(ref.theta_d), math.sin(ref.theta_d)
    comp.x_r, comp.y_r, comp.theta = ref.x_rd - c + 0.5 * s, ref.y_rd - s - 0.5 * c, ref.theta_d
    comp.clock.n = 100
    comp.evaluate()
    assert comp.delta_v > 0.0 and comp.delta_omega > 0.0       # speed up, turn left


def test_laws_differ_and_fuzzy_is_the_default():
    assert CompensatorParameters().law == "fuzzy"
    outs = set()
    for law in LAWS:
        comp = KinematicCompensator(CompensatorParameters(law=law))
        comp.x_r, comp.y_r, comp.theta = 10.0, 0.0, 0.0
        comp.evaluate()
        outs.add((comp.delta_v, comp.delta_omega))
    assert len(outs) == len(LAWS)


def test_the_shipped_gains_are_the_defaults_and_points_of_the_tuning_grid():
    doc = tomllib.loads(resources.files("triwheel.components").joinpath("data", "baseline_gains.toml").read_text())
    d = defaults("KinematicCompensator")
    for law, gains in baseline_gains().items():
        assert doc[law]["meets_targets"] in (True, False)
        for name, value in gains.items():
            assert d[name] == value
    # Kanayama's law at critical damping: K_y = K_theta^2 / 4
    k = baseline_gains()["kanayama"]
    assert k["K_y"] == k["K_theta"] ** 2 / 4


def test_bad_law_and_distribution_name_the_parameter():
    with pytest.raises(ParameterError, match="parameter law = 'pid' must be one of fuzzy, proportional, kanayama"):
        check("KinematicCompensator", {"law": "pid"})
    with pytest.raises(ParameterError, match="parameter distribution = 'laplace'"):
        check("KinematicCompensator", {"distribution": "laplace"})
    with pytest.raises(RuleBaseError, match="parameter omega_rule_file = '/nonexistent/rules.toml'"):
        check("KinematicCompensator", {"omega_rule_file": "/nonexistent/rules.toml"})


def test_omega_rule_file_replaces_delta_omega_only(tmp_path):
    from triwheel.study.report.rules import rule_text, write_variants
    paths = write_variants(tmp_path, rule_text())
    full = KinematicCompensator()
    split = KinematicCompensator(CompensatorParameters(omega_rule_file=str(paths["no_line_of_sight"])))
    alone = KinematicCompensator(CompensatorParameters(rule_file=str(paths["no_line_of_sight"])))
    args = (1.3, 2.0, 1.5, 0.2, math.hypot(2.0, 1.5), math.atan2(1.5, 2.0))
    dv_full, dw_full = full.compensations(*args)
    dv_split, dw_split = split.compensations(*args)
    assert dv_split == dv_full                                      # Delta v: the full rule file's
    assert dw_split == alone.compensations(*args)[1] != dw_full     # Delta omega: the other file's


def test_uniform_noise_stays_within_its_bounds_and_is_seeded():
    p = SensorParameters(noise=True, distribution="uniform", seed=3)
    sensor = PostureSensor(p)
    errs = np.array([np.subtract(sensor.measure(k, 0.0, 0.0, 0.0), 0.0) for k in range(4000)])
    assert np.all(np.abs(errs[:, :2]) <= p.sigma_position) and np.all(np.abs(errs[:, 2]) <= p.sigma_heading)
    # a uniform error on [-b, b] has standard deviation b / sqrt(3); 4000 draws: within 3 % (about 3 sigma)
    assert errs[:, 0].std() == pytest.approx(p.sigma_position / math.sqrt(3), rel=0.03)
    assert sensor.measure(7, 1.0, 2.0, 0.3) == PostureSensor(p).measure(7, 1.0, 2.0, 0.3)
    gauss = PostureSensor(SensorParameters(noise=True, seed=3)).measure(7, 1.0, 2.0, 0.3)
    assert gauss != sensor.measure(7, 1.0, 2.0, 0.3)


def _controller(tau_max):
    ctrl = DynamicController(ControllerParameters(tau_max=tau_max))
    ctrl.u_c1, ctrl.u_c1_dot, ctrl.y_c1 = 40.0, 50.0, 2.0         # far ahead of the wheel: a large torque
    ctrl.evaluate()
    return ctrl


def test_torque_limit_clips_and_reports_the_demand():
    free, limited = _controller((0.0, 0.0)), _controller((5.0, 5.0))
    assert free.tau1 == free.tau1_demand and abs(free.tau1) > 5.0            # off by default: no clipping
    assert limited.tau1_demand == free.tau1_demand                          # the law asked for the same
    assert limited.tau1 == math.copysign(5.0, free.tau1)                    # and got the limit
    assert limited.tau2 == limited.tau2_demand == free.tau2                 # tau2 was within its limit
    assert ControllerParameters().tau_max == (0.0, 0.0)
    with pytest.raises(ParameterError, match="tau_max2 = -1.0 must be finite and >= 0"):
        ControllerParameters(tau_max=(1.0, -1.0))
