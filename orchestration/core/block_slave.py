"""A model in process behind the slave interface: the oracle that FMU runs are checked against.

The model is a *block*: an object whose inputs and outputs are plain float attributes, with

- ``inputs``, ``outputs``: their names; ``dependencies``: {output: inputs it depends on directly};
- ``evaluate()``: compute the outputs from the inputs and the state (no state change);
- ``do_step(t, h)``: advance the state from t to t + h with the inputs held;
- ``start(t0)``: set the block's start time.

Outputs are evaluated lazily, when read, exactly as an FMU wrapper around the same block does.
"""

from collections.abc import Callable, Sequence
from operator import attrgetter
from typing import Any

from .errors import BadSystemError
from .slave import Capabilities

#: Reads some float attributes of a block, in order.
Reader = Callable[[Any], list[float]]


def attribute_reader(names: Sequence[str]) -> Reader:
    """A function returning ``[getattr(block, n) for n in names]``, the loop done in C (``attrgetter``)."""
    if not names:
        return lambda block: []
    if len(names) == 1:
        one = attrgetter(names[0])
        return lambda block: [one(block)]
    many = attrgetter(*names)
    return lambda block: list(many(block))


class BlockSlave:
    """One block (see the module docstring) as a slave; ``step_invariant`` as the block declares."""

    def __init__(self, name: str, block: Any, step_invariant: bool = True):
        self.name, self.block = name, block
        self.input_names = tuple(block.inputs)
        self.output_names = tuple(block.outputs)
        self.dependencies = {o: tuple(block.dependencies[o]) for o in self.output_names}
        self.capabilities = Capabilities(step_invariant=step_invariant, partial_inputs=True)
        self._in: tuple[str, ...] = ()
        self._read = attribute_reader(self.output_names)
        self._some: dict[tuple[int, ...], tuple[str, ...]] = {}
        self._vars = vars(block)               # inputs are plain attributes: set them in one dict update

    def bind(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        for names, known, what in ((inputs, self.input_names, "input"), (outputs, self.output_names, "output")):
            for n in names:
                if n not in known:
                    raise BadSystemError(f"component {self.name}: {type(self.block).__name__} has no {what} {n!r}")
        self._in, self._read = tuple(inputs), attribute_reader(tuple(outputs))
        self._some = {}

    def initialize(self, start_time: float) -> None:
        self.block.start(start_time)

    def set_inputs(self, values: Sequence[float]) -> None:
        self._vars.update(zip(self._in, values, strict=True))

    def set_some_inputs(self, positions: tuple[int, ...], values: Sequence[float]) -> None:
        """Set the bound inputs at ``positions`` (indices into the ``bind`` order) only."""
        names = self._some.get(positions)
        if names is None:
            names = self._some[positions] = tuple(self._in[j] for j in positions)
        self._vars.update(zip(names, values, strict=True))

    def get_outputs(self) -> list[float]:
        block = self.block
        block.evaluate()
        return self._read(block)

    def do_step(self, t: float, h: float) -> None:
        self.block.do_step(t, h)

    def terminate(self) -> None:
        """Nothing to release."""
