"""Reduced Appell equation (31), Lemmas 1-2, regressor (38), kinematics (32) and constraints (7)-(10)."""

import math

import numpy as np
import pytest

from triwheel.components import Plant, PlantInitialState, RobotParameters
from triwheel.components.dynamics import (
    coriolis_matrix,
    input_matrix,
    input_matrix_inverse,
    kinetic_energy,
    mass_matrix,
    regressor,
)
from triwheel.components.kinematics import generalized_velocities, rolling_constraint_residuals

ROBOT = RobotParameters()
THETA, ETA = ROBOT.Theta, ROBOT.eta_a
rng = np.random.default_rng(20261214)
STATES = [(rng.uniform(-math.pi, math.pi), rng.uniform(-10, 10), rng.uniform(-3, 3)) for _ in range(200)]


def test_derived_inertias_match_the_papers_theta_true():
    # the paper's Theta_true = [1, 2.3, 0.3, 0.09] is rounded; with b = 0.5 m the exact Theta is
    # [1.00195, 2.34, 0.27, 0.09] (eq. 31 by hand); 1e-5 covers its 6 digits.
    assert ROBOT.Theta == pytest.approx((1.00195, 2.34, 0.27, 0.09), abs=1e-5)


@pytest.mark.parametrize("phi,u1,u2", STATES)
def test_lemma1_mass_matrix_symmetric_positive_definite(phi, u1, u2):
    M = np.array(mass_matrix(phi, THETA, ETA))
    assert np.all(np.linalg.eigvals(M).real > 0.0) and np.allclose(M, M.T)


@pytest.mark.parametrize("phi,u1,u2", STATES)
def test_lemma2_mdot_minus_2c_is_skew(phi, u1, u2):
    # M_dot = dM/dphi * phi_dot, by central differences (step 1e-6: truncation ~1e-12, rounding ~1e-10).
    d = 1e-6
    dM = (np.array(mass_matrix(phi + d, THETA, ETA)) - np.array(mass_matrix(phi - d, THETA, ETA))) / (2 * d)
    Pi = dM * u2 - 2.0 * np.array(coriolis_matrix(phi, u2, THETA, ETA))
    assert np.allclose(Pi + Pi.T, 0.0, atol=1e-8)


@pytest.mark.parametrize("phi,u1,u2", STATES[:50])
def test_regressor_identity(phi, u1, u2):
    us1, us2, us1_dot, us2_dot = rng.uniform(-5, 5, 4)
    M = np.array(mass_matrix(phi, THETA, ETA))
    C = np.array(coriolis_matrix(phi, u2, THETA, ETA))
    lhs = M @ [us1_dot, us2_dot] + C @ [us1, us2]
    rhs = np.array(regressor(phi, u2, us1, us2, us1_dot, us2_dot, ETA)) @ THETA
    assert lhs == pytest.approx(rhs, rel=1e-12, abs=1e-12)   # same products summed in another order


def test_input_matrix_inverse():
    for phi, _, _ in STATES[:20]:
        assert np.array(input_matrix(phi, ETA)) @ np.array(input_matrix_inverse(phi, ETA)) == pytest.approx(np.eye(2))


@pytest.mark.parametrize("phi,u1,u2", STATES[:50])
def test_kinematics_satisfy_rolling_constraints(phi, u1, u2):
    theta = rng.uniform(-math.pi, math.pi)
    q_dot = generalized_velocities(theta, phi, u1, u2, ROBOT.a, ETA, ROBOT.eta_b)
    residuals = rolling_constraint_residuals(theta, phi, q_dot, ROBOT.a, ROBOT.b, ROBOT.rho)
    assert residuals == pytest.approx((0.0,) * 4, abs=1e-12)   # rounding of O(10) velocities


def _energy_drift(h, t_end=10.0):
    plant = Plant(ROBOT, PlantInitialState(0.0, 0.0, 0.0, 0.3, 0.0, 3.0, 2.0), internal_step=h)
    e0 = kinetic_energy(plant.phi, plant.u1, plant.u2, THETA, ETA)
    plant.do_step(0.0, t_end)
    return abs(kinetic_energy(plant.phi, plant.u1, plant.u2, THETA, ETA) - e0) / e0


def test_energy_conserved_without_torque_and_drift_shrinks_with_rk4_order():
    assert _energy_drift(1e-3) < 1e-9          # RK4 at 1 ms over 10 s: the claim of plant.py
    # At 1 ms the drift is near rounding (1e-13), so the order is measured at 20 and 10 ms, where
    # it is far above rounding: order 4 predicts a ratio of at least 2^4 = 16 (measured: about 29).
    ratio = _energy_drift(2e-2) / _energy_drift(1e-2)
    assert 12.0 < ratio < 64.0


def test_plant_time_is_integer_steps_and_rejects_steps_it_cannot_serve():
    plant = Plant(internal_step=1e-3)
    for n in range(1000):
        plant.do_step(n * 1e-3, 1e-3)
    assert plant.clock.n == 1000 and plant.clock.time == 1.0
    plant.do_step(1.0, 1.5e-3)                         # off the 1 ms grid: two substeps of 0.75 ms
    assert plant.clock.time == 1.0 + 1.5e-3 and plant.clock.between is not None
    plant.do_step(1.0015, 0.5e-3)                      # back on the grid (within TIME_TOLERANCE)
    assert plant.clock.between is None and plant.clock.n == 1002
    with pytest.raises(ValueError, match="block is at t = 1.002"):
        plant.do_step(2.0, 1e-3)
    for h in (0.0, -1e-3, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=rf"step size {h!r} s is not allowed: a step must be finite and > 0 s"):
            plant.do_step(1.002, h)


def test_plant_rejects_non_finite_torque():
    plant = Plant()
    plant.tau1 = float("nan")
    with pytest.raises(ValueError, match="input tau1 = nan is not finite"):
        plant.do_step(0.0, 1e-3)


@pytest.mark.parametrize("field", ["a", "m_p", "b", "rho_f"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_robot_parameters_rejected(field, value):
    with pytest.raises(ValueError, match=f"parameter {field} = "):
        RobotParameters(**{field: value})


def test_plant_integrator_agrees_with_the_reference_dynamics():
    # Plant._integrate writes (32) and (36) out on floats for speed; an RK4 step built from
    # dynamics.acceleration and kinematics.posture_rates must give the same state (to rounding).
    from triwheel.components.dynamics import acceleration
    from triwheel.components.kinematics import posture_rates
    x0 = (1.0, 2.0, 0.3, 0.4, 0.5, 3.0, -1.0)
    plant = Plant(ROBOT, PlantInitialState(*x0), internal_step=1e-3)
    plant.tau1, plant.tau2 = 40.0, -5.0

    def f(x):
        _, _, th, ph, _, u1, u2 = x
        return (*posture_rates(th, ph, u1, ROBOT.a, ETA), u2, u1, *acceleration(ph, u1, u2, 40.0, -5.0, THETA, ETA))

    h = 1e-3
    k1 = f(x0)
    k2 = f([a + h / 2 * b for a, b in zip(x0, k1, strict=True)])
    k3 = f([a + h / 2 * b for a, b in zip(x0, k2, strict=True)])
    k4 = f([a + h * b for a, b in zip(x0, k3, strict=True)])
    ref = [a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x0, k1, k2, k3, k4, strict=True)]
    plant.do_step(0.0, h)
    assert plant.get_state()[1:] == pytest.approx(ref, rel=1e-13, abs=1e-15)   # same formulas, other order
