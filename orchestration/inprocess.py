"""In-process slaves: the components driven directly, without FMI (the oracle of the FMU runs)."""

from ..components.block import attribute_reader, write_attributes
from ..components.configure import BUILDERS
from .errors import BadSystemError


class InProcessSlave:
    """A component behind the slave interface the master uses (same calls as an FMU slave).

    ``set_inputs``/``get_outputs`` move values by position for the names chosen
    in :meth:`bind`; outputs are evaluated lazily, exactly as the FMU wrappers do.
    """

    def __init__(self, name: str, kind: str, parameters: dict):
        if kind not in BUILDERS:
            raise BadSystemError(f"component {name}: no in-process model {kind!r} (known: {', '.join(BUILDERS)})")
        self.name, self.kind = name, kind
        self.component = BUILDERS[kind](dict(parameters))
        self.input_names = tuple(self.component.inputs)
        self.output_names = tuple(self.component.outputs)
        self._in, self._read = (), attribute_reader(self.output_names)
        self._some = {}
        self.step_invariant = True       # every component steps k periods exactly as k steps

    def bind(self, inputs, outputs) -> None:
        """Choose the inputs ``set_inputs`` writes and the outputs ``get_outputs`` returns, in order."""
        for names, known, what in ((inputs, self.input_names, "input"), (outputs, self.output_names, "output")):
            for n in names:
                if n not in known:
                    raise BadSystemError(f"component {self.name}: {self.kind} has no {what} {n!r}")
        self._in, self._read = tuple(inputs), attribute_reader(tuple(outputs))
        self._some = {}
        deps = self.component.dependencies
        self.feedthrough = any(deps[o] for o in outputs)

    def initialize(self, start_time: float) -> None:
        self.component.clock.t0 = start_time

    def set_inputs(self, values) -> None:
        write_attributes(self.component, self._in, values)

    def set_some_inputs(self, positions, values) -> None:
        """Set the bound inputs at ``positions`` (indices into the ``bind`` order) only."""
        names = self._some.get(positions)
        if names is None:
            names = self._some[positions] = tuple(self._in[j] for j in positions)
        write_attributes(self.component, names, values)

    def get_outputs(self) -> list:
        comp = self.component
        comp.evaluate()
        return self._read(comp)

    def do_step(self, t: float, h: float) -> None:
        self.component.do_step(t, h)

    def terminate(self) -> None:
        """Nothing to release."""
