"""The paper's algorithms as plain Python: plant, controller, compensator, planner, sensor.

No FMI here: ``triwheel.fmus`` wraps these classes one per FMU, and ``triwheel.study`` can run
them directly as the in-process oracle. The names below are imported on first use, so that
importing one module (``triwheel.components.errors``) loads no other.
"""

from importlib import import_module
from typing import Any

#: Public name -> the module that defines it.
_WHERE = {
    "CompensatorParameters": "compensator", "KinematicCompensator": "compensator",
    "ControllerParameters": "controller", "DynamicController": "controller",
    "InputError": "errors", "ParameterError": "errors", "RuleBaseError": "errors", "TriwheelError": "errors",
    "FuzzyEngine": "fuzzy", "RuleBase": "fuzzy", "load_rule_base": "fuzzy",
    "Plant": "plant", "PlantInitialState": "plant",
    "Planner": "planner", "PlannerParameters": "planner", "SECTION_V_WAYPOINTS": "planner",
    "RobotParameters": "robot", "PostureSensor": "sensor", "SensorParameters": "sensor",
}
__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
