"""The ablation rule files of ``triwheel report``, derived from the rule file in use.

- ``no_compensator``: every consequent ZE/ZE, so Delta v = Delta omega = 0 (checked on a grid:
  a ZE set that is not symmetric about 0 would not give exactly 0, and the report says so);
- ``no_line_of_sight``: in each heading-error block every line-of-sight row is that block's
  ZE row, and every line-of-sight set is 1 over the whole range: with AND = min the rows' own
  memberships would otherwise still clip the rule strengths (at 30 deg ZE and PS are both 0.5),
  so the angle would still act a little. So the line-of-sight angle has no effect, exactly.
  As the compensator's ``omega_rule_file`` (Delta v from the rule file in use) it removes the
  line of sight from Delta omega only;
- ``no_heading_error``: every heading-error block is the Z block and every heading-error set
  is 1 over the whole range: the line of sight (and the distance) alone, as in the paper's
  "if only the line-of-sight angle is included".

The membership functions and the inference settings are kept as they are.
"""

import json
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from ...components.fuzzy import DEFAULT_RULE_FILE, FuzzyEngine, load_rule_base

#: Names of the line-of-sight and heading-error inputs in the rule file.
LOS_INPUT, HEADING_INPUT = "los", "theta_e"
#: Heading-error label whose block is "no heading error".
HEADING_ZERO_LABEL = "Z"
#: Label whose consequents mean "no compensation" (and the line-of-sight label "straight ahead").
ZERO_LABEL = "ZE"
RULE_VARIANTS = ("no_compensator", "no_line_of_sight", "no_heading_error")


def rule_text(path=None) -> str:
    """The text of a rule file; None: the packaged one."""
    if path is None:
        return resources.files("triwheel.components").joinpath("data", DEFAULT_RULE_FILE).read_text()
    return Path(path).read_text()


def _zero_rules(rules, outputs):
    cell = "/".join([ZERO_LABEL] * len(outputs))
    return {k: ({r: [cell] * len(cells) for r, cells in v.items()} if isinstance(v, dict) else v)
            for k, v in rules.items()}


def _no_los_rules(rules):
    if rules.get("row") != LOS_INPUT:
        raise ValueError(f"rules.row = {rules.get('row')!r}: the no-line-of-sight ablation expects the rows "
                         f"to be the {LOS_INPUT!r} input")
    out = {}
    for k, v in rules.items():
        if isinstance(v, dict):
            if ZERO_LABEL not in v:
                raise ValueError(f"rules.{k}: no {ZERO_LABEL} row to copy")
            out[k] = {r: list(v[ZERO_LABEL]) for r in v}
        else:
            out[k] = v
    return out


def _no_heading_rules(rules: dict) -> dict:
    if rules.get("block") != HEADING_INPUT:
        raise ValueError(f"rules.block = {rules.get('block')!r}: the no-heading-error ablation expects the blocks "
                         f"to be the {HEADING_INPUT!r} input")
    if not isinstance(rules.get(HEADING_ZERO_LABEL), dict):
        raise ValueError(f"rules.{HEADING_ZERO_LABEL}: no block to copy")
    return {k: ({r: list(c) for r, c in rules[HEADING_ZERO_LABEL].items()} if isinstance(v, dict) else v)
            for k, v in rules.items()}


def _flat_sets(var: dict) -> None:
    lo, hi = var["range"]
    var["sets"] = {label: [lo, lo, hi, hi] for label in var["sets"]}


def variant_text(name: str, base_text: str) -> str:
    """The rule file ``name`` (one of :data:`RULE_VARIANTS`) derived from ``base_text``."""
    doc = tomllib.loads(base_text)
    if name == "no_compensator":
        doc["rules"] = _zero_rules(doc["rules"], doc["rules"]["outputs"])
    elif name == "no_line_of_sight":
        doc["rules"] = _no_los_rules(doc["rules"])
        _flat_sets(doc["inputs"][LOS_INPUT])
    elif name == "no_heading_error":
        doc["rules"] = _no_heading_rules(doc["rules"])
        _flat_sets(doc["inputs"][HEADING_INPUT])
    else:
        raise ValueError(f"unknown rule variant {name!r} (known: {', '.join(RULE_VARIANTS)})")
    head = f"# triwheel report: the '{name}' ablation of the rule file in use (membership functions unchanged).\n\n"
    return head + dumps(doc)


def write_variants(out_dir, base_text: str) -> dict:
    """Each ablation rule file written into ``out_dir``: {name: path}."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name in RULE_VARIANTS:
        paths[name] = out_dir / f"rules_{name}.toml"
        paths[name].write_text(variant_text(name, base_text))
        load_rule_base(paths[name])                 # it must load: a bad derivation fails here, named
    return paths


def max_compensation(path, points: int = 11) -> float:
    """max |Delta v|, |Delta omega| (normalised) of a rule file over a grid of its inputs."""
    rb = load_rule_base(path)
    engine = FuzzyEngine(rb)
    grids = [np.linspace(v.lo, v.hi, points) for v in (rb.block, rb.row, rb.column)]
    return max(abs(x) for b in grids[0] for r in grids[1] for c in grids[2] for x in engine.infer(b, r, c))


# -- a small TOML writer (the standard library reads TOML but does not write it) --------

def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)            # a JSON string is a valid TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def dumps(doc: dict, prefix: str = "") -> str:
    """``doc`` (tables, strings, numbers, booleans, lists) as TOML text."""
    def key(k):
        return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)
    lines = [f"{key(k)} = {_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    text = ("\n".join(lines) + "\n") if lines else ""
    for k, v in doc.items():
        if isinstance(v, dict):
            name = f"{prefix}.{key(k)}" if prefix else key(k)
            body = dumps(v, name)
            text += f"\n[{name}]\n" + body
    return text
