"""FMU-backed slaves on fmpy: one FMI 2.0 co-simulation instance behind the slave interface.

fmpy does the FMI binding (``read_model_description``, ``extract``, ``FMU2Slave``); this
module adds what an execution needs around it: checked extraction, parameter start values by
type, the FMU's declared dependencies and capabilities, the FMU's log messages attached to
every error. The per-step calls are in ``fmu_calls``.
"""

import ctypes
import hashlib
import itertools
import os
import re
import shutil
import sys
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

from .archives import check_entries
from .errors import BadSystemError, ScratchSpaceError, SimulationError
from .fmu_calls import step_calls
from .scratch import OWNER_FILE, fill, make_folder, remove_folder
from .slave import Capabilities
from .sources import stands_for_built

#: The vendor annotation by which an FMU declares that one long step equals many short ones:
#: ``<VendorAnnotations><Tool name="triwheel"><StepInvariant/></Tool></VendorAnnotations>``.
STEP_INVARIANT_ANNOTATION = "VendorAnnotations/Tool[@name='triwheel']/StepInvariant"

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


_PY_EXCEPTION = re.compile(r"Fatal py exception encountered: \[\w+\] \w+\s+(\w+)\((['\"])(.*)\2\)\s*$", re.S)


def _clean(message: str) -> str:
    """pythonfmu's "Fatal py exception encountered: [call] ...\nError('text')" as just the text."""
    m = _PY_EXCEPTION.search(message)
    return m.group(3) if m else message.strip()


#: At most this many bytes (uncompressed, all entries together) are extracted from one FMU.
MAX_FMU_BYTES = 1 << 30
#: URL schemes of a component's source that name a remote FMU (not fetched: refused).
URL_SCHEMES = ("http:", "https:", "ftp:", "file:")
_GUID = re.compile(rb"\{?[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}\}?")
_CHECKED = {}                   # (path, inode, size, mtime) of archives that passed check_archive


def check_archive(path: Path, label=None) -> None:
    """Refuse a file that is not a zip, whose entries escape the extraction folder, are too large
    together (:data:`MAX_FMU_BYTES`) or fail their CRC check (damaged data). ``label``: the name
    used in messages (default ``path``)."""
    label = path if label is None else label
    if not path.is_file():
        raise BadSystemError(f"{label}: FMU file not found")
    st = path.stat()
    key = (str(path), st.st_ino, st.st_size, st.st_mtime_ns)
    if key in _CHECKED:
        return
    if not zipfile.is_zipfile(path):
        raise BadSystemError(f"{label}: not an FMU (not a zip archive)")
    try:
        with zipfile.ZipFile(path) as zf:
            check_entries(label, zf.infolist(), MAX_FMU_BYTES, "FMU folder")
            bad = zf.testzip()              # reads every entry: CRC and deflate data
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, ValueError) as exc:
        raise BadSystemError(f"{label}: damaged FMU archive ({type(exc).__name__}: {exc})") from None
    if bad is not None:
        raise BadSystemError(f"{label}: damaged FMU archive: entry {bad!r} fails its CRC check")
    _CHECKED[key] = True


def check_guid(path: Path, md, label=None) -> str:
    """'' if the binary for this platform states the model description's GUID; else why the GUID
    could not be checked. Raises if the binary states GUIDs and none is the model description's.

    Cheap: the binary is searched for GUID-shaped strings (a C FMU compiles its GUID in; a
    pythonfmu FMU's binary is generic and states none).
    """
    label = path if label is None else label
    from fmpy import platform, sharedLibraryExtension
    name = f"binaries/{platform}/{md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
    with zipfile.ZipFile(path) as zf:
        try:
            binary = zf.read(name)
        except KeyError:
            return f"no binary {name} to check the GUID against"
    stated = {m.strip(b"{}").lower() for m in _GUID.findall(binary)}
    if not stated:
        return f"the GUID is not checked: {name} states none (its GUID is in modelDescription.xml only)"
    if md.guid.strip("{}").lower().encode() not in stated:
        raise BadSystemError(f"{label}: modelDescription.xml has GUID {md.guid}, but {name} expects "
                             f"{', '.join(sorted(g.decode() for g in stated))}: the binary is of another build")
    return ""


