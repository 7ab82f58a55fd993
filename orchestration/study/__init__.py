"""The Section V study on the co-simulation core: scenario, runs, metrics, figures, sweeps, bench, CLI."""

from .run import RunResult, run_system
from .scenario import section_v_system

__all__ = ["RunResult", "run_system", "section_v_system"]
