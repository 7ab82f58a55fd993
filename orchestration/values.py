"""Parsing parameter values given as text (``--set``, SSP files) by their FMI type."""

from math import isfinite

from .errors import BadUsageError

_TRUE, _FALSE = {"true", "1", "yes", "on"}, {"false", "0", "no", "off"}


def parse_value(text: str, type_name: str, where: str):
    """``text`` as a value of FMI type ``type_name`` ('Real', 'Integer', 'Boolean', 'String')."""
    if type_name == "String":
        return text
    if type_name == "Boolean":
        low = text.strip().lower()
        if low in _TRUE:
            return True
        if low in _FALSE:
            return False
        raise BadUsageError(f"{where}: {text!r} is not a Boolean (expected true or false)")
    try:
        value = int(text) if type_name == "Integer" else float(text)
    except ValueError:
        raise BadUsageError(f"{where}: {text!r} is not a{'n Integer' if type_name == 'Integer' else ' Real'}") from None
    if type_name == "Real" and not isfinite(value):
        raise BadUsageError(f"{where}: {text!r} is not finite")
    return value


_PYTHON_TYPES = {"Real": (float, int), "Integer": (int,), "Enumeration": (int,), "Boolean": (bool,), "String": (str,)}


def fits_type(value, type_name: str) -> bool:
    """A Python value is acceptable for an FMI variable of ``type_name`` (a bool is not a number here)."""
    if isinstance(value, bool) and type_name != "Boolean":
        return False
    return isinstance(value, _PYTHON_TYPES.get(type_name, (object,)))


def parse_assignment(text: str) -> tuple:
    """``component.parameter=value`` as (component, parameter, value text)."""
    name, sep, value = text.partition("=")
    comp, dot, param = name.strip().partition(".")
    if not sep or not dot or not comp or not param:
        raise BadUsageError(f"--set {text!r}: expected component.parameter=value")
    return comp, param, value.strip()
