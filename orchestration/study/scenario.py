"""The Section V scenario: the shipped system file, and the names its analysis reads.

Rates (in ``data/SectionV/SystemStructure.ssd``): compensator 10 Hz, controller
100 Hz, plant 1 kHz on a 1 ms base step; stop time 45 s, the planner's t_f.

The master runs any system; this module is where the robot is known: which
component plays which role, and which columns the summary and the plots use.
"""

from importlib import resources
from pathlib import Path

from ..core.system import System

COMPENSATOR, CONTROLLER, PLANT = "KinematicCompensator", "DynamicController", "Plant"

#: Where the CLI's --noise and --seed land.
NOISE_PARAMETER = (COMPENSATOR, "noise")
SEED_PARAMETER = (COMPENSATOR, "seed")


def section_v_path():
    """The shipped Section V system: an SSP folder with its SystemStructure.ssd."""
    return resources.files(__package__).joinpath("data", "SectionV")


def _declare_built_fmus() -> None:
    """The shipped system names triwheel's FMUs under resources/: they are built, not shipped."""
    from ..core.sources import built_elsewhere
    built_elsewhere(Path(str(section_v_path())) / "resources")


def section_v_system() -> System:
    """The hierarchy of Fig. 3 at the rates of Section V, read from the shipped SSP folder."""
    from ..core.ssp import read_system
    return read_system(section_v_path())[0]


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

_declare_built_fmus()
