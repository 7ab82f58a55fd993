"""The slave interface: what the execution asks of one simulator (an FMU, or a model in process).

A slave moves values by position: :meth:`Slave.bind` chooses which inputs ``set_inputs``
writes and which outputs ``get_outputs`` returns, in that order. What a slave can do beyond
that it declares in :class:`Capabilities`; how its outputs depend on its inputs it declares in
``dependencies`` (the FMI ``ModelStructure``), from which the sampled coupling orders the slaves.

Calls into slaves run in a critical section (:data:`CRITICAL`): an application's signal handler
that finds :func:`in_critical_section` true records the signal instead of raising it there, and
the application raises it at its next checkpoint. An FMU that runs Python in this interpreter
would otherwise get the exception inside its own code, return fmi2Fatal, and allow no further
call, not even fmi2FreeInstance.
"""

import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class Capabilities:
    """What a slave declares beyond the required calls.

    ``step_invariant``: one ``do_step(t, k h)`` gives the same values as k steps of h with the
    inputs held (a fixed internal step, a loop over sample periods), so the execution may merge
    steps nobody observes. ``partial_inputs``: the slave has ``set_some_inputs(positions, values)``
    and keeps the inputs not set (FMI inputs do), so only the values that moved are sent.
    """

    step_invariant: bool = False
    partial_inputs: bool = False


class Slave(Protocol):
    """One simulator behind the execution (see the module docstring)."""

    name: str
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    capabilities: Capabilities
    #: {output: the inputs it depends on directly}; None for an output that may depend on every input.
    dependencies: Mapping[str, tuple[str, ...] | None]

    def bind(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """Choose the inputs ``set_inputs`` writes and the outputs ``get_outputs`` returns, in order."""

    def initialize(self, start_time: float) -> None:
        """Enter the run at ``start_time`` (inputs may be set before the first step)."""

    def set_inputs(self, values: Sequence[float]) -> None:
        """Set every bound input."""

    def get_outputs(self) -> list[float]:
        """The bound outputs at the slave's current time."""

    def do_step(self, t: float, h: float) -> None:
        """Advance from t to t + h with the inputs held."""

    def terminate(self) -> None:
        """End the run and release what the slave holds (called once, also after a failure)."""


def depends_on_inputs(slave: Slave, outputs: Sequence[str]) -> bool:
    """True if any of ``outputs`` may depend directly on an input of ``slave`` (direct feedthrough)."""
    for output in outputs:
        inputs = slave.dependencies.get(output)
        if inputs is None or len(inputs) > 0:        # None: it may depend on every input
            return True
    return False


_local = threading.local()


class _CriticalSection:
    """``with CRITICAL:`` marks code that a signal must not interrupt (re-entrant, per thread)."""

    __slots__ = ()

    def __enter__(self) -> "_CriticalSection":
        _local.depth = getattr(_local, "depth", 0) + 1
        return self

    def __exit__(self, *exc: object) -> None:
        _local.depth -= 1


#: The critical section around calls into slaves (see the module docstring).
CRITICAL = _CriticalSection()


def in_critical_section() -> bool:
    """True while this thread runs code inside :data:`CRITICAL` (a signal handler asks this)."""
    depth: int = getattr(_local, "depth", 0)
    return depth > 0