def describe(path: Path, label=None):
    """The model description of an FMU 2.0 co-simulation file, checked."""
    path = Path(path)
    label = path if label is None else label
    check_archive(path, label)
    try:
        with zipfile.ZipFile(path) as zf:
            version = ET.fromstring(zf.read("modelDescription.xml")).get("fmiVersion")
    except (KeyError, ET.ParseError) as exc:
        raise BadSystemError(f"{label}: cannot read modelDescription.xml ({exc})") from None
    if version != "2.0":
        raise BadSystemError(f"{label}: FMI version {version} is not supported (expected 2.0)")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds for a broken modelDescription.xml
        raise BadSystemError(f"{label}: cannot read modelDescription.xml ({exc})") from None
    if md.fmiVersion != "2.0":
        raise BadSystemError(f"{label}: FMI version {md.fmiVersion} is not supported (expected 2.0)")
    if md.coSimulation is None:
        raise BadSystemError(f"{label}: not a co-simulation FMU (model exchange only)")
    check_guid(path, md, label)
    return md


def _declares_step_invariance(path: Path) -> bool:
    """True if the FMU states (triwheel vendor annotation) that a long step equals many short ones."""
    with zipfile.ZipFile(path) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    return root.find(STEP_INVARIANT_ANNOTATION) is not None


@dataclass(frozen=True)
class _Unpacked:
    """An FMU file read and extracted once per process (keyed by its content)."""

    md: object                 # fmpy ModelDescription, checked by describe()
    step_invariant: bool
    folder: str                # the extraction, removed at exit


_UNPACKED = {}


def _unpack(path: Path) -> _Unpacked:
    """The FMU at ``path``, described, checked and extracted, from this process's cache if its
    content was seen before (a sweep instantiates the same three FMUs for every run).

    The file is read once; the checks and the extraction work on a private copy of those
    bytes, so a file replaced meanwhile (a rebuild) cannot mix two versions.
    """
    if not path.is_file():
        raise BadSystemError(f"{path}: FMU file not found")
    data = path.read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    cached = _UNPACKED.get(digest)
    if cached is not None and os.path.isdir(cached.folder):
        return cached
    folder = make_folder("triwheel_fmu_")
    copy = os.path.join(folder, "archive.fmu")
    fill(folder, lambda: Path(copy).write_bytes(data), f"a copy of {path.name}")
    try:
        md = describe(Path(copy), label=path)
        invariant = _declares_step_invariance(Path(copy))
    except BaseException:
        remove_folder(folder)
        raise
    from fmpy import extract
    fill(folder, lambda: extract(copy, folder), f"the contents of {path.name}")
    os.unlink(copy)
    cached = _UNPACKED[digest] = _Unpacked(md, invariant, folder)
    return cached


def _instance_folder(unpacked: _Unpacked, name: str) -> str:
    """A folder of the FMU for one instance: its own copy of ``binaries`` (pythonfmu keeps static
    state per loaded library, so each instance loads its own file) and links to the rest of the
    shared extraction; a full copy where links cannot be made."""
    prefix = f"triwheel_{_safe(name)}_"
    folder = make_folder(prefix)

    def link_or_copy():
        for entry in os.listdir(unpacked.folder):
            if entry == OWNER_FILE:                 # the shared folder's own, not the FMU's
                continue
            src, dst = os.path.join(unpacked.folder, entry), os.path.join(folder, entry)
            if entry == "binaries":
                shutil.copytree(src, dst)
            else:
                os.symlink(src, dst, target_is_directory=os.path.isdir(src))
    try:
        fill(folder, link_or_copy, f"an instance of {name}")
    except ScratchSpaceError:
        if os.name != "nt":
            raise
        folder = make_folder(prefix)            # e.g. Windows without the symlink privilege: a full copy
        fill(folder, lambda: shutil.copytree(unpacked.folder, folder, dirs_exist_ok=True), f"an instance of {name}")
    return folder


def _safe(name: str) -> str:
    """A component name as a portable file name part (letters, digits, _ and -)."""
    return re.sub(r"[^A-Za-z0-9_-]", "_", name)[:40]


def resolve_fmu(component, system, fmu_dir=None) -> Path:
    """The FMU file of a component: its source as the system file gives it; for a source that
    stands for a built FMU (:func:`built_elsewhere`), the file of that name in ``fmu_dir``."""
    src = Path(component.source)
    if src.is_file():
        return src
    if stands_for_built(src):
        if fmu_dir is not None and (Path(fmu_dir) / src.name).is_file():
            return Path(fmu_dir) / src.name
        raise BadSystemError(f"{system.origin}: component {component.name}: FMU {src.name} not found in the "
                             f"FMU folder {fmu_dir} (build it with `triwheel build`)")
    raise BadSystemError(f"{system.origin}: component {component.name}: FMU source {component.source!r} "
                         "not found")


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


