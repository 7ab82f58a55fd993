"""Errors of the co-simulation core: a bad system description, a bad value, failed slaves."""

from collections.abc import Iterable
from dataclasses import dataclass


class CosimError(Exception):
    """Base class of the core's errors."""


class BadSystemError(CosimError, ValueError):
    """The system description (file, component, connection, step size, stop time) is invalid."""


class BadValueError(CosimError, ValueError):
    """A value given as text (a parameter binding, a command-line value) does not fit its type."""


@dataclass(frozen=True)
class SlaveFailure:
    """One slave's failure: which slave, in which call, at what time, and why."""

    component: str
    call: str
    time: float
    message: str

    def __post_init__(self) -> None:
        # a slave's own message often starts with its name already: say it once
        prefix = f"{self.component}: "
        if self.message.startswith(prefix):
            object.__setattr__(self, "message", self.message[len(prefix):])

    def __str__(self) -> str:
        return f"{self.component}: {self.call} failed at t = {self.time:.6g} s: {self.message}"


class SimulationError(CosimError, RuntimeError):
    """One or more slaves failed during a run; every failure is named (slave, call, time, message).

    ``component``, ``call``, ``time`` and ``detail`` describe the first failure.
    """

    def __init__(self, component: str, call: str, time: float, message: str, *more: SlaveFailure):
        self.failures = (SlaveFailure(component, call, time, message), *more)
        super().__init__("; ".join(str(f) for f in self.failures))
        first = self.failures[0]
        self.component, self.call, self.time, self.detail = first.component, first.call, first.time, first.message

    @classmethod
    def of(cls, failures: Iterable[SlaveFailure]) -> "SimulationError":
        """One error reporting every failure in ``failures`` (at least one)."""
        first, *rest = failures
        return cls(first.component, first.call, first.time, first.message, *rest)


class RecordingError(CosimError, RuntimeError):
    """An observer could not keep the results (the file it writes, the process that writes it)."""


class ScratchSpaceError(CosimError, OSError):
    """A temporary folder (FMU extraction, archive contents) cannot be made or written (disk full...)."""
