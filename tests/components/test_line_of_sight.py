"""The line of sight behind the robot: a hysteresis on the turn direction, saved with the state."""

import math

import pytest

from triwheel.components import CompensatorParameters, KinematicCompensator, SensorParameters
from triwheel.components.compensator import LOS_BEHIND_BAND, LOS_HYSTERESIS_DISTANCE, line_of_sight

DEG = math.radians(1.0)


def _los(los_deg, d_e=10.0, theta_e_deg=0.0, side=0):
    """line_of_sight for a desired position at d_e and angle los_deg from the robot."""
    xi, eta = d_e * math.cos(los_deg * DEG), d_e * math.sin(los_deg * DEG)
    los, new_side = line_of_sight(xi, eta, d_e, theta_e_deg * DEG, side)
    return los / DEG, new_side


@pytest.mark.parametrize("los_deg", [-149.0, -90.0, -1.0, 0.0, 45.0, 149.0])
@pytest.mark.parametrize("side", [-1, 0, 1])
def test_outside_the_band_it_is_atan2_and_remembers_the_side(los_deg, side):
    los, new_side = _los(los_deg, side=side)
    assert los == pytest.approx(los_deg, abs=1e-12)
    assert new_side == (1 if los_deg >= 0.0 else -1)


@pytest.mark.parametrize("theta_e_deg,side", [(45.0, 1), (-45.0, -1), (0.0, 1)])
def test_straight_behind_at_the_start_takes_the_side_of_the_heading_error(theta_e_deg, side):
    # Section V: the desired position straight behind (atan2 gives +180), desired heading +45 deg
    los, new_side = line_of_sight(-10.0, 0.0, 10.0, theta_e_deg * DEG, 0)
    assert new_side == side and los == math.copysign(math.pi, side)


@pytest.mark.parametrize("los_deg", [-179.0, -160.0, -(180.0 - LOS_BEHIND_BAND / DEG) - 0.5])
def test_within_the_band_noise_cannot_flip_the_side(los_deg):
    # last seen on the left (+): a measurement just across the back still counts as on the left
    assert _los(los_deg, side=1) == (pytest.approx(180.0, abs=1e-12), 1)
    assert _los(-los_deg, side=1)[0] == pytest.approx(-los_deg, abs=1e-12)   # on its side: unchanged


def test_close_to_the_desired_position_there_is_no_hysteresis():
    # below LOS_HYSTERESIS_DISTANCE the line of sight is mostly noise: plain atan2
    los, side = _los(-179.0, d_e=0.9 * LOS_HYSTERESIS_DISTANCE, side=1)
    assert los == pytest.approx(-179.0, abs=1e-12) and side == -1


def test_the_side_is_part_of_the_saved_state():
    params = CompensatorParameters(sensor=SensorParameters(noise=True, seed=7))

    def start(comp):
        comp.x_r, comp.y_r, comp.theta = 10.0, 0.0, 0.0       # Section V's initial posture
        return comp

    comp = start(KinematicCompensator(params))
    comp.do_step(0.0, 0.1)
    saved = comp.get_state()
    assert saved[2] == 1                # turned round anticlockwise: theta_e = +45 deg
    comp.do_step(0.1, 0.1)
    comp.evaluate()
    expected = (comp.los_e, comp.delta_omega, comp.get_state())
    other = start(KinematicCompensator(params))
    other.set_state(saved)
    other.do_step(0.1, 0.1)
    other.evaluate()
    assert (other.los_e, other.delta_omega, other.get_state()) == expected
    flipped = start(KinematicCompensator(params))
    flipped.set_state((saved[0], saved[1], -1))              # the side changes what the rules see
    flipped.do_step(0.1, 0.1)
    flipped.evaluate()
    assert flipped.los_e < 0.0 < comp.los_e
