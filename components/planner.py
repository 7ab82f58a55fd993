"""Motion-planning level: a cubic spline through the waypoints of Section V.

Contract
--------
parameters  waypoints ((x, y), ...) [m]; duration t_f [s]; start_heading [rad]
            and clamp_start_heading (tangent clamped at the first waypoint, else
            not-a-knot); rho = rho_r + rho_f [m] for the steering reference
output      Reference at time t: x_rd, y_rd [m], theta_d, phi_d [rad],
            v_d [m/s], omega_d [rad/s] and their time derivatives up to the
            order (33)-(34) need, all analytic from the spline.

Choices (docs/reconstruction.md): chord-length time parametrisation scaled to
t_f, so the reference speed stays near path length / t_f; start tangent clamped
to 45 deg with that mean speed (the paper's desired start posture); natural end
condition. Outside [0, t_f] the reference continues along the end tangent at
constant speed (omega_d = 0), so a run longer than t_f stays defined.
"""

from bisect import bisect_right
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from math import atan, atan2, cos, isfinite, radians, sin, sqrt

import numpy as np

from .errors import ParameterError, require_finite, require_positive
from .parameters import parameter

#: An (x, y) pair.
Pair = tuple[float, float]
#: The 11 intermediate points of Section V [m].
SECTION_V_WAYPOINTS = ((0.0, 0.0), (2.0, 9.0), (5.0, 16.0), (9.0, 20.0), (13.0, 18.0), (14.5, 15.0),
                       (17.0, 11.0), (22.0, 13.0), (22.0, 20.0), (17.0, 22.0), (13.0, 18.0))
#: Time to run the path (not given in the paper): the path is about 60 m, and 45 s keeps v_d >= 1.15 m/s.
DEFAULT_DURATION = 45.0
#: The largest waypoint coordinate accepted [m] (1000 km): beyond it the spline's arithmetic
#: (squares of the chord lengths) loses the precision a 1 ms reference needs, and overflows near 1e154.
MAX_COORDINATE_M = 1e6
#: Desired start heading of Section V [deg].
DEFAULT_START_HEADING_DEG = 45.0


@dataclass(frozen=True)
class PlannerParameters:
    """Waypoints and timing of the reference path."""

    waypoints: tuple[tuple[float, float], ...] = parameter(
        SECTION_V_WAYPOINTS, "m", "planner waypoints 'x1,y1; x2,y2; ...'",
                                 flat=(str, lambda w: format_waypoints(w), lambda s: parse_waypoints(s)))
    duration: float = parameter(DEFAULT_DURATION, "s", "time to run the path, t_f")
    clamp_start_heading: bool = parameter(True, "", "clamp the spline's start tangent to start_heading")
    start_heading: float = parameter(radians(DEFAULT_START_HEADING_DEG), "rad", "desired start heading")

    def __post_init__(self) -> None:
        pts = tuple(tuple(float(c) for c in p) for p in self.waypoints)
        if len(pts) < 2 or any(len(p) != 2 for p in pts):
            raise ParameterError(f"Planner: parameter waypoints = {self.waypoints!r} must be at least two (x, y) pairs")
        for i, p in enumerate(pts):
            if not all(isfinite(c) and abs(c) <= MAX_COORDINATE_M for c in p):
                raise ParameterError(f"Planner: waypoint {i + 1} = {p!r} must be finite and within "
                                     f"{MAX_COORDINATE_M:g} m of the origin in x and y")
        for i in range(1, len(pts)):
            if pts[i] == pts[i - 1]:
                raise ParameterError(f"Planner: waypoints {i} and {i + 1} are both {pts[i]!r}; "
                                     "consecutive waypoints must differ")
        object.__setattr__(self, "waypoints", pts)
        object.__setattr__(self, "duration", require_positive("Planner", "duration", self.duration))
        object.__setattr__(self, "start_heading", require_finite("Planner", "start_heading", self.start_heading))
        object.__setattr__(self, "clamp_start_heading", bool(self.clamp_start_heading))


def parse_waypoints(text: str) -> tuple[tuple[float, ...], ...]:
    """Parse ``"x1,y1; x2,y2; ..."`` (the FMU's string parameter) into waypoint pairs."""
    try:
        pts = tuple(tuple(float(c) for c in item.split(",")) for item in text.split(";") if item.strip())
    except ValueError:
        raise ParameterError(f"Planner: parameter waypoints = {text!r} must look like 'x1,y1; x2,y2; ...'") from None
    if any(len(p) != 2 for p in pts):
        raise ParameterError(f"Planner: parameter waypoints = {text!r} must look like 'x1,y1; x2,y2; ...'")
    return pts


