"""Mamdani fuzzy inference for the kinematic compensator (Sec. IV-B, Table I, Fig. 5).

The rule base is data (``data/table1.toml`` by default): :func:`load_rule_base`
reads and validates it into an immutable :class:`RuleBase`; :class:`FuzzyEngine`
evaluates it (AND = min, aggregation = max, centre-of-gravity defuzzification).

Written with numpy rather than scikit-fuzzy: the engine runs at every compensator
sample of every co-simulation, and skfuzzy's ControlSystemSimulation costs
milliseconds per call where this vectorised form costs tens of microseconds.
"""

import tomllib
from dataclasses import dataclass
from importlib import resources
from math import isfinite, radians
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import RuleBaseError

DEFAULT_RULE_FILE = "table1.toml"
#: How a rule's strength shapes its consequent: clip it (min) or scale it (product).
IMPLICATIONS = ("min", "product")
#: The finest defuzzification grid a rule file may ask for: 100 times the shipped 401 points is
#: far past any difference in the result, and keeps an engine's arrays at a few MB.
MAX_OUTPUT_POINTS = 40001
#: Units converted to SI on load; any other unit string is taken as already SI.
_UNIT_SCALE = {"deg": radians(1.0)}


class Trapezoid:
    """Trapezoid (a, b, c, d): 0 left of a, rising to 1 at b, 1 up to c, falling to 0 at d."""

    def __init__(self, a: float, b: float, c: float, d: float):
        self.a, self.b, self.c, self.d = a, b, c, d

    def scalar(self, x: float) -> float:
        """Membership of one number (plain floats: this runs for every label at every sample)."""
        if x < self.a or x > self.d:
            return 0.0
        if x < self.b:
            return (x - self.a) / (self.b - self.a)
        if x > self.c:
            return (self.d - x) / (self.d - self.c)
        return 1.0

    def __call__(self, grid: npt.ArrayLike) -> npt.NDArray[np.float64]:
        a, b, c, d = self.a, self.b, self.c, self.d
        x = np.asarray(grid, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            rise = np.where(x >= b, 1.0, np.where(x > a, (x - a) / (b - a), 0.0))
            fall = np.where(x <= c, 1.0, np.where(x < d, (d - x) / (d - c), 0.0))
        return np.minimum(rise, fall)


class PiecewiseLinear:
    """Membership through points (x_i, mu_i), linear between them, constant beyond the ends."""

    def __init__(self, xs: npt.ArrayLike, mus: npt.ArrayLike):
        self.xs, self.mus = np.asarray(xs, float), np.asarray(mus, float)

    def scalar(self, x: float) -> float:
        return float(np.interp(x, self.xs, self.mus))

    def __call__(self, grid: npt.ArrayLike) -> npt.NDArray[np.float64]:
        return np.asarray(np.interp(np.asarray(grid, dtype=float), self.xs, self.mus), dtype=float)


@dataclass(frozen=True)
class Variable:
    """A linguistic variable: name, range, labels and their membership functions (in SI units)."""

    name: str
    lo: float
    hi: float
    labels: tuple[str, ...]
    functions: tuple["Trapezoid | PiecewiseLinear", ...]  # one membership function per label

    def memberships(self, x: float) -> npt.NDArray[np.float64]:
        """Degree of membership of x (clipped to the range) in every label."""
        x = min(max(x, self.lo), self.hi)
        return np.array([f.scalar(x) for f in self.functions])

    def curves(self, grid: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Membership of every grid point in every label, shape (n_labels, n_points)."""
        return np.array([f(grid) for f in self.functions])


@dataclass(frozen=True)
class RuleBase:
    """Immutable rule base: inputs (block, row, column variables), outputs and the rule table."""

    source: str
    block: Variable
    row: Variable
    column: Variable
    outputs: tuple[Variable, ...]
    consequents: npt.NDArray[np.intp]   # (n_outputs, n_block, n_row, n_column) label indices
    output_points: int
    implication: str = "min"  # "min" (Mamdani clipping) or "product" (Larsen scaling)


def _err(source: str, key: str, msg: str) -> RuleBaseError:
    return RuleBaseError(f"{source}: {key}: {msg}")


def _read_variable(source: str, key: str, spec: object) -> Variable:
    if not isinstance(spec, dict):
        raise _err(source, key, "must be a table with 'range' and 'sets'")
    unit = spec.get("unit", "1")
    scale = _UNIT_SCALE.get(unit, 1.0)
    rng = spec.get("range")
    if not (isinstance(rng, list) and len(rng) == 2 and all(isinstance(v, (int, float)) and isfinite(v) for v in rng)
            and rng[0] < rng[1]):
        raise _err(source, f"{key}.range", f"{rng!r} must be two finite numbers [min, max] with min < max")
    sets = spec.get("sets")
    if not isinstance(sets, dict) or not sets:
        raise _err(source, f"{key}.sets", "must define at least one label")
    functions: list[Trapezoid | PiecewiseLinear] = []
    for label, pts in sets.items():
        functions.append(_read_set(source, f"{key}.sets.{label}", pts, scale))
    var = Variable(key.split(".")[-1], rng[0] * scale, rng[1] * scale, tuple(sets), tuple(functions))
    grid = np.linspace(var.lo, var.hi, 2001)
    uncovered = grid[var.curves(grid).max(axis=0) <= 0.0]
    if uncovered.size:
        raise _err(source, f"{key}.sets", f"no label covers {uncovered[0] / scale:g} {unit}: "
                   "the membership functions must cover the whole range")
    return var


def _read_set(source: str, where: str, pts: Any, scale: float) -> "Trapezoid | PiecewiseLinear":
    """A membership function from 3 numbers (triangle), 4 (trapezoid) or a list of [x, mu] points."""
    numbers = isinstance(pts, list) and all(isinstance(v, (int, float)) for v in pts)
    if numbers and not all(isfinite(v) for v in pts):
        raise _err(source, where, f"{pts!r} must be finite numbers")
    if numbers and len(pts) in (3, 4):
        if any(pts[i] > pts[i + 1] for i in range(len(pts) - 1)):
            raise _err(source, where, f"{pts!r} must be non-decreasing")
        if pts[0] == pts[-1]:
            raise _err(source, where, f"{pts!r} has zero width")
        a, b, c, d = (pts[0], pts[1], pts[1], pts[2]) if len(pts) == 3 else pts
        return Trapezoid(a * scale, b * scale, c * scale, d * scale)
    pairs = isinstance(pts, list) and len(pts) >= 2 and all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) for v in p) for p in pts)
    if not pairs:
        raise _err(source, where, f"{pts!r} must be 3 numbers (triangle), 4 numbers (trapezoid) "
                   "or a list of [x, membership] points")
    xs, mus = [p[0] for p in pts], [p[1] for p in pts]
    if not all(isfinite(v) for v in xs + mus):
        raise _err(source, where, f"the points {pts!r} must be finite numbers")
    if any(xs[i] >= xs[i + 1] for i in range(len(xs) - 1)):
        raise _err(source, where, f"the x of the points {pts!r} must be strictly increasing")
    if any(not 0.0 <= m <= 1.0 for m in mus):
        raise _err(source, where, f"memberships in {pts!r} must lie in [0, 1]")
    return PiecewiseLinear([x * scale for x in xs], mus)


def load_rule_base(path: str | Path | None = None) -> RuleBase:
    """Read and validate a rule file; ``None`` loads the packaged Table I reconstruction."""
    if path is None:
        source = DEFAULT_RULE_FILE
        text = resources.files(__package__).joinpath("data", DEFAULT_RULE_FILE).read_bytes()
    else:
        source = str(path)
        try:
            text = Path(path).read_bytes()
        except OSError as exc:
            raise RuleBaseError(f"{source}: cannot read the rule file ({exc.strerror})") from None
    try:
        doc = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RuleBaseError(f"{source}: not a valid TOML rule file ({exc})") from None
    for section in ("inputs", "outputs", "rules"):
        if not isinstance(doc.get(section), dict):
            raise _err(source, section, "section is missing")
    rules = doc["rules"]
    names: dict[str, str] = {}
    for role in ("block", "row"):
        name = rules.get(role)
        if name not in doc["inputs"]:
            raise _err(source, f"rules.{role}", f"{name!r} is not one of the inputs {sorted(doc['inputs'])}")
        names[role] = name
    col_names = [n for n in doc["inputs"] if n not in names.values()]
    if len(col_names) != 1:
        raise _err(source, "inputs", f"expected exactly three inputs, found {sorted(doc['inputs'])}")
    inputs = {n: _read_variable(source, f"inputs.{n}", doc["inputs"][n])
              for n in doc["inputs"]}
    block, row, column = inputs[names["block"]], inputs[names["row"]], inputs[col_names[0]]
    if rules.get("columns") != list(column.labels):
        raise _err(source, "rules.columns", f"{rules.get('columns')!r} must list the labels of "
                   f"{column.name} in order: {list(column.labels)}")
    out_names = rules.get("outputs")
    if not isinstance(out_names, list) or sorted(out_names) != sorted(doc["outputs"]):
        raise _err(source, "rules.outputs", f"{out_names!r} must list the outputs {sorted(doc['outputs'])}")
    outputs = tuple(_read_variable(source, f"outputs.{n}", doc["outputs"][n]) for n in out_names)
    for var in outputs:
        if var.lo != -var.hi:
            raise _err(source, f"outputs.{var.name}.range", "must be symmetric, [-r, r] (outputs are normalised)")
    cons = np.zeros((len(outputs), len(block.labels), len(row.labels), len(column.labels)), dtype=np.intp)
    for i, bl in enumerate(block.labels):
        table = rules.get(bl)
        if not isinstance(table, dict):
            raise _err(source, f"rules.{bl}", f"block for {block.name} = {bl} is missing")
        extra = sorted(set(table) - set(row.labels))
        if extra:
            raise _err(source, f"rules.{bl}.{extra[0]}",
                       f"{extra[0]!r} is not a label of {row.name} {list(row.labels)}")
        for j, rl in enumerate(row.labels):
            key = f"rules.{bl}.{rl}"
            cells = table.get(rl)
            if not (isinstance(cells, list) and len(cells) == len(column.labels)):
                raise _err(source, key, f"must be a list of {len(column.labels)} cells, one per {column.name} label")
            for k, cell in enumerate(cells):
                parts = cell.split("/") if isinstance(cell, str) else []
                if len(parts) != len(outputs):
                    raise _err(source, f"{key}[{k + 1}]", f"{cell!r} must look like "
                               + "/".join(f"<{o.name} label>" for o in outputs))
                for o, (var, label) in enumerate(zip(outputs, parts, strict=True)):
                    if label.strip() not in var.labels:
                        raise _err(source, f"{key}[{k + 1}]", f"{cell!r}: {label.strip()!r} is not a label of "
                                   f"{var.name} {list(var.labels)}")
                    cons[o, i, j, k] = var.labels.index(label.strip())
    points = doc.get("inference", {}).get("output_points", 401)
    if not (isinstance(points, int) and 11 <= points <= MAX_OUTPUT_POINTS and points % 2 == 1):
        raise _err(source, "inference.output_points", f"{points!r} must be an odd integer from 11 to "
                   f"{MAX_OUTPUT_POINTS}")
    implication = doc.get("inference", {}).get("implication", "min")
    if implication not in IMPLICATIONS:
        raise _err(source, "inference.implication", f"{implication!r} must be one of {', '.join(IMPLICATIONS)}")
    return RuleBase(source, block, row, column, outputs, cons, points, implication)


class FuzzyEngine:
    """Evaluates a :class:`RuleBase`; precomputes the output grid and membership curves."""

    def __init__(self, rule_base: RuleBase):
        self.rule_base = rule_base
        rb = rule_base
        self._grids: list[npt.NDArray[np.float64]] = []
        self._curves: list[npt.NDArray[np.float64]] = []
        self._cons: list[npt.NDArray[np.intp]] = []
        for o, var in enumerate(rb.outputs):
            half = np.linspace(0.0, var.hi, (rb.output_points + 1) // 2)
            grid = np.concatenate((-half[:0:-1], half))          # exactly antisymmetric
            self._grids.append(half[1:])
            self._curves.append(var.curves(grid))                # (n_labels, n_points)
            self._cons.append(rb.consequents[o].ravel())
        self._n_labels = [len(v.labels) for v in rb.outputs]

    def infer(self, block_value: float, row_value: float, column_value: float) -> tuple[float, ...]:
        """Crisp outputs for crisp inputs (block, row, column in SI units)."""
        rb = self.rule_base
        strength = np.minimum(np.minimum(rb.block.memberships(block_value)[:, None, None],
                                         rb.row.memberships(row_value)[None, :, None]),
                              rb.column.memberships(column_value)[None, None, :]).ravel()
        result = []
        for cons, curves, half, n in zip(self._cons, self._curves, self._grids, self._n_labels, strict=True):
            level = np.zeros(n)
            np.maximum.at(level, cons, strength)
            shaped = np.minimum(level[:, None], curves) if rb.implication == "min" else level[:, None] * curves
            agg = shaped.max(axis=0)
            m = agg.size // 2
            pos, neg = agg[m + 1:], agg[m - 1::-1]
            area = float(agg[m]) + float(np.sum(pos + neg))
            if not area > 0.0:
                raise RuleBaseError(f"{rb.source}: no rule fires for inputs ({block_value!r}, {row_value!r}, "
                                    f"{column_value!r}); the rule system is probably too sparse")
            # centre of gravity, summed over mirrored pairs so that mirrored inputs give exactly -output
            result.append(float(np.dot(half, pos - neg)) / area)
        return tuple(result)
