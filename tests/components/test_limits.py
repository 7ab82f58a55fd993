"""Bounds on what a parameter or a rule file may ask of the components, with clear messages."""

import pytest

from triwheel.components.configure import BUILDERS
from triwheel.components.errors import ParameterError, RuleBaseError
from triwheel.components.fuzzy import MAX_OUTPUT_POINTS, load_rule_base
from triwheel.components.plant import MIN_INTERNAL_STEP


def _rule_file(tmp_path, old, new):
    from importlib import resources
    text = resources.files("triwheel.components").joinpath("data", "table1.toml").read_text()
    assert old in text                         # the edit applies to the shipped file
    path = tmp_path / "rules.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def test_a_huge_defuzzification_grid_is_refused_before_it_is_allocated(tmp_path):
    path = _rule_file(tmp_path, "output_points = 401", "output_points = 200000001")
    with pytest.raises(RuleBaseError, match=rf"inference.output_points: 200000001 must be an odd integer from 11 to "
                                            rf"{MAX_OUTPUT_POINTS}"):
        load_rule_base(path)


def test_a_membership_function_with_nan_is_refused(tmp_path):
    path = _rule_file(tmp_path, "sets.ZE = [-30.0, 0.0, 30.0]", "sets.ZE = [-30.0, nan, 30.0]")
    with pytest.raises(RuleBaseError, match=r"sets.ZE: \[-30.0, nan, 30.0\] must be finite numbers"):
        load_rule_base(path)


def test_an_absurdly_fine_internal_step_is_refused():
    with pytest.raises(ParameterError, match=rf"internal_step = 1e-300 s must be >= {MIN_INTERNAL_STEP!r} s"):
        BUILDERS["Plant"]({"internal_step": 1e-300})
    BUILDERS["Plant"]({"internal_step": MIN_INTERNAL_STEP})          # the bound itself is accepted


def test_waypoints_far_away_are_refused():
    with pytest.raises(ParameterError, match=r"waypoint 2 = \(1e\+308, 0.0\) must be finite and within"):
        BUILDERS["KinematicCompensator"]({"waypoints": "0,0; 1e308,0; 5,5"})
