"""Posture sensor seen by the kinematic compensator (GPS-like, Sec. V).

Contract
--------
parameters  noise (on/off), distribution, sigma_position [m], sigma_heading [rad], seed (int >= 0)
measure(k, x_r, y_r, theta) -> (x_m, y_m, theta_m) for sample index k

Section V says "sensor errors, such as 10 cm in position and 5 deg in angle" without saying
what the numbers are. ``distribution = "gaussian"`` (the default) reads them as standard
deviations; ``"uniform"`` as bounds: each error uniform on [-sigma, +sigma] (a standard
deviation of sigma / sqrt(3)). The noise is counter-based: sample k draws from a generator
seeded with (seed, k), so a measurement depends only on (seed, k) and needs no RNG state to
save, restore or serialise.
"""

from dataclasses import dataclass
from math import radians

import numpy as np

from .errors import ParameterError, require_finite
from .parameters import parameter

SECTION_V_SIGMA_POSITION = 0.10
SECTION_V_SIGMA_HEADING = radians(5.0)
#: How the noise amplitudes are read: as standard deviations (Gaussian) or as bounds (uniform).
DISTRIBUTIONS = ("gaussian", "uniform")


def _check_distribution(value: object) -> None:
    if value not in DISTRIBUTIONS:
        raise ParameterError(f"Sensor: parameter distribution = {value!r} must be one of {', '.join(DISTRIBUTIONS)}")


@dataclass(frozen=True)
class SensorParameters:
    """Noise switch, its distribution, amplitudes and seed."""

    noise: bool = parameter(False, "", "noise on the measured posture")
    distribution: str = parameter("gaussian", "", "noise distribution: gaussian (sigma_* are standard deviations) "
                                  "or uniform (on +-sigma_*)")
    sigma_position: float = parameter(SECTION_V_SIGMA_POSITION, "m", "position noise: standard deviation or bound")
    sigma_heading: float = parameter(SECTION_V_SIGMA_HEADING, "rad", "heading noise: standard deviation or bound")
    seed: int = parameter(0, "", "noise seed (>= 0)")

    def __post_init__(self) -> None:
        for name in ("sigma_position", "sigma_heading"):
            value = require_finite("Sensor", name, getattr(self, name))
            if value < 0.0:
                raise ParameterError(f"Sensor: parameter {name} = {value!r} must be >= 0")
            object.__setattr__(self, name, value)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError(f"Sensor: parameter seed = {self.seed!r} must be an integer >= 0")
        _check_distribution(self.distribution)
        object.__setattr__(self, "noise", bool(self.noise))


class PostureSensor:
    """Adds seeded noise to the true posture when enabled."""

    def __init__(self, params: SensorParameters = SensorParameters()):
        self.params = params
        self._uniform = params.distribution == "uniform"

    def measure(self, k: int, x_r: float, y_r: float, theta: float) -> tuple[float, float, float]:
        p = self.params
        if not p.noise:
            return x_r, y_r, theta
        rng = np.random.default_rng([p.seed, k])
        n = rng.uniform(-1.0, 1.0, 3) if self._uniform else rng.standard_normal(3)
        return (x_r + p.sigma_position * float(n[0]), y_r + p.sigma_position * float(n[1]),
                theta + p.sigma_heading * float(n[2]))
