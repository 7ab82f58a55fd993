"""Flat, named parameters for each component, and builders from such a mapping.

The names here are the FMU parameter names (``triwheel.fmus``) and the keys of
``--set component.parameter=value`` (``triwheel.orchestration``), so one table
defines defaults, units and descriptions for every way of configuring a run.
"""

from dataclasses import dataclass
from math import degrees, radians

from .compensator import CompensatorParameters, KinematicCompensator
from .controller import ControllerParameters, DynamicController
from .errors import ParameterError
from .plant import Plant, PlantInitialState
from .planner import PlannerParameters, format_waypoints, parse_waypoints
from .robot import RobotParameters
from .sensor import SensorParameters


@dataclass(frozen=True)
class ParameterSpec:
    """One scalar parameter: FMI type ('Real', 'Integer', 'Boolean', 'String'), default, unit, text."""

    name: str
    type: str
    default: object
    unit: str
    description: str
    tunable: bool = False


def _robot_specs(prefix=""):
    d = RobotParameters()
    text = {"a": "wheel radius", "rho_r": "mass centre to rear axle", "rho_f": "mass centre to front wheel",
            "l": "platform length", "w": "platform width", "m_p": "platform mass",
            "m_p_edge": "mass of the platform edge m'_p", "m_w": "wheel mass", "m_w_rim": "mass of the wheel rim m'_w",
            "b": "half the rear-axle width"}
    unit = {"m_p": "kg", "m_p_edge": "kg", "m_w": "kg", "m_w_rim": "kg"}
    return tuple(ParameterSpec(n, "Real", getattr(d, n), unit.get(n, "m"), f"{prefix}{t}") for n, t in text.items())


_GEOMETRY = ("a", "rho_r", "rho_f")

PLANT_PARAMETERS = _robot_specs("true plant: ") + (
    ParameterSpec("x_r0", "Real", 10.0, "m", "initial x of the rear-axle centre"),
    ParameterSpec("y_r0", "Real", 0.0, "m", "initial y of the rear-axle centre"),
    ParameterSpec("theta0", "Real", 0.0, "rad", "initial heading"),
    ParameterSpec("phi0", "Real", 0.0, "rad", "initial steering angle"),
    ParameterSpec("varphi_3_0", "Real", 0.0, "rad", "initial front-wheel spin angle"),
    ParameterSpec("u1_0", "Real", 0.0, "rad/s", "initial spin rate"),
    ParameterSpec("u2_0", "Real", 0.0, "rad/s", "initial steering rate"),
    ParameterSpec("internal_step", "Real", 1e-3, "s", "RK4 integration step"),
)

CONTROLLER_PARAMETERS = tuple(s for s in _robot_specs("nominal: ") if s.name in _GEOMETRY) + (
    ParameterSpec("K_s1", "Real", 10.0, "1/s", "sliding gain K_s[1] (eq. 40)", True),
    ParameterSpec("K_s2", "Real", 10.0, "1/s", "sliding gain K_s[2] (eq. 40)", True),
    ParameterSpec("Lambda1", "Real", 4.0, "1/s", "sliding-surface slope Lambda[1] (eq. 37)", True),
    ParameterSpec("Lambda2", "Real", 4.0, "1/s", "sliding-surface slope Lambda[2] (eq. 37)", True),
    ParameterSpec("Gamma1", "Real", 20.0, "1", "adaptation inverse gain Gamma[1] (eq. 40)", True),
    ParameterSpec("Gamma2", "Real", 10.0, "1", "adaptation inverse gain Gamma[2] (eq. 40)", True),
    ParameterSpec("Gamma3", "Real", 100.0, "1", "adaptation inverse gain Gamma[3] (eq. 40)", True),
    ParameterSpec("Gamma4", "Real", 1000.0, "1", "adaptation inverse gain Gamma[4] (eq. 40)", True),
    ParameterSpec("theta_hat1_0", "Real", 0.1, "kg m2", "initial estimate of eta_a^2 I_1"),
    ParameterSpec("theta_hat2_0", "Real", 0.1, "kg m2", "initial estimate of I_2"),
    ParameterSpec("theta_hat3_0", "Real", 0.1, "kg m2", "initial estimate of I_3"),
    ParameterSpec("theta_hat4_0", "Real", 0.001, "kg m2", "initial estimate of I_m"),
    ParameterSpec("sample_period", "Real", 0.01, "s", "controller sample period (= communication step)"),
)

