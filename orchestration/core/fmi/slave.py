"""An FMU instance behind the slave interface, on fmpy.

fmpy does the FMI binding (``FMU2Slave``); this module adds what an execution needs around it:
parameter start values by type, the FMU's declared dependencies and capabilities, the FMU's log
messages attached to every error, and the one place where an FMI status above fmi2Warning becomes
an error (:meth:`FmuSlave._fail`). The per-step calls are in ``calls``; every other call runs in
the critical section of ``core.slave``.
"""

import ctypes
import itertools
from collections.abc import Callable, Sequence
from typing import Any, NoReturn, TypeVar

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy

from ..errors import BadSystemError, SimulationError
from ..scratch import remove_folder
from ..slave import CRITICAL, Capabilities
from .calls import StepCalls
from .file import FmuFile

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
_FATAL = 4
_T = TypeVar("_T")


def _route_message(env: int | None, instance: bytes, status: int, category: bytes, message: bytes) -> None:
    """The one FMI logger: fmpy's formatting proxy keeps a single (static) Python logger for
    every FMU, so messages are routed to their slave by the component environment."""
    messages = _ROUTES.get(env or 0)
    if messages is not None:
        text = message.decode("utf-8", "replace") if message else ""
        messages.append((_STATUS[status] if 0 <= status < len(_STATUS) else str(status), text))


#: Route id -> the message list of a live slave. A registry because fmpy's logger proxy is one C
#: callback for the whole process; the component environment of each instance is its route id.
_ROUTES: dict[int, list[tuple[str, str]]] = {}
_ROUTE_IDS = itertools.count(1)
_ROUTING_LOGGER = fmi2CallbackLoggerTYPE(_route_message)


def _nothing(values: Sequence[float]) -> None:
    """set_inputs of a slave with no bound input."""


def _no_outputs() -> list[float]:
    """get_outputs of a slave with no bound output."""
    return []


