"""Cubic-spline planner: waypoints, start heading, analytic derivatives."""

import math

import numpy as np
import pytest

from triwheel.components import SECTION_V_WAYPOINTS, Planner, PlannerParameters
from triwheel.components.errors import ParameterError
from triwheel.components.planner import format_waypoints, parse_waypoints

PLANNER = Planner(PlannerParameters(), rho=1.25)


def test_passes_through_every_waypoint():
    knots = PLANNER.spline.x
    for t, (x, y) in zip(knots, SECTION_V_WAYPOINTS, strict=True):
        ref = PLANNER.reference(float(t))
        assert (ref.x_rd, ref.y_rd) == pytest.approx((x, y), abs=1e-9)   # interpolation is exact up to rounding


def test_start_heading_is_clamped_to_45_degrees():
    assert math.degrees(PLANNER.reference(0.0).theta_d) == pytest.approx(45.0, abs=1e-9)


def test_unclamped_start_is_the_plain_spline_heading():
    free = Planner(PlannerParameters(clamp_start_heading=False))
    # the plain spline starts at about 80 deg
    assert math.degrees(free.reference(0.0).theta_d) == pytest.approx(79.85, abs=0.05)


@pytest.mark.parametrize("t", np.linspace(0.3, 44.7, 23))
def test_derivatives_agree_with_finite_differences(t):
    # central differences with step 1e-4 s: truncation error ~1e-8 relative to these O(1) signals,
    # but omega_ddot jumps at the knots (the cubic's third derivative is piecewise constant), so
    # points within 2e-4 s of a knot are skipped.
    d = 1e-4
    if np.min(np.abs(PLANNER.spline.x - t)) < 2 * d:
        pytest.skip("too close to a knot")
    r, rp, rm = PLANNER.reference(t), PLANNER.reference(t + d), PLANNER.reference(t - d)
    assert r.v_d_dot == pytest.approx((rp.v_d - rm.v_d) / (2 * d), rel=1e-5, abs=1e-6)
    assert r.v_d_ddot == pytest.approx((rp.v_d_dot - rm.v_d_dot) / (2 * d), rel=1e-5, abs=1e-6)
    assert r.omega_d_dot == pytest.approx((rp.omega_d - rm.omega_d) / (2 * d), rel=1e-5, abs=1e-6)
    assert r.omega_d_ddot == pytest.approx((rp.omega_d_dot - rm.omega_d_dot) / (2 * d), rel=1e-5, abs=1e-6)
    dtheta = math.remainder(rp.theta_d - rm.theta_d, 2 * math.pi) / (2 * d)
    assert r.omega_d == pytest.approx(dtheta, rel=1e-5, abs=1e-6)     # omega_d is the heading rate
    assert r.phi_d == pytest.approx(math.atan(1.25 * r.omega_d / r.v_d))


def test_reference_continues_along_end_tangent_after_t_f():
    end, later = PLANNER.reference(45.0), PLANNER.reference(50.0)
    assert later.omega_d == 0.0 and later.v_d == pytest.approx(end.v_d)
    assert math.hypot(later.x_rd - end.x_rd, later.y_rd - end.y_rd) == pytest.approx(5.0 * end.v_d)


def test_waypoint_text_round_trip_and_errors():
    assert parse_waypoints(format_waypoints(SECTION_V_WAYPOINTS)) == SECTION_V_WAYPOINTS
    with pytest.raises(ParameterError, match="'x1,y1; x2,y2; ...'"):
        parse_waypoints("0,0; 1")
    with pytest.raises(ParameterError, match="waypoints 2 and 3 are both"):
        PlannerParameters(waypoints=((0, 0), (1, 1), (1, 1)))
    with pytest.raises(ParameterError, match="duration = -1"):
        PlannerParameters(duration=-1)
