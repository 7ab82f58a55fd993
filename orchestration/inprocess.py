"""In-process slaves: the components driven directly, without FMI (the oracle of the FMU runs)."""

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
        self._in, self._out = (), ()
        self.step_invariant = True       # every component steps k periods exactly as k steps

    def bind(self, inputs, outputs) -> None:
        """Choose the inputs ``set_inputs`` writes and the outputs ``get_outputs`` returns, in order."""
        for names, known, what in ((inputs, self.input_names, "input"), (outputs, self.output_names, "output")):
            for n in names:
                if n not in known:
                    raise BadSystemError(f"component {self.name}: {self.kind} has no {what} {n!r}")
        self._in, self._out = tuple(inputs), tuple(outputs)
        deps = self.component.dependencies
        self.feedthrough = any(deps[o] for o in outputs)

    def initialize(self, start_time: float) -> None:
        self.component.clock.t0 = start_time

    def set_inputs(self, values) -> None:
        comp = self.component
        for name, value in zip(self._in, values):
            setattr(comp, name, value)

    def get_outputs(self) -> list:
        comp = self.component
        comp.evaluate()
        return [getattr(comp, name) for name in self._out]

    def do_step(self, t: float, h: float) -> None:
        self.component.do_step(t, h)

    def terminate(self) -> None:
        """Nothing to release."""
