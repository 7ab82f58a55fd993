"""Typed values, the one place for their rules: FMI/SSP type names, text, Python values.

A parameter value is one of four types, spelled as in FMI 2.0 and SSP: ``Real`` (a finite
float), ``Integer`` (an int), ``Boolean`` (a bool) and ``String`` (a str). A bool is never a
number here, though Python makes it an int.
"""

from collections.abc import Iterable
from math import isfinite
from typing import Any

from .errors import BadValueError

TYPES = ("Real", "Integer", "Boolean", "String")
#: The range of an FMI 2.0 Integer (fmi2Integer is a C int, 32 bits): one range in FMU and in-process runs.
INTEGER_MIN, INTEGER_MAX = -(1 << 31), (1 << 31) - 1
_PYTHON = {"Real": float, "Integer": int, "Boolean": bool, "String": str}
_TRUE, _FALSE = {"true", "1", "yes", "on"}, {"false", "0", "no", "off"}


def type_of(value: object) -> str:
    """The type name of a Python value (``True`` is Boolean, ``1`` Integer, ``1.0`` Real)."""
    if isinstance(value, bool):
        return "Boolean"
    if isinstance(value, int):
        return "Integer"
    if isinstance(value, float):
        return "Real"
    return "String"


def type_name(python_type: type) -> str:
    """The type name of a Python type (float, int, bool, str)."""
    for name, t in _PYTHON.items():
        if python_type is t:
            return name
    raise BadValueError(f"{python_type!r} is not one of float, int, bool, str")


def fits(value: object, type_name_: str) -> bool:
    """A Python value is acceptable for a variable of this type (an int is a Real, a bool is not)."""
    if isinstance(value, bool):
        return type_name_ == "Boolean"
    if type_name_ == "Real":
        return isinstance(value, (int, float)) and isfinite(value)
    if type_name_ in ("Integer", "Enumeration"):
        return isinstance(value, int) and INTEGER_MIN <= value <= INTEGER_MAX
    if type_name_ == "String":
        return isinstance(value, str) and _utf8(value)
    return isinstance(value, _PYTHON.get(type_name_, object))


def _utf8(text: str) -> bool:
    """True if ``text`` encodes as UTF-8 (a command-line argument with other bytes holds surrogates)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def parse(text: str, type_name_: str, where: str) -> Any:
    """``text`` as a value of type ``type_name_``; :class:`BadValueError` names ``where`` otherwise."""
    if type_name_ == "String":
        if not _utf8(text):
            raise BadValueError(f"{where}: {text!r} is not valid UTF-8 (FMI strings are UTF-8; a file name "
                                "with other bytes cannot be passed: rename the file)")
        return text
    if type_name_ == "Boolean":
        low = text.strip().lower()
        if low in _TRUE:
            return True
        if low in _FALSE:
            return False
        raise BadValueError(f"{where}: {text!r} is not a Boolean (expected true or false)")
    try:
        value = int(text) if type_name_ in ("Integer", "Enumeration") else float(text)
    except (TypeError, ValueError):
        article = "an Integer" if type_name_ in ("Integer", "Enumeration") else "a Real"
        raise BadValueError(f"{where}: {text!r} is not {article}") from None
    if not isfinite(value):
        raise BadValueError(f"{where}: {text!r} is not finite")
    if isinstance(value, int) and not INTEGER_MIN <= value <= INTEGER_MAX:
        raise BadValueError(f"{where}: {text!r} is outside the FMI Integer range "
                            f"[{INTEGER_MIN}, {INTEGER_MAX}] (a 32-bit fmi2Integer)")
    return value


def coerce(value: object, type_name_: str, where: str) -> Any:
    """``value`` (a Python value, or text) as the Python value of type ``type_name_``."""
    if isinstance(value, str) and type_name_ != "String":
        return parse(value, type_name_, where)
    if type_name_ == "Real" and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not fits(value, type_name_):
        raise BadValueError(f"{where}: {value!r} is not a{'n' if type_name_[0] in 'IE' else ''} {type_name_} value")
    return value


def to_text(value: object) -> str:
    """A value as SSP attribute text (repr for floats: exact round trip)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def parse_assignment(text: str, option: str = "--set") -> tuple[str, str, str]:
    """``component.parameter=value`` as (component, parameter, value text)."""
    name, sep, value = text.partition("=")
    comp, dot, param = name.strip().partition(".")
    if not sep or not dot or not comp or not param:
        raise BadValueError(f"{option} {text!r}: expected component.parameter=value")
    return comp, param, value.strip()


def parse_assignments(texts: Iterable[str], types: dict[str, dict[str, str]],
                      option: str = "--set") -> dict[str, dict[str, Any]]:
    """``component.parameter=value`` texts as {component: {parameter: value}}, each value parsed
    by its type in ``types`` ({component: {parameter: type name}})."""
    out: dict[str, dict[str, Any]] = {}
    for text in texts:
        comp, param, value = parse_assignment(text, option)
        if comp not in types:
            raise BadValueError(f"{option} {text!r}: no component {comp!r} (components: {', '.join(types)})")
        if param not in types[comp]:
            raise BadValueError(f"{option} {text!r}: {comp} has no parameter {param!r} "
                                f"(parameters: {', '.join(types[comp])})")
        if not value.strip():
            raise BadValueError(f"{option} {text!r}: no value (an empty value is not the default: to keep "
                                f"{comp}.{param}'s value, leave the {option} out)")
        out.setdefault(comp, {})[param] = parse(value, types[comp][param], f"{option} {comp}.{param}")
    return out
