"""Numerical checks of Lemma 1, Lemma 2 and the Lyapunov property of eq. (40), on the code itself.

- Lemma 1: M(y) of ``components.dynamics`` symmetric and positive definite on a grid of phi.
- Lemma 2: Mdot - 2C skew-symmetric on a grid of (phi, u2); Mdot = dM/dphi u2 by central
  differences of ``mass_matrix`` (M depends on phi only), so the check does not reuse C.
- Eq. (40): with tau and Theta_hat_dot from the ``DynamicController`` block and u_dot from the
  plant's ``acceleration`` (true Theta), V = 1/2 s'Ms + 1/2 Theta_tilde' Gamma Theta_tilde has
  V_dot = -s'K_s s in continuous time, on random states.

Each check has a falsifier, the same test on something it must reject: Lemma 1 on M built from
an estimate Theta_hat (the clean run's last one), Lemma 2 with C_11 missing the paper's factor
0.5, eq. (40) with Gamma read as a direct gain (Theta_hat_dot = -Gamma Delta' s).
"""

import numpy as np

from ...components import dynamics
from ...components.controller import ControllerParameters, DynamicController
from ...components.robot import RobotParameters

#: Central-difference step for dM/dphi [rad]: truncation ~h^2 = 1e-12, rounding ~eps/h = 2e-10.
DIFF_STEP = 1e-6
#: Lemma 2 passes if max|Pi + Pi'| <= this times max|Pi| (the difference quotient's error, x5000).
SKEW_TOLERANCE = 1e-6
#: Eq. (40) passes if max|V_dot + s'K_s s| <= this times the largest term of V_dot: Theta_hat_dot
#: comes from one forward-Euler step of the block, (Theta_hat(T) - Theta_hat(0)) / T, whose
#: rounding is ~eps |Theta_hat| / (T |Theta_hat_dot|); 1e-8 leaves a margin of about 100.
LYAPUNOV_TOLERANCE = 1e-8
#: Sample period used to read Theta_hat_dot off the block [s].
READ_PERIOD = 1e-3


def _matrix(m):
    return np.array(m, dtype=float)


def _dM(phi, theta, eta_a, h=DIFF_STEP):
    up, down = dynamics.mass_matrix(phi + h, theta, eta_a), dynamics.mass_matrix(phi - h, theta, eta_a)
    return (_matrix(up) - _matrix(down)) / (2 * h)


def lemma1(robot=None, points: int = 721, Theta=None) -> dict:
    """Smallest eigenvalue and largest asymmetry of M(phi) for phi in [-pi, pi] (``Theta``: in place of
    the robot's, e.g. an estimate)."""
    robot = robot or RobotParameters()
    Theta = tuple(robot.Theta if Theta is None else Theta)
    min_eig, asym = np.inf, 0.0
    for phi in np.linspace(-np.pi, np.pi, points):
        M = _matrix(dynamics.mass_matrix(phi, Theta, robot.eta_a))
        asym = max(asym, abs(M[0, 1] - M[1, 0]))
        min_eig = min(min_eig, float(np.linalg.eigvalsh(0.5 * (M + M.T)).min()))
    return {"grid_points": points, "min_eigenvalue": min_eig, "max_asymmetry": asym,
            "passed": bool(min_eig > 0.0 and asym == 0.0)}


def _coriolis_without_half(phi, u2, Theta, eta_a):
    """C of eq. (31) with C_11 = (Theta1 - Theta2) u2 sin 2 phi: the paper's factor 0.5 dropped."""
    (c11, c12), row2 = dynamics.coriolis_matrix(phi, u2, Theta, eta_a)
    return ((2.0 * c11, c12), row2)


def lemma2(robot=None, phis: int = 181, u2s: int = 21, mutant: bool = False) -> dict:
    """max|Pi + Pi'| / max|Pi| with Pi = Mdot - 2C over phi in [-pi, pi], u2 in [-5, 5] rad/s
    (``mutant``: C_11 without its factor 0.5)."""
    robot = robot or RobotParameters()
    coriolis = _coriolis_without_half if mutant else dynamics.coriolis_matrix
    worst, scale = 0.0, 0.0
    for phi in np.linspace(-np.pi, np.pi, phis):
        dM = _dM(phi, robot.Theta, robot.eta_a)
        for u2 in np.linspace(-5.0, 5.0, u2s):
            Pi = dM * u2 - 2.0 * _matrix(coriolis(phi, u2, robot.Theta, robot.eta_a))
            worst = max(worst, float(np.abs(Pi + Pi.T).max()))
            scale = max(scale, float(np.abs(Pi).max()))
    ratio = worst / scale if scale > 0 else float("inf")
    return {"grid_points": phis * u2s, "max_symmetric_part": worst, "max_entry": scale,
            "relative": ratio, "tolerance": SKEW_TOLERANCE, "passed": bool(ratio <= SKEW_TOLERANCE)}