_ROUTES = {}
_ROUTE_IDS = itertools.count(1)
_ROUTING_LOGGER = fmi2CallbackLoggerTYPE(_route_message)


def _nothing(values) -> None:
    """set_inputs of a slave with no bound input."""


class FmuSlave:
    """One FMU instance behind the slave interface (``core.slave``)."""

    def __init__(self, name: str, path: Path, parameters: dict):
        self.name, self.path = name, Path(path)
        unpacked = _unpack(self.path)
        self.md = unpacked.md
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.capabilities = Capabilities(step_invariant=unpacked.step_invariant, partial_inputs=True)
        # no dependencies attribute: the output may depend on every input (FMI 2.0)
        self.dependencies = {u.variable.name: (None if u.dependencies is None
                                               else tuple(d.name for d in u.dependencies))
                             for u in self.md.outputs}
        self.input_names = tuple(v.name for v in self.md.modelVariables if v.causality == "input")
        self.output_names = tuple(v.name for v in self.md.modelVariables if v.causality == "output")
        self.parameters = dict(parameters)
        self.messages = []
        self._calls = None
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
        """Bind the inputs and outputs by name and choose the step calls (native or ctypes) once."""
        for names, what in ((inputs, "input"), (outputs, "output")):
            for n in names:
                v = self.variables.get(n)
                if v is None or v.causality != what:
                    raise BadSystemError(f"component {self.name}: {self.path.name} has no {what} {n!r}")
                if v.type != "Real":
                    raise BadSystemError(f"component {self.name}: {what} {n!r} is {v.type}; only Real connects")
        if self._calls is not None:
            self._calls.release()
        self._calls = step_calls(self.fmu, self.md, [self.variables[n].valueReference for n in inputs],
                                 [self.variables[n].valueReference for n in outputs], self.messages, self._failed)
        # the hot calls go straight to the chosen way (one Python frame each)
        self.set_inputs = self._calls.set_inputs if inputs else _nothing
        self.set_some_inputs = self._calls.set_some_inputs
        self.get_outputs = self._calls.get_outputs if outputs else list
        self._step = self._calls.do_step

    def initialize(self, start_time: float) -> None:
        self._t = start_time
        self._guard("fmi2SetupExperiment", lambda: self.fmu.setupExperiment(startTime=start_time), start_time)
        self._guard("fmi2EnterInitializationMode", self.fmu.enterInitializationMode, start_time)
        self._in_init = True

    def _leave_init(self):
        if self._in_init:
            self._in_init = False
            self._guard("fmi2ExitInitializationMode", self.fmu.exitInitializationMode, self._t)

    def _failed(self, call, why, seen):
        """Raise the SimulationError of a step call that returned a status above warning (``why``
        an int) or raised (``why`` the exception: the FMU's state is unknown, treated as fatal)."""
        if isinstance(why, int):
            self._fail(call, call, why, self._t, seen)
        self._fatal = True
        raise SimulationError(self.name, call, self._t, f"{type(why).__name__}: {why}") from None

    def set_inputs(self, values) -> None:
        raise BadSystemError(f"component {self.name}: set_inputs before bind")

    def set_some_inputs(self, positions, values) -> None:
        """Set the bound inputs at ``positions`` (indices into the ``bind`` order) only."""
        raise BadSystemError(f"component {self.name}: set_some_inputs before bind")

    def get_outputs(self) -> list:
        raise BadSystemError(f"component {self.name}: get_outputs before bind")

    def do_step(self, t: float, h: float) -> None:
        if self._in_init:
            self._leave_init()
        self._t = t
        self._step(t, h)
        self._t = t + h

    def terminate(self) -> None:
        if not getattr(self, "_alive", False):
            return
        self._alive = False
        if self._calls is not None:
            self._calls.release()          # the step calls must not reach a freed instance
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
            remove_folder(self._unzipdir)

    def _discard(self):
        """Forget an instance that never came to life: its log route and extracted folder."""
        _ROUTES.pop(self._route, None)
        remove_folder(self._unzipdir)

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
