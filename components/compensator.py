"""Kinematic level: fuzzy compensator (Sec. IV-B) and corrected references (33)-(34).

Contract
--------
inputs   x_r, y_r, theta            true posture of the robot [m, m, rad]
outputs  y_c1, y_c2                 corrected privileged coordinates (34) at t_c [rad]
         u_c1, u_c2                 corrected privileged velocities (33) at t_c [rad/s]
         u_c1_dot, u_c2_dot         their time derivatives at t_c [rad/s^2]
         t_c                        time of this reference segment [s]
         diagnostics: x_rd, y_rd, theta_d, phi_d (desired), x_m, y_m, theta_m
         (measured), d_e, los_e, theta_e (posture error, eq. 35), delta_v, delta_omega
state    sample counter; y_c1 (the integral in eq. 34); the side (-1, 0, +1) the desired
         position was last seen on, for the line of sight behind the robot (see below)
parameters  CompensatorParameters (the kinematic law among them)

Each sample (period 100 ms) infers the normalised compensations (dv, dw) in [-1, 1] from
the measured posture error and holds them for the period (all outputs are held
between sample instants, block.SampledBlock). The outputs describe the
corrected reference as a segment valid from t_c: y_c(t) = y_c + (t - t_c) u_c +
(t - t_c)^2 / 2 u_c_dot, with u_c_dot analytic from the spline and the held
compensations (docs/reconstruction.md), so the 100 Hz controller never
differentiates the 10 Hz jumps.

The line-of-sight angle atan2(eta_e, xi_e) jumps from +180 to -180 deg when the
desired position passes straight behind the robot, where Table I turns hardest one
way or the other (rows PB and NB). Within LOS_BEHIND_BAND of straight behind and
at least LOS_HYSTERESIS_DISTANCE away, the angle counts as on the side where the desired position
was last seen outside the band; if it has not been seen outside yet (Section V starts with it exactly behind),
as on the side the heading error theta_e points to. Sensor noise therefore cannot
flip the turn direction while the robot turns round (docs/reconstruction.md).

The kinematic law (``law``) is the paper's fuzzy one or one of two baselines that take its
place, each giving (dv, dw) in [-1, 1] to the same output scaling and (33)-(34):

- ``proportional``: dv = sat(k_v xi_e), dw = sat(k_w eta_e + k_th sin theta_e), sat clipping
  to [-1, 1];
- ``kanayama``: the tracking law of Kanayama, Kimura, Miyazaki and Noguchi, "A stable tracking
  control method for an autonomous mobile robot", Proc. IEEE ICRA 1990, pp. 384-389:
  v = v_d cos theta_e + K_x xi_e, omega = omega_d + v_d (K_y eta_e + K_theta sin theta_e), as
  Delta v = v - v_d, Delta omega = omega - omega_d divided by the output scaling and clipped
  to [-1, 1] (so its compensations are bounded as the fuzzy law's are).

Their gains default to ``data/baseline_gains.toml``, chosen on tuning seeds only
(docs/baselines.md). ``omega_rule_file`` takes Delta omega from a second rule file (an
ablation: the line of sight removed from Delta omega alone).
"""

import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from math import atan2, copysign, cos, hypot, pi, radians, sin, sqrt

from . import segment
from .block import SampledBlock, check_finite
from .errors import ParameterError, RuleBaseError, require_finite, require_positive
from .fuzzy import FuzzyEngine, RuleBase, load_rule_base
from .parameters import group, parameter
from .planner import Planner, PlannerParameters, Reference
from .robot import RobotParameters
from .sensor import PostureSensor, SensorParameters

INPUT_NAMES = ("x_r", "y_r", "theta")
REFERENCE_NAMES = segment.NAMES
DIAGNOSTIC_NAMES = ("x_rd", "y_rd", "theta_d", "phi_d", "x_m", "y_m", "theta_m",
                    "d_e", "los_e", "theta_e", "delta_v", "delta_omega")
#: Section V: "The scale of Delta v is proportional to v_d with factor 0.6".
SECTION_V_SPEED_GAIN = 0.6
#: Section V: "that of Delta omega is inversely proportional to v_d with factor 5".
SECTION_V_TURN_GAIN = 5.0
#: Half-width of the band around straight behind (+-180 deg) in which the line of sight
#: keeps the side it was last seen on (a hysteresis on the turn direction) [rad].
LOS_BEHIND_BAND = radians(30.0)
#: Distance from which that hysteresis holds [m]: ten times the 10 cm position noise. Closer, the
#: line of sight is mostly noise, and a robot just ahead of its reference is corrected by slowing
#: down (Table I's rows NB and PB), not by turning round.
LOS_HYSTERESIS_DISTANCE = 1.0
#: The kinematic laws: the paper's fuzzy compensator and the two baselines.
LAWS = ("fuzzy", "proportional", "kanayama")
#: The baselines' gains, chosen on tuning seeds (tests/research/baseline_search.py writes the file).
BASELINE_GAINS_FILE = "baseline_gains.toml"


