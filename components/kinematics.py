"""Nonholonomic kinematics of the robot: eq. (32) and the rolling constraints (7)-(10).

Contract
--------
posture (x_r, y_r, theta): rear-axle centre Q_r [m] and heading [rad]
phi: steering angle [rad]; u1 = varphi_3_dot, u2 = phi_dot [rad/s]
"""

from collections.abc import Sequence
from math import cos, sin


def posture_rates(theta: float, phi: float, u1: float, a: float, eta_a: float) -> tuple[float, float, float]:
    """(x_r_dot, y_r_dot, theta_dot) of eq. (32)."""
    v = a * u1 * cos(phi)
    return v * cos(theta), v * sin(theta), eta_a * u1 * sin(phi)


def generalized_velocities(theta: float, phi: float, u1: float, u2: float, a: float, eta_a: float,
                           eta_b: float) -> tuple[float, float, float, float, float, float]:
    """q_dot = A(q) y_dot of eq. (17): (x_r, y_r, theta, varphi_1, varphi_3, phi) rates."""
    x_dot, y_dot, theta_dot = posture_rates(theta, phi, u1, a, eta_a)
    return (x_dot, y_dot, theta_dot, (cos(phi) - eta_b * sin(phi)) * u1, u1, u2)


def rolling_constraint_residuals(theta: float, phi: float, q_dot: Sequence[float], a: float, b: float,
                                 rho: float) -> tuple[float, float, float, float]:
    """Residuals of the nonholonomic constraints (7)-(10); all zero for a rolling robot."""
    x_dot, y_dot, theta_dot, varphi1_dot, varphi3_dot, _ = q_dot
    sp, cp = sin(theta + phi), cos(theta + phi)
    return (x_dot * sin(theta) - y_dot * cos(theta),                                    # (7)
            x_dot * cos(theta) + y_dot * sin(theta) - b * theta_dot - a * varphi1_dot,  # (8)
            x_dot * sp - y_dot * cp - rho * theta_dot * cos(phi),                       # (9)
            x_dot * cp + y_dot * sp + rho * theta_dot * sin(phi) - a * varphi3_dot)     # (10)
