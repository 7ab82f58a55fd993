"""The system as an SSP file: read (``.ssd``, zipped ``.ssp`` or a folder) and write.

Conventions (those libcosim and Ecos read): namespaces ``ssd``, ``ssc``, ``ssv``,
``osp`` declared on the root; each component's step size, where it is not the base step, as
``<ssc:Annotation type="com.opensimulationplatform"><osp:StepSizeHint value=".."/>`` (a
component without one communicates at the base step, as in libcosim and Ecos);
the base step as ``osp:Algorithm/osp:FixedStepAlgorithm baseStepSize`` in the
annotations of ``ssd:DefaultExperiment``, and for OMSimulator also as
``oms:SimulationInformation/oms:FixedStepMaster stepSize`` in an annotation of type
``org.openmodelica`` of ``ssd:System`` (OMSimulator's command line needs a system
annotation of its own and refuses any annotation of a component); parameters as inline
``ssv:ParameterSet`` bindings (or ``.ssv`` files named by ``source``). A component's
kind (its in-process model) is the stem of its FMU file name. The order of
``ssd:Elements`` means nothing to the couplings: the sampled coupling orders the
components by the dependencies their FMUs declare.

Written with the standard library: pyssp-standard writes SSD but not annotations,
and the subset needed here is small.
"""

import os
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path, PurePosixPath
from typing import Any
from xml.etree import ElementTree as ET

from .errors import BadSystemError, BadValueError
from .files import StrPath, check_archive, read_bounded
from .scratch import fill, make_folder
from .system import Component, Connection, System
from .values import TYPES, parse, to_text, type_of

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
OSP_ANNOTATION = "com.opensimulationplatform"
#: The annotation type OMSimulator reads its system's master algorithm from.
OMS_ANNOTATION = "org.openmodelica"
#: OMSimulator's fixed-step master (its own name for it) and the relative tolerance it is given.
OMS_MASTER, OMS_TOLERANCE = "oms-ma", "0.0001"
#: Connector declarations: {component: {connector: (kind, type[, unit])}}.
Connectors = Mapping[str, Mapping[str, tuple[str, ...]]]
SSD_NAME = "SystemStructure.ssd"
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


# -- reading ---------------------------------------------------------------------

def _load_ssd_bytes(path: Path) -> tuple[bytes, Path, Path | None]:
    """(SSD bytes, base directory for relative sources, archive or None) for .ssd, .ssp or folder."""
    if not path.exists():
        raise BadSystemError(f"{path}: system file not found")
    if path.is_dir():
        return read_bounded(path / SSD_NAME, MAX_SSD_BYTES, f"the folder's {SSD_NAME}"), path, None
    if path.suffix.lower() == ".ssp":
        check_archive(path, path, MAX_SSP_BYTES, "SSP archive", crc=False)
        try:
            with zipfile.ZipFile(path) as zf:
                count = sum(PurePosixPath(i.filename).as_posix() == SSD_NAME for i in zf.infolist())
                if count != 1:
                    raise BadSystemError(f"{path}: archive has {count or 'no'} {SSD_NAME} entries (expected one)")
                folder = Path(make_folder("triwheel_ssp_"))
                fill(folder, lambda: zf.extractall(folder), f"the contents of {path.name}")   # FMUs under resources/
        except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as exc:
            raise BadSystemError(f"{path}: damaged SSP archive ({type(exc).__name__}: {exc})") from None
        return read_bounded(folder / SSD_NAME, MAX_SSD_BYTES, f"the archive's {SSD_NAME}"), folder, path
    return read_bounded(path, MAX_SSD_BYTES, "system file"), path.parent, None


#: At most this many bytes (the archive, and its entries uncompressed) are read from one .ssp.
MAX_SSP_BYTES = 2 << 30
#: At most this many bytes are read from a system file (.ssd) or a parameter file (.ssv).
MAX_SSD_BYTES = 16 << 20