def format_waypoints(waypoints: Iterable[Sequence[float]]) -> str:
    """Inverse of :func:`parse_waypoints`."""
    return "; ".join(f"{x!r},{y!r}" for x, y in waypoints)


@dataclass(frozen=True)
class Reference:
    """Reference at one instant; ``*_dot``/``*_ddot`` are first/second time derivatives."""

    t: float
    x_rd: float
    y_rd: float
    theta_d: float
    phi_d: float
    v_d: float
    v_d_dot: float
    v_d_ddot: float
    omega_d: float
    omega_d_dot: float
    omega_d_ddot: float


class Planner:
    """Cubic-spline reference q_d(t); see the module docstring."""

    def __init__(self, params: PlannerParameters = PlannerParameters(), rho: float = 1.25):
        from scipy.interpolate import CubicSpline  # here, not at import: the plant and the controller need no scipy
        self.params = params
        self.rho = require_positive("Planner", "rho", rho)
        pts = np.array(params.waypoints)
        chords = np.hypot(*np.diff(pts, axis=0).T)
        knots = np.concatenate(([0.0], np.cumsum(chords))) / chords.sum() * params.duration
        start: str | tuple[int, np.ndarray]
        if not params.clamp_start_heading:
            start = "not-a-knot" if len(pts) > 3 else "natural"
        else:
            speed = chords.sum() / params.duration
            psi = params.start_heading
            start = (1, np.array([speed * cos(psi), speed * sin(psi)]))
        self.spline = CubicSpline(knots, pts, bc_type=(start, "natural"))
        # The piecewise-cubic coefficients as plain floats: reference() runs at every
        # compensator sample, and evaluating a cubic by hand costs a few microseconds
        # where four CubicSpline calls cost about sixty (scipy builds the spline).
        self._knots = [float(k) for k in knots]
        self._coef = [[tuple(float(v) for v in self.spline.c[:, i, d]) for d in range(2)]
                      for i in range(len(knots) - 1)]

    def flat_outputs(self, t: float) -> tuple[Pair, Pair, Pair, Pair]:
        """Position and its first three derivatives at t (each an (x, y) pair), linear outside [0, t_f]."""
        t_f = self.params.duration
        tc = min(max(t, 0.0), t_f)
        i = min(max(bisect_right(self._knots, tc) - 1, 0), len(self._coef) - 1)
        s = tc - self._knots[i]
        out: list[tuple[float, float, float, float]] = []
        for c3, c2, c1, c0 in self._coef[i]:              # x, then y: c3 s^3 + c2 s^2 + c1 s + c0
            out.append((((c3 * s + c2) * s + c1) * s + c0, (3.0 * c3 * s + 2.0 * c2) * s + c1,
                        6.0 * c3 * s + 2.0 * c2, 6.0 * c3))
        (x, x1, x2, x3), (y, y1, y2, y3) = out
        if tc != t:
            return (x + (t - tc) * x1, y + (t - tc) * y1), (x1, y1), (0.0, 0.0), (0.0, 0.0)
        return (x, y), (x1, y1), (x2, y2), (x3, y3)

    def reference(self, t: float) -> Reference:
        """The desired posture and velocities of Sec. IV-A at time t, with derivatives."""
        (x, y), (x1, y1), (x2, y2), (x3, y3) = self.flat_outputs(t)
        D = x1 * x1 + y1 * y1                      # v_d^2
        if not D > 0.0:
            raise ParameterError(f"Planner: the reference speed is zero at t = {t!r} s; "
                                 "waypoints/timing give no heading")
        v = sqrt(D)
        D1 = 2.0 * (x1 * x2 + y1 * y2)
        D2 = 2.0 * (x2 * x2 + y2 * y2 + x1 * x3 + y1 * y3)
        v1 = D1 / (2.0 * v)
        v2 = (D2 / 2.0 - v1 * v1) / v
        N = x1 * y2 - y1 * x2                      # omega_d = N / D (Sec. IV-A)
        N1 = x1 * y3 - y1 * x3
        N2 = x2 * y3 - y2 * x3                     # fourth derivative of a cubic is zero
        w = N / D
        w1 = (N1 - w * D1) / D
        w2 = (N2 - 2.0 * w1 * D1 - w * D2) / D
        return Reference(t=t, x_rd=x, y_rd=y, theta_d=atan2(y1, x1), phi_d=atan(self.rho * w / v),
                         v_d=v, v_d_dot=v1, v_d_ddot=v2, omega_d=w, omega_d_dot=w1, omega_d_ddot=w2)
