"""The paper's algorithms as plain Python: plant, controller, compensator, planner, sensor.

No FMI here: ``triwheel.fmus`` wraps these classes one per FMU, and
``triwheel.orchestration`` can run them directly as the in-process oracle.
"""

from .compensator import CompensatorParameters, KinematicCompensator
from .controller import ControllerParameters, DynamicController
from .errors import InputError, ParameterError, RuleBaseError, TriwheelError
from .fuzzy import FuzzyEngine, RuleBase, load_rule_base
from .plant import Plant, PlantInitialState
from .planner import Planner, PlannerParameters, SECTION_V_WAYPOINTS
from .robot import RobotParameters
from .sensor import PostureSensor, SensorParameters

__all__ = [
    "CompensatorParameters", "ControllerParameters", "DynamicController", "FuzzyEngine", "InputError",
    "KinematicCompensator", "ParameterError", "Plant", "PlantInitialState", "Planner", "PlannerParameters",
    "PostureSensor", "RobotParameters", "RuleBase", "RuleBaseError", "SECTION_V_WAYPOINTS",
    "SensorParameters", "TriwheelError", "load_rule_base",
]