def baseline_gains() -> dict[str, dict[str, float]]:
    """{law: {gain: value}} of the shipped gains file."""
    text = resources.files(__package__).joinpath("data", BASELINE_GAINS_FILE).read_text()
    doc = tomllib.loads(text)
    return {law: {k: float(v) for k, v in doc[law]["gains"].items()} for law in ("proportional", "kanayama")}


_GAINS = baseline_gains()


def _check_law(value: object) -> None:
    if value not in LAWS:
        raise ParameterError(f"KinematicCompensator: parameter law = {value!r} must be one of {', '.join(LAWS)}")


@dataclass(frozen=True)
class CompensatorParameters:
    """Nominal geometry, output scaling, rule file, sample period, planner and sensor."""

    robot: RobotParameters = group(RobotParameters(), prefix="nominal: ", only=("a", "rho_r", "rho_f"))
    speed_gain: float = parameter(SECTION_V_SPEED_GAIN, "1", "Delta v = speed_gain * v_d * fuzzy output (Sec. V)")
    turn_gain: float = parameter(SECTION_V_TURN_GAIN, "m/s2", "Delta omega = turn_gain / v_d * fuzzy output (Sec. V)")
    rule_file: str = parameter("", "", "fuzzy rule file (TOML); empty: the packaged Table I",
                               check=lambda path: rule_base(path))
    sample_period: float = parameter(0.1, "s", "compensator sample period")
    y_c1_0: float = parameter(0.0, "rad", "initial corrected spin-angle reference")
    law: str = parameter("fuzzy", "", "kinematic law: fuzzy (Sec. IV-B), or a baseline: proportional, kanayama")
    omega_rule_file: str = parameter("", "", "rule file whose Delta omega output the fuzzy law uses; empty: "
                                     "rule_file's", check=lambda path: path and rule_base(path, "omega_rule_file"))
    k_v: float = parameter(_GAINS["proportional"]["k_v"], "1/m", "proportional law: dv = sat(k_v xi_e)")
    k_w: float = parameter(_GAINS["proportional"]["k_w"], "1/m",
                           "proportional law: dw = sat(k_w eta_e + k_th sin theta_e)")
    k_th: float = parameter(_GAINS["proportional"]["k_th"], "1", "proportional law: heading gain k_th")
    K_x: float = parameter(_GAINS["kanayama"]["K_x"], "1/s", "Kanayama law: v = v_d cos theta_e + K_x xi_e")
    K_y: float = parameter(_GAINS["kanayama"]["K_y"], "1/m2",
                           "Kanayama law: omega = omega_d + v_d (K_y eta_e + K_theta sin theta_e)")
    K_theta: float = parameter(_GAINS["kanayama"]["K_theta"], "1/m", "Kanayama law: heading gain K_theta")
    planner: PlannerParameters = group(PlannerParameters())
    sensor: SensorParameters = group(SensorParameters())

    def __post_init__(self) -> None:
        for name in ("speed_gain", "turn_gain", "sample_period"):
            object.__setattr__(self, name, require_positive("KinematicCompensator", name, getattr(self, name)))
        for name in ("y_c1_0", "k_v", "k_w", "k_th", "K_x", "K_y", "K_theta"):
            object.__setattr__(self, name, require_finite("KinematicCompensator", name, getattr(self, name)))
        _check_law(self.law)


def rule_base(rule_file: str, parameter_name: str = "rule_file") -> RuleBase:
    """The rule base of the parameter ``rule_file`` ('' the packaged Table I); its errors name the
    parameter."""
    try:
        return load_rule_base(rule_file or None)
    except RuleBaseError as exc:
        raise RuleBaseError(f"KinematicCompensator: parameter {parameter_name} = {rule_file!r}: {exc}") from None


def wrap_angle(angle: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle + pi) % (2.0 * pi) - pi


def posture_error(x_rd: float, y_rd: float, theta_d: float, x_r: float, y_r: float,
                  theta: float) -> tuple[float, float, float]:
    """(xi_e, eta_e, theta_e) of eq. (35), theta_e wrapped to [-pi, pi)."""
    dx, dy = x_rd - x_r, y_rd - y_r
    c, s = cos(theta), sin(theta)
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(theta_d - theta)


