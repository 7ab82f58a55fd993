"""FMU ``DynamicController``: adaptive sliding-mode control (37)-(40), 100 Hz."""

import importlib.util
import sys
from pathlib import Path

# a standalone FMU's packages, for the Python it carries: after the host's own (which win)
_CARRIED = Path(__file__).resolve().parent / f"python{sys.version_info[0]}.{sys.version_info[1]}"
if _CARRIED.is_dir() and str(_CARRIED) not in sys.path:
    sys.path.append(str(_CARRIED))

# inside the FMU, the package that travels in resources/ (first, what this Python lacks for it)
if importlib.util.find_spec("triwheel_dynamic_controller_lib") is not None:
    from triwheel_dynamic_controller_lib.fmus.requirements import check
    check("DynamicController")
    from triwheel_dynamic_controller_lib.fmus.glue import ComponentSlave
else:                                  # from the source tree / an installed triwheel
    from triwheel.fmus.glue import ComponentSlave


# pythonfmu 0.7.0 re-executes this script at every instantiation and then drops one reference to
# the module's namespace too many (Py_DECREF of the borrowed PyModule_GetDict result in findClass).
# Unbalanced, the namespace is freed while in use: a second instance fails or crashes, and the
# interpreter frees it again at exit. One reference held per execution keeps the count right.
globals().setdefault("_NAMESPACE_REFS", []).append(globals())


class DynamicController(ComponentSlave):
    """Adaptive sliding-mode controller: tracks the corrected references (y_c, u_c) with torques tau."""

    kind = "DynamicController"
    default_step = 1e-2
    description = "Adaptive sliding-mode controller of the privileged variables (eqs. 37-40)"
