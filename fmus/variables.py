"""The components' parameters and signals spelled in FMI 2.0: types, causality, variability, units.

``components`` declares each parameter (Python type, default, unit, meaning,
tunable) and each input and output (unit, meaning); this module turns them into
pythonfmu variables and the modelDescription's ``unit`` attributes and
``UnitDefinitions``, and finds a compensator's rule file in the FMU's resources.
"""

from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Variability

from ..components.fuzzy import DEFAULT_RULE_FILE

#: FMI 2.0 type name of each Python parameter type.
FMI_TYPE_NAMES = {float: "Real", int: "Integer", bool: "Boolean", str: "String"}
_VARIABLE_CLASSES = {float: Real, int: Integer, bool: Boolean, str: String}

#: Every unit the components use, as exponents of the SI base units (FMI 2.0 ``BaseUnit``).
#: Radians count as a base unit (FMI 2.0 has ``rad``); torque N.m is kg.m2.s-2.
UNITS = {
    "1": {}, "m": {"m": 1}, "kg": {"kg": 1}, "s": {"s": 1}, "rad": {"rad": 1},
    "1/s": {"s": -1}, "1/m": {"m": -1}, "1/m2": {"m": -2}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1}, "rad/s2": {"rad": 1, "s": -2},
    "kg.m2": {"kg": 1, "m": 2}, "N.m": {"kg": 1, "m": 2, "s": -2}, "N.m.s": {"kg": 1, "m": 2, "s": -1},
    "kg-1.m-2.s-2": {"kg": -1, "m": -2, "s": -2},
}


def description(text: str, unit: str) -> str:
    """The variable description: its meaning (the unit is the variable's ``unit`` attribute, and
    a tool shows both: repeating it in the text would show it twice)."""
    return text


def parameter_variable(spec, getter, setter):
    """A pythonfmu parameter for a :class:`~triwheel.components.parameters.ParameterSpec`."""
    cast = spec.type
    return _VARIABLE_CLASSES[spec.type](
        spec.name, causality=Fmi2Causality.parameter,
        variability=Fmi2Variability.tunable if spec.tunable else Fmi2Variability.fixed,
        description=description(spec.description, spec.unit), getter=getter, setter=lambda v: setter(cast(v)))


def input_variable(name, signal, getter, setter):
    unit, text = signal
    return Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                description=description(text, unit), getter=getter, setter=setter)


def output_variable(name, signal, getter, held: bool):
    """An output; ``held`` (changes only at sample instants) makes it discrete."""
    unit, text = signal
    return Real(name, causality=Fmi2Causality.output,
                variability=Fmi2Variability.discrete if held else Fmi2Variability.continuous,
                initial=Fmi2Initial.calculated, description=description(text, unit), getter=getter)


def add_units(root: Element, units: dict) -> None:
    """Give every Real variable of a modelDescription its ``unit`` and add the ``UnitDefinitions``.

    ``units`` maps a variable name to its unit; a unit not in :data:`UNITS` is an error.
    """
    used = []
    variables, co_simulation = root.find("ModelVariables"), root.find("CoSimulation")
    if variables is None or co_simulation is None:
        raise ValueError("the model description has no ModelVariables or no CoSimulation element")
    for node in variables:
        real = node.find("Real")
        if real is None:
            continue
        unit = units.get(node.get("name")) or "1"
        if unit not in UNITS:
            raise ValueError(f"variable {node.get('name')}: unit {unit!r} has no definition in fmus/variables.py UNITS")
        real.set("unit", unit)
        if unit not in used:
            used.append(unit)
    definitions = Element("UnitDefinitions")
    for unit in sorted(used):
        SubElement(SubElement(definitions, "Unit", name=unit), "BaseUnit",
                   {k: str(v) for k, v in UNITS[unit].items()})
    root.insert(list(root).index(co_simulation) + 1, definitions)


def resolve_rule_file(rule_file: str, resources: str | None, package: str) -> str:
    """The compensator's rule file as this FMU instance reads it.

    Empty: the packaged Table I from this instance's own resources (the package's modules
    may have been imported from another instance's folder, deleted since). Relative: looked
    up in the resources first. Anything else: unchanged.
    """
    if not resources:
        return rule_file
    if not rule_file:
        own = Path(resources) / package / "components" / "data" / DEFAULT_RULE_FILE
        return str(own) if own.is_file() else ""
    candidate = Path(resources) / rule_file
    return str(candidate) if candidate.exists() else rule_file