def _inside(base: Path, relative: str, where: str, origin: str) -> Path:
    """``base / relative`` for a file the system names relative to its folder: refused if it is
    absolute or leads out of ``base`` (a system names its own files, nothing else)."""
    rel = PurePosixPath(relative.replace("\\", "/"))
    target = Path(os.path.realpath(base / rel))
    root = Path(os.path.realpath(base))
    if rel.is_absolute() or (target != root and root not in target.parents):
        raise BadSystemError(f"{origin}: {where}: {relative!r} is outside the system's folder {root} "
                             "(a parameter file must lie beside the system file or below it)")
    return target


#: Schemes of a source that names a file elsewhere (not fetched: refused with a clear message).
URL_SCHEMES = ("http://", "https://", "ftp://", "file:", "urn:")


def _attr(elem: ET.Element, name: str, where: str, origin: str) -> str:
    value = elem.get(name)
    if value is None:
        raise BadSystemError(f"{origin}: {where}: attribute {name!r} is missing")
    return value


def _float(text: str, where: str, origin: str) -> float:
    value: float = _parameter_value("Real", text, where, origin)
    return value


def _parameter_value(ptype: str, text: str, where: str, origin: str) -> Any:
    try:
        return parse(text, ptype, where)
    except BadValueError as exc:
        raise BadSystemError(f"{origin}: {exc}") from None


def _read_parameter_set(pset: ET.Element, where: str, origin: str) -> dict[str, Any]:
    values: dict[str, Any] = {}
    params = pset.find("ssv:Parameters", NS)
    for p in (params if params is not None else ()):
        name = _attr(p, "name", f"{where}: ssv:Parameter", origin)
        typed = [c for c in p if c.tag in {_q(f"ssv:{t}") for t in TYPES}]
        if len(typed) != 1:
            raise BadSystemError(f"{origin}: {where}: parameter {name!r} needs exactly one of "
                                 f"ssv:Real, ssv:Integer, ssv:Boolean, ssv:String")
        ptype = typed[0].tag.split("}")[1]
        values[name] = _parameter_value(ptype, _attr(typed[0], "value", f"{where}: parameter {name}", origin),
                                        f"{where}: parameter {name}", origin)
    return values


