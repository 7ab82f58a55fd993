"""Co-simulation of the components: system description, master, slaves, results, CLI."""

from .master import COUPLINGS, Master
from .run import RunResult, run_system
from .scenario import section_v_system
from .system import Component, Connection, System

__all__ = ["COUPLINGS", "Component", "Connection", "Master", "RunResult", "System", "run_system",
           "section_v_system"]
