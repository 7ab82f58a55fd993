"""The Section V scenario: the shipped system file, and the names its analysis reads.

Rates (in ``SectionV/SystemStructure.ssd``): compensator 10 Hz, controller
100 Hz, plant 1 kHz on a 1 ms base step; stop time 45 s, the planner's t_f.

The master runs any system; this module is where the robot is known: which
component plays which role, and which columns the summary and the plots use.
"""

from dataclasses import replace
from importlib import resources
from pathlib import Path

from ...core.system import System

COMPENSATOR, CONTROLLER, PLANT = "KinematicCompensator", "DynamicController", "Plant"

#: Default recording interval [s]: the controller's rate, fine enough for Fig. 6 and 7.
DEFAULT_RECORD_INTERVAL = 0.01
#: Longest run accepted [s of simulated time]: a day. Longer is almost surely a typo (1e12), and
#: would run for weeks; the limit is a named constant so a study that needs more changes it here.
MAX_SIMULATED_S = 24 * 3600.0

#: Where the CLI's --noise and --seed land.
NOISE_PARAMETER = (COMPENSATOR, "noise")
SEED_PARAMETER = (COMPENSATOR, "seed")


#: triwheel's own FMUs by file name: a system that names one of them as ``resources/<name>`` beside
#: its system file, where it is missing, runs the one built here (the shipped Section V system,
#: and the system a results folder keeps, name them so and carry none).
BUILT_FMUS = (f"{COMPENSATOR}.fmu", f"{CONTROLLER}.fmu", f"{PLANT}.fmu")


def section_v_path() -> Path:
    """The shipped Section V system: an SSP folder with its SystemStructure.ssd."""
    return Path(str(resources.files(__package__).joinpath("SectionV")))


def load(path=None) -> tuple:
    """(System, connectors) of an SSP file or folder; None: the shipped Section V system."""
    from ...core.ssp import read_system
    return read_system(path if path is not None else section_v_path())


def noise_on(system: System) -> bool:
    """True if the compensator's sensor noise is on (bound in the system, or its default)."""
    from .models import defaults, parameter_types
    comp, param = NOISE_PARAMETER
    for c in system.components:
        if c.name == comp:
            default = defaults(c.kind).get(param, False) if parameter_types(c.kind) else False
            return bool(c.parameters.get(param, default))
    return False


def section_v_system() -> System:
    """The hierarchy of Fig. 3 at the rates of Section V, read from the shipped SSP folder."""
    return load()[0]


def stands_for_built(source) -> bool:
    """True if an FMU source is a missing ``resources/<one of BUILT_FMUS>``."""
    path = Path(source)
    return path.name in BUILT_FMUS and path.parent.name == "resources" and not path.is_file()


def needs_built_fmus(system: System) -> bool:
    """True if some component's FMU is one of triwheel's own that is not there (built instead)."""
    return any(stands_for_built(c.source) for c in system.components)


def with_built_fmus(system: System, fmu_dir) -> System:
    """``system`` with each FMU that :func:`stands_for_built` pointed at the one in ``fmu_dir``."""
    comps = tuple(replace(c, source=str(Path(fmu_dir) / Path(c.source).name)) if stands_for_built(c.source) else c
                  for c in system.components)
    return replace(system, components=comps)


#: Result columns that the summary and the figures read (component.variable).
ROLES = {
    "x": f"{PLANT}.x_r", "y": f"{PLANT}.y_r", "theta": f"{PLANT}.theta", "phi": f"{PLANT}.phi",
    "x_d": f"{COMPENSATOR}.x_rd", "y_d": f"{COMPENSATOR}.y_rd", "theta_d": f"{COMPENSATOR}.theta_d",
    "phi_d": f"{COMPENSATOR}.phi_d", "t_sample": f"{COMPENSATOR}.t_c",
    "theta_hat": tuple(f"{CONTROLLER}.theta_hat{i}" for i in range(1, 5)),
    "tau": (f"{CONTROLLER}.tau1", f"{CONTROLLER}.tau2"),
}
#: Component whose ``waypoints`` parameter the trajectory figure marks.
WAYPOINTS_COMPONENT = COMPENSATOR
