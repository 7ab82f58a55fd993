"""Errors of the study's commands, beside the core's (the CLI maps them to exit codes)."""

from ..components.errors import TriwheelError
from ..core.errors import BadSystemError, BadValueError, CosimError, RecordingError, SimulationError

__all__ = ["BadSystemError", "BadUsageError", "BadValueError", "CosimError", "RecordingError", "SimulationError"]


class BadUsageError(TriwheelError, ValueError):
    """A command-line value or option is invalid."""
