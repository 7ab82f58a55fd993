"""FMU-backed slaves on fmpy: the same interface as the in-process slaves.

fmpy does the FMI binding (``read_model_description``, ``extract``,
``FMU2Slave``); this module adds what a master needs around it: checked
extraction, parameter start values by type, preallocated value buffers, the
FMU's log messages attached to every error.
"""

import atexit
import ctypes
import hashlib
import itertools
import os
import re
import shutil
import struct
import sys
import tempfile
import zipfile
from ctypes import c_double
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from xml.etree import ElementTree as ET

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2True,
                       fmi2Warning)
from fmpy.logging import addLoggerProxy

from .errors import BadSystemError, SimulationError
from .scratch import scratch_dir

try:                                     # the per-step calls without ctypes (optional C extension)
    from . import _fmi2call
except ImportError:                      # not compiled: ctypes does them
    _fmi2call = None

#: Set to 1 to make the master call FMUs through ctypes even where _fmi2call is built.
CTYPES_VARIABLE = "TRIWHEEL_FMI_CTYPES"

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


_PY_EXCEPTION = re.compile(r"Fatal py exception encountered: \[\w+\] \w+\s+(\w+)\((['\"])(.*)\2\)\s*$", re.S)


def _clean(message: str) -> str:
    """pythonfmu's "Fatal py exception encountered: [call] ...\nError('text')" as just the text."""
    m = _PY_EXCEPTION.search(message)
    return m.group(3) if m else message.strip()


def check_archive(path: Path) -> None:
    """Refuse a file that is not a zip, or whose entries escape the extraction folder."""
    if not path.is_file():
        raise BadSystemError(f"{path}: FMU file not found")
    if not zipfile.is_zipfile(path):
        raise BadSystemError(f"{path}: not an FMU (not a zip archive)")
    with zipfile.ZipFile(path) as zf:
        for name in zf.namelist():
            p = PurePosixPath(name.replace("\\", "/"))
            if p.is_absolute() or ".." in p.parts or (p.parts and ":" in p.parts[0]):
                raise BadSystemError(f"{path}: entry {name!r} escapes the FMU folder; refusing to extract")


def describe(path: Path):
    """The model description of an FMU 2.0 co-simulation file, checked."""
    path = Path(path)
    check_archive(path)
    try:
        with zipfile.ZipFile(path) as zf:
            version = ET.fromstring(zf.read("modelDescription.xml")).get("fmiVersion")
    except (KeyError, ET.ParseError) as exc:
        raise BadSystemError(f"{path}: cannot read modelDescription.xml ({exc})") from None
    if version != "2.0":
        raise BadSystemError(f"{path}: FMI version {version} is not supported (expected 2.0)")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds for a broken modelDescription.xml
        raise BadSystemError(f"{path}: cannot read modelDescription.xml ({exc})") from None
    if md.fmiVersion != "2.0":
        raise BadSystemError(f"{path}: FMI version {md.fmiVersion} is not supported (expected 2.0)")
    if md.coSimulation is None:
        raise BadSystemError(f"{path}: not a co-simulation FMU (model exchange only)")
    return md


def _declares_step_invariance(path: Path) -> bool:
    """True if the FMU states (triwheel vendor annotation) that a long step equals many short ones."""
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    return root.find("VendorAnnotations/Tool[@name='triwheel']/StepInvariant") is not None


@dataclass(frozen=True)
class _Unpacked:
    """An FMU file read and extracted once per process (keyed by its content)."""

    md: object                 # fmpy ModelDescription, checked by describe()
    step_invariant: bool
    folder: str                # the extraction, removed at exit


_UNPACKED = {}


def _unpack(path: Path) -> _Unpacked:
    """The FMU at ``path``, described, checked and extracted, from this process's cache if its
    content was seen before (a sweep instantiates the same three FMUs for every run)."""
    digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None
    cached = _UNPACKED.get(digest)
    if cached is not None and os.path.isdir(cached.folder):
        return cached
    md = describe(path)
    folder = tempfile.mkdtemp(prefix="triwheel_fmu_", dir=scratch_dir())
    atexit.register(shutil.rmtree, folder, True)
    from fmpy import extract
    extract(str(path), folder)
    cached = _UNPACKED[digest] = _Unpacked(md, _declares_step_invariance(path), folder)
    return cached


