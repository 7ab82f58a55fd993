"""FMU ``Plant``: the robot, reduced Appell dynamics (36) and kinematics (32), 1 kHz."""

import importlib.util
import sys
from pathlib import Path

# a standalone FMU's packages, for the Python it carries: after the host's own (which win)
_CARRIED = Path(__file__).resolve().parent / f"python{sys.version_info[0]}.{sys.version_info[1]}"
if _CARRIED.is_dir() and str(_CARRIED) not in sys.path:
    sys.path.append(str(_CARRIED))

# inside the FMU, the package that travels in resources/ (first, what this Python lacks for it)
if importlib.util.find_spec("triwheel_plant_lib") is not None:
    from triwheel_plant_lib.fmus.requirements import check
    check("Plant")
    from triwheel_plant_lib.fmus.glue import ComponentSlave
else:                                  # from the source tree / an installed triwheel
    from triwheel.fmus.glue import ComponentSlave


# pythonfmu 0.7.0 re-executes this script at every instantiation and then drops one reference to
# the module's namespace too many (Py_DECREF of the borrowed PyModule_GetDict result in findClass).
# Unbalanced, the namespace is freed while in use: a second instance fails or crashes, and the
# interpreter frees it again at exit. One reference held per execution keeps the count right.
globals().setdefault("_NAMESPACE_REFS", []).append(globals())


class Plant(ComponentSlave):
    """Tri-wheeled robot of Tsai, Wang and Chang: inputs tau1, tau2; outputs posture, spin, steering."""

    kind = "Plant"
    default_step = 1e-3
    description = "Tri-wheeled robot: reduced Appell dynamics (eq. 31/36) and nonholonomic kinematics (eq. 32)"