def lyapunov(n: int = 500, seed: int = 40, robot=None, gamma_direct: bool = False) -> dict:
    """V_dot + s'K_s s over ``n`` random states (continuous time), relative to V_dot's terms
    (``gamma_direct``: Theta_hat_dot = -Gamma Delta' s, Gamma read as a direct gain)."""
    robot = robot or RobotParameters()
    theta_true = np.array(robot.Theta)
    rng = np.random.default_rng(seed)
    worst, worst_abs, max_vdot = 0.0, 0.0, -np.inf
    for _ in range(n):
        K_s = tuple(rng.uniform(1.0, 20.0, 2))
        Gamma = tuple(rng.uniform(1.0, 1000.0, 4))
        Lambda = tuple(rng.uniform(1.0, 8.0, 2))
        theta_hat = theta_true * rng.uniform(0.1, 3.0, 4)
        ctrl = DynamicController(ControllerParameters(robot=robot, K_s=K_s, Lambda=Lambda, Gamma=Gamma,
                                                      theta_hat_0=tuple(theta_hat), sample_period=READ_PERIOD))
        y1, phi = rng.uniform(-3, 3), rng.uniform(-1.2, 1.2)
        u = rng.uniform(-5, 5, 2)
        yc, uc, uc_dot = rng.uniform(-1, 1, 2) + (y1, phi), rng.uniform(-5, 5, 2), rng.uniform(-5, 5, 2)
        for name, v in zip(("varphi_3", "phi", "u1", "u2", "y_c1", "y_c2", "u_c1", "u_c2", "u_c1_dot", "u_c2_dot"),
                           (y1, phi, *u, *yc, *uc, *uc_dot), strict=True):
            setattr(ctrl, name, float(v))
        ctrl.t_c = 0.0                                  # the segment starts at the block's time 0
        ctrl.evaluate()
        s = np.array([ctrl.s1, ctrl.s2])
        tau = (ctrl.tau1, ctrl.tau2)
        before = np.array(ctrl.get_state()[1:])
        ctrl.do_step(0.0, READ_PERIOD)
        theta_hat_dot = (np.array(ctrl.get_state()[1:]) - before) / READ_PERIOD
        if gamma_direct:                                # -Gamma Delta' s = Gamma^2 (-Gamma^-1 Delta' s)
            theta_hat_dot = np.array(Gamma) ** 2 * theta_hat_dot
        u_dot = np.array(dynamics.acceleration(phi, u[0], u[1], tau[0], tau[1], tuple(theta_true), robot.eta_a))
        lam = np.array(Lambda)
        us_dot = uc_dot - lam * (u - uc)                # u_s = u_c - Lambda y_tilde (37)
        s_dot = u_dot - us_dot
        M = _matrix(dynamics.mass_matrix(phi, tuple(theta_true), robot.eta_a))
        M_dot = _dM(phi, tuple(theta_true), robot.eta_a) * u[1]
        terms = (s @ M @ s_dot, 0.5 * s @ M_dot @ s,
                 (theta_hat - theta_true) @ (np.array(Gamma) * theta_hat_dot))
        v_dot = sum(terms)
        target = -(s @ (np.array(K_s) * s))
        err = abs(v_dot - target)
        worst_abs = max(worst_abs, err)
        worst = max(worst, err / max(max(abs(t) for t in terms), abs(target), 1e-300))
        max_vdot = max(max_vdot, v_dot)
    return {"states": n, "max_relative_residual": worst, "max_abs_residual": worst_abs,
            "max_V_dot": float(max_vdot), "tolerance": LYAPUNOV_TOLERANCE, "passed": bool(worst <= LYAPUNOV_TOLERANCE)}


def all_checks() -> dict:
    """The three checks and their falsifiers (Lemma 1's needs a run's Theta_hat: ``lemma1(Theta=...)``)."""
    return {"lemma1": lemma1(), "lemma2": lemma2(), "lyapunov": lyapunov(),
            "lemma2_falsifier": lemma2(mutant=True), "lyapunov_falsifier": lyapunov(gamma_direct=True)}
