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
parameters  PlantParameters: RobotParameters (true plant), initial state,
            internal_step [s]

Integration: classical 4th-order Runge-Kutta at a fixed internal step (default
1 ms). A communication step h that is k internal steps takes k steps of
internal_step; any other h takes ceil(h / internal_step) equal substeps of h / k
(the internal step is an upper bound). RK4 because the right-hand side is smooth, the step is fixed by the
co-simulation grid, and its O(h^4) energy drift at 1 ms is below 1e-9 of the
kinetic energy over 10 s (tests/components/test_dynamics.py); an adaptive
scipy solver would re-enter Python more often per step and make results depend
on tolerances rather than on the grid.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from math import ceil, cos, isfinite, sin

from .block import TIME_TOLERANCE, Clock, check_finite
from .errors import InputError, ParameterError, require_finite, require_positive
from .parameters import group, parameter
from .robot import RobotParameters

STATE_NAMES = ("x_r", "y_r", "theta", "phi", "varphi_3", "u1", "u2")
INPUT_NAMES = ("tau1", "tau2")


@dataclass(frozen=True)
class PlantInitialState:
    """Initial state; Section V starts at (10 m, 0, 0 deg) from rest."""

    x_r: float = parameter(10.0, "m", "initial x of the rear-axle centre")
    y_r: float = parameter(0.0, "m", "initial y of the rear-axle centre")
    theta: float = parameter(0.0, "rad", "initial heading")
    phi: float = parameter(0.0, "rad", "initial steering angle")
    varphi_3: float = parameter(0.0, "rad", "initial front-wheel spin angle")
    u1: float = parameter(0.0, "rad/s", "initial spin rate")
    u2: float = parameter(0.0, "rad/s", "initial steering rate")

    def __post_init__(self) -> None:
        for name in STATE_NAMES:
            object.__setattr__(self, name, require_finite("Plant", name, getattr(self, name)))

    def as_tuple(self) -> tuple[float, ...]:
        return tuple(getattr(self, name) for name in STATE_NAMES)


#: RK4 step of the plant (an upper bound for steps that are not whole multiples of it) [s].
DEFAULT_INTERNAL_STEP = 1e-3
#: The finest internal step accepted [s]: a thousand RK4 steps per millisecond, far below any
#: accuracy the model needs (RK4 at 1 ms is already at 1e-9 of the energy), and a bound on the
#: time one step can take.
MIN_INTERNAL_STEP = 1e-6


@dataclass(frozen=True)
class PlantParameters:
    """The true robot, its initial state and the integration step."""

    robot: RobotParameters = group(RobotParameters(), prefix="true plant: ")
    initial: PlantInitialState = group(PlantInitialState(), suffix="0")
    internal_step: float = parameter(DEFAULT_INTERNAL_STEP, "s", "RK4 integration step (upper bound)")


#: The defaults of :class:`Plant` (frozen: shared safely).
DEFAULT_ROBOT, DEFAULT_INITIAL = RobotParameters(), PlantInitialState()

#: Unit and meaning of every input and output.
SIGNALS = {
    "tau1": ("N.m", "spin torque on the front wheel"), "tau2": ("N.m", "steering torque on the front wheel"),
    "x_r": ("m", "x of the rear-axle centre Q_r"), "y_r": ("m", "y of the rear-axle centre Q_r"),
    "theta": ("rad", "heading (continuous)"), "phi": ("rad", "steering angle y_2"),
    "varphi_3": ("rad", "front-wheel spin angle y_1"), "u1": ("rad/s", "spin rate varphi_3_dot"),
    "u2": ("rad/s", "steering rate phi_dot"),
}


