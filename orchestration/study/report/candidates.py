"""The candidate readings of Fig. 5 (the membership functions of the kinematic compensator).

Fig. 5 did not survive in the paper's text. These are the readings compared when the shipped
one (``uniform``, ``components/data/table1.toml``) was chosen on noise seeds 1-100 and checked
on 10101-10200 (``tests/research/membership_search.py``, docs/reconstruction.md). Each shares
Table I's rules and inference (the packaged rule file's ``[outputs]``, ``[inference]`` and
``[rules]``) and differs in the inputs' membership functions (distance in m, angles in deg).
``triwheel report`` runs them again, on its held-out seeds, as a sensitivity.
"""

import json
import tomllib
from importlib import resources
from typing import Any


def _triangles(peaks: list[float], labels: list[str]) -> dict[str, list[float]]:
    """Triangles through consecutive peaks; the outer two saturate (shoulders) at the range ends."""
    sets: dict[str, list[float]] = {}
    for i, label in enumerate(labels):
        left = peaks[max(i - 1, 0)]
        right = peaks[min(i + 1, len(peaks) - 1)]
        sets[label] = [left, peaks[i], right]
    return sets


def uniform_distance(top: float) -> dict[str, Any]:
    """ZE, PS, PM, PB: triangles with peaks at 0, top/3, 2 top/3, top on [0, top]."""
    return {"range": [0.0, top], "sets": _triangles([round(top * i / 3, 4) for i in range(4)],
                                                      ["ZE", "PS", "PM", "PB"])}


def uniform_los(saturation: float) -> dict[str, Any]:
    """Seven triangles with peaks at 0, +-s/3, +-2s/3, +-s; NB and PB flat from +-s to +-180 deg."""
    peaks = [round(saturation * i / 3, 4) for i in range(-3, 4)]
    sets = _triangles(peaks, ["NB", "NM", "NS", "ZE", "PS", "PM", "PB"])
    if saturation < 180.0:
        sets["NB"] = [-180.0, -180.0, -saturation, peaks[1]]
        sets["PB"] = [peaks[5], saturation, 180.0, 180.0]
    return {"range": [-180.0, 180.0], "sets": sets}


def heading(peak: float) -> dict[str, Any]:
    """N, Z, P with peaks at -peak, 0, +peak; N and P flat out to -+180 deg."""
    return {"range": [-180.0, 180.0],
            "sets": {"N": [-180.0, -180.0, -peak, 0.0], "Z": [-peak, 0.0, peak],
                     "P": [0.0, peak, 180.0, 180.0]}}


def _packaged() -> dict[str, Any]:
    return tomllib.loads(resources.files("triwheel.components").joinpath("data", "table1.toml").read_text())


#: The readings compared, each the inputs' membership functions (distance in m, angles in deg).
CANDIDATES: dict[str, dict[str, Any]] = {}


def candidate(name: str, doc: str, d_e: dict[str, Any], los: dict[str, Any], theta_e: dict[str, Any]) -> None:
    CANDIDATES[name] = {"doc": doc, "d_e": d_e, "los": los, "theta_e": theta_e}


candidate("tuned-dead-zone",
          "distance to 40 m, PB from 12 m, soft dead zone below 0.2 m; line of sight peaks every "
          "60 deg to +-180; heading peaks at +-60 deg",
          {"range": [0.0, 40.0], "sets": {
              "ZE": [[0.0, 1.0], [0.2, 0.99], [3.0, 0.0]],
              "PS": [[0.0, 0.0], [0.2, 0.01], [3.0, 1.0], [12.0, 0.0]],
              "PM": [3.0, 12.0, 25.0], "PB": [12.0, 25.0, 40.0, 40.0]}},
          uniform_los(180.0), heading(60.0))
candidate("uniform", "distance to 20 m, line of sight saturating at +-90 deg, heading peaks at +-45 deg",
          uniform_distance(20.0), uniform_los(90.0), heading(45.0))
