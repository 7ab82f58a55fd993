"""A generic FMI 2.0 co-simulation core: systems as SSP, slaves, couplings, execution, observers.

It names no model: any system of FMUs (or of in-process blocks) runs. The pieces, after
libcosim's roles:

- the system as data (:mod:`.system`), read from and written to SSP (:mod:`.ssp`, :mod:`.osp`);
  typed values (:mod:`.values`); the files it reads and writes (:mod:`.files`, :mod:`.scratch`);
- slaves (:mod:`.slave`: the interface, capabilities and the critical section of slave calls;
  :mod:`.fmi`: FMUs on fmpy, loaded once per file; :mod:`.block_slave`: a model in process);
- couplings (:mod:`.couplings`: the per-tick plan of ``sampled`` and ``jacobi``) over the
  resolved connections (:mod:`.wiring`);
- the execution (:mod:`.execution`: slaves, clock, observers, failures);
- observers (:mod:`.recorder`: the CSV recorder, its writer process and the CSV's reader).
"""

from .couplings import COUPLINGS, Coupling, Feed, Jacobi, Sampled, TickPlan
from .errors import BadSystemError, BadValueError, CosimError, RecordingError, SimulationError, SlaveFailure
from .execution import Execution, RunStats
from .slave import CRITICAL, Capabilities, Slave, in_critical_section
from .system import Component, Connection, System, whole_steps

__all__ = ["BadSystemError", "BadValueError", "COUPLINGS", "CRITICAL", "Capabilities", "Component", "Connection",
           "CosimError", "Coupling", "Execution", "Feed", "Jacobi", "RecordingError", "RunStats", "Sampled",
           "SimulationError", "Slave", "SlaveFailure", "System", "TickPlan", "in_critical_section", "whole_steps"]
