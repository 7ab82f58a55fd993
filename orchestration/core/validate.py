"""Checks of a system against its FMUs; every problem reported at once, with file and element."""

from fmpy.validation import validate_fmu

from .errors import BadSystemError
from .fmu_slave import check_guid, describe, resolve_fmu
from .values import fits


def validate_system(system, connectors: dict, fmu_dir=None, check_fmus=True) -> list:
    """Warnings of a system whose FMUs agree with it; raise BadSystemError listing every error."""
    errors, warnings = [], []
    connected = {(c.end_component, c.end_variable) for c in system.connections}
    for comp in system.components:
        where = f"component {comp.name}"
        try:
            path = resolve_fmu(comp, system, fmu_dir)
            md = describe(path)
        except BadSystemError as exc:
            errors.append(str(exc).split(": ", 1)[-1] if str(exc).startswith(system.origin) else str(exc))
            continue
        if check_fmus:
            errors += [f"{path.name}: {p}" for p in validate_fmu(str(path))]
            unchecked = check_guid(path, md)
            if unchecked:
                warnings.append(f"{where}: {path.name}: {unchecked}")
        variables = {v.name: v for v in md.modelVariables}
        for name, (kind, ctype) in connectors.get(comp.name, {}).items():
            v = variables.get(name)
            if v is None:
                errors.append(f"{where}: connector {name!r}: {path.name} has no variable {name!r}")
            elif v.type != ctype:
                errors.append(f"{where}: connector {name!r} is {ctype} but {path.name} declares {v.type}")
            elif v.causality != kind:
                errors.append(f"{where}: connector {name!r} is {kind} but {path.name} declares {v.causality}")
        for pname, value in comp.parameters.items():
            v = variables.get(pname)
            if v is None or v.causality != "parameter":
                errors.append(f"{where}: parameter binding {pname!r}: {path.name} has no such parameter")
            elif not fits(value, v.type):
                errors.append(f"{where}: parameter {pname!r} = {value!r} is not of the FMU's type {v.type}")
        for v in md.modelVariables:
            if v.causality == "input" and (comp.name, v.name) not in connected:
                warnings.append(f"{where}: input {v.name!r} is not connected (it keeps its start value)")
    if errors:
        raise BadSystemError(f"{system.origin}: {len(errors)} problem(s): " + "; ".join(errors))
    return warnings

