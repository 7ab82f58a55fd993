"""Posture sensor seen by the kinematic compensator (GPS-like, Sec. V).

Contract
--------
parameters  noise (on/off), sigma_position [m], sigma_heading [rad], seed (int >= 0)
measure(k, x_r, y_r, theta) -> (x_m, y_m, theta_m) for sample index k

Noise is Gaussian with the given standard deviations (Section V: 10 cm and
5 deg). It is counter-based: sample k draws from a generator seeded with
(seed, k), so a measurement depends only on (seed, k) and needs no RNG state
to save, restore or serialise.
"""

from dataclasses import dataclass
from math import radians

import numpy as np

from .errors import ParameterError, require_finite
from .parameters import parameter

SECTION_V_SIGMA_POSITION = 0.10
SECTION_V_SIGMA_HEADING = radians(5.0)


@dataclass(frozen=True)
class SensorParameters:
    """Noise switch, standard deviations and seed."""

    noise: bool = parameter(False, "", "Gaussian noise on the measured posture")
    sigma_position: float = parameter(SECTION_V_SIGMA_POSITION, "m", "position noise standard deviation")
    sigma_heading: float = parameter(SECTION_V_SIGMA_HEADING, "rad", "heading noise standard deviation")
    seed: int = parameter(0, "", "noise seed (>= 0)")

    def __post_init__(self):
        for name in ("sigma_position", "sigma_heading"):
            value = require_finite("Sensor", name, getattr(self, name))
            if value < 0.0:
                raise ParameterError(f"Sensor: parameter {name} = {value!r} must be >= 0")
            object.__setattr__(self, name, value)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError(f"Sensor: parameter seed = {self.seed!r} must be an integer >= 0")
        object.__setattr__(self, "noise", bool(self.noise))


class PostureSensor:
    """Adds seeded Gaussian noise to the true posture when enabled."""

    def __init__(self, params: SensorParameters = SensorParameters()):
        self.params = params

    def measure(self, k: int, x_r: float, y_r: float, theta: float):
        p = self.params
        if not p.noise:
            return x_r, y_r, theta
        n = np.random.default_rng([p.seed, k]).standard_normal(3)
        return (x_r + p.sigma_position * float(n[0]), y_r + p.sigma_position * float(n[1]),
                theta + p.sigma_heading * float(n[2]))