def _instance_folder(unpacked: _Unpacked, name: str) -> str:
    """A folder of the FMU for one instance: its own copy of ``binaries`` (pythonfmu keeps static
    state per loaded library, so each instance loads its own file) and links to the rest of the
    shared extraction; a full copy where links cannot be made."""
    folder = tempfile.mkdtemp(prefix=f"triwheel_{name}_", dir=scratch_dir())
    try:
        for entry in os.listdir(unpacked.folder):
            src, dst = os.path.join(unpacked.folder, entry), os.path.join(folder, entry)
            if entry == "binaries":
                shutil.copytree(src, dst)
            else:
                os.symlink(src, dst, target_is_directory=os.path.isdir(src))
    except OSError:                     # e.g. Windows without the symlink privilege
        shutil.rmtree(folder, ignore_errors=True)
        folder = tempfile.mkdtemp(prefix=f"triwheel_{name}_", dir=scratch_dir())
        shutil.copytree(unpacked.folder, folder, dirs_exist_ok=True)
    return folder


def resolve_fmu(component, system, fmu_dir=None) -> Path:
    """The FMU file of a component: its source as the system file gives it, else by name in ``fmu_dir``."""
    src = Path(component.source)
    candidates = [src] + ([Path(fmu_dir) / src.name] if fmu_dir is not None else [])
    for c in candidates:
        if c.is_file():
            return c
    raise BadSystemError(f"{system.origin}: component {component.name}: FMU {component.source!r} not found "
                         f"(looked in {', '.join(str(c.parent) for c in candidates)})")


def parameter_types(system, fmu_dir=None) -> dict:
    """{component: {parameter: FMI type}} read from each component's FMU."""
    out = {}
    for c in system.components:
        md = describe(resolve_fmu(c, system, fmu_dir))
        out[c.name] = {v.name: v.type for v in md.modelVariables if v.causality == "parameter"}
    return out


def _route_message(env, instance, status, category, message):
    """The one FMI logger: fmpy's formatting proxy keeps a single (static) Python logger for
    every FMU, so messages are routed to their slave by the component environment."""
    messages = _ROUTES.get(env or 0)
    if messages is not None:
        text = message.decode("utf-8", "replace") if message else ""
        messages.append((_STATUS[status] if 0 <= status < len(_STATUS) else str(status), text))


#: FMUs made by these tools run Python in the importer's interpreter (pythonfmu embeds or joins
#: it): their functions are called without releasing the GIL, which they would take back at once.
PYTHON_HOSTED_TOOLS = ("PythonFMU",)


def _python_hosted(md) -> bool:
    return (md.generationTool or "").startswith(PYTHON_HOSTED_TOOLS)


def _step_functions(fmu, md):
    """fmi2SetReal, fmi2GetReal, fmi2DoStep of a loaded FMU as bare ctypes functions.

    Bare: without ``argtypes``, so the caller passes ctypes objects of the FMI types (checking and
    converting arguments would cost about as much as the call). For a Python-hosted FMU
    (:data:`PYTHON_HOSTED_TOOLS`) they come from a ``ctypes.PyDLL`` view of the same library:
    ctypes then keeps the GIL over the call instead of releasing it for the FMU's
    ``PyGILState_Ensure`` to take back at once.
    """
    if _python_hosted(md):
        lib = ctypes.PyDLL(fmu.dll._name, handle=fmu.dll._handle)
    else:
        lib = ctypes.CDLL(fmu.dll._name, handle=fmu.dll._handle)
    out = []
    for name in ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep"):
        fn = getattr(lib, name)
        fn.restype = ctypes.c_int             # fmi2Status
        out.append(fn)
    return out


def _input_part(value_references) -> tuple:
    """(value references, count, buffer, packer) of one fmi2SetReal over these inputs, preallocated."""
    n = len(value_references)
    return ((ctypes.c_uint * max(1, n))(*value_references), ctypes.c_size_t(n),
            (ctypes.c_double * max(1, n))(), struct.Struct(f"{n}d").pack_into)


