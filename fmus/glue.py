"""Glue shared by the triwheel FMUs: variables, lazy evaluation, FMU state, errors.

Each FMU script (``triwheel_plant.py`` ...) defines one :class:`ComponentSlave`
subclass naming its component kind. Everything here is bookkeeping: read the
inputs, call the component, write the outputs. The math is in ``components``.

Inside a built FMU this module and the components travel in ``resources/`` as a
package whose name is unique to the FMU, so several triwheel FMUs load in one
process without sharing modules.
"""

import hashlib
import sys
import types
import uuid
import weakref
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, tostring

from pythonfmu import DefaultExperiment, Fmi2Slave
from pythonfmu.enums import Fmi2Status

from ..components.block import SampledBlock, attribute_reader, write_attributes
from ..components.configure import BUILDERS, KINDS, PARAMETERS
from ..components.errors import TriwheelError
from . import front_contract
from .variables import add_units, input_variable, output_variable, parameter_variable, resolve_rule_file

COMPONENT_CLASSES = {kind: cls for kind, (cls, _, _) in KINDS.items()}
#: What a refused get returns to pythonfmu for each type (the front answers fmi2Error).
_ZERO = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}
HANDOVER_MODULE = front_contract.HANDOVER_MODULE
#: The default experiment's stop time [s]: the length of the paper's Section V run (a tool that
#: simulates an FMU with its defaults runs that long, not FMPy's 1 s).
DEFAULT_STOP_TIME = 45.0


def _hand_over(slave) -> None:
    """Leave ``slave`` (weakly) for the C front, which takes it once pythonfmu's fmi2Instantiate returns."""
    module = sys.modules.get(HANDOVER_MODULE)
    if module is None:
        module = sys.modules.setdefault(HANDOVER_MODULE, types.ModuleType(HANDOVER_MODULE))
    module.last = weakref.ref(slave)              # type: ignore[attr-defined]  # a module made for it

