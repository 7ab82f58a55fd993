"""The system in libcosim's own format, ``OspSystemStructure.xml`` (step sizes, initial values, connections)."""

from typing import Any
from xml.etree import ElementTree as ET

from .system import System
from .values import to_text, type_of

OSP_NAME = "OspSystemStructure.xml"
OSP_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"


def osp_system_structure(system: System, sources: dict[str, str],
                         variables: dict[str, dict[str, Any]] | None = None) -> bytes:
    """``OspSystemStructure.xml`` bytes (libcosim's format) for ``system``; ``sources``: {component: path}."""
    ET.register_namespace("", OSP_NS)

    def sub(parent: ET.Element, tag: str, text: str | None = None, **attrib: str) -> ET.Element:
        el = ET.SubElement(parent, f"{{{OSP_NS}}}{tag}", attrib)
        if text is not None:
            el.text = text
        return el
    root = ET.Element(f"{{{OSP_NS}}}OspSystemStructure", {"version": "0.1"})
    sub(root, "StartTime", repr(system.start_time))
    if system.stop_time is not None:
        sub(root, "EndTime", repr(system.stop_time))
    sub(root, "BaseStepSize", repr(system.base_step))
    sub(root, "Algorithm", "fixedStep")
    sims = sub(root, "Simulators")
    for c in system.components:
        sim = sub(sims, "Simulator", name=c.name, source=sources[c.name], stepSize=repr(c.step_size))
        if c.parameters:
            values = sub(sim, "InitialValues")
            for name, value in c.parameters.items():
                vtype = (variables or {}).get(c.name, {}).get(name, (None, None))[1] or type_of(value)
                sub(sub(values, "InitialValue", variable=name), vtype, value=to_text(value))
    conns = sub(root, "Connections")
    for conn in system.connections:
        vc = sub(conns, "VariableConnection")
        sub(vc, "Variable", simulator=conn.start_component, name=conn.start_variable, causality="output")
        sub(vc, "Variable", simulator=conn.end_component, name=conn.end_variable, causality="input")
    ET.indent(root, space="  ")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n").encode()