def line_of_sight(xi_e: float, eta_e: float, d_e: float, theta_e: float, side: int) -> tuple[float, int]:
    """The line-of-sight angle the rules see, and the side to remember (-1, +1; 0 = none yet).

    atan2(eta_e, xi_e), except when the desired position is at least LOS_HYSTERESIS_DISTANCE
    away and within LOS_BEHIND_BAND of straight behind: then it is put on ``side`` (on the side
    theta_e points to if no side is known yet), at +-180 deg if atan2 puts it across.
    """
    los = atan2(eta_e, xi_e)
    if abs(los) <= pi - LOS_BEHIND_BAND or d_e < LOS_HYSTERESIS_DISTANCE:
        return los, (1 if los >= 0.0 else -1)
    if side == 0:
        side = 1 if theta_e >= 0.0 else -1
    return (los if (los >= 0.0) == (side > 0) else copysign(pi, side)), side


def corrected_references(ref: Reference, dv: float, dw: float, a: float, rho: float, speed_gain: float,
                         turn_gain: float) -> tuple[float, float, float, float, float]:
    """u_c, y_c2 and u_c_dot of (33)-(34) for held normalised compensations (dv, dw).

    Delta v = speed_gain v_d dv and Delta omega = turn_gain dw / v_d (Sec. V); the
    derivatives follow analytically from those of v_d and omega_d.
    Returns (u_c1, u_c1_dot, y_c2, u_c2, u_c2_dot).
    """
    g = 1.0 + speed_gain * dv
    Q, Q1, Q2 = ref.v_d * g, ref.v_d_dot * g, ref.v_d_ddot * g        # v_d + Delta v and derivatives
    v, v1, v2 = ref.v_d, ref.v_d_dot, ref.v_d_ddot
    k = turn_gain * dw                                                  # Delta omega = k / v_d
    P = rho * (ref.omega_d + k / v)                                     # rho (omega_d + Delta omega)
    P1 = rho * (ref.omega_d_dot - k * v1 / (v * v))
    P2 = rho * (ref.omega_d_ddot + k * (2.0 * v1 * v1 / (v * v * v) - v2 / (v * v)))
    R = P * P + Q * Q
    root = sqrt(R)
    cross = Q * P1 - P * Q1
    dot = P * P1 + Q * Q1
    u_c1 = root / a                                                     # (33), first entry
    u_c1_dot = dot / (a * root)
    y_c2 = atan2(P, Q)                                                  # (34), second entry
    u_c2 = cross / R                                                    # (33), second entry
    u_c2_dot = (Q * P2 - P * Q2) / R - 2.0 * cross * dot / (R * R)
    return u_c1, u_c1_dot, y_c2, u_c2, u_c2_dot


def saturate(x: float) -> float:
    """x clipped to [-1, 1], the range of the normalised compensations."""
    return min(max(x, -1.0), 1.0)


def proportional_law(xi_e: float, eta_e: float, theta_e: float, k_v: float, k_w: float,
                     k_th: float) -> tuple[float, float]:
    """The proportional baseline: (dv, dw) = (sat(k_v xi_e), sat(k_w eta_e + k_th sin theta_e))."""
    return saturate(k_v * xi_e), saturate(k_w * eta_e + k_th * sin(theta_e))


def kanayama_law(xi_e: float, eta_e: float, theta_e: float, v_d: float, K_x: float, K_y: float, K_theta: float,
                 speed_gain: float, turn_gain: float) -> tuple[float, float]:
    """Kanayama et al. (1990) as normalised compensations: Delta v = v_d (cos theta_e - 1) + K_x xi_e,
    Delta omega = v_d (K_y eta_e + K_theta sin theta_e), divided by the output scaling (speed_gain v_d,
    turn_gain / v_d) and clipped to [-1, 1]."""
    delta_v = v_d * (cos(theta_e) - 1.0) + K_x * xi_e
    delta_omega = v_d * (K_y * eta_e + K_theta * sin(theta_e))
    return saturate(delta_v / (speed_gain * v_d)), saturate(delta_omega * v_d / turn_gain)


#: Unit and meaning of every input and output.
SIGNALS = {
    "x_r": ("m", "true x of the rear-axle centre"), "y_r": ("m", "true y of the rear-axle centre"),
    "theta": ("rad", "true heading"),
    **segment.SIGNALS,
    "x_rd": ("m", "desired x"), "y_rd": ("m", "desired y"), "theta_d": ("rad", "desired heading"),
    "phi_d": ("rad", "desired steering angle"), "x_m": ("m", "measured x"), "y_m": ("m", "measured y"),
    "theta_m": ("rad", "measured heading"), "d_e": ("m", "distance to the desired position"),
    "los_e": ("rad", "line-of-sight angle"), "theta_e": ("rad", "heading error (eq. 35)"),
    "delta_v": ("m/s", "speed compensation Delta v"), "delta_omega": ("rad/s", "turn-rate compensation Delta omega"),
}


