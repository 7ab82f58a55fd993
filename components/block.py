"""What every component shares: an integer clock and finite-input checks.

A component is a sampled block whose inputs and outputs are plain float
attributes named as the FMU variables that wrap them. ``evaluate()`` computes
the outputs from the inputs and the state without changing the state (direct
feedthrough, sampled at a communication point); ``do_step(t, h)`` advances
the state from t to t + h with the inputs held. ``get_state()`` /
``set_state()`` capture everything that evolves, as a tuple of numbers.
"""

from math import isfinite
from operator import attrgetter

from .errors import InputError, require_positive

#: Relative tolerance when a caller's time or step is compared with the block's own clock.
CLOCK_TOLERANCE = 1e-9


class Clock:
    """Time as t0 + n * period with an integer n: never advanced by adding floats."""

    def __init__(self, owner: str, period: float, t0: float = 0.0):
        self.owner = owner
        self.period = require_positive(owner, "period", period)
        self.t0 = float(t0)
        self.n = 0

    @property
    def time(self) -> float:
        return self.t0 + self.n * self.period

    def ticks_in(self, t: float, h: float) -> int:
        """Number of periods in a step (t, h); raise :class:`InputError` if it is not whole or t is off-clock."""
        tol = CLOCK_TOLERANCE * max(1.0, abs(t), self.period)
        if abs(t - self.time) > tol:
            raise InputError(f"{self.owner}: step requested at t = {t!r} s but the block is at t = {self.time!r} s")
        k = round(h / self.period)
        if k < 1 or abs(k * self.period - h) > CLOCK_TOLERANCE * max(h, self.period):
            raise InputError(f"{self.owner}: step size {h!r} s is not a positive integer multiple "
                             f"of the block's period {self.period!r} s")
        return k


def check_finite(owner: str, names, values) -> None:
    """Raise :class:`InputError` naming the first input that is NaN or infinite."""
    for name, value in zip(names, values):
        if not isfinite(value):
            raise InputError(f"{owner}: input {name} = {value!r} is not finite")


def attribute_reader(names):
    """A function returning ``[getattr(block, n) for n in names]``, the loop done in C (``attrgetter``).

    The master and the FMU glue read outputs this way at every step, so both pay the same.
    """
    if not names:
        return lambda block: []
    if len(names) == 1:
        one = attrgetter(names[0])
        return lambda block: [one(block)]
    many = attrgetter(*names)
    return lambda block: list(many(block))


def write_attributes(block, names, values) -> None:
    """Set the plain attributes ``names`` of ``block`` to ``values`` (inputs are plain attributes)."""
    vars(block).update(zip(names, values))