class Declared:
    """What an FMU declares of itself, behind the part of the slave interface that wiring and
    couplings read (names, dependencies, capabilities): a system is checked without instantiating."""

    def __init__(self, name: str, fmu: FmuFile):
        self.name = name
        self.input_names, self.output_names, self.dependencies = fmu.input_names, fmu.output_names, fmu.dependencies
        self.capabilities = Capabilities(step_invariant=fmu.step_invariant, partial_inputs=True)

    def bind(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """Nothing to bind: no instance."""


class FmuSlave(Declared):
    """One instance of an :class:`~.file.FmuFile` behind the slave interface (``core.slave``)."""

    def __init__(self, name: str, fmu: FmuFile, parameters: dict[str, Any]):
        super().__init__(name, fmu)
        self.file = fmu
        self.path, self.md, self.variables = fmu.path, fmu.md, fmu.variables
        self.parameters = dict(parameters)
        self.messages: list[tuple[str, str]] = []
        self._calls: StepCalls | None = None
        self._fatal = False
        self._alive = False
        self._in_init = False
        self._t = 0.0
        # the hot calls: bound by bind() straight to the step calls (one Python frame each)
        self.set_inputs: Callable[[Sequence[float]], None] = self._unbound
        self.set_some_inputs: Callable[[tuple[int, ...], Sequence[float]], None] = self._unbound
        self.get_outputs: Callable[[], list[float]] = self._unbound
        self._step: Callable[[float, float], None] = self._unbound
        for pname in self.parameters:
            var = self.variables.get(pname)
            if var is None or var.causality != "parameter":
                raise BadSystemError(f"component {name}: {self.path.name} has no parameter {pname!r}")
        self._unzipdir = fmu.instance_folder(name)
        self._route = next(_ROUTE_IDS)
        _ROUTES[self._route] = self.messages
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _ROUTING_LOGGER
        self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self._callbacks.freeMemory = defaultCallbacks.freeMemory
        self._callbacks.componentEnvironment = ctypes.c_void_p(self._route)
        addLoggerProxy(ctypes.byref(self._callbacks))
        try:
            with CRITICAL:
                self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self._unzipdir,
                                     modelIdentifier=fmu.model_identifier, instanceName=name)
                self._guard("fmi2Instantiate",
                            lambda: self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True))
        except SimulationError:
            self._discard()
            raise
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain Exception (no binary, failed instantiate)
            self._discard()
            raise BadSystemError(f"component {name}: {self.path.name} cannot be loaded: {exc}") from None
        self._alive = True
        self._guard("set parameters", self._apply_parameters)

    def _guard(self, call: str, fn: Callable[[], _T]) -> _T:
        """Run an fmpy call in the critical section; a status above warning becomes the error."""
        seen = len(self.messages)
        try:
            with CRITICAL:
                return fn()
        except FMICallException as exc:
            self._fail(call, exc.status, seen)

    def _fail(self, call: str, why: Any, seen: int) -> NoReturn:
        """Raise the SimulationError of ``call``: ``why`` is the status it returned (an int) or the
        exception it raised (the FMU's state is then unknown: treated as fatal); the FMU's messages
        logged from ``seen`` on give the reason."""
        if not isinstance(why, int):
            self._fatal = True
            raise SimulationError(self.name, call, self._t, f"{type(why).__name__}: {why}") from None
        if why >= _FATAL:
            self._fatal = True              # FMI 2.0: no call after fmi2Fatal, not even fmi2FreeInstance
        logged = [m for s, m in self.messages[seen:] if s in ("error", "fatal")] or \
                 [m for _, m in self.messages[seen:]]
        # the FMU's own message comes first; its tool may append a generic one
        detail = self.file.hooks.message(logged[0]) if logged else \
            f"{call} returned {_STATUS[why] if 0 <= why < len(_STATUS) else why}"
        raise SimulationError(self.name, call, self._t, detail) from None

    def _apply_parameters(self) -> None:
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

    def parameter_values(self) -> dict[str, Any]:
        """Every parameter's current value, read back from the FMU."""
        def read() -> dict[str, Any]:
            out = {}
            for v in self.md.modelVariables:
                if v.causality != "parameter":
                    continue
                getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                          "Enumeration": self.fmu.getInteger, "Boolean": self.fmu.getBoolean,
                          "String": self.fmu.getString}[v.type]
                value = getter([v.valueReference])[0]
                out[v.name] = value.decode() if isinstance(value, bytes) else value
            return out
        return self._guard("read parameters", read)

    # -- the slave interface -----------------------------------------------------
    def bind(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """Bind the inputs and outputs by name and prepare the step calls."""
        for names, what in ((inputs, "input"), (outputs, "output")):
            for n in names:
                v = self.variables.get(n)
                if v is None or v.causality != what:
                    raise BadSystemError(f"component {self.name}: {self.path.name} has no {what} {n!r}")
                if v.type != "Real":
                    raise BadSystemError(f"component {self.name}: {what} {n!r} is {v.type}; only Real connects")
        if self._calls is not None:
            self._calls.release()
        calls = self._calls = StepCalls(self.fmu, self.file.hooks.keep_gil,
                                        [self.variables[n].valueReference for n in inputs],
                                        [self.variables[n].valueReference for n in outputs], self.messages,
                                        self._fail)
        self.set_inputs = calls.set_inputs if inputs else _nothing
        self.set_some_inputs = calls.set_some_inputs
        self.get_outputs = calls.get_outputs if outputs else _no_outputs
        self._step = calls.do_step

    def initialize(self, start_time: float) -> None:
        self._t = start_time
        self._guard("fmi2SetupExperiment", lambda: self.fmu.setupExperiment(startTime=start_time))
        self._guard("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)
        self._in_init = True

    def _leave_init(self) -> None:
        if self._in_init:
            self._in_init = False
            self._guard("fmi2ExitInitializationMode", self.fmu.exitInitializationMode)

    def _unbound(self, *args: object) -> NoReturn:
        """Stands for the step calls until bind() (set_some_inputs sets the bound inputs at
        ``positions``, indices into the ``bind`` order, only)."""
        raise BadSystemError(f"component {self.name}: a step call before bind")

    def do_step(self, t: float, h: float) -> None:
        if self._in_init:
            self._leave_init()
        self._t = t
        self._step(t, h)
        self._t = t + h

    def terminate(self) -> None:
        if not self._alive:
            return
        self._alive = False
        if self._calls is not None:
            self._calls.release()          # the step calls must not reach a freed instance
        try:
            with CRITICAL:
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

    def _discard(self) -> None:
        """Forget an instance that never came to life: its log route and extracted folder."""
        _ROUTES.pop(self._route, None)
        remove_folder(self._unzipdir)

    def _free(self) -> None:
        """Free the instance, let the FMU's tool clean up after it (hooks), unload its library."""
        self.fmu.fmi2FreeInstance(self.fmu.component)
        self.file.hooks.freed(self.fmu.dll, self._unzipdir)
        self.fmu.freeLibrary()
