"""A system's FMUs loaded and checked against it; every problem reported at once, with file and element."""

from pathlib import Path
from typing import Any

from ..couplings import COUPLINGS
from ..errors import BadSystemError
from ..system import System
from ..values import fits
from ..wiring import Wiring
from .file import FmuFile, FmuLibrary
from .slave import Declared


def load_fmus(system: System, library: FmuLibrary) -> dict[str, FmuFile]:
    """{component: FmuFile} of every component, each source loaded once through ``library``;
    BadSystemError naming the component whose FMU is missing or broken."""
    out = {}
    for c in system.components:
        if not Path(c.source).is_file():
            raise BadSystemError(f"{system.origin}: component {c.name}: FMU source {c.source!r} not found")
        try:
            out[c.name] = library.load(c.source)
        except BadSystemError as exc:
            raise BadSystemError(f"{system.origin}: component {c.name}: {exc}") from None
    return out


def validate_system(system: System, connectors: dict[str, dict[str, Any]], fmus: dict[str, FmuFile],
                    check_fmus: bool = True, coupling: str = "sampled") -> list[str]:
    """Warnings of a system whose FMUs ({component: FmuFile}) agree with it; raise BadSystemError
    listing every error. The checks: connectors and parameter bindings against the FMUs' variables,
    the units at both ends of each connection, and that ``coupling`` has an order for the
    connections (no algebraic loop in the sampled coupling). ``check_fmus``: also fmpy's validation
    of each FMU file."""
    errors: list[str] = []
    warnings: list[str] = []
    connected = {(c.end_component, c.end_variable) for c in system.connections}
    for comp in system.components:
        where = f"component {comp.name}"
        fmu: FmuFile = fmus[comp.name]
        name = fmu.path.name
        if check_fmus:
            from fmpy.validation import validate_fmu
            errors += [f"{name}: {p}" for p in validate_fmu(str(fmu.path))]
            unchecked = fmu.guid_note()
            if unchecked:
                warnings.append(f"{where}: {name}: {unchecked}")
        for var, (kind, ctype, *unit) in connectors.get(comp.name, {}).items():
            v = fmu.variables.get(var)
            if v is None:
                errors.append(f"{where}: connector {var!r}: {name} has no variable {var!r}")
            elif v.type != ctype:
                errors.append(f"{where}: connector {var!r} is {ctype} but {name} declares {v.type}")
            elif v.causality != kind:
                errors.append(f"{where}: connector {var!r} is {kind} but {name} declares {v.causality}")
            elif unit and fmu.unit(var) and unit[0] != fmu.unit(var):
                errors.append(f"{where}: connector {var!r} is in {unit[0]} but {name} declares {fmu.unit(var)}")
        for pname, value in comp.parameters.items():
            v = fmu.variables.get(pname)
            if v is None or v.causality != "parameter":
                errors.append(f"{where}: parameter binding {pname!r}: {name} has no such parameter")
            elif not fits(value, v.type):
                errors.append(f"{where}: parameter {pname!r} = {value!r} is not of the FMU's type {v.type}")
        for v in fmu.md.modelVariables:
            if v.causality == "input" and (comp.name, v.name) not in connected:
                warnings.append(f"{where}: input {v.name!r} is not connected (it keeps its start value)")
    errors += _unit_mismatches(system, fmus)
    if errors:
        raise BadSystemError(f"{system.origin}: {len(errors)} problem(s): " + "; ".join(errors))
    COUPLINGS[coupling](Wiring(system, {c.name: Declared(c.name, fmus[c.name]) for c in system.components}))
    return warnings


def _unit_mismatches(system: System, fmus: dict[str, FmuFile]) -> list[str]:
    """A connection whose two ends declare different units (a value in rad fed to an input in m);
    an end that declares no unit takes any."""
    out = []
    for conn in system.connections:
        start, end = fmus.get(conn.start_component), fmus.get(conn.end_component)
        if start is None or end is None or conn.start_variable not in start.variables \
                or conn.end_variable not in end.variables:
            continue                    # named in the errors above, or by the wiring
        u_start, u_end = start.unit(conn.start_variable), end.unit(conn.end_variable)
        if u_start and u_end and u_start != u_end:
            out.append(f"connection {conn}: {conn.start_component}.{conn.start_variable} is in {u_start} but "
                       f"{conn.end_component}.{conn.end_variable} is in {u_end}")
    return out
