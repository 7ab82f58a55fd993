"""Kinematic compensator (33)-(35), sensor model, and the adaptive sliding-mode law (37)-(40)."""

import math

import numpy as np
import pytest

from triwheel.components import (
    CompensatorParameters,
    ControllerParameters,
    DynamicController,
    KinematicCompensator,
    Planner,
    PostureSensor,
    RobotParameters,
    SensorParameters,
)
from triwheel.components.compensator import corrected_references, posture_error, wrap_angle
from triwheel.components.dynamics import coriolis_matrix, input_matrix, mass_matrix
from triwheel.components.errors import InputError, ParameterError

ROBOT = RobotParameters()
PLANNER = Planner(rho=ROBOT.rho)


def test_posture_error_is_eq35():
    xi, eta, th = posture_error(1.0, 2.0, 0.5, 0.0, 0.0, math.pi / 2)
    assert (xi, eta) == pytest.approx((2.0, -1.0))       # robot heading +y: the target lies ahead and to the right
    assert th == pytest.approx(wrap_angle(0.5 - math.pi / 2))


@pytest.mark.parametrize("t", [3.3, 12.7, 25.2, 38.9])
@pytest.mark.parametrize("dv,dw", [(0.0, 0.0), (0.4, -0.3), (-0.5, 0.6)])
def test_corrected_reference_derivatives_agree_with_finite_differences(t, dv, dw):
    # the compensations are held over a sample, so (33)'s derivatives are those of the smooth
    # reference with dv, dw fixed; central differences with 1e-4 s are accurate to ~1e-7 here
    d = 1e-4
    def f(tt):
        return corrected_references(PLANNER.reference(tt), dv, dw, ROBOT.a, ROBOT.rho, 0.6, 5.0)
    u_c1, u_c1_dot, y_c2, u_c2, u_c2_dot = f(t)
    p, m = f(t + d), f(t - d)
    assert u_c1_dot == pytest.approx((p[0] - m[0]) / (2 * d), rel=1e-5, abs=1e-6)
    assert u_c2 == pytest.approx((p[2] - m[2]) / (2 * d), rel=1e-5, abs=1e-6)
    assert u_c2_dot == pytest.approx((p[3] - m[3]) / (2 * d), rel=1e-5, abs=1e-6)


def test_zero_compensation_gives_the_flat_reference():
    ref = PLANNER.reference(20.0)
    u_c1, _, y_c2, _, _ = corrected_references(ref, 0.0, 0.0, ROBOT.a, ROBOT.rho, 0.6, 5.0)
    assert y_c2 == pytest.approx(ref.phi_d)
    assert ROBOT.a * u_c1 * math.cos(y_c2) == pytest.approx(ref.v_d)      # v = a u1 cos(phi), Sec. IV-A


def test_compensator_on_the_reference_outputs_the_flat_reference():
    comp = KinematicCompensator()
    ref = PLANNER.reference(0.0)
    comp.x_r, comp.y_r, comp.theta = ref.x_rd, ref.y_rd, ref.theta_d
    comp.evaluate()
    assert (comp.delta_v, comp.delta_omega) == (0.0, 0.0)
    assert comp.y_c2 == pytest.approx(ref.phi_d) and comp.t_c == 0.0


def test_compensator_integrates_y_c1_over_its_segment():
    comp = KinematicCompensator()
    comp.x_r, comp.y_r, comp.theta = 10.0, 0.0, 0.0
    comp.evaluate()
    expected = 0.1 * comp.u_c1 + 0.005 * comp.u_c1_dot
    comp.do_step(0.0, 0.1)
    assert comp.y_c1 == expected and comp.clock.time == 0.1


def test_compensator_rejects_non_finite_posture():
    comp = KinematicCompensator()
    comp.x_r = float("inf")
    with pytest.raises(InputError, match="KinematicCompensator: input x_r = inf is not finite"):
        comp.evaluate()


def test_sensor_noise_is_seeded_and_has_the_stated_spread():
    on = PostureSensor(SensorParameters(noise=True, seed=7))
    assert on.measure(3, 1.0, 2.0, 0.5) == on.measure(3, 1.0, 2.0, 0.5)
    assert on.measure(3, 1.0, 2.0, 0.5) != PostureSensor(SensorParameters(noise=True, seed=8)).measure(3, 1.0, 2.0, 0.5)
    assert PostureSensor(SensorParameters(noise=False)).measure(3, 1.0, 2.0, 0.5) == (1.0, 2.0, 0.5)
    samples = np.array([on.measure(k, 0.0, 0.0, 0.0) for k in range(20000)])
    # standard error of a standard deviation from 20000 samples is 0.5 %: 3 % is six of them
    assert samples[:, 0].std() == pytest.approx(0.10, rel=0.03)
    assert samples[:, 2].std() == pytest.approx(math.radians(5.0), rel=0.03)


