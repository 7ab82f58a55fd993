"""Reduced Appell equation of the robot: M(y), C(y, u), B(y) of eq. (31) and the regressor of eq. (38).

Contract
--------
y = (varphi_3, phi): front-wheel spin angle and steering angle [rad]
u = (u1, u2) = (varphi_3_dot, phi_dot) [rad/s]
tau = (tau1, tau2): spin and steering torques on the front wheel [N m]
Theta = (eta_a^2 I_1, I_2, I_3, I_m) [kg m^2]; eta_a = a / rho [-]

All matrices are written in terms of Theta, so the plant (true Theta) and the
controller (estimate Theta_hat) share one implementation. Functions take and
return Python floats and tuples: these 2x2 expressions are evaluated at 1 kHz
and small numpy arrays would cost more than the arithmetic.
"""

from collections.abc import Sequence
from math import cos, sin

#: A 2x2 matrix as rows of floats.
Matrix2 = tuple[tuple[float, float], tuple[float, float]]


def mass_matrix(phi: float, Theta: Sequence[float], eta_a: float) -> Matrix2:
    """M(y) of eq. (31) as ((M11, M12), (M21, M22)); symmetric, positive definite (Lemma 1)."""
    t1, t2, t3, t4 = Theta
    s, c = sin(phi), cos(phi)
    m12 = eta_a * t4 * s
    return ((t1 * s * s + t2 * c * c + t3, m12), (m12, t4))


def coriolis_matrix(phi: float, u2: float, Theta: Sequence[float], eta_a: float) -> Matrix2:
    """C(y, u) of eq. (31); M_dot - 2C is skew-symmetric (Lemma 2)."""
    t1, t2, _, t4 = Theta
    return ((0.5 * (t1 - t2) * u2 * sin(2.0 * phi), 0.0), (eta_a * t4 * u2 * cos(phi), 0.0))


def input_matrix(phi: float, eta_a: float) -> Matrix2:
    """B(y) of eq. (31)."""
    return ((1.0, eta_a * sin(phi)), (0.0, 1.0))


def input_matrix_inverse(phi: float, eta_a: float) -> Matrix2:
    """B(y)^-1 = [[1, -eta_a sin phi], [0, 1]]; B is square and invertible, so B# = B^-1 (eq. 40)."""
    return ((1.0, -eta_a * sin(phi)), (0.0, 1.0))


def acceleration(phi: float, u1: float, u2: float, tau1: float, tau2: float, Theta: Sequence[float],
                 eta_a: float) -> tuple[float, float]:
    """u_dot from eq. (36): M(y) u_dot = B(y) tau - C(y, u) u, solved in closed form."""
    t1, t2, t3, t4 = Theta
    s, c = sin(phi), cos(phi)
    m11 = t1 * s * s + t2 * c * c + t3
    m12 = eta_a * t4 * s
    r1 = tau1 + eta_a * s * tau2 - (t1 - t2) * u2 * s * c * u1   # (B tau - C u)_1
    r2 = tau2 - eta_a * t4 * u2 * c * u1                                     # (B tau - C u)_2
    det = m11 * t4 - m12 * m12
    return ((t4 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)


def regressor(phi: float, u2: float, us1: float, us2: float, us1_dot: float, us2_dot: float,
              eta_a: float) -> tuple[tuple[float, float, float, float], tuple[float, float, float, float]]:
    """Regressor Delta(y, u, u_s, u_s_dot) of eq. (38): 2x4 (the paper prints a third row of zeros, an artefact).

    M(y) u_s_dot + C(y, u) u_s = Delta Theta.
    """
    s, c = sin(phi), cos(phi)
    coupling = 0.5 * us1 * u2 * sin(2.0 * phi)
    return ((us1_dot * s * s + coupling, us1_dot * c * c - coupling, us1_dot, eta_a * us2_dot * s),
            (0.0, 0.0, 0.0, eta_a * us1_dot * s + us2_dot + eta_a * us1 * u2 * c))


def kinetic_energy(phi: float, u1: float, u2: float, Theta: Sequence[float], eta_a: float) -> float:
    """Kinetic energy 1/2 u^T M(y) u [J]; conserved when tau = 0 (consequence of Lemma 2)."""
    (m11, m12), (_, m22) = mass_matrix(phi, Theta, eta_a)
    return 0.5 * (m11 * u1 * u1 + 2.0 * m12 * u1 * u2 + m22 * u2 * u2)