class ComponentSlave(Fmi2Slave):
    """An FMI 2.0 co-simulation slave around one triwheel component."""

    kind: str = ""            # key into components.configure.BUILDERS
    default_step: float = 0.0
    _start_time = 0.0         # set by setup_experiment
    fmi_front_protocol = front_contract.PROTOCOL    # the C front's contract (fmus/front_contract.py)
    author = "triwheel"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cls = COMPONENT_CLASSES[self.kind]
        self._cls = cls
        self._params = {s.name: s.default for s in PARAMETERS[self.kind]}
        self._tunable = {s.name: s.tunable for s in PARAMETERS[self.kind]}
        self._inputs = {name: 0.0 for name in cls.inputs}
        self._component = None
        self._fresh = False
        self._initialized = False
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=DEFAULT_STOP_TIME,
                                                    step_size=self.default_step)
        for spec in PARAMETERS[self.kind]:
            self.register_variable(parameter_variable(
                spec, getter=lambda n=spec.name: self._params[n],
                setter=lambda v, n=spec.name: self._set_parameter(n, v)))
        for name in cls.inputs:
            self.register_variable(input_variable(name, cls.signals[name],
                                                  getter=lambda n=name: self._input_values()[n],
                                                  setter=lambda v, n=name: self._set_input(n, v)))
        held = issubclass(cls, SampledBlock)         # outputs change only at sample instants
        for name in cls.outputs:
            self.register_variable(output_variable(name, cls.signals[name], getter=lambda n=name: self._output(n),
                                                   held=held))
        by_name = {v.name: vr for vr, v in self.vars.items()}
        self._output_vr = {by_name[n]: n for n in cls.outputs}
        self._input_vr = {by_name[n]: n for n in cls.inputs}
        self._readers, self._writers = {}, {}       # value-reference lists seen -> attribute names
        # the C front's refusal list goes here (front_contract); set now, so that the front's
        # setattr adds no key and the instance keeps the fast attribute layout of the others
        setattr(self, front_contract.REFUSALS_ATTRIBUTE, None)
        _hand_over(self)

    def _refuse(self, reason, result=None):
        """Refuse the current FMI call: with the C front fmi2Error with ``reason`` logged (and
        ``result`` returned to pythonfmu); pythonfmu alone has no fmi2Error: a raise, fmi2Fatal."""
        if front_contract.refuse(self, reason):
            return result
        raise TriwheelError(reason)

    # -- values ----------------------------------------------------------------
    def _set_parameter(self, name, value):
        if self._initialized and not self._tunable[name]:
            # FMI 2.0: a fixed parameter is set before fmi2ExitInitializationMode only
            return self._refuse(f"{self.kind}: parameter {name} is fixed: it can only be set before "
                                f"initialization ends (got {value!r} during the run)")
        self._params[name] = value
        if self._initialized:                  # a tunable parameter changed during the run
            self._retune()
        else:
            self._drop_component()             # rebuilt from the new values when next needed

    def _retune(self):
        state = self._ensure_component().get_state()
        self._drop_component()
        self._ensure_component().set_state(state)

    def _drop_component(self):
        """Forget the component (rebuilt from the parameters when next needed); its inputs stay here."""
        if self._component is not None:
            self._inputs = self._input_values()
            self._component = None
        self._fresh = False

    def _build_values(self):
        """The parameters as the component is built from them: the rule file found in the resources."""
        values = dict(self._params)
        if "rule_file" in values:
            values["rule_file"] = resolve_rule_file(str(values["rule_file"]), self.resources,
                                                    __package__.rsplit(".", 1)[0])
        if values.get("omega_rule_file"):           # empty: the rule file's own Delta omega
            values["omega_rule_file"] = resolve_rule_file(str(values["omega_rule_file"]), self.resources,
                                                          __package__.rsplit(".", 1)[0])
        return values

    def _input_values(self) -> dict:
        """The inputs: held here until the component exists, then by the component alone."""
        comp = self._component
        return dict(self._inputs) if comp is None else {n: getattr(comp, n) for n in self._inputs}

    def _set_input(self, name, value):
        self._set_inputs((name,), (value,))

    def _set_inputs(self, names, values):
        comp = self._component
        if comp is None:
            self._inputs.update(zip(names, values, strict=True))
        else:
            write_attributes(comp, names, values)
        self._fresh = False

    def _ensure_component(self):
        if self._component is None:
            comp = self._component = BUILDERS[self.kind](self._build_values())
            self._component_vars = vars(comp)          # inputs are plain attributes (components.block)
            comp.clock.t0 = self._start_time
            write_attributes(comp, tuple(self._inputs), tuple(self._inputs.values()))
            self._fresh = False
        return self._component

    def _output(self, name):
        comp = self._ensure_component()
        if not self._fresh:
            comp.evaluate()
            self._fresh = True
        return getattr(comp, name)

    # -- fast paths for the calls a master makes at every step (same results as the generic ones):
    # pythonfmu calls these from C for every fmi2GetReal / fmi2SetReal, so each line counts
    def get_real(self, vrs):
        read = self._readers.get(tuple(vrs))
        comp = self._component
        if read is None or comp is None:
            return self._get_real_first(vrs)
        if not self._fresh:
            comp.evaluate()
            self._fresh = True
        return read(comp)

    def _not_of(self, kind, call, vrs, settable):
        """Why ``call`` cannot serve these value references ('' if it can), the variable named: each
        must be a ``kind`` variable of this FMU, and an input or a parameter to be set."""
        for vr in vrs:
            var = self.vars.get(vr)
            if var is None or type(var).__name__ != kind:
                what = "no variable" if var is None else f"{var.name}, a {type(var).__name__}"
                article = "an" if kind == "Integer" else "a"
                return (f"{self.kind}: {call}: value reference {vr} is {what}, not {article} {kind} variable "
                        "of this FMU")
            if settable and var.setter is None:
                return (f"{self.kind}: {call}: {var.name} is an {var.causality.name}: only inputs and "
                        "parameters can be set")
        return ""

    def _checked(self, kind, call, vrs, values=None):
        """pythonfmu's own get (``values`` None) or set of ``kind`` values, after the check."""
        why = self._not_of(kind, call, vrs, settable=values is not None)
        if why:
            return self._refuse(why, None if values is not None else [_ZERO[kind]] * len(vrs))
        method = getattr(super(), f"{'set' if values is not None else 'get'}_{kind.lower()}")
        return method(vrs) if values is None else method(vrs, values)

    def get_integer(self, vrs):
        return self._checked("Integer", "fmi2GetInteger", vrs)

    def get_boolean(self, vrs):
        return self._checked("Boolean", "fmi2GetBoolean", vrs)

    def get_string(self, vrs):
        return self._checked("String", "fmi2GetString", vrs)

    def set_integer(self, vrs, values):
        return self._checked("Integer", "fmi2SetInteger", vrs, values)

    def set_boolean(self, vrs, values):
        return self._checked("Boolean", "fmi2SetBoolean", vrs, values)

    def set_string(self, vrs, values):
        return self._checked("String", "fmi2SetString", vrs, values)

    def _get_real_first(self, vrs):
        key = tuple(vrs)
        if not all(vr in self._output_vr for vr in key):
            return self._checked("Real", "fmi2GetReal", key)
        self._readers[key] = attribute_reader(tuple(self._output_vr[vr] for vr in key))
        self._ensure_component()
        return self.get_real(vrs)

    def set_real(self, vrs, values):
        names = self._writers.get(tuple(vrs))
        if names is None or self._component is None:
            return self._set_real_first(vrs, values)
        self._component_vars.update(zip(names, values, strict=True))
        self._fresh = False

    def _set_real_first(self, vrs, values):
        key = tuple(vrs)
        if not all(vr in self._input_vr for vr in key):
            return self._checked("Real", "fmi2SetReal", key, values)
        names = self._writers[key] = tuple(self._input_vr[vr] for vr in key)
        self._set_inputs(names, values)

    # -- FMI calls ---------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._start_time = float(start_time or 0.0)

    def exit_initialization_mode(self):
        try:
            self._ensure_component()
        except TriwheelError as exc:           # an invalid parameter: refused, with the reason
            return self._refuse(str(exc))
        self._initialized = True

    def do_step(self, current_time, step_size):
        comp = self._component
        if comp is None:
            comp = self._ensure_component()
        try:
            comp.do_step(current_time, step_size)
        except TriwheelError as exc:
            # with the C front: fmi2Error with the reason logged. pythonfmu alone: fmi2Discard with the
            # reason in the log (a raise would be fmi2Fatal, after which its instance must not be freed)
            if not front_contract.refuse(self, str(exc)):  # the message names the component
                self.log(str(exc), Fmi2Status.error)
            return False
        self._fresh = False
        return True

    # -- FMU state: registered variables plus the component's own state -----------
    def _get_fmu_state(self):
        state = {"parameters": dict(self._params), "inputs": self._input_values(),
                 "initialized": self._initialized, "start_time": self._start_time,
                 "component": list(self._ensure_component().get_state())}
        return state

    def _set_fmu_state(self, state):
        self._params = dict(state["parameters"])
        self._inputs = dict(state["inputs"])
        self._start_time = state["start_time"]
        self._component = None
        self._ensure_component().set_state(tuple(state["component"]))
        self._initialized = state["initialized"]
        self._fresh = False

    # -- model description: the truth about outputs and their dependencies ---------
    def to_xml(self, model_options=None):
        self.guid = "00000000-0000-0000-0000-000000000000"    # replaced by a content hash below
        root = super().to_xml(model_options or {})
        root.attrib.pop("generationDateAndTime", None)          # optional; would differ between rebuilds
        root.set("version", triwheel_version())
        root.set("generationTool", f"triwheel {triwheel_version()} with {root.get('generationTool')}")
        index = {v.name: i + 1 for i, v in enumerate(self.vars.values())}
        for node, var in zip(root.find("ModelVariables"), self.vars.values(), strict=True):
            real = node.find("Real")
            if real is not None and real.get("start") is not None:
                real.set("start", repr(float(var.getter())))   # round-trip exact, not 16 digits
        add_units(root, {**{s.name: s.unit for s in PARAMETERS[self.kind]}, **{n: u for n, (u, _) in
                                                                                self._cls.signals.items()}})
        # doStep(t, k h) equals k steps of h with the inputs held, for h a whole number of internal
        # steps (plant) or any h (sampled blocks): a master may merge steps nobody observes
        vendor = Element("VendorAnnotations")
        SubElement(SubElement(vendor, "Tool", name="triwheel"), "StepInvariant")
        root.insert(list(root).index(root.find("ModelVariables")), vendor)
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        for name in self._cls.outputs:
            deps = self._cls.dependencies[name]
            SubElement(outputs, "Unknown", index=str(index[name]),
                       dependencies=" ".join(str(index[d]) for d in deps),
                       dependenciesKind=" ".join("dependent" for _ in deps))
            SubElement(initial, "Unknown", index=str(index[name]))
        root.set("guid", "{%s}" % content_guid(self.resources, tostring(root)))
        return root


def triwheel_version() -> str:
    """The version of the installed triwheel (its package metadata, the one version source)."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("triwheel")
    except PackageNotFoundError:          # a source tree that was never installed
        return "0+unknown"


def content_guid(resources, xml: bytes) -> str:
    """A GUID from the FMU's files and model description: same sources, same GUID."""
    h = hashlib.sha256(xml)
    for path in sorted(Path(resources).rglob("*")) if resources else ():
        if path.is_file() and "__pycache__" not in path.parts:
            h.update(path.relative_to(resources).as_posix().encode())
            h.update(path.read_bytes())
    return str(uuid.uuid5(uuid.NAMESPACE_URL, h.hexdigest()))