class Plant:
    """Tri-wheeled robot simulator; see the module docstring for the contract."""

    inputs = INPUT_NAMES
    outputs = STATE_NAMES
    signals = SIGNALS
    #: Inputs each output depends on directly (none: the outputs are the state).
    dependencies = {name: () for name in STATE_NAMES}

    @classmethod
    def from_parameters(cls, params: PlantParameters) -> "Plant":
        return cls(params.robot, params.initial, params.internal_step)

    def __init__(self, robot: RobotParameters = DEFAULT_ROBOT, initial: PlantInitialState = DEFAULT_INITIAL,
                 internal_step: float = DEFAULT_INTERNAL_STEP):
        self.robot = robot
        self.initial = initial
        internal_step = require_positive("Plant", "internal_step", internal_step)
        if internal_step < MIN_INTERNAL_STEP:
            raise ParameterError(f"Plant: parameter internal_step = {internal_step!r} s must be >= "
                                 f"{MIN_INTERNAL_STEP!r} s (a 1 ms step would take more than "
                                 f"{round(1e-3 / MIN_INTERNAL_STEP)} RK4 steps)")
        self.clock = Clock("Plant", internal_step)
        self._Theta = robot.Theta
        self._a = robot.a
        self._eta_a = robot.eta_a
        self.tau1 = 0.0
        self.tau2 = 0.0
        self.set_state((0, *initial.as_tuple()))

    # -- outputs are the state ------------------------------------------------
    def evaluate(self) -> None:
        """No direct feedthrough: outputs already equal the state."""

    def _publish(self, x: tuple[float, ...]) -> None:
        self.x_r, self.y_r, self.theta, self.phi, self.varphi_3, self.u1, self.u2 = x
        self._x = x

    def do_step(self, t: float, h: float) -> None:
        """Integrate from t to t + h with (tau1, tau2) held, in substeps no longer than internal_step."""
        check_finite("Plant", INPUT_NAMES, (self.tau1, self.tau2))
        clock = self.clock
        end = clock.step_end(t, h)
        k = whole = clock.whole_periods(h)
        substep = clock.period
        if not whole:
            k = max(1, ceil(h / clock.period - TIME_TOLERANCE))
            substep = h / k
        try:
            x = self._integrate(self._x, k, substep)
        except (ValueError, OverflowError, ZeroDivisionError):   # sin(inf), inf * 0, singular M: diverged
            x = (float("nan"),) * len(STATE_NAMES)
        if not isfinite(sum(x)):
            raise InputError(f"Plant: the state diverged (not finite) at t = {t + h:.6g} s "
                             f"with tau1 = {self.tau1!r}, tau2 = {self.tau2!r}: "
                             f"{dict(zip(STATE_NAMES, x, strict=True))}")
        if whole and clock.between is None:
            clock.n += k                          # on the grid: time stays t0 + n * internal_step exactly
        else:
            clock.move_to(end)
        self._publish(x)

    def _integrate(self, x: tuple[float, ...], steps: int, h: float) -> tuple[float, ...]:
        """``steps`` classical RK4 steps of (32) and (36) with the torques held.

        Written out on Python floats: this runs 1000 times per simulated second, and
        tuples, loops or small numpy arrays cost several times the arithmetic.
        """
        t1, t2, t3, t4 = self._Theta
        eta, a = self._eta_a, self._a
        tau1, tau2 = self.tau1, self.tau2
        d12 = t1 - t2
        et4 = eta * t4

        def f(th: float, ph: float, u1: float, u2: float) -> tuple[float, float, float, float, float]:
            # eq. (36): M(y) u_dot = B(y) tau - C(y, u) u, solved in closed form; eq. (32) for the posture
            s, c = sin(ph), cos(ph)
            m11 = t1 * s * s + t2 * c * c + t3
            m12 = et4 * s
            r1 = tau1 + eta * s * tau2 - d12 * u2 * s * c * u1
            r2 = tau2 - et4 * u2 * c * u1
            inv = 1.0 / (m11 * t4 - m12 * m12)
            v = a * u1 * c
            return (v * cos(th), v * sin(th), eta * u1 * s,
                    (t4 * r1 - m12 * r2) * inv, (m11 * r2 - m12 * r1) * inv)

        X, Y, th, ph, p3, u1, u2 = x
        hh, h6 = 0.5 * h, h / 6.0
        for _ in range(steps):
            ax, ay, at, a1, a2 = f(th, ph, u1, u2)
            bx, by, bt, b1, b2 = f(th + hh * at, ph + hh * u2, u1 + hh * a1, u2 + hh * a2)
            u1b, u2b = u1 + hh * a1, u2 + hh * a2
            u1c, u2c = u1 + hh * b1, u2 + hh * b2
            cx, cy, ct, c1, c2 = f(th + hh * bt, ph + hh * u2b, u1c, u2c)
            u1d, u2d = u1 + h * c1, u2 + h * c2
            dx, dy, dt, d1, d2 = f(th + h * ct, ph + h * u2c, u1d, u2d)
            X += h6 * (ax + 2.0 * bx + 2.0 * cx + dx)
            Y += h6 * (ay + 2.0 * by + 2.0 * cy + dy)
            th += h6 * (at + 2.0 * bt + 2.0 * ct + dt)
            ph += h6 * (u2 + 2.0 * u2b + 2.0 * u2c + u2d)
            p3 += h6 * (u1 + 2.0 * u1b + 2.0 * u1c + u1d)
            u1 += h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            u2 += h6 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        return (X, Y, th, ph, p3, u1, u2)

    # -- state ----------------------------------------------------------------
    def start(self, t0: float) -> None:
        """Set the start time: the block's clock counts from t0."""
        self.clock.t0 = float(t0)

    def get_state(self) -> tuple[float, ...]:
        """(step counter, x_r, y_r, theta, phi, varphi_3, u1, u2), then the time if it is off the step grid."""
        off_grid = () if self.clock.between is None else (self.clock.between,)
        return (self.clock.n, *self._x, *off_grid)

    def set_state(self, state: Sequence[float]) -> None:
        size = 1 + len(STATE_NAMES)
        self.clock.n = int(state[0])
        self.clock.between = float(state[size]) if len(state) > size else None
        self._publish(tuple(float(v) for v in state[1:size]))
