"""A generic FMI 2.0 co-simulation core: systems as SSP, slaves, couplings, execution, observers.

It names no model: any system of FMUs (or of in-process blocks) runs. The pieces, after
libcosim's roles:

- the system as data (:mod:`.system`), read from and written to SSP (:mod:`.ssp`, :mod:`.osp`),
  checked against its FMUs (:mod:`.validate`); typed values (:mod:`.values`);
- slaves (:mod:`.slave`: the interface and capabilities; :mod:`.fmu_slave` on fmpy;
  :mod:`.block_slave` for a model in process);
- couplings (:mod:`.couplings`: the per-tick plan of ``sampled`` and ``jacobi``) over the
  resolved connections (:mod:`.wiring`);
- the execution (:mod:`.execution`: slaves, clock, observers, failures);
- observers (:mod:`.recorder`: the CSV recorder and its writer process).
"""

from .couplings import COUPLINGS, Coupling, Feed, Jacobi, Sampled, TickPlan
from .errors import BadSystemError, BadValueError, CosimError, RecordingError, SimulationError, SlaveFailure
from .execution import Execution, RunStats
from .slave import Capabilities, Slave
from .system import Component, Connection, System

__all__ = ["BadSystemError", "BadValueError", "COUPLINGS", "Capabilities", "Component", "Connection",
           "CosimError", "Coupling", "Execution", "Feed", "Jacobi", "RecordingError", "RunStats", "Sampled",
           "SimulationError", "Slave", "SlaveFailure", "System", "TickPlan"]
