"""The three calls of every step (fmi2SetReal, fmi2GetReal, fmi2DoStep) of one FMU instance.

fmpy's wrappers add a Python layer and a log check per call; these call the FMU's functions
directly, about 30 000 times in a 45 s run. Two ways, chosen once per instance:

- :class:`NativeCalls`: through the small C extension ``_fmi2call`` (compiled at install where
  a C compiler and Python's headers exist), which raises ``StatusError`` for a status above
  fmi2Warning;
- :class:`CtypesCalls`: through ctypes, the fallback (or with :data:`CTYPES_VARIABLE` set).

Both report a failed call to ``fail(call, status or exception, messages seen before the call)``,
which raises; each method is one Python frame on the way to the FMU.
"""

import ctypes
import os
import struct
from ctypes import c_double

from fmpy.fmi2 import fmi2True

try:                                     # the per-step calls without ctypes (optional C extension)
    from . import _fmi2call
except ImportError:                      # not compiled: ctypes does them
    _fmi2call = None

#: Set to 1 to make the execution call FMUs through ctypes even where _fmi2call is built.
CTYPES_VARIABLE = "TRIWHEEL_FMI_CTYPES"
_WARNING = 1                             # fmi2Warning: statuses above it are failures

#: FMUs made by these tools run Python in the importer's interpreter (pythonfmu embeds or joins
#: it): their functions are called without releasing the GIL, which they would take back at once.
PYTHON_HOSTED_TOOLS = ("PythonFMU",)


def python_hosted(md) -> bool:
    return (md.generationTool or "").startswith(PYTHON_HOSTED_TOOLS)


def native_available() -> bool:
    return _fmi2call is not None and os.environ.get(CTYPES_VARIABLE, "") in ("", "0")


def _step_functions(fmu, md):
    """fmi2SetReal, fmi2GetReal, fmi2DoStep of a loaded FMU as bare ctypes functions.

    Bare: without ``argtypes``, so the caller passes ctypes objects of the FMI types (checking and
    converting arguments would cost about as much as the call). For a Python-hosted FMU they come
    from a ``ctypes.PyDLL`` view of the same library: ctypes then keeps the GIL over the call
    instead of releasing it for the FMU's ``PyGILState_Ensure`` to take back at once.
    """
    kind = ctypes.PyDLL if python_hosted(md) else ctypes.CDLL
    lib = kind(fmu.dll._name, handle=fmu.dll._handle)
    out = []
    for name in ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep"):
        fn = getattr(lib, name)
        fn.restype = ctypes.c_int             # fmi2Status
        out.append(fn)
    return out


def _freed(*args):
    """Stands for an FMI function of a freed instance (its library may be unloaded)."""
    raise RuntimeError("called after the FMU instance was freed")


def _input_part(value_references) -> tuple:
    """(value references, count, buffer, packer) of one fmi2SetReal over these inputs, preallocated."""
    n = len(value_references)
    return ((ctypes.c_uint * max(1, n))(*value_references), ctypes.c_size_t(n),
            (ctypes.c_double * max(1, n))(), struct.Struct(f"{n}d").pack_into)


class CtypesCalls:
    """The step calls through ctypes."""

    def __init__(self, fmu, md, in_vrs, out_vrs, messages, fail):
        self._set, self._get, self._step = _step_functions(fmu, md)
        self._c = ctypes.c_void_p(fmu.component)
        self._in_vrs, self._messages, self._fail = list(in_vrs), messages, fail
        self._all = _input_part(self._in_vrs)
        self._some = {}
        n = len(out_vrs)
        self._out = ((ctypes.c_uint * max(1, n))(*out_vrs), ctypes.c_size_t(n), (ctypes.c_double * max(1, n))())
        self._out_view = memoryview(self._out[2]).cast("B").cast("d")[:n]
        self._step_args = (c_double(), c_double())    # reused: setting .value costs a quarter of a new c_double

    def _call(self, call, fn, a, b, c):
        seen = len(self._messages)
        try:
            status = fn(self._c, a, b, c)
        except Exception as exc:            # noqa: BLE001 - a Python error the FMU left set (PyDLL)
            self._fail(call, exc, seen)
        if status > _WARNING:
            self._fail(call, status, seen)

    def set_inputs(self, values) -> None:
        vr, nc, buf, pack = self._all
        pack(buf, 0, *values)
        self._call("fmi2SetReal", self._set, vr, nc, buf)

    def set_some_inputs(self, positions, values) -> None:
        part = self._some.get(positions)
        if part is None:
            part = self._some[positions] = _input_part([self._in_vrs[j] for j in positions])
        vr, nc, buf, pack = part
        pack(buf, 0, *values)
        self._call("fmi2SetReal", self._set, vr, nc, buf)

    def get_outputs(self) -> list:
        self._call("fmi2GetReal", self._get, *self._out)
        return self._out_view.tolist()

    def do_step(self, t: float, h: float) -> None:
        ct, ch = self._step_args
        ct.value, ch.value = t, h
        self._call("fmi2DoStep", self._step, ct, ch, fmi2True)

    def release(self) -> None:
        """The instance is about to be freed: a call after this raises instead of reaching it."""
        self._set = self._get = self._step = _freed


class NativeCalls:
    """The step calls through the C extension ``_fmi2call``."""

    def __init__(self, fmu, md, in_vrs, out_vrs, messages, fail):
        address = lambda fn: ctypes.cast(fn, ctypes.c_void_p).value     # noqa: E731
        set_, get_, step = _step_functions(fmu, md)
        self._calls = _fmi2call.Calls(address(set_), address(get_), address(step), fmu.component,
                                      python_hosted(md))
        self._in_vrs, self._messages, self._fail = list(in_vrs), messages, fail
        self._all = self._calls.refs(self._in_vrs)
        self._out = self._calls.refs(list(out_vrs))
        self._some = {}
        self._set, self._get, self._step = self._calls.set_real, self._calls.get_real, self._calls.do_step

    def _failed(self, call, exc, seen):
        self._fail(call, exc.args[0] if isinstance(exc, _fmi2call.StatusError) else exc, seen)

    def set_inputs(self, values) -> None:
        seen = len(self._messages)
        try:
            self._set(self._all, values)
        except Exception as exc:            # noqa: BLE001 - StatusError or the FMU's Python error
            self._failed("fmi2SetReal", exc, seen)

    def set_some_inputs(self, positions, values) -> None:
        part = self._some.get(positions)
        if part is None:
            part = self._some[positions] = self._calls.refs([self._in_vrs[j] for j in positions])
        seen = len(self._messages)
        try:
            self._set(part, values)
        except Exception as exc:            # noqa: BLE001 - see set_inputs
            self._failed("fmi2SetReal", exc, seen)

    def get_outputs(self) -> list:
        seen = len(self._messages)
        try:
            return self._get(self._out, None)
        except Exception as exc:            # noqa: BLE001 - see set_inputs
            self._failed("fmi2GetReal", exc, seen)

    def do_step(self, t: float, h: float) -> None:
        seen = len(self._messages)
        try:
            self._step(t, h)
        except Exception as exc:            # noqa: BLE001 - see set_inputs
            self._failed("fmi2DoStep", exc, seen)

    def release(self) -> None:
        """The instance is about to be freed: the extension drops its function pointers, and a
        call after this raises instead of reaching them."""
        self._calls.close()


def step_calls(fmu, md, in_vrs, out_vrs, messages, fail):
    """The step calls of one bound instance: native where available, else ctypes."""
    kind = NativeCalls if native_available() else CtypesCalls
    return kind(fmu, md, in_vrs, out_vrs, messages, fail)
