"""The Section V scenario as a system description, and the names its analysis reads.

The master runs any system; this module is where the robot is known: which
component plays which role, and which columns the summary and the plots use.
"""

from .system import Component, Connection, System

COMPENSATOR, CONTROLLER, PLANT = "KinematicCompensator", "DynamicController", "Plant"

#: Section V rates: compensator 10 Hz, controller 100 Hz, plant 1 kHz; base step 1 ms.
SECTION_V_STEPS = {COMPENSATOR: 0.1, CONTROLLER: 0.01, PLANT: 0.001}
SECTION_V_BASE_STEP = 0.001
#: Run length: the planner's t_f (components/planner.py, DEFAULT_DURATION).
SECTION_V_STOP_TIME = 45.0

#: Where the CLI's --noise and --seed land.
NOISE_PARAMETER = (COMPENSATOR, "noise")
SEED_PARAMETER = (COMPENSATOR, "seed")


def _connections():
    wires = [(PLANT, v, COMPENSATOR, v) for v in ("x_r", "y_r", "theta")]
    wires += [(PLANT, v, CONTROLLER, v) for v in ("varphi_3", "phi", "u1", "u2")]
    wires += [(COMPENSATOR, v, CONTROLLER, v) for v in ("y_c1", "y_c2", "u_c1", "u_c2", "u_c1_dot", "u_c2_dot", "t_c")]
    wires += [(CONTROLLER, v, PLANT, v) for v in ("tau1", "tau2")]
    return tuple(Connection(*w) for w in wires)


def section_v_system() -> System:
    """The hierarchy of Fig. 3 at the rates of Section V, in hierarchy order (top first)."""
    comps = tuple(Component(name, f"{name}.fmu", name, SECTION_V_STEPS[name], {})
                  for name in (COMPENSATOR, CONTROLLER, PLANT))
    return System("SectionV", comps, _connections(), SECTION_V_BASE_STEP, 0.0, SECTION_V_STOP_TIME)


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
