"""Flat, named parameters of each component kind and builders from such a mapping.

Everything here is derived from the components' parameter dataclasses
(``components.parameters``): the flat names are the FMU parameter names
(``triwheel.fmus``) and the keys of ``--set Component.parameter=value``
(``triwheel.orchestration``); defaults, units and meanings are the dataclass
fields'. ``SIGNALS`` gives the unit and meaning of every input and output.
"""

from collections.abc import Callable, Mapping
from typing import Any

from .compensator import CompensatorParameters, KinematicCompensator
from .controller import ControllerParameters, DynamicController
from .errors import ParameterError
from .parameters import ParameterSpec, flat_specs, from_flat, run_checks
from .plant import Plant, PlantParameters

#: A component and its parameter dataclass.
Component = Plant | DynamicController | KinematicCompensator
Parameters = PlantParameters | ControllerParameters | CompensatorParameters

#: kind -> (component class, default parameters, constructor from the parameter dataclass).
KINDS: dict[str, tuple[type[Component], Parameters, Callable[[Any], Component]]] = {
    "Plant": (Plant, PlantParameters(), Plant.from_parameters),
    "DynamicController": (DynamicController, ControllerParameters(), DynamicController),
    "KinematicCompensator": (KinematicCompensator, CompensatorParameters(), KinematicCompensator),
}

#: kind -> tuple of :class:`ParameterSpec`, in the order the FMUs list them.
PARAMETERS: dict[str, tuple[ParameterSpec, ...]] = {kind: flat_specs(default)
                                                    for kind, (_, default, _) in KINDS.items()}

#: kind -> {input or output name: (unit, meaning)}.
SIGNALS: dict[str, dict[str, tuple[str, str]]] = {kind: cls.signals for kind, (cls, _, _) in KINDS.items()}

_TYPE_TEXT = {float: "a real number", int: "an integer", bool: "a boolean", str: "a string"}


def defaults(kind: str) -> dict[str, Any]:
    """Default parameter values of a component kind."""
    return {s.name: s.default for s in PARAMETERS[kind]}


def fits(spec: ParameterSpec, value: object) -> bool:
    """True if ``value`` is a valid Python value for ``spec`` (an int is a float; a bool is only a bool)."""
    if isinstance(value, bool):
        return spec.type is bool
    return isinstance(value, (float, int) if spec.type is float else spec.type)


def _complete(kind: str, values: Mapping[str, Any]) -> dict[str, Any]:
    specs = {s.name: s for s in PARAMETERS[kind]}
    unknown = sorted(set(values) - set(specs))
    if unknown:
        raise ParameterError(f"{kind}: unknown parameter {unknown[0]!r}; known: {', '.join(specs)}")
    for name, value in values.items():
        if not fits(specs[name], value):
            raise ParameterError(f"{kind}: parameter {name} = {value!r} is not {_TYPE_TEXT[specs[name].type]}")
    return {**defaults(kind), **values}


def parameters(kind: str, values: Mapping[str, Any] | None = None) -> Parameters:
    """The parameter dataclass of ``kind`` from flat values (missing ones take their defaults)."""
    return from_flat(KINDS[kind][1], _complete(kind, values or {}))


def check(kind: str, values: Mapping[str, Any] | None = None) -> Parameters:
    """The parameter dataclass of ``kind`` from flat values, checked as a component built from them
    would check them (the declarations' own checks, a rule file read), without building one."""
    params = parameters(kind, values)
    run_checks(params)
    return params


def _builder(kind: str) -> Callable[[Mapping[str, Any] | None], Component]:
    make = KINDS[kind][2]

    def build(values: Mapping[str, Any] | None = None) -> Component:
        return make(parameters(kind, values))
    build.__doc__ = f"A {kind} from flat parameters (missing ones take their defaults)."
    return build


#: kind -> function(flat values) -> component.
BUILDERS: dict[str, Callable[[Mapping[str, Any] | None], Component]] = {kind: _builder(kind) for kind in KINDS}