@pytest.mark.parametrize("kwargs,message", [({"seed": -1}, "seed = -1"), ({"sigma_position": -0.1}, "sigma_position"),
                                            ({"seed": 1.5}, "seed = 1.5")])
def test_sensor_parameters_rejected(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        SensorParameters(**kwargs)


def _controller_on_reference(theta_hat, phi=0.4, u2=0.7):
    ctrl = DynamicController(ControllerParameters(theta_hat_0=theta_hat))
    ref = dict(y_c1=1.0, y_c2=phi, u_c1=4.0, u_c2=u2, u_c1_dot=0.8, u_c2_dot=-0.3, t_c=0.0)
    for k, v in ref.items():
        setattr(ctrl, k, v)
    ctrl.varphi_3, ctrl.phi, ctrl.u1, ctrl.u2 = 1.0, phi, 4.0, u2
    ctrl.evaluate()
    return ctrl, ref


def test_control_law_on_the_reference_with_true_parameters_is_the_inverse_model():
    # s = 0 and Theta_hat = Theta: tau = B^-1 (M u_c_dot + C u_c), eqs. (38) and (40)
    ctrl, ref = _controller_on_reference(ROBOT.Theta)
    M = np.array(mass_matrix(ref["y_c2"], ROBOT.Theta, ROBOT.eta_a))
    C = np.array(coriolis_matrix(ref["y_c2"], ref["u_c2"], ROBOT.Theta, ROBOT.eta_a))
    B = np.array(input_matrix(ref["y_c2"], ROBOT.eta_a))
    lhs = B @ [ctrl.tau1, ctrl.tau2]
    assert lhs == pytest.approx(M @ [ref["u_c1_dot"], ref["u_c2_dot"]] + C @ [ref["u_c1"], ref["u_c2"]], rel=1e-12)
    assert (ctrl.s1, ctrl.s2) == (0.0, 0.0)


def test_adaptive_law_sign_and_euler_step():
    ctrl, _ = _controller_on_reference((0.1, 0.1, 0.1, 0.001))
    ctrl.u1 = 4.5                                  # s1 = 0.5 > 0
    ctrl.evaluate()
    before, rate = ctrl.get_state()[1:], ctrl._theta_hat_dot
    ctrl.do_step(0.0, 0.01)
    assert ctrl.get_state()[1:] == tuple(b + 0.01 * r for b, r in zip(before, rate, strict=True))
    # Theta_hat_dot = -Gamma^-1 Delta^T s: the first entry's regressor is u_s1_dot sin^2 + ..., here > 0
    assert rate[0] < 0.0 and ctrl.s1 > 0.0


def test_controller_extrapolates_the_reference_segment():
    ctrl, ref = _controller_on_reference(ROBOT.Theta)
    ctrl.do_step(0.0, 0.01)
    ctrl.varphi_3 = ref["y_c1"] + 0.01 * ref["u_c1"] + 0.5e-4 * ref["u_c1_dot"]
    ctrl.phi = ref["y_c2"] + 0.01 * ref["u_c2"] + 0.5e-4 * ref["u_c2_dot"]
    ctrl.u1, ctrl.u2 = ref["u_c1"] + 0.01 * ref["u_c1_dot"], ref["u_c2"] + 0.01 * ref["u_c2_dot"]
    ctrl.evaluate()
    assert (ctrl.s1, ctrl.s2) == pytest.approx((0.0, 0.0), abs=1e-12)   # on the segment at t = 10 ms


@pytest.mark.parametrize("kwargs,message", [({"K_s": (10.0, 0.0)}, r"K_s2 = 0.0"),
                                            ({"Gamma": (1, 2, 3)}, "Gamma"),
                                            ({"sample_period": -0.01}, "sample_period = -0.01"),
                                            ({"Lambda": (4.0, float("nan"))}, r"Lambda2 = nan")])
def test_controller_parameters_rejected(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        ControllerParameters(**kwargs)


def test_compensator_parameters_rejected():
    with pytest.raises(ParameterError, match="speed_gain = 0"):
        CompensatorParameters(speed_gain=0)