class KinematicCompensator(SampledBlock):
    """Kinematic compensator (fuzzy, or a baseline law) with its motion planner and posture sensor."""

    inputs = INPUT_NAMES
    outputs = REFERENCE_NAMES + DIAGNOSTIC_NAMES
    signals = SIGNALS
    state_names = ("y_c1", "los_side")
    #: Inputs each output depends on directly: y_c1 (state), t_c and the desired posture (time) on none.
    dependencies = {name: (() if name in ("y_c1", "t_c", "x_rd", "y_rd", "theta_d", "phi_d") else INPUT_NAMES)
                    for name in REFERENCE_NAMES + DIAGNOSTIC_NAMES}

    def __init__(self, params: CompensatorParameters = CompensatorParameters()):
        super().__init__("KinematicCompensator", params.sample_period)
        self.params = params
        self.engine = FuzzyEngine(rule_base(params.rule_file))
        self.omega_engine = FuzzyEngine(rule_base(params.omega_rule_file, "omega_rule_file")) \
            if params.omega_rule_file else None
        self.planner = Planner(params.planner, params.robot.rho)
        self.sensor = PostureSensor(params.sensor)
        self._a, self._rho = params.robot.a, params.robot.rho
        self.x_r, self.y_r, self.theta = 0.0, 0.0, 0.0
        self._key: tuple[int, float, float, float] | None = None
        self._los_side = self._los_side_next = 0
        self._y_c1: float = params.y_c1_0
        self.set_state((0, params.y_c1_0, 0))

    def compensations(self, v_d: float, xi_e: float, eta_e: float, theta_e: float, d_e: float,
                      los_e: float) -> tuple[float, float]:
        """The normalised (dv, dw) of the law in use."""
        p = self.params
        if p.law == "proportional":
            return proportional_law(xi_e, eta_e, theta_e, p.k_v, p.k_w, p.k_th)
        if p.law == "kanayama":
            return kanayama_law(xi_e, eta_e, theta_e, v_d, p.K_x, p.K_y, p.K_theta, p.speed_gain, p.turn_gain)
        dv, dw = self.engine.infer(theta_e, los_e, d_e)
        if self.omega_engine is not None:
            dw = self.omega_engine.infer(theta_e, los_e, d_e)[1]
        return dv, dw

    def sample(self) -> None:
        """Sample the posture at the sample instant and compute the reference segment (no state change)."""
        key = (self.clock.n, self.x_r, self.y_r, self.theta)
        if key == self._key:
            return
        check_finite("KinematicCompensator", INPUT_NAMES, key[1:])
        p = self.params
        t = self.clock.time
        ref = self.planner.reference(t)
        x_m, y_m, theta_m = self.sensor.measure(self.clock.n, self.x_r, self.y_r, self.theta)
        xi_e, eta_e, theta_e = posture_error(ref.x_rd, ref.y_rd, ref.theta_d, x_m, y_m, theta_m)
        d_e = hypot(xi_e, eta_e)
        los_e, self._los_side_next = line_of_sight(xi_e, eta_e, d_e, theta_e, self._los_side)
        dv, dw = self.compensations(ref.v_d, xi_e, eta_e, theta_e, d_e, los_e)
        u_c1, u_c1_dot, y_c2, u_c2, u_c2_dot = corrected_references(
            ref, dv, dw, self._a, self._rho, p.speed_gain, p.turn_gain)
        self.y_c1, self.y_c2, self.u_c1, self.u_c2 = self._y_c1, y_c2, u_c1, u_c2
        self.u_c1_dot, self.u_c2_dot, self.t_c = u_c1_dot, u_c2_dot, t
        self.x_rd, self.y_rd, self.theta_d, self.phi_d = ref.x_rd, ref.y_rd, ref.theta_d, ref.phi_d
        self.x_m, self.y_m, self.theta_m = x_m, y_m, theta_m
        self.d_e, self.los_e, self.theta_e = d_e, los_e, theta_e
        self.delta_v = p.speed_gain * ref.v_d * dv
        self.delta_omega = p.turn_gain * dw / ref.v_d
        self._key = key

    def advance(self) -> None:
        """y_c1 over one sample period: the segment's polynomial integrated exactly (eq. 34)."""
        self._y_c1, _ = segment.at(self.clock.period, self._y_c1, self.u_c1, self.u_c1_dot)
        self.y_c1 = self._y_c1
        self._los_side = self._los_side_next

    def own_state(self) -> tuple[float, ...]:
        """(y_c1, line-of-sight side) (the state is (sample counter, y_c1, side), see SampledBlock.get_state)."""
        return (self._y_c1, self._los_side)

    def set_own_state(self, state: Sequence[float]) -> None:
        self._y_c1 = self.y_c1 = float(state[0])
        self._los_side = int(state[1])
        self._key = None
        for name in self.outputs:
            if name != "y_c1":
                setattr(self, name, 0.0)
