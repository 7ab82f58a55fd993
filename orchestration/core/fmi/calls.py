"""The three calls of every step (fmi2SetReal, fmi2GetReal, fmi2DoStep) of one FMU instance.

fmpy's wrappers add a Python layer and a log check per call; these call the FMU's functions
through bare ctypes functions with preallocated arguments, about 30 000 times in a 45 s run.
A call that returns a status above fmi2Warning, or raises, is reported to
``fail(call, status or exception, messages seen before the call)``, which raises.
"""

import ctypes
import struct
from collections.abc import Callable, Sequence
from ctypes import c_double
from typing import Any, NoReturn, cast

from fmpy.fmi2 import fmi2True

_WARNING = 1                             # fmi2Warning: statuses above it are failures

#: fail(call, status or exception, messages seen before the call): raises
Fail = Callable[[str, Any, int], NoReturn]


def _step_functions(fmu: Any, keep_gil: bool) -> list[Any]:
    """fmi2SetReal, fmi2GetReal, fmi2DoStep of a loaded FMU as bare ctypes functions.

    Bare: without ``argtypes``, so the caller passes ctypes objects of the FMI types (checking and
    converting arguments would cost about as much as the call). ``keep_gil``: from a
    ``ctypes.PyDLL`` view of the same library, which keeps the GIL over the call instead of
    releasing it (for an FMU that runs Python in this interpreter and would take it back at once).
    """
    kind = ctypes.PyDLL if keep_gil else ctypes.CDLL
    lib = kind(fmu.dll._name, handle=fmu.dll._handle)
    out = []
    for name in ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep"):
        fn = getattr(lib, name)
        fn.restype = ctypes.c_int             # fmi2Status
        out.append(fn)
    return out


def _freed(*args: object) -> int:
    """Stands for an FMI function of a freed instance (its library may be unloaded)."""
    raise RuntimeError("called after the FMU instance was freed")


def _input_part(value_references: Sequence[int]) -> tuple[Any, ctypes.c_size_t, Any, Callable[..., None]]:
    """(value references, count, buffer, packer) of one fmi2SetReal over these inputs, preallocated."""
    n = len(value_references)
    return ((ctypes.c_uint * max(1, n))(*value_references), ctypes.c_size_t(n),
            (ctypes.c_double * max(1, n))(), struct.Struct(f"{n}d").pack_into)


class StepCalls:
    """The step calls of one bound instance (see the module docstring)."""

    def __init__(self, fmu: Any, keep_gil: bool, in_vrs: Sequence[int], out_vrs: Sequence[int],
                 messages: list[tuple[str, str]], fail: Fail):
        self._set, self._get, self._step = _step_functions(fmu, keep_gil)
        self._c = ctypes.c_void_p(fmu.component)
        self._in_vrs, self._messages, self._fail = list(in_vrs), messages, fail
        self._all = _input_part(self._in_vrs)
        self._some: dict[tuple[int, ...], tuple[Any, ctypes.c_size_t, Any, Callable[..., None]]] = {}
        n = len(out_vrs)
        self._out = ((ctypes.c_uint * max(1, n))(*out_vrs), ctypes.c_size_t(n), (ctypes.c_double * max(1, n))())
        self._out_view = memoryview(self._out[2]).cast("B").cast("d")[:n]
        self._step_args = (c_double(), c_double())    # reused: setting .value costs a quarter of a new c_double

    def _call(self, call: str, fn: Callable[..., int], a: Any, b: Any, c: Any) -> None:
        seen = len(self._messages)
        try:
            status = fn(self._c, a, b, c)
        except Exception as exc:            # noqa: BLE001 - a Python error the FMU left set (PyDLL)
            self._fail(call, exc, seen)
        if status > _WARNING:
            self._fail(call, status, seen)

    def set_inputs(self, values: Sequence[float]) -> None:
        vr, nc, buf, pack = self._all
        pack(buf, 0, *values)
        self._call("fmi2SetReal", self._set, vr, nc, buf)

    def set_some_inputs(self, positions: tuple[int, ...], values: Sequence[float]) -> None:
        part = self._some.get(positions)
        if part is None:
            part = self._some[positions] = _input_part([self._in_vrs[j] for j in positions])
        vr, nc, buf, pack = part
        pack(buf, 0, *values)
        self._call("fmi2SetReal", self._set, vr, nc, buf)

    def get_outputs(self) -> list[float]:
        self._call("fmi2GetReal", self._get, *self._out)
        return cast(list[float], self._out_view.tolist())

    def do_step(self, t: float, h: float) -> None:
        ct, ch = self._step_args
        ct.value, ch.value = t, h
        self._call("fmi2DoStep", self._step, ct, ch, fmi2True)

    def release(self) -> None:
        """The instance is about to be freed: a call after this raises instead of reaching it."""
        self._set = self._get = self._step = _freed
