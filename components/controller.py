"""Dynamic level: adaptive sliding-mode controller, eqs. (37)-(40).

Contract
--------
inputs   varphi_3, phi, u1, u2       encoders: y = (varphi_3, phi) [rad], u [rad/s]
         y_c1, y_c2, u_c1, u_c2,     corrected reference segment from the
         u_c1_dot, u_c2_dot, t_c     kinematic compensator (see compensator.py)
outputs  tau1, tau2                  torques applied [N m]: eq. (40), clipped to +-tau_max if set
         tau1_demand, tau2_demand    the torques of eq. (40) before any clipping [N m]
         theta_hat1..theta_hat4      parameter estimate Theta_hat [kg m^2]
         s1, s2                      sliding variable, eq. (37) [rad/s]
state    sample counter; Theta_hat
parameters  ControllerParameters: nominal geometry (eta_a), K_s, Lambda, Gamma
            (diagonals), Theta_hat(0), sample period (10 ms), torque limits tau_max
            (0: none, the default; the paper has none)

At each sample instant t the reference segment is evaluated at t - t_c; the
adaptive law Theta_hat_dot = -Gamma^-1 Delta^T s (40) is integrated with forward
Euler over the sample period, the update applied at the next sample instant.
Gamma is an inverse gain, as (40) prints it (used as a direct gain, Section V's
Gamma = diag(20, 10, 100, 1000) diverges at 100 Hz).
Between sample instants the outputs are held (block.SampledBlock). A torque limit never clips
silently: tau*_demand carry what the law asked for, tau* what was applied.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from math import isfinite

from . import segment
from .block import SampledBlock, check_finite
from .dynamics import input_matrix_inverse, regressor
from .errors import ParameterError, require_positive
from .parameters import group, parameter
from .robot import RobotParameters

ENCODER_NAMES = ("varphi_3", "phi", "u1", "u2")
INPUT_NAMES = ENCODER_NAMES + segment.NAMES
OUTPUT_NAMES = ("tau1", "tau2", "theta_hat1", "theta_hat2", "theta_hat3", "theta_hat4", "s1", "s2",
                "tau1_demand", "tau2_demand")


@dataclass(frozen=True)
class ControllerParameters:
    """Section V gains: K_s = diag(10, 10), Lambda = diag(4, 4), Gamma = diag(20, 10, 100, 1000)."""

    robot: RobotParameters = group(RobotParameters(), prefix="nominal: ", only=("a", "rho_r", "rho_f"))
    K_s: tuple[float, ...] = parameter((10.0, 10.0), "N.m.s", "sliding gain K_s[{i}] (eq. 40)", tunable=True)
    Lambda: tuple[float, ...] = parameter((4.0, 4.0), "1/s", "sliding-surface slope Lambda[{i}] (eq. 37)", tunable=True)
    Gamma: tuple[float, ...] = parameter((20.0, 10.0, 100.0, 1000.0), "kg-1.m-2.s-2",
                             "adaptation inverse gain Gamma[{i}] (eq. 40)", tunable=True)
    theta_hat_0: tuple[float, ...] = parameter((0.1, 0.1, 0.1, 0.001), "kg.m2",
                                   tuple(f"initial estimate of {x}" for x in ("eta_a^2 I_1", "I_2", "I_3", "I_m")))
    sample_period: float = parameter(0.01, "s", "controller sample period")
    tau_max: tuple[float, ...] = parameter((0.0, 0.0), "N.m", "torque limit |tau{i}| <= tau_max{i} (0: no limit)")

    def __post_init__(self) -> None:
        for name, size in (("K_s", 2), ("Lambda", 2), ("Gamma", 4)):
            values = tuple(getattr(self, name))
            if len(values) != size:
                raise ParameterError(f"DynamicController: parameter {name} = {values!r} must have {size} "
                                     "diagonal entries")
            object.__setattr__(self, name, tuple(require_positive("DynamicController", f"{name}{i + 1}", v)
                                                 for i, v in enumerate(values)))
        theta = tuple(float(v) for v in self.theta_hat_0)
        if len(theta) != 4 or not all(isfinite(v) for v in theta):
            raise ParameterError(f"DynamicController: parameter theta_hat_0 = {self.theta_hat_0!r} must be "
                                 "4 finite numbers")
        object.__setattr__(self, "theta_hat_0", theta)
        object.__setattr__(self, "sample_period",
                           require_positive("DynamicController", "sample_period", self.sample_period))
        limits = tuple(self.tau_max)
        if len(limits) != 2:
            raise ParameterError(f"DynamicController: parameter tau_max = {limits!r} must have 2 entries")
        for i, v in enumerate(limits):
            if not (isinstance(v, (int, float)) and isfinite(v) and v >= 0.0):
                raise ParameterError(f"DynamicController: parameter tau_max{i + 1} = {v!r} must be finite and >= 0 "
                                     "(0: no limit)")
        object.__setattr__(self, "tau_max", tuple(float(v) for v in limits))


#: Unit and meaning of every input and output.
SIGNALS = {
    "varphi_3": ("rad", "encoder: front-wheel spin angle y_1"), "phi": ("rad", "encoder: steering angle y_2"),
    "u1": ("rad/s", "encoder: spin rate"), "u2": ("rad/s", "encoder: steering rate"),
    **segment.SIGNALS,
    "tau1": ("N.m", "spin torque (eq. 40)"), "tau2": ("N.m", "steering torque (eq. 40)"),
    "theta_hat1": ("kg.m2", "estimate of eta_a^2 I_1"), "theta_hat2": ("kg.m2", "estimate of I_2"),
    "theta_hat3": ("kg.m2", "estimate of I_3"), "theta_hat4": ("kg.m2", "estimate of I_m"),
    "s1": ("rad/s", "sliding variable s_1 (eq. 37)"), "s2": ("rad/s", "sliding variable s_2 (eq. 37)"),
    "tau1_demand": ("N.m", "spin torque of eq. (40) before the limit"),
    "tau2_demand": ("N.m", "steering torque of eq. (40) before the limit"),
}


class DynamicController(SampledBlock):
    """Adaptive sliding-mode tracking of (y_c, u_c); see the module docstring."""

    inputs = INPUT_NAMES
    outputs = OUTPUT_NAMES
    signals = SIGNALS
    state_names = ("theta_hat1", "theta_hat2", "theta_hat3", "theta_hat4")
    #: Inputs each output depends on directly: tau and s on all inputs, Theta_hat on none (it is state).
    dependencies = {name: (() if name.startswith("theta_hat") else INPUT_NAMES) for name in OUTPUT_NAMES}
    # the inputs, plain attributes (set by name: block.write_attributes)
    varphi_3: float
    phi: float
    u1: float
    u2: float
    y_c1: float
    y_c2: float
    u_c1: float
    u_c2: float
    u_c1_dot: float
    u_c2_dot: float
    t_c: float

    def __init__(self, params: ControllerParameters = ControllerParameters()):
        super().__init__("DynamicController", params.sample_period)
        self.params = params
        self._eta_a = params.robot.eta_a
        self._tau_max = params.tau_max
        for name in INPUT_NAMES:
            setattr(self, name, 0.0)
        self._key: tuple[int, tuple[float, ...]] | None = None
        self._theta_hat_dot = (0.0, 0.0, 0.0, 0.0)
        self.set_state((0, *params.theta_hat_0))

    def sample(self) -> None:
        """Control law (40) at the sample instant from the current inputs (no state change)."""
        inputs = (self.varphi_3, self.phi, self.u1, self.u2, self.y_c1, self.y_c2, self.u_c1, self.u_c2,
                  self.u_c1_dot, self.u_c2_dot, self.t_c)
        key = (self.clock.n, inputs)
        if key == self._key:
            return
        check_finite("DynamicController", INPUT_NAMES, inputs)
        y1, y2, u1, u2, yc1, yc2, uc1, uc2, uc1_dot, uc2_dot, t_c = inputs
        lam1, lam2 = self.params.Lambda
        k1, k2 = self.params.K_s
        dt = self.clock.time - t_c                           # reference segment evaluated at t
        yc1, uc1 = segment.at(dt, yc1, uc1, uc1_dot)
        yc2, uc2 = segment.at(dt, yc2, uc2, uc2_dot)
        ey1, ey2 = y1 - yc1, y2 - yc2                         # y_tilde
        eu1, eu2 = u1 - uc1, u2 - uc2                         # u_tilde
        s1, s2 = eu1 + lam1 * ey1, eu2 + lam2 * ey2           # (37) s = u_tilde + Lambda y_tilde
        us1, us2 = uc1 - lam1 * ey1, uc2 - lam2 * ey2         # u_s = u_c - Lambda y_tilde
        us1_dot, us2_dot = uc1_dot - lam1 * eu1, uc2_dot - lam2 * eu2
        (a1, a2, a3, a4), (_, _, _, b4) = regressor(y2, u2, us1, us2, us1_dot, us2_dot, self._eta_a)  # (38)
        t1, t2, t3, t4 = self._theta_hat
        f1 = a1 * t1 + a2 * t2 + a3 * t3 + a4 * t4 - k1 * s1              # Delta Theta_hat - K_s s
        f2 = b4 * t4 - k2 * s2                                            # (row 2 of Delta is 0, 0, 0, b4)
        (b11, b12), (_, b22) = input_matrix_inverse(y2, self._eta_a)
        tau1, tau2 = b11 * f1 + b12 * f2, b22 * f2                        # (40) tau = B^-1 [...]
        self.tau1_demand, self.tau2_demand = tau1, tau2
        self.tau1, self.tau2 = clip(tau1, self._tau_max[0]), clip(tau2, self._tau_max[1])
        self.s1, self.s2 = s1, s2
        g1, g2, g3, g4 = self.params.Gamma                                # (40) -Gamma^-1 Delta^T s
        self._theta_hat_dot = (-(a1 * s1) / g1, -(a2 * s1) / g2, -(a3 * s1) / g3, -(a4 * s1 + b4 * s2) / g4)
        self._key = key

    def advance(self) -> None:
        """Theta_hat over one sample period: forward Euler on the adaptive law (40)."""
        T = self.clock.period
        self._set_theta_hat(tuple(th + T * d for th, d in zip(self._theta_hat, self._theta_hat_dot, strict=True)))

    def _set_theta_hat(self, theta_hat: tuple[float, ...]) -> None:
        self._theta_hat = theta_hat
        self.theta_hat1, self.theta_hat2, self.theta_hat3, self.theta_hat4 = theta_hat
        self._key = None

    def own_state(self) -> tuple[float, ...]:
        """theta_hat1..4 (the state is (sample counter, theta_hat1..4), see SampledBlock.get_state)."""
        return self._theta_hat

    def set_own_state(self, state: Sequence[float]) -> None:
        self._set_theta_hat(tuple(float(v) for v in state))
        self.tau1 = self.tau2 = self.s1 = self.s2 = self.tau1_demand = self.tau2_demand = 0.0


def clip(tau: float, limit: float) -> float:
    """tau limited to [-limit, limit]; a limit of 0 is no limit."""
    if limit > 0.0 and abs(tau) > limit:
        return limit if tau > 0.0 else -limit
    return tau