def read_system(path: StrPath) -> tuple[System, dict[str, dict[str, tuple[str, ...]]]]:
    """Read an SSP system: returns (System, connector declarations {component: {name: (kind, type[, unit])}})."""
    path = Path(path)
    origin = str(path)
    data, base, _ = _load_ssd_bytes(path)
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise BadSystemError(f"{origin}: malformed XML ({exc})") from None
    if root.tag != _q("ssd:SystemStructureDescription"):
        raise BadSystemError(f"{origin}: root element is {root.tag!r}, expected ssd:SystemStructureDescription")
    system = root.find("ssd:System", NS)
    if system is None:
        raise BadSystemError(f"{origin}: ssd:System is missing")
    sys_name = system.get("name") or root.get("name") or path.stem
    pending: list[tuple[str, str, str, float | None, dict[str, Any]]] = []
    connectors: dict[str, dict[str, tuple[str, ...]]] = {}
    elements = system.find("ssd:Elements", NS)
    if elements is None or not len(elements):
        raise BadSystemError(f"{origin}: ssd:System/ssd:Elements has no component")
    for elem in elements:
        if elem.tag != _q("ssd:Component"):
            raise BadSystemError(f"{origin}: element {elem.tag!r} is not supported (only ssd:Component)")
        name = _attr(elem, "name", "ssd:Component", origin)
        where = f"component {name}"
        if name in connectors:
            raise BadSystemError(f"{origin}: {where}: name used twice")
        source = _attr(elem, "source", where, origin)
        if source.lower().startswith(URL_SCHEMES):
            raise BadSystemError(f"{origin}: {where}: FMU source {source!r} is a URL; only files are supported "
                                 "(download the FMU and name its path)")
        decl: dict[str, tuple[str, ...]] = {}
        for conn in elem.findall("ssd:Connectors/ssd:Connector", NS):
            cname = _attr(conn, "name", f"{where}: ssd:Connector", origin)
            kind = _attr(conn, "kind", f"{where}: connector {cname}", origin)
            typed = [c.tag.split("}")[1] for c in conn if c.tag in {_q(f"ssc:{t}") for t in TYPES}]
            if len(typed) != 1:
                raise BadSystemError(f"{origin}: {where}: connector {cname!r} needs a type "
                                     "(ssc:Real, ssc:Integer, ssc:Boolean or ssc:String)")
            typed_element = conn.find(f"ssc:{typed[0]}", NS)
            unit = typed_element.get("unit") if typed_element is not None else None
            # (kind, type) or, when the connector names its unit, (kind, type, unit)
            decl[cname] = (kind, typed[0], unit) if unit else (kind, typed[0])
        params: dict[str, Any] = {}
        for binding in elem.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            pset: ET.Element | None
            ssv_source = binding.get("source")
            if ssv_source:
                ssv_path = _inside(base, ssv_source, f"{where}: parameter file", origin)
                data = read_bounded(ssv_path, MAX_SSD_BYTES, "parameter file")
                try:
                    pset = ET.fromstring(data)
                except ET.ParseError as exc:
                    raise BadSystemError(f"{origin}: {where}: parameter file {ssv_path}: {exc}") from None
            else:
                pset = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if pset is not None:
                params.update(_read_parameter_set(pset, where, origin))
        step: float | None = None
        for ann in elem.findall("ssd:Annotations/ssc:Annotation", NS):
            hint = ann.find("osp:StepSizeHint", NS) if ann.get("type") == OSP_ANNOTATION else None
            if hint is not None:
                step = _float(_attr(hint, "value", f"{where}: osp:StepSizeHint", origin),
                              f"{where}: osp:StepSizeHint", origin)
        src = PurePosixPath(source)
        resolved = source if src.is_absolute() else str(base / source)
        pending.append((name, resolved, src.stem, step, params))      # no step size hint: the base step
        connectors[name] = decl
    conns: list[Connection] = []
    for c in system.findall("ssd:Connections/ssd:Connection", NS):
        attrs = [_attr(c, a, "ssd:Connection", origin) for a in ("startElement", "startConnector",
                                                                  "endElement", "endConnector")]
        conns.append(Connection(*attrs))
    start: float = 0.0
    stop: float | None = None
    base_step: float | None = None
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        start = _float(exp.get("startTime", "0"), "ssd:DefaultExperiment startTime", origin)
        stop_text = exp.get("stopTime")
        if stop_text is not None:
            stop = _float(stop_text, "ssd:DefaultExperiment stopTime", origin)
        for ann in exp.findall("ssd:Annotations/ssc:Annotation", NS):
            algo = ann.find("osp:Algorithm/osp:FixedStepAlgorithm", NS) if ann.get("type") == OSP_ANNOTATION else None
            if algo is not None:
                base_step = _float(_attr(algo, "baseStepSize", "osp:FixedStepAlgorithm", origin),
                                   "osp:FixedStepAlgorithm baseStepSize", origin)
    if base_step is None:
        raise BadSystemError(f"{origin}: no base step (ssd:DefaultExperiment annotation "
                             "osp:Algorithm/osp:FixedStepAlgorithm baseStepSize)")
    if not base_step > 0:
        raise BadSystemError(f"{origin}: base step {base_step!r} s must be > 0")
    comps = [Component(name, source, kind, base_step if step is None else step, params)
             for name, source, kind, step, params in pending]
    result = System(sys_name, tuple(comps), tuple(conns), base_step, start, stop, origin, connectors)
    check_structure(result, connectors)
    return result, connectors


def declared_connectors(system: System) -> dict[str, dict[str, tuple[str, ...]]]:
    """The connectors to check against the FMUs: those the system file declares and, where it
    declares none, those of the system's connections."""
    return {name: {**connected, **system.connectors.get(name, {})}
            for name, connected in connected_connectors(system).items()}


