"""The robot: reduced Appell dynamics (36) with M, C, B of (31) and the kinematics (32).

Contract
--------
inputs   tau1, tau2       torques on the front wheel: spin, steering [N m]
outputs  x_r, y_r         rear-axle centre Q_r [m]
         theta            heading [rad] (continuous, not wrapped)
         phi              steering angle y_2 [rad]
         varphi_3         front-wheel spin angle y_1 [rad]
         u1, u2           privileged velocities varphi_3_dot, phi_dot [rad/s]
state    the seven outputs (no direct feedthrough: outputs are the state)
parameters  RobotParameters (true plant), initial state, internal_step [s]

Integration: classical 4th-order Runge-Kutta at a fixed internal step (default
1 ms). RK4 because the right-hand side is smooth, the step is fixed by the
co-simulation grid, and its O(h^4) energy drift at 1 ms is below 1e-9 of the
kinetic energy over 10 s (tests/components/test_dynamics.py); an adaptive
scipy solver would re-enter Python more often per step and make results depend
on tolerances rather than on the grid.
"""

from dataclasses import dataclass
from math import cos, isfinite, sin

from .block import Clock, check_finite
from .errors import InputError, require_finite, require_positive
from .robot import RobotParameters

STATE_NAMES = ("x_r", "y_r", "theta", "phi", "varphi_3", "u1", "u2")
INPUT_NAMES = ("tau1", "tau2")


@dataclass(frozen=True)
class PlantInitialState:
    """Initial state; Section V starts at (10 m, 0, 0 deg) from rest."""

    x_r: float = 10.0
    y_r: float = 0.0
    theta: float = 0.0
    phi: float = 0.0
    varphi_3: float = 0.0
    u1: float = 0.0
    u2: float = 0.0

    def __post_init__(self):
        for name in STATE_NAMES:
            object.__setattr__(self, name, require_finite("Plant", name, getattr(self, name)))

    def as_tuple(self):
        return tuple(getattr(self, name) for name in STATE_NAMES)


class Plant:
    """Tri-wheeled robot simulator; see the module docstring for the contract."""

    inputs = INPUT_NAMES
    outputs = STATE_NAMES
    #: Inputs each output depends on directly (none: the outputs are the state).
    dependencies = {name: () for name in STATE_NAMES}

    def __init__(self, robot: RobotParameters = RobotParameters(),
                 initial: PlantInitialState = PlantInitialState(), internal_step: float = 1e-3):
        self.robot = robot
        self.initial = initial
        self.clock = Clock("Plant", require_positive("Plant", "internal_step", internal_step))
        self._Theta = robot.Theta
        self._a = robot.a
        self._eta_a = robot.eta_a
        self.tau1 = 0.0
        self.tau2 = 0.0
        self.set_state((0, *initial.as_tuple()))

    # -- outputs are the state ------------------------------------------------
    def evaluate(self):
        """No direct feedthrough: outputs already equal the state."""

    def _publish(self, x):
        self.x_r, self.y_r, self.theta, self.phi, self.varphi_3, self.u1, self.u2 = x
        self._x = x

    def do_step(self, t: float, h: float) -> None:
        """Integrate from t to t + h with (tau1, tau2) held, in whole internal steps."""
        check_finite("Plant", INPUT_NAMES, (self.tau1, self.tau2))
        k = self.clock.ticks_in(t, h)
        x, dt = self._x, self.clock.period
        for _ in range(k):
            x = self._rk4(x, dt)
        if not isfinite(sum(x)):
            raise InputError(f"Plant: the state diverged (not finite) at t = {t + h!r} s "
                             f"with tau1 = {self.tau1!r}, tau2 = {self.tau2!r}: {dict(zip(STATE_NAMES, x))}")
        self.clock.n += k
        self._publish(x)

    def _rhs(self, x):
        """Right-hand side of (32) and (36); inlined from dynamics.acceleration for speed."""
        _, _, theta, phi, _, u1, u2 = x
        t1, t2, t3, t4 = self._Theta
        eta_a, tau1, tau2 = self._eta_a, self.tau1, self.tau2
        s, c = sin(phi), cos(phi)
        m11 = t1 * s * s + t2 * c * c + t3
        m12 = eta_a * t4 * s
        r1 = tau1 + eta_a * s * tau2 - (t1 - t2) * u2 * s * c * u1   # eq. (36): B tau - C u
        r2 = tau2 - eta_a * t4 * u2 * c * u1
        det = m11 * t4 - m12 * m12
        v = self._a * u1 * c                                          # eq. (32)
        return (v * cos(theta), v * sin(theta), eta_a * u1 * s, u2, u1,
                (t4 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)

    def _rk4(self, x, h):
        f = self._rhs
        k1 = f(x)
        k2 = f(tuple(xi + 0.5 * h * ki for xi, ki in zip(x, k1)))
        k3 = f(tuple(xi + 0.5 * h * ki for xi, ki in zip(x, k2)))
        k4 = f(tuple(xi + h * ki for xi, ki in zip(x, k3)))
        return tuple(xi + h / 6.0 * (a + 2.0 * b + 2.0 * c + d)
                     for xi, a, b, c, d in zip(x, k1, k2, k3, k4))

    # -- state ----------------------------------------------------------------
    def get_state(self):
        """(step counter, x_r, y_r, theta, phi, varphi_3, u1, u2)."""
        return (self.clock.n, *self._x)

    def set_state(self, state):
        self.clock.n = int(state[0])
        self._publish(tuple(float(v) for v in state[1:]))