COMPENSATOR_PARAMETERS = tuple(s for s in _robot_specs("nominal: ") if s.name in _GEOMETRY) + (
    ParameterSpec("speed_gain", "Real", 0.6, "1", "Delta v = speed_gain * v_d * fuzzy output (Sec. V)"),
    ParameterSpec("turn_gain", "Real", 5.0, "m/s2", "Delta omega = turn_gain / v_d * fuzzy output (Sec. V)"),
    ParameterSpec("rule_file", "String", "", "", "fuzzy rule file (TOML); empty: the packaged Table I"),
    ParameterSpec("sample_period", "Real", 0.1, "s", "compensator sample period (= communication step)"),
    ParameterSpec("y_c1_0", "Real", 0.0, "rad", "initial corrected spin-angle reference"),
    ParameterSpec("waypoints", "String", format_waypoints(PlannerParameters().waypoints), "m",
                  "planner waypoints 'x1,y1; x2,y2; ...'"),
    ParameterSpec("duration", "Real", PlannerParameters().duration, "s", "time to run the path, t_f"),
    ParameterSpec("clamp_start_heading", "Boolean", True, "", "clamp the spline's start tangent to start_heading"),
    ParameterSpec("start_heading", "Real", radians(PlannerParameters().start_heading_deg), "rad",
                  "desired start heading"),
    ParameterSpec("noise", "Boolean", False, "", "Gaussian noise on the measured posture"),
    ParameterSpec("sigma_position", "Real", 0.10, "m", "position noise standard deviation"),
    ParameterSpec("sigma_heading", "Real", radians(5.0), "rad", "heading noise standard deviation"),
    ParameterSpec("seed", "Integer", 0, "", "noise seed (>= 0)"),
)

PARAMETERS = {"Plant": PLANT_PARAMETERS, "DynamicController": CONTROLLER_PARAMETERS,
              "KinematicCompensator": COMPENSATOR_PARAMETERS}


def defaults(kind: str) -> dict:
    """Default parameter values of a component kind."""
    return {s.name: s.default for s in PARAMETERS[kind]}


_PYTHON_TYPES = {"Real": (float, int), "Integer": (int,), "Boolean": (bool,), "String": (str,)}


def _complete(kind, values):
    specs = {s.name: s for s in PARAMETERS[kind]}
    unknown = sorted(set(values) - set(specs))
    if unknown:
        raise ParameterError(f"{kind}: unknown parameter {unknown[0]!r}; known: {', '.join(specs)}")
    for name, value in values.items():
        t = specs[name].type
        if not isinstance(value, _PYTHON_TYPES[t]) or (isinstance(value, bool) and t != "Boolean"):
            raise ParameterError(f"{kind}: parameter {name} = {value!r} is not a{'n' if t == 'Integer' else ''} "
                                 f"{t} value")
    return {**defaults(kind), **values}


def _robot(v, names):
    return RobotParameters(**{n: v[n] for n in names})


def build_plant(values: dict | None = None) -> Plant:
    """A :class:`Plant` from flat parameters (missing ones take their defaults)."""
    v = _complete("Plant", values or {})
    initial = PlantInitialState(v["x_r0"], v["y_r0"], v["theta0"], v["phi0"], v["varphi_3_0"], v["u1_0"], v["u2_0"])
    return Plant(_robot(v, [s.name for s in _robot_specs()]), initial, v["internal_step"])


def controller_parameters(values: dict | None = None) -> ControllerParameters:
    v = _complete("DynamicController", values or {})
    return ControllerParameters(
        robot=RobotParameters(**{n: v[n] for n in _GEOMETRY}),
        K_s=(v["K_s1"], v["K_s2"]), Lambda=(v["Lambda1"], v["Lambda2"]),
        Gamma=tuple(v[f"Gamma{i}"] for i in range(1, 5)),
        theta_hat_0=tuple(v[f"theta_hat{i}_0"] for i in range(1, 5)), sample_period=v["sample_period"])


def build_controller(values: dict | None = None) -> DynamicController:
    """A :class:`DynamicController` from flat parameters."""
    return DynamicController(controller_parameters(values))