def check_structure(system: System, connectors: dict[str, dict[str, tuple[str, ...]]]) -> None:
    """Problems the file shows on its own (all reported together): connectors, step sizes, double feeds."""
    problems: list[str] = []
    try:
        system.step_factors()
    except BadSystemError as exc:
        problems.append(str(exc).split(": ", 1)[1])
    fed: dict[tuple[str, str], Connection] = {}
    for conn in system.connections:
        ends = ((conn.start_component, conn.start_variable, "output"), (conn.end_component, conn.end_variable, "input"))
        types, units = [], []
        for comp, var, kind in ends:
            decl = connectors.get(comp)
            if decl is None:
                problems.append(f"connection {conn}: no component {comp!r}")
            elif var not in decl:
                problems.append(f"connection {conn}: component {comp} declares no connector {var!r}")
            else:
                if decl[var][0] not in (kind, "inout") and not (kind == "output" and decl[var][0] == "parameter"):
                    problems.append(f"connection {conn}: connector {comp}.{var} is {decl[var][0]}, expected {kind}")
                types.append(decl[var][1])
                units.append(decl[var][2] if len(decl[var]) > 2 else None)
        if len(types) == 2 and types[0] != types[1]:
            problems.append(f"connection {conn}: type mismatch ({types[0]} -> {types[1]})")
        elif len(units) == 2 and None not in units and units[0] != units[1]:
            problems.append(f"connection {conn}: unit mismatch ({units[0]} -> {units[1]})")
        key = (conn.end_component, conn.end_variable)
        if key in fed:
            problems.append(f"input {key[0]}.{key[1]} is fed twice: by {fed[key]} and by {conn}")
        fed[key] = conn
    if problems:
        raise BadSystemError(f"{system.origin}: " + "; ".join(problems))


# -- writing ---------------------------------------------------------------------

def _sub(parent: ET.Element, tag: str, **attrib: str | None) -> ET.Element:
    return ET.SubElement(parent, _q(tag), {k: v for k, v in attrib.items() if v is not None})


#: The SI base units of an ``ssc:BaseUnit``, as FMI 2.0's ``BaseUnit`` has them too.
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def parameter_set_xml(parameters: dict[str, Any], name: str = "parameters") -> ET.Element:
    """An ``ssv:ParameterSet`` of {parameter: value}, each typed by its Python value."""
    pset = ET.Element(_q("ssv:ParameterSet"), {"version": "1.0", "name": name})
    params = _sub(pset, "ssv:Parameters")
    for pname, value in parameters.items():
        _sub(_sub(params, "ssv:Parameter", name=pname), f"ssv:{type_of(value)}", value=to_text(value))
    return pset


def parameter_file(parameters: dict[str, Any], name: str = "parameters") -> bytes:
    """An ``.ssv`` file holding one parameter set."""
    root = parameter_set_xml(parameters, name)
    root.set("xmlns:ssc", NS["ssc"])
    ET.indent(root, space="  ")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n").encode()


