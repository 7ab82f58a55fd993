"""A system's FMUs loaded and checked against it; every problem reported at once, with file and element."""

from pathlib import Path
from typing import Any

from ..errors import BadSystemError
from ..system import System
from ..values import fits
from .file import FmuFile, FmuLibrary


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
                    check_fmus: bool = True) -> list[str]:
    """Warnings of a system whose FMUs ({component: FmuFile}) agree with it; raise BadSystemError
    listing every error. ``check_fmus``: also fmpy's validation of each FMU file."""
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
        for var, (kind, ctype) in connectors.get(comp.name, {}).items():
            v = fmu.variables.get(var)
            if v is None:
                errors.append(f"{where}: connector {var!r}: {name} has no variable {var!r}")
            elif v.type != ctype:
                errors.append(f"{where}: connector {var!r} is {ctype} but {name} declares {v.type}")
            elif v.causality != kind:
                errors.append(f"{where}: connector {var!r} is {kind} but {name} declares {v.causality}")
        for pname, value in comp.parameters.items():
            v = fmu.variables.get(pname)
            if v is None or v.causality != "parameter":
                errors.append(f"{where}: parameter binding {pname!r}: {name} has no such parameter")
            elif not fits(value, v.type):
                errors.append(f"{where}: parameter {pname!r} = {value!r} is not of the FMU's type {v.type}")
        for v in fmu.md.modelVariables:
            if v.causality == "input" and (comp.name, v.name) not in connected:
                warnings.append(f"{where}: input {v.name!r} is not connected (it keeps its start value)")
    if errors:
        raise BadSystemError(f"{system.origin}: {len(errors)} problem(s): " + "; ".join(errors))
    return warnings
