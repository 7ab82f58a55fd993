"""Fault-injection FMU for the reliability tests: passes u on as y, and fails (logging its ``message``
through pythonfmu's own logger), diverges or sends its process SIGINT on request."""

import os
import signal

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String
from pythonfmu.enums import Fmi2Status

# pythonfmu 0.7.0 drops one reference to this module's namespace per instantiation (see docs/fmus.md)
globals().setdefault("_NAMESPACE_REFS", []).append(globals())


class Fault(Fmi2Slave):
    """y = u + time; doStep fails from fail_time on; y becomes NaN from nan_time on; the step that
    reaches signal_time sends SIGINT to this process (the host's, pythonfmu runs in it)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u, self.y, self.time = 0.0, 0.0, 0.0
        self.fail_time, self.nan_time, self.signal_time = 1e9, 1e9, 1e9
        self.message = "injected fault"
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    description="input [1]"))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    description="u + time, or NaN [1]"))
        self.register_variable(Real("fail_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, description="doStep fails from here [s]"))
        self.register_variable(Real("nan_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, description="y is NaN from here [s]"))
        self.register_variable(Real("signal_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, description="SIGINT to the host here [s]"))
        self.register_variable(String("message", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed, description="what a failed step logs"))

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_time:
            self.log(f"{self.message} at t = {current_time}", Fmi2Status.error)
            return False
        if current_time < self.signal_time <= current_time + step_size:
            os.kill(os.getpid(), signal.SIGINT)      # the handler runs here, inside this FMU's code
        self.time = current_time + step_size
        self.y = float("nan") if self.time >= self.nan_time else self.u + self.time
        return True