def _freed(*args):
    """Stands for an FMI function of a freed instance (its library may be unloaded)."""
    raise RuntimeError("called after the FMU instance was freed")


_ROUTES = {}
_ROUTE_IDS = itertools.count(1)
_ROUTING_LOGGER = fmi2CallbackLoggerTYPE(_route_message)


class FmuSlave:
    """One FMU instance behind the master's slave interface."""

    def __init__(self, name: str, path: Path, parameters: dict):
        self.name, self.path = name, Path(path)
        unpacked = _unpack(self.path)
        self.md = unpacked.md
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.step_invariant = unpacked.step_invariant
        self.input_names = tuple(v.name for v in self.md.modelVariables if v.causality == "input")
        self.output_names = tuple(v.name for v in self.md.modelVariables if v.causality == "output")
        self.parameters = dict(parameters)
        self.messages = []
        self._fatal = False
        self._alive = False
        self._in_init = False
        for pname, value in self.parameters.items():
            var = self.variables.get(pname)
            if var is None or var.causality != "parameter":
                raise BadSystemError(f"component {name}: {self.path.name} has no parameter {pname!r}")
        self._unzipdir = _instance_folder(unpacked, name)
        self._route = next(_ROUTE_IDS)
        _ROUTES[self._route] = self.messages
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _ROUTING_LOGGER
        self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self._callbacks.freeMemory = defaultCallbacks.freeMemory
        self._callbacks.componentEnvironment = ctypes.c_void_p(self._route)
        addLoggerProxy(ctypes.byref(self._callbacks))
        try:
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self._unzipdir,
                                 modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
            self._guard("fmi2Instantiate",
                        lambda: self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True), 0.0)
        except SimulationError:
            self._discard()
            raise
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exception (no binary, failed instantiate)
            self._discard()
            raise BadSystemError(f"component {name}: {self.path.name} cannot be loaded: {exc}") from None
        self._alive = True
        self._guard("set parameters", self._apply_parameters, 0.0)
        self._in_vr = self._out_vr = None

    @classmethod
    def from_component(cls, component, system, fmu_dir=None) -> "FmuSlave":
        return cls(component.name, resolve_fmu(component, system, fmu_dir), component.parameters)

    def _guard(self, call, fn, t):
        """Run an FMI call; an error becomes a SimulationError carrying the FMU's last error message."""
        seen = len(self.messages)
        try:
            return fn()
        except FMICallException as exc:
            self._fail(call, exc.function, exc.status, t, seen)

    def _fail(self, call, function, status, t, seen):
        """Raise the SimulationError of a call that returned ``status`` (logged messages from ``seen`` on)."""
        if status >= 4:
            self._fatal = True              # pythonfmu: such an instance must not be freed (double free)
        logged = [m for s, m in self.messages[seen:] if s in ("error", "fatal")] or \
                 [m for _, m in self.messages[seen:]]
        # the FMU's own message comes first; pythonfmu appends a generic one
        detail = _clean(logged[0]) if logged else f"{function} returned {_STATUS[status]}"
        raise SimulationError(self.name, call, t, detail) from None

    def _raised(self, call, exc):
        """A call through ``ctypes.PyDLL`` raised the Python error the FMU left set: the FMU's state
        is unknown, so it is treated as fatal (never freed, as for fmi2Fatal)."""
        self._fatal = True
        raise SimulationError(self.name, call, self._t, f"{type(exc).__name__}: {exc}") from None

    def _apply_parameters(self):
        for pname, value in self.parameters.items():
            var = self.variables[pname]
            vr = [var.valueReference]
            if var.type == "Real":
                self.fmu.setReal(vr, [float(value)])
            elif var.type in ("Integer", "Enumeration"):
                self.fmu.setInteger(vr, [int(value)])
            elif var.type == "Boolean":
                self.fmu.setBoolean(vr, [bool(value)])
            else:
                self.fmu.setString(vr, [str(value)])

    def parameter_values(self) -> dict:
        """Every parameter's current value, read back from the FMU."""
        out = {}
        for v in self.md.modelVariables:
            if v.causality != "parameter":
                continue
            getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Enumeration": self.fmu.getInteger,
                      "Boolean": self.fmu.getBoolean, "String": self.fmu.getString}[v.type]
            value = getter([v.valueReference])[0]
            out[v.name] = value.decode() if isinstance(value, bytes) else value
        return out

    # -- the slave interface -----------------------------------------------------
    def bind(self, inputs, outputs) -> None:
        for names, what in ((inputs, "input"), (outputs, "output")):
            for n in names:
                v = self.variables.get(n)
                if v is None or v.causality != what:
                    raise BadSystemError(f"component {self.name}: {self.path.name} has no {what} {n!r}")
                if v.type != "Real":
                    raise BadSystemError(f"component {self.name}: {what} {n!r} is {v.type}; only Real connects")
        deps = {u.variable.name: u.dependencies for u in self.md.outputs}
        # no dependencies attribute means "may depend on every input"
        self.feedthrough = any(deps.get(o) is None or len(deps[o]) > 0 for o in outputs)
        self._in_vr = [self.variables[n].valueReference for n in inputs]
        self._in_n = len(inputs)
        self._all_inputs = _input_part(self._in_vr)
        self._some = {}                      # input positions -> their _input_part
        self._out_vr = (ctypes.c_uint * max(1, len(outputs)))(*[self.variables[n].valueReference for n in outputs])
        self._out_n = len(outputs)
        self._out_buf = (ctypes.c_double * max(1, len(outputs)))()
        self._out_view = memoryview(self._out_buf).cast("B").cast("d")[:len(outputs)]
        self._set_real, self._get_real, self._do_step = _step_functions(self.fmu, self.md)
        self._c = ctypes.c_void_p(self.fmu.component)
        self._step_args = (c_double(), c_double())    # currentCommunicationPoint, communicationStepSize
        self._out_nc = ctypes.c_size_t(self._out_n)
        self._native = None
        if _fmi2call is not None and os.environ.get(CTYPES_VARIABLE, "") in ("", "0"):
            address = lambda fn: ctypes.cast(fn, ctypes.c_void_p).value     # noqa: E731
            self._native = _fmi2call.Calls(address(self._set_real), address(self._get_real),
                                           address(self._do_step), self.fmu.component, _python_hosted(self.md))
            self._all_inputs = self._native.refs(self._in_vr)
            self._out_refs = self._native.refs([self.variables[n].valueReference for n in outputs])
            self._native_set, self._native_get = self._native.set_real, self._native.get_real
            self._native_step = self._native.do_step

    def initialize(self, start_time: float) -> None:
        self._t = start_time
        self._guard("fmi2SetupExperiment", lambda: self.fmu.setupExperiment(startTime=start_time), start_time)
        self._guard("fmi2EnterInitializationMode", self.fmu.enterInitializationMode, start_time)
        self._in_init = True

    def _leave_init(self):
        if self._in_init:
            self._in_init = False
            self._guard("fmi2ExitInitializationMode", self.fmu.exitInitializationMode, self._t)

    # The three calls of every step go straight to the FMU's functions (fmpy's wrappers add a
    # Python layer and a log check per call); a status above warning raises as in _guard. They
    # run ~30 000 times in a 45 s run: one helper of fixed arity per way of calling (no *args
    # tuple per call). The native way (_fmi2call, a C extension) raises StatusError for a status
    # above warning; the ctypes way returns the status.
    def _fmi(self, call, fn, a, b, c) -> None:
        seen = len(self.messages)
        try:
            status = fn(self._c, a, b, c)
        except Exception as exc:            # noqa: BLE001 - see _raised
            self._raised(call, exc)
        if status > fmi2Warning:
            self._fail(call, call, status, self._t, seen)

    def _native_failed(self, call, exc, seen):
        """Raise the SimulationError of a native call that raised ``exc`` (logged messages from ``seen`` on)."""
        if isinstance(exc, _fmi2call.StatusError):
            self._fail(call, call, exc.args[0], self._t, seen)
        self._raised(call, exc)

    def _send(self, part, values) -> None:
        """fmi2SetReal through ctypes (the fallback)."""
        vr, nc, buf, pack = part
        pack(buf, 0, *values)
        self._fmi("fmi2SetReal", self._set_real, vr, nc, buf)

    # The native way has one Python frame per call (the hot path: ~27 000 calls a run); the
    # error handling is called only when a call failed.
    def set_inputs(self, values) -> None:
        if not self._in_n:
            return
        if self._native is None:
            self._send(self._all_inputs, values)
            return
        seen = len(self.messages)
        try:
            self._native_set(self._all_inputs, values)
        except Exception as exc:            # noqa: BLE001 - see _native_failed
            self._native_failed("fmi2SetReal", exc, seen)

    def set_some_inputs(self, positions, values) -> None:
        """Set the bound inputs at ``positions`` (indices into the ``bind`` order) only."""
        part = self._some.get(positions)
        if part is None:
            vrs = [self._in_vr[j] for j in positions]
            part = self._some[positions] = self._native.refs(vrs) if self._native is not None else _input_part(vrs)
        if self._native is None:
            self._send(part, values)
            return
        seen = len(self.messages)
        try:
            self._native_set(part, values)
        except Exception as exc:            # noqa: BLE001 - see _native_failed
            self._native_failed("fmi2SetReal", exc, seen)

    def get_outputs(self) -> list:
        if not self._out_n:
            return []
        if self._native is None:
            self._fmi("fmi2GetReal", self._get_real, self._out_vr, self._out_nc, self._out_buf)
            return self._out_view.tolist()
        seen = len(self.messages)
        try:
            return self._native_get(self._out_refs, None)
        except Exception as exc:            # noqa: BLE001 - see _native_failed
            self._native_failed("fmi2GetReal", exc, seen)

    def do_step(self, t: float, h: float) -> None:
        if self._in_init:
            self._leave_init()
        self._t = t
        if self._native is None:
            ct, ch = self._step_args              # reused: setting .value costs a quarter of a new c_double
            ct.value, ch.value = t, h
            self._fmi("fmi2DoStep", self._do_step, ct, ch, fmi2True)
        else:
            seen = len(self.messages)
            try:
                self._native_step(t, h)
            except Exception as exc:        # noqa: BLE001 - see _native_failed
                self._native_failed("fmi2DoStep", exc, seen)
        self._t = t + h

    def terminate(self) -> None:
        if not getattr(self, "_alive", False):
            return
        self._alive = False
        if getattr(self, "_native", None) is not None:
            self._native.close()                 # its function pointers die with the instance
        self._set_real = self._get_real = self._do_step = _freed   # the ctypes ones too
        try:
            if not self._fatal:
                try:
                    self._leave_init()
                    self.fmu.terminate()
                except (FMICallException, SimulationError):
                    pass
                self._free()
        finally:
            _ROUTES.pop(self._route, None)
            shutil.rmtree(self._unzipdir, ignore_errors=True)

    def _discard(self):
        """Forget an instance that never came to life: its log route and extracted folder."""
        _ROUTES.pop(self._route, None)
        shutil.rmtree(self._unzipdir, ignore_errors=True)

    def _free(self):
        """Free the instance, then release pythonfmu's interpreter handle while it is still valid.

        pythonfmu 0.7.0 keeps a static shared_ptr and a library destructor that resets it; dlclose
        never unloads its .so, so at process exit the destructor wrote to freed memory (the
        "corrupted double-linked list" abort). finalizePythonInterpreter resets it in time; each
        instance has its own extracted copy of the library, so this is its last instance.
        """
        self.fmu.fmi2FreeInstance(self.fmu.component)
        finalize = getattr(self.fmu.dll, "finalizePythonInterpreter", None)
        if finalize is not None:
            finalize()
        self.fmu.freeLibrary()
        # pythonfmu appends each instance's resources folder to sys.path and never removes it
        resources = str(Path(self._unzipdir, "resources"))
        sys.path[:] = [p for p in sys.path if p != resources]
