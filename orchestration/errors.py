"""Errors of the orchestration layer, mapped to CLI exit codes (2: bad input, 1: simulation failed)."""

from ..components.errors import TriwheelError


class BadSystemError(TriwheelError, ValueError):
    """The system description (file, component, connection, step size) is invalid."""


class BadUsageError(TriwheelError, ValueError):
    """A command-line value or option is invalid."""


class SimulationError(TriwheelError, RuntimeError):
    """A component failed during the run; names the component, the call and the time."""

    def __init__(self, component: str, call: str, time: float, message: str):
        super().__init__(f"{component}: {call} failed at t = {time:.6g} s: {message}")
        self.component, self.call, self.time, self.detail = component, call, time, message
