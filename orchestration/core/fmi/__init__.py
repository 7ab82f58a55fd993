"""FMI 2.0 co-simulation FMUs as slaves, on fmpy: files loaded once, instances, their checks."""

from .file import MAX_FMU_BYTES, FmuFile, FmuLibrary, ImporterHooks
from .slave import FmuSlave
from .validate import load_fmus, validate_system

__all__ = ["MAX_FMU_BYTES", "FmuFile", "FmuLibrary", "FmuSlave", "ImporterHooks", "load_fmus", "validate_system"]
