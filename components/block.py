"""What every component shares: its clock, the sampled-block step, finite-input checks.

A component's inputs and outputs are plain float attributes named as the FMU
variables that wrap them. ``evaluate()`` computes the outputs from the inputs
and the state without changing the state (direct feedthrough at a
communication point); ``do_step(t, h)`` advances the state from t to t + h with
the inputs held, for any h > 0. ``get_state()`` / ``set_state()`` capture
everything that evolves, as a tuple of numbers; ``start(t0)`` sets the start time.
"""

from collections.abc import Callable, Iterable, Sequence
from math import floor, isfinite
from operator import attrgetter
from typing import Any

from .errors import InputError, require_positive

#: Two instants closer than this (relative to max(1 s, |t|)) are the same instant. Hosts add up
#: communication steps in floating point (FMPy: ``time += h``), which after 10 000 steps of 1 ms
#: is off by about 1e-12 s; 1e-9 leaves three orders of margin and is still a million times
#: shorter than the plant's 1 ms internal step.
TIME_TOLERANCE = 1e-9
#: The longest step one call may take [s]: an hour is 3.6 million steps of the plant's 1 ms RK4
#: (about a minute of computing); a longer one is almost surely a host's mistake (a step given in
#: ms, or a stop time as a step), and would hold its caller for hours.
MAX_STEP = 3600.0


def same_instant(a: float, b: float) -> bool:
    """True if a and b are one instant within :data:`TIME_TOLERANCE`."""
    return abs(a - b) <= TIME_TOLERANCE * max(1.0, abs(a), abs(b))


class Clock:
    """A block's time: a grid instant t0 + n * period (integer n, no float sums) or a time between two.

    ``between`` is None at the grid instant n, else the time in (t_n, t_n+1) where the
    last step ended.
    """

    def __init__(self, owner: str, period: float, t0: float = 0.0):
        self.owner = owner
        self.period = require_positive(owner, "period", period)
        self.t0 = float(t0)
        self.n = 0
        self.between: float | None = None

    def instant(self, n: int) -> float:
        return self.t0 + n * self.period

    @property
    def time(self) -> float:
        return self.instant(self.n) if self.between is None else self.between

    def step_end(self, t: float, h: float) -> float:
        """t + h for a step that starts where the block is; raise :class:`InputError` otherwise."""
        if not (isfinite(h) and h > 0.0):
            raise InputError(f"{self.owner}: step size {h!r} s is not allowed: a step must be finite and > 0 s")
        if h > MAX_STEP:
            raise InputError(f"{self.owner}: step size {h!r} s is longer than one step may be ({MAX_STEP:g} s); "
                             "communicate more often")
        if not (isfinite(t) and same_instant(t, self.time)):
            raise InputError(f"{self.owner}: step requested from t = {t!r} s but the block is at "
                             f"t = {self.time!r} s: a step must start where the last one ended")
        return t + h

    def whole_periods(self, h: float) -> int:
        """k if h is k >= 1 periods (within the tolerance), else 0."""
        k = round(h / self.period)
        return k if k >= 1 and abs(k * self.period - h) <= TIME_TOLERANCE * max(h, self.period) else 0

    def move_to(self, t: float) -> None:
        """Place the block at time t: on the grid instant t is (within the tolerance), else between two."""
        n = round((t - self.t0) / self.period)
        if same_instant(t, self.instant(n)):
            self.n, self.between = n, None
        else:
            self.n, self.between = floor((t - self.t0) / self.period), t


class SampledBlock:
    """A block that samples its inputs at t0 + n * period and holds its outputs in between.

    Subclasses define ``sample()`` (the outputs at the current sample instant, from the
    inputs and the state; cached) and ``advance()`` (the state from instant n to n + 1,
    after ``sample()`` of n). ``do_step`` serves any step: shorter than the period (the
    outputs of the last sample instant are held, the state moves at the next instant)
    or longer (one sample per instant in [t, t + h), the inputs held). The sample of an
    instant a step ends on is taken when next evaluated, with the inputs set then.
    """

    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    #: Names of the block's own state (what ``own_state()`` returns, in order).
    state_names: tuple[str, ...] = ()

    def __init__(self, owner: str, period: float):
        self.clock = Clock(owner, period)
        self._held_inputs: tuple[float, ...] = ()     # the inputs of the held sample, while between two instants

    def sample(self) -> None:
        """The outputs at the current sample instant from the inputs and the state (no state change)."""
        raise NotImplementedError

    def advance(self) -> None:
        """The state from sample instant n to n + 1 (after ``sample()`` of n)."""
        raise NotImplementedError

    def own_state(self) -> tuple[float, ...]:
        """The block's own state, in the order of ``state_names``."""
        raise NotImplementedError

    def set_own_state(self, state: Sequence[float]) -> None:
        """Restore what ``own_state()`` returned."""
        raise NotImplementedError

    def start(self, t0: float) -> None:
        """Set the start time: the sample instants are t0 + n * period."""
        self.clock.t0 = float(t0)

    def evaluate(self) -> None:
        """The outputs at the block's time: a new sample at an instant, else the held sample."""
        if self.clock.between is None:
            self.sample()

    def do_step(self, t: float, h: float) -> None:
        clock = self.clock
        end = clock.step_end(t, h)
        while True:
            next_instant = clock.instant(clock.n + 1)
            if end < next_instant and not same_instant(end, next_instant):
                break
            if clock.between is None:
                self.sample()
            self.advance()
            clock.n += 1
            clock.between = None
            if same_instant(end, next_instant):
                return
        if clock.between is None:
            self.sample()
            self._held_inputs = tuple(getattr(self, name) for name in self.inputs)
        clock.between = end

    def get_state(self) -> tuple[float, ...]:
        """(n, *own state) at a sample instant; (n, *own state, time, *inputs of the held sample) between."""
        own = self.own_state()
        if self.clock.between is None:
            return (self.clock.n, *own)
        return (self.clock.n, *own, self.clock.between, *self._held_inputs)

    def set_state(self, state: Sequence[float]) -> None:
        size = 1 + len(self.state_names)
        self.clock.n, self.clock.between = int(state[0]), None
        self.set_own_state(state[1:size])
        if len(state) > size:                    # between two instants: retake the held sample
            current = tuple(getattr(self, name) for name in self.inputs)
            held = tuple(float(v) for v in state[size + 1:])
            write_attributes(self, self.inputs, held)
            self.sample()
            write_attributes(self, self.inputs, current)
            self._held_inputs = held
            self.clock.between = float(state[size])


def check_finite(owner: str, names: Iterable[str], values: Iterable[float]) -> None:
    """Raise :class:`InputError` naming the first input that is NaN or infinite."""
    for name, value in zip(names, values, strict=True):
        if not isfinite(value):
            raise InputError(f"{owner}: input {name} = {value!r} is not finite")


def attribute_reader(names: Sequence[str]) -> Callable[[object], list[Any]]:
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


def write_attributes(block: object, names: Iterable[str], values: Iterable[float]) -> None:
    """Set the plain attributes ``names`` of ``block`` to ``values`` (inputs are plain attributes)."""
    vars(block).update(zip(names, values, strict=True))
