"""Parameter fields that carry their unit and meaning, and the flat table derived from them.

The components' frozen dataclasses are the one place a default is written:
each field is declared with :func:`parameter` (a scalar or a tuple of them) or
:func:`group` (a nested parameter dataclass). :func:`flat_specs` lists the flat
scalar parameters of a dataclass (the names FMUs and ``--set`` use) and
:func:`from_flat` builds the dataclass back from such a mapping.

Flat names: a field's own name; entry i of a tuple field ``K_s`` is ``K_s<i>``
(``theta_hat_0`` gives ``theta_hat<i>_0``); a group with ``suffix="0"`` appends
it (``x_r0``, ``theta0``; ``_0`` after a digit: ``u1_0``).
"""

from collections.abc import Callable, Iterator, Mapping
from dataclasses import Field, dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

T = TypeVar("T")
#: A parameter dataclass.
D = TypeVar("D", bound="DataclassInstance")
#: ``flat = (type, encode, decode)`` of a structured parameter stored as one flat scalar.
Flat = tuple[type, Callable[[Any], Any], Callable[[Any], Any]]

#: Python types a flat parameter can have.
SCALAR_TYPES = (float, int, bool, str)


@dataclass(frozen=True)
class ParameterSpec:
    """One flat scalar parameter: name, Python type, default, unit ('' if none), meaning, tunable."""

    name: str
    type: type
    default: object
    unit: str
    description: str
    tunable: bool = False


def parameter(default: T, unit: str = "", description: str | tuple[str, ...] = "", *, tunable: bool = False,
              flat: Flat | None = None, check: Callable[[Any], object] | None = None) -> T:
    """A dataclass field with its unit and meaning.

    For a tuple field, ``description`` may hold ``{i}`` (the entry, from 1) or be one text per
    entry. ``flat = (type, encode, decode)`` stores a structured value as one flat scalar.
    ``check(value)``: what a value must pass beyond the dataclass's own checks, before a
    component is built from it (it raises a :class:`~.errors.TriwheelError`).
    """
    return field(default=default, metadata={"unit": unit, "description": description, "tunable": tunable,
                                            "flat": flat, "check": check})


def group(default: T, *, prefix: str = "", only: tuple[str, ...] | None = None, suffix: str = "") -> T:
    """A nested parameter dataclass; ``only`` restricts the flat parameters to those fields."""
    return field(default=default, metadata={"group": True, "prefix": prefix, "only": only, "suffix": suffix})


def _name(name: str, suffix: str) -> str:
    return name + ("_" if suffix and name[-1].isdigit() else "") + suffix


def _entry(name: str, i: int) -> str:
    return f"{name[:-2]}{i}_0" if name.endswith("_0") else f"{name}{i}"


def _slots(default: "DataclassInstance", only: tuple[str, ...] | None,
           suffix: str) -> Iterator[tuple[Field[Any], str, Any]]:
    """(field, flat name, value) of every flat-visible field of a dataclass instance."""
    for f in fields(default):
        if only is None or f.name in only:
            yield f, _name(f.name, suffix), getattr(default, f.name)


def flat_specs(default: "DataclassInstance", prefix: str = "", only: tuple[str, ...] | None = None,
               suffix: str = "") -> tuple[ParameterSpec, ...]:
    """The flat parameters of a parameter dataclass instance, its values as defaults, in field order."""
    out: list[ParameterSpec] = []
    for f, name, value in _slots(default, only, suffix):
        m = f.metadata
        if m.get("group"):
            out += flat_specs(value, prefix + m["prefix"], m["only"], m["suffix"])
            continue
        text, unit, tunable = m["description"], m["unit"], m["tunable"]
        if m["flat"] is not None:
            out.append(ParameterSpec(name, m["flat"][0], m["flat"][1](value), unit, prefix + text, tunable))
        elif isinstance(value, tuple):
            for i, v in enumerate(value, 1):
                entry = text[i - 1] if isinstance(text, tuple) else text.format(i=i)
                out.append(ParameterSpec(_entry(name, i), type(v), v, unit, prefix + entry, tunable))
        else:
            if f.type not in SCALAR_TYPES:
                raise TypeError(f"{type(default).__name__}.{f.name}: a flat parameter must be one of "
                                f"{SCALAR_TYPES}, not {f.type!r}")
            out.append(ParameterSpec(name, f.type, value, unit, prefix + text, tunable))
    return tuple(out)


def run_checks(params: "DataclassInstance") -> None:
    """Run the ``check`` of every field of a parameter dataclass instance (groups included)."""
    for f in fields(params):
        value = getattr(params, f.name)
        if f.metadata.get("group"):
            run_checks(value)
        elif f.metadata.get("check") is not None:
            f.metadata["check"](value)


def from_flat(default: D, values: Mapping[str, Any], only: tuple[str, ...] | None = None, suffix: str = "") -> D:
    """``default`` with every flat-visible field taken from ``values`` (flat name -> value, all present)."""
    changes: dict[str, Any] = {}
    for f, name, value in _slots(default, only, suffix):
        m = f.metadata
        if m.get("group"):
            changes[f.name] = from_flat(value, values, m["only"], m["suffix"])
        elif m["flat"] is not None:
            changes[f.name] = m["flat"][2](values[name])
        elif isinstance(value, tuple):
            changes[f.name] = tuple(values[_entry(name, i)] for i in range(1, len(value) + 1))
        else:
            changes[f.name] = values[name]
    return replace(default, **changes)
