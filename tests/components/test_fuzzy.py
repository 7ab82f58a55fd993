"""Fuzzy rule base: loading, validation messages, symmetry, zero error."""

import math
from pathlib import Path

import pytest

from triwheel.components import FuzzyEngine, RuleBaseError, load_rule_base
from triwheel.components.fuzzy import DEFAULT_RULE_FILE

RB = load_rule_base()
ENGINE = FuzzyEngine(RB)
PACKAGED = Path(__file__).parents[2] / "components" / "data" / DEFAULT_RULE_FILE
LABELS = ["NB", "NM", "NS", "ZE", "PS", "PM", "PB"]


def test_packaged_rule_base_has_84_rules():
    assert RB.consequents.shape == (2, 3, 7, 4)        # 2 outputs x (3 heading x 7 LOS x 4 distance)


def test_heading_blocks_are_block_z_with_delta_omega_shifted():
    # docs/reconstruction.md: N and P shift the Delta omega label one level down/up, saturating.
    z = RB.consequents[:, RB.block.labels.index("Z")]
    for label, shift in (("N", -1), ("P", 1)):
        blk = RB.consequents[:, RB.block.labels.index(label)]
        assert (blk[0] == z[0]).all()
        assert (blk[1] == (z[1] + shift).clip(0, 6)).all()


def test_zero_error_gives_zero_compensation():
    assert ENGINE.infer(0.0, 0.0, 0.0) == (0.0, 0.0)   # exact: the aggregated set is symmetric


@pytest.mark.parametrize("los_deg", [5, 30, 60, 95, 130, 170])
@pytest.mark.parametrize("d_e", [0.1, 0.7, 2.0, 6.0, 11.0, 30.0])
@pytest.mark.parametrize("theta_deg", [0, 15, 70])
def test_mirroring_flips_delta_omega_and_keeps_delta_v(los_deg, d_e, theta_deg):
    los, th = math.radians(los_deg), math.radians(theta_deg)
    dv, dw = ENGINE.infer(th, los, d_e)
    dv_m, dw_m = ENGINE.infer(-th, -los, d_e)
    # exact: mirrored memberships are computed with the same floating-point operations, and the
    # centroid is summed over mirrored pairs of grid points
    assert (dv_m, dw_m) == (dv, -dw)


def test_turns_towards_the_desired_position():
    assert ENGINE.infer(0.0, math.radians(90), 1.0)[1] > 0.0     # target on the left: turn left
    assert ENGINE.infer(math.radians(30), 0.0, 0.0)[1] > 0.0     # desired heading to the left: turn left
    assert ENGINE.infer(0.0, 0.0, 5.0)[0] > 0.0                  # target ahead: speed up
    assert ENGINE.infer(0.0, math.pi, 1.0)[0] < 0.0              # target behind: slow down


def _broken(tmp_path, old, new):
    text = PACKAGED.read_text()
    assert old in text
    path = tmp_path / "rules.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old,new,message", [
    ('NM = ["ZE/ZE", "PS/NM", "PS/NS", "PM/ZE"]', 'NM = ["ZE/ZE", "PS/NM", "PS/XX", "PM/ZE"]',
     r"rules\.Z\.NM\[3\]: 'PS/XX': 'XX' is not a label of delta_omega"),
    ('NM = ["ZE/ZE", "PS/NM", "PS/NS", "PM/ZE"]', 'NM = ["ZE/ZE", "PS/NM", "PS/NS"]',
     r"rules\.Z\.NM: must be a list of 4 cells"),
    ('NM = ["ZE/ZE", "PS/NM", "PS/NS", "PM/ZE"]', 'NM = ["ZE/ZE", "PSNM", "PS/NS", "PM/ZE"]',
     r"rules\.Z\.NM\[2\]: 'PSNM' must look like <delta_v label>/<delta_omega label>"),
    ("[rules.N]", "[rules.Q]", r"rules\.N: block for theta_e = N is missing"),
    ("sets.PM = [6.6667, 13.3333, 20.0]", "sets.PM = [13.3333, 6.6667, 20.0]",
     r"inputs\.d_e\.sets\.PM: .* non-decreasing"),
    ("sets.PB = [13.3333, 20.0, 20.0]", "sets.PB = [13.3333, 16.0, 18.0]", r"no label covers 20 m"),
    ("\nimplication = \"min\"", "\nimplication = \"max\"", r"inference\.implication: 'max' must be one of"),
    ("[inputs.los]", "[inputs.los", r"not a valid TOML rule file"),
])
def test_malformed_rule_file_is_rejected_with_its_key(tmp_path, old, new, message):
    path = _broken(tmp_path, old, new)
    with pytest.raises(RuleBaseError, match=message) as info:
        load_rule_base(path)
    assert str(path) in str(info.value)


def test_missing_rule_file(tmp_path):
    with pytest.raises(RuleBaseError, match="cannot read the rule file"):
        load_rule_base(tmp_path / "nope.toml")


def test_product_implication_is_selectable(tmp_path):
    rb = load_rule_base(_broken(tmp_path, '\nimplication = "min"', '\nimplication = "product"'))
    dv_prod, _ = FuzzyEngine(rb).infer(0.0, 0.0, 5.0)
    dv_min, _ = ENGINE.infer(0.0, 0.0, 5.0)
    assert rb.implication == "product" and 0.0 < dv_prod != dv_min