candidate("uniform-d15", "as uniform, distance to 15 m (higher gain near the path; 10 m is PM)",
          uniform_distance(15.0), uniform_los(90.0), heading(45.0))
candidate("uniform-d30", "as uniform, distance to 30 m (lower gain near the path; 10 m is PS)",
          uniform_distance(30.0), uniform_los(90.0), heading(45.0))
candidate("uniform-los180", "as uniform, line of sight peaks every 60 deg to +-180 (no saturation)",
          uniform_distance(20.0), uniform_los(180.0), heading(45.0))
candidate("uniform-los60", "as uniform, line of sight saturating at +-60 deg (higher gain)",
          uniform_distance(20.0), uniform_los(60.0), heading(45.0))
candidate("uniform-h30", "as uniform, heading peaks at +-30 deg (higher heading gain)",
          uniform_distance(20.0), uniform_los(90.0), heading(30.0))
candidate("uniform-h90", "as uniform, heading peaks at +-90 deg (lower heading gain)",
          uniform_distance(20.0), uniform_los(90.0), heading(90.0))
candidate("uniform-dead-zone", "as uniform, with the soft dead zone below 0.2 m of tuned-dead-zone",
          {"range": [0.0, 20.0], "sets": {
              "ZE": [[0.0, 1.0], [0.2, 0.997], [6.6667, 0.0]],
              "PS": [[0.0, 0.0], [0.2, 0.003], [6.6667, 1.0], [13.3333, 0.0]],
              "PM": [6.6667, 13.3333, 20.0], "PB": [13.3333, 20.0, 20.0]}},
          uniform_los(90.0), heading(45.0))
#: Simplicity classes (the choice takes the simplest class with a candidate meeting the targets):
#: uniform triangles, on any scale; then shapes with extra points (a dead zone, uneven partitions).
SIMPLICITY = {"uniform": 1, "uniform-d15": 1, "uniform-d30": 1, "uniform-los60": 1, "uniform-los180": 1,
              "uniform-h30": 1, "uniform-h90": 1, "uniform-dead-zone": 2, "tuned-dead-zone": 2}


def _toml_value(v: object) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (int, float)):
        return repr(float(v))
    raise TypeError(f"cannot write {v!r} as TOML")


def rule_file_text(name: str) -> str:
    """A complete rule file for candidate ``name``: its inputs, the packaged outputs, inference and rules."""
    c, pkg = CANDIDATES[name], _packaged()
    lines = [f"# Candidate reading {name!r} of Fig. 5 (triwheel.study.report.candidates): {c['doc']}."]
    units = {"d_e": "m", "los": "deg", "theta_e": "deg"}
    for var in ("d_e", "los", "theta_e"):
        spec = c[var]
        lines += ["", f"[inputs.{var}]", f"description = {json.dumps(pkg['inputs'][var]['description'])}",
                  f"unit = \"{units[var]}\"", f"range = {_toml_value(spec['range'])}"]
        lines += [f"sets.{label} = {_toml_value(pts)}" for label, pts in spec["sets"].items()]
    for out, spec in pkg["outputs"].items():
        lines += ["", f"[outputs.{out}]", f"description = {json.dumps(spec['description'])}",
                  f"unit = \"{spec['unit']}\"", f"range = {_toml_value(spec['range'])}"]
        lines += [f"sets.{label} = {_toml_value(pts)}" for label, pts in spec["sets"].items()]
    inf = pkg["inference"]
    lines += ["", "[inference]", f"implication = \"{inf['implication']}\"", f"output_points = {inf['output_points']}"]
    rules = pkg["rules"]
    lines += ["", "[rules]", f"block = \"{rules['block']}\"", f"row = \"{rules['row']}\"",
              f"columns = {_toml_value(rules['columns'])}", f"outputs = {_toml_value(rules['outputs'])}"]
    for block, table in rules.items():
        if isinstance(table, dict):
            lines += ["", f"[rules.{block}]"] + [f"{row} = {_toml_value(cells)}" for row, cells in table.items()]
    return "\n".join(lines) + "\n"