def system_to_xml(system: System, connectors: Connectors,
                  sources: dict[str, str] | None = None, parameter_set_name: str = "parameters",
                  units: dict[str, dict[str, Any]] | None = None,
                  parameter_files: dict[str, str] | None = None) -> bytes:
    """SSD bytes for ``system``; ``connectors`` gives {component: {name: (kind, type[, unit])}} to
    declare; ``units`` {unit name: {base unit: exponent, "factor": f, "offset": o}} the units they
    use; ``parameter_files`` {component: .ssv path in the archive}: bind those instead of inline sets."""
    root = ET.Element(_q("ssd:SystemStructureDescription"), {"version": "1.0", "name": system.name})
    sysel = _sub(root, "ssd:System", name=system.name)
    elements = _sub(sysel, "ssd:Elements")
    for c in system.components:
        comp = _sub(elements, "ssd:Component", name=c.name, source=(sources or {}).get(c.name, c.source),
                    type="application/x-fmu-sharedlibrary")
        conns = _sub(comp, "ssd:Connectors")
        for cname, (kind, ctype, *rest) in connectors.get(c.name, {}).items():
            unit = rest[0] if rest and rest[0] and ctype == "Real" and rest[0] in (units or {}) else None
            _sub(_sub(conns, "ssd:Connector", name=cname, kind=kind), f"ssc:{ctype}", unit=unit)
        if c.parameters and parameter_files and c.name in parameter_files:
            _sub(_sub(comp, "ssd:ParameterBindings"), "ssd:ParameterBinding", source=parameter_files[c.name])
        elif c.parameters:
            values = _sub(_sub(_sub(comp, "ssd:ParameterBindings"), "ssd:ParameterBinding"), "ssd:ParameterValues")
            values.append(parameter_set_xml(c.parameters, parameter_set_name))
        if c.step_size != system.base_step:
            ann = _sub(_sub(comp, "ssd:Annotations"), "ssc:Annotation", type=OSP_ANNOTATION)
            _sub(ann, "osp:StepSizeHint", value=repr(c.step_size))
    links = _sub(sysel, "ssd:Connections")
    for conn in system.connections:
        _sub(links, "ssd:Connection", startElement=conn.start_component, startConnector=conn.start_variable,
             endElement=conn.end_component, endConnector=conn.end_variable)
    oms = _sub(_sub(_sub(_sub(sysel, "ssd:Annotations"), "ssc:Annotation", type=OMS_ANNOTATION), "oms:Annotations"),
               "oms:SimulationInformation")
    _sub(oms, "oms:FixedStepMaster", description=OMS_MASTER, stepSize=repr(system.base_step),
         relativeTolerance=OMS_TOLERANCE)
    if units:
        declared = _sub(root, "ssd:Units")
        for name, base in sorted(units.items()):
            attrs = {k: to_text(v) for k, v in base.items() if v not in (0, None) and (k in BASE_UNITS or
                     (k == "factor" and v != 1) or k == "offset")}
            _sub(_sub(declared, "ssc:Unit", name=name), "ssc:BaseUnit", **attrs)
    exp = _sub(root, "ssd:DefaultExperiment", startTime=repr(system.start_time),
               stopTime=None if system.stop_time is None else repr(system.stop_time))
    ann = _sub(_sub(exp, "ssd:Annotations"), "ssc:Annotation", type=OSP_ANNOTATION)
    _sub(_sub(ann, "osp:Algorithm"), "osp:FixedStepAlgorithm", baseStepSize=repr(system.base_step))
    ET.indent(root, space="  ")
    used = {el.tag[1:].split("}")[0] for el in root.iter()}
    for prefix, uri in NS.items():          # both engines expect all four prefixes on the root
        if uri not in used:
            root.set(f"xmlns:{prefix}", uri)
    text = ET.tostring(root, encoding="unicode")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + text + "\n").encode("utf-8")


def connected_connectors(system: System,
                         types: dict[tuple[str, str], str] | None = None) -> dict[str, dict[str, tuple[str, ...]]]:
    """Connector declarations for every connected variable: {component: {name: (kind, type)}}."""
    out: dict[str, dict[str, tuple[str, ...]]] = {c.name: {} for c in system.components}
    for conn in system.connections:
        t = (types or {}).get((conn.start_component, conn.start_variable), "Real")
        out[conn.start_component][conn.start_variable] = ("output", t)
        out[conn.end_component][conn.end_variable] = ("input", t)
    return out


def write_ssd(system: System, path: StrPath, connectors: Connectors | None = None,
              sources: dict[str, str] | None = None) -> Path:
    """Write ``system`` as a SystemStructure.ssd file."""
    path = Path(path)
    path.write_bytes(system_to_xml(system, connectors or connected_connectors(system), sources))
    return path


def write_ssp(system: System, path: StrPath, fmus: dict[str, StrPath],
              connectors: Connectors | None = None,
              units: dict[str, dict[str, Any]] | None = None, parameter_files: bool = False) -> Path:
    """Write a zipped .ssp with the SSD and the FMUs ({component: fmu path}) under resources/;
    ``parameter_files``: each component's parameters as ``resources/<component>.ssv``, not inline."""
    path = Path(path)
    sources = {name: f"resources/{Path(p).name}" for name, p in fmus.items()}
    files = {c.name: f"resources/{c.name}.ssv" for c in system.components if c.parameters} if parameter_files else {}
    xml = system_to_xml(system, connectors or connected_connectors(system), sources, units=units,
                        parameter_files=files)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(SSD_NAME, xml)
        for c in system.components:
            if c.name in files:
                zf.writestr(files[c.name], parameter_file(c.parameters))
        for p in sorted(set(map(str, fmus.values()))):
            zf.write(p, f"resources/{Path(p).name}")
    return path