def build_compensator(values: dict | None = None, resource_dir: str | None = None,
                      default_rule_file: str | None = None) -> KinematicCompensator:
    """A :class:`KinematicCompensator` from flat parameters.

    A relative rule_file is looked up in ``resource_dir`` first; an empty one means
    ``default_rule_file``, or the packaged Table I when that is None.
    """
    v = _complete("KinematicCompensator", values or {})
    rule_file = v["rule_file"] or default_rule_file
    if rule_file and resource_dir:
        from pathlib import Path
        candidate = Path(resource_dir) / rule_file
        rule_file = str(candidate) if candidate.exists() else rule_file
    planner = PlannerParameters(parse_waypoints(v["waypoints"]), v["duration"],
                                degrees(v["start_heading"]) if v["clamp_start_heading"] else None)
    sensor = SensorParameters(bool(v["noise"]), v["sigma_position"], v["sigma_heading"], v["seed"])
    return KinematicCompensator(CompensatorParameters(
        robot=RobotParameters(**{n: v[n] for n in _GEOMETRY}), speed_gain=v["speed_gain"], turn_gain=v["turn_gain"],
        rule_file=rule_file, sample_period=v["sample_period"], y_c1_0=v["y_c1_0"], planner=planner, sensor=sensor))


BUILDERS = {"Plant": build_plant, "DynamicController": build_controller, "KinematicCompensator": build_compensator}


#: Unit and meaning of every input and output, by component kind (FMU variable descriptions).
SIGNALS = {
    "Plant": {
        "tau1": ("N.m", "spin torque on the front wheel"), "tau2": ("N.m", "steering torque on the front wheel"),
        "x_r": ("m", "x of the rear-axle centre Q_r"), "y_r": ("m", "y of the rear-axle centre Q_r"),
        "theta": ("rad", "heading (continuous)"), "phi": ("rad", "steering angle y_2"),
        "varphi_3": ("rad", "front-wheel spin angle y_1"), "u1": ("rad/s", "spin rate varphi_3_dot"),
        "u2": ("rad/s", "steering rate phi_dot"),
    },
    "DynamicController": {
        "varphi_3": ("rad", "encoder: front-wheel spin angle y_1"), "phi": ("rad", "encoder: steering angle y_2"),
        "u1": ("rad/s", "encoder: spin rate"), "u2": ("rad/s", "encoder: steering rate"),
        "y_c1": ("rad", "corrected spin-angle reference at t_c (eq. 34)"),
        "y_c2": ("rad", "corrected steering reference at t_c (eq. 34)"),
        "u_c1": ("rad/s", "corrected spin-rate reference at t_c (eq. 33)"),
        "u_c2": ("rad/s", "corrected steering-rate reference at t_c (eq. 33)"),
        "u_c1_dot": ("rad/s2", "time derivative of u_c1"), "u_c2_dot": ("rad/s2", "time derivative of u_c2"),
        "t_c": ("s", "time of the reference segment"),
        "tau1": ("N.m", "spin torque (eq. 40)"), "tau2": ("N.m", "steering torque (eq. 40)"),
        "theta_hat1": ("kg.m2", "estimate of eta_a^2 I_1"), "theta_hat2": ("kg.m2", "estimate of I_2"),
        "theta_hat3": ("kg.m2", "estimate of I_3"), "theta_hat4": ("kg.m2", "estimate of I_m"),
        "s1": ("rad/s", "sliding variable s_1 (eq. 37)"), "s2": ("rad/s", "sliding variable s_2 (eq. 37)"),
    },
    "KinematicCompensator": {
        "x_r": ("m", "true x of the rear-axle centre"), "y_r": ("m", "true y of the rear-axle centre"),
        "theta": ("rad", "true heading"),
        "y_c1": ("rad", "corrected spin-angle reference at t_c (eq. 34)"),
        "y_c2": ("rad", "corrected steering reference at t_c (eq. 34)"),
        "u_c1": ("rad/s", "corrected spin-rate reference at t_c (eq. 33)"),
        "u_c2": ("rad/s", "corrected steering-rate reference at t_c (eq. 33)"),
        "u_c1_dot": ("rad/s2", "time derivative of u_c1"), "u_c2_dot": ("rad/s2", "time derivative of u_c2"),
        "t_c": ("s", "time of this reference segment (the sample time)"),
        "x_rd": ("m", "desired x"), "y_rd": ("m", "desired y"), "theta_d": ("rad", "desired heading"),
        "phi_d": ("rad", "desired steering angle"), "x_m": ("m", "measured x"), "y_m": ("m", "measured y"),
        "theta_m": ("rad", "measured heading"), "d_e": ("m", "distance to the desired position"),
        "los_e": ("rad", "line-of-sight angle"), "theta_e": ("rad", "heading error (eq. 35)"),
        "delta_v": ("m/s", "speed compensation Delta v"), "delta_omega": ("rad/s", "turn-rate compensation Delta omega"),
    },
}
