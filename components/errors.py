"""Exception types raised by the components.

Each message names the component, the parameter or input and the value, and
says what was expected, so a caller (CLI, FMU wrapper) can show it unchanged.
"""


class TriwheelError(Exception):
    """Base class of all errors raised by triwheel."""


class ParameterError(TriwheelError, ValueError):
    """A parameter has a value outside its valid domain."""


class RuleBaseError(TriwheelError, ValueError):
    """A fuzzy rule file cannot be read or is inconsistent."""


class InputError(TriwheelError, ValueError):
    """An input value is not finite, or a step is inconsistent with the block's clock."""


def require_positive(component: str, name: str, value: float) -> float:
    """Return ``value`` as float if finite and > 0, else raise :class:`ParameterError`."""
    value = require_finite(component, name, value)
    if not value > 0.0:
        raise ParameterError(f"{component}: parameter {name} = {value!r} must be > 0")
    return value


def require_finite(component: str, name: str, value: float) -> float:
    """Return ``value`` as float if it is a finite number, else raise :class:`ParameterError`."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{component}: parameter {name} = {value!r} is not a number") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise ParameterError(f"{component}: parameter {name} = {value!r} must be finite")
    return value
