"""What an importer in Python does for pythonfmu FMUs beyond FMI 2.0: the hooks given to the core.

pythonfmu (0.7.0) runs an FMU's Python code in the importer's own interpreter. So:

- its functions are called with the GIL held (``keep_gil``): they take it at once anyway;
- a Python error comes back as "Fatal py exception encountered: [call] ...\\nError('text')":
  the error's text is the ``text`` part (:meth:`PythonFmuHooks.message`);
- after fmi2FreeInstance the library's static interpreter handle is released while the library
  is still loaded (``finalizePythonInterpreter``; pythonfmu's library destructor would otherwise
  reset it at process exit and write to freed memory), and the instance's ``resources`` folder,
  which pythonfmu appends to ``sys.path``, is taken off it again.

The core knows none of this: the application hands :func:`hooks_for` to its ``FmuLibrary``
(``triwheel.core.fmi``), whose ``ImporterHooks`` these have the shape of.
"""

import re
import sys
from pathlib import Path

#: The generationTool of a pythonfmu model description names it ("PythonFMU 0.7.0"; triwheel's
#: FMUs: "triwheel 0.1.0 with PythonFMU 0.7.0").
PYTHONFMU_TOOL = "PythonFMU"
_PY_EXCEPTION = re.compile(r"Fatal py exception encountered: \[\w+\] \w+\s+(\w+)\((['\"])(.*)\2\)\s*$", re.S)


class PythonFmuHooks:
    """The hooks of a pythonfmu FMU (see the module docstring)."""

    keep_gil = True

    def message(self, text: str) -> str:
        m = _PY_EXCEPTION.search(text)
        return m.group(3) if m else text.strip()

    def freed(self, dll, folder: str) -> None:
        finalize = getattr(dll, "finalizePythonInterpreter", None)
        if finalize is not None:
            finalize()
        resources = str(Path(folder, "resources"))
        sys.path[:] = [p for p in sys.path if p != resources]


    def checks_guid(self, folder: str, binary: str) -> bool:
        """pythonfmu's own library does not; triwheel's C front (beside it, ``<id>_front``) compares
        the GUID with the FMU's modelDescription.xml at fmi2Instantiate."""
        from .front import FRONT_SUFFIX
        return Path(folder, str(Path(binary).with_suffix("")) + FRONT_SUFFIX).is_file()


PYTHONFMU_HOOKS = PythonFmuHooks()


def hooks_for(md) -> PythonFmuHooks | None:
    """The hooks of an FMU from its model description: pythonfmu's for pythonfmu FMUs, else None."""
    return PYTHONFMU_HOOKS if PYTHONFMU_TOOL in (md.generationTool or "") else None
