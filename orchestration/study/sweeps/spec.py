"""The sweep specification (a TOML file): base system, run length, axes, and how axes combine.

```toml
[sweep]
name = "montecarlo"          # optional; default: the file's stem
system = "my_system.ssp"     # optional SSP file/folder, relative to this file; default: Section V
t_end = 45.0                 # optional; default: the system's stop time
coupling = "sampled"         # or "jacobi"
combine = "zip"              # "product" (default), "zip", or groups: [["a"], ["b", "c"]]
seed = 2024                  # default seed of the random axes (each axis draws its own stream)

[fixed]                      # settings of every run (same names as axes, one value each)
"KinematicCompensator.noise" = true

[axes]                       # one column of the table each, in this order
"KinematicCompensator.seed" = { range = { start = 1, stop = 40 } }
plant_mass_scale = { random = { distribution = "uniform", low = 0.8, high = 1.2, n = 40 } }
"DynamicController.K_s1" = [5.0, 10.0, 20.0]
```

An axis name is either ``Component.parameter`` (any parameter of the component's kind in
``components/configure.py`` except ``sample_period``) or one of :data:`DERIVED` (rates,
plant-mass factors, gain pairs). Type errors, unknown keys and empty axes are rejected
here (:class:`BadUsageError` naming the key); a value of the right type that a component
refuses (a negative mass) is a failed run, not a bad spec.
"""

import hashlib
import itertools
import json
import math
import tomllib
import zlib
from dataclasses import dataclass, replace
from math import radians
from pathlib import Path
from typing import Any, Callable, NoReturn

import numpy as np

from ...components.errors import TriwheelError
from ...core.couplings import COUPLINGS
from ...core.errors import BadValueError, CosimError
from ...core.files import read_bounded
from ...core.system import whole_steps
from ...core.values import coerce
from ..errors import BadUsageError
from ..section_v.models import defaults, parameter_types
from ..section_v.run import DEFAULT_RECORD_INTERVAL, check_duration
from ..section_v.scenario import COMPENSATOR, CONTROLLER, PLANT, load, section_v_path

#: Most runs one sweep may hold (each axis, and all axes combined): a bigger spec is almost surely a
#: typo (a step of 1e-9), and its points alone would exhaust the memory before the first run.
MAX_RUNS = 100_000
#: The largest spec file read [bytes].
MAX_SPEC_BYTES = 1 << 20

#: Plant masses that a plant-uncertainty axis scales (the inertias I_1..I_m derive from them).
PLANT_MASSES = ("m_p", "m_p_edge", "m_w", "m_w_rim")


@dataclass(frozen=True)
class Derived:
    """A named axis that is not one parameter: what it sets and how.

    ``how``: "set" (the value, converted by ``convert``, to each target), "scale" (the base
    value times the axis value), "rate" (step size and sample_period of the component = 1/value).
    """

    how: str
    targets: tuple          # (component, parameter) pairs
    text: str
    convert: Callable[[Any], Any] | None = None


DERIVED = {
    "compensator_rate_hz": Derived("rate", ((COMPENSATOR, "sample_period"),),
                                   "compensator sample rate [Hz]: step size and sample_period"),
    "controller_rate_hz": Derived("rate", ((CONTROLLER, "sample_period"),),
                                  "controller sample rate [Hz]: step size and sample_period"),
    "plant_mass_scale": Derived("scale", tuple((PLANT, m) for m in PLANT_MASSES),
                                "factor on all four plant masses (true plant only; the controller keeps its "
                                "nominal Theta_hat(0))"),
    **{f"plant_{m}_scale": Derived("scale", ((PLANT, m),), f"factor on the plant's {m} alone") for m in PLANT_MASSES},
    "K_s": Derived("set", ((CONTROLLER, "K_s1"), (CONTROLLER, "K_s2")), "both sliding gains K_s1 = K_s2"),
    "Lambda": Derived("set", ((CONTROLLER, "Lambda1"), (CONTROLLER, "Lambda2")), "both slopes Lambda1 = Lambda2"),
    "Gamma_scale": Derived("scale", tuple((CONTROLLER, f"Gamma{i}") for i in range(1, 5)),
                           "factor on the four adaptation gains Gamma1..4"),
    "initial_heading_deg": Derived("set", ((PLANT, "theta0"),), "initial heading of the plant [deg]", radians),
}

SWEEP_KEYS = ("name", "system", "t_end", "coupling", "combine", "seed", "record_interval", "description")
DISTRIBUTIONS = {"uniform": ("low", "high"), "loguniform": ("low", "high"), "normal": ("mean", "std"),
                 "integers": ("low", "high")}
#: Relative tolerance for "this range's stop lies on its grid".
RANGE_TOLERANCE = 1e-9
#: Relative tolerance of "a rate's period is a whole number of base steps": looser than a step's
#: (timegrid.STEP_RATIO_TOLERANCE, 1e-9) because a rate is typed in Hz, e.g. 33.33333 for 30 ms,
#: and the period is then snapped to the whole number of base steps (build_system).
RATE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Axis:
    """One axis: its name (the table column), its values, and whether they were drawn at random."""

    name: str
    values: tuple
    random: bool = False


@dataclass(frozen=True)
class Point:
    """One run of the sweep: its index (the table's row order) and its axis values."""

    index: int
    values: dict


@dataclass(frozen=True)
class SweepSpec:
    """A parsed SPEC: everything needed to list the runs and build each run's system."""

    path: Path
    name: str
    description: str
    system: object              # triwheel.core.system.System
    t_end: float
    coupling: str
    record_interval: float
    fixed: dict                 # setting name -> value
    axes: tuple                 # Axis, in file order
    groups: tuple               # tuples of axis names: zipped within, product across
    points: tuple               # Point, by index

    @property
    def axis_names(self):
        return tuple(a.name for a in self.axes)

    def system_for(self, point: Point):
        """The system of one run: the base system with the fixed settings and the point's values."""
        return build_system(self.system, {**self.fixed, **point.values}, self.t_end)

    def warnings(self) -> list[str]:
        """What in the spec has no effect: a seed axis while the sensor noise is off in every run."""
        from ..section_v.scenario import SEED_PARAMETER, noise_on
        seed = ".".join(SEED_PARAMETER)
        if seed in self.axis_names and not any(noise_on(self.system_for(p)) for p in self.points):
            return [f"axis {seed} has no effect: sensor noise is off in every run (add "
                    f"\"{SEED_PARAMETER[0]}.noise\" = true under [fixed])"]
        return []

    def digest(self) -> str:
        """SHA-256 of what the runs are (systems, run length, coupling): same digest, same table."""
        h = hashlib.sha256()
        h.update(json.dumps([self.t_end, self.coupling, self.record_interval], sort_keys=True).encode())
        for p in self.points:
            s = self.system_for(p)
            h.update(json.dumps([p.index, p.values, [(c.name, c.step_size, c.parameters, Path(c.source).name)
                                                    for c in s.components]], sort_keys=True, default=repr).encode())
        return h.hexdigest()


# -- values and their types --------------------------------------------------------

def _fail(where: str, message: str) -> NoReturn:
    raise BadUsageError(f"{where}: {message}")


def _unquoted(table, system, where):
    """TOML reads an unquoted Plant.m_p = ... as a table Plant = {m_p = ...}: say so."""
    names = {c.name for c in system.components}
    for key, value in table.items():
        if key in names and isinstance(value, dict):
            inner = next(iter(value), "parameter")
            _fail(f"{where}.{key}", f"quote dotted names: write \"{key}.{inner}\" = ... "
                                    f"(TOML reads {key}.{inner} = ... as a table {key!r})")


def _axis_type(name, system, where):
    """FMI type of the values of axis/setting ``name`` ('Real', 'Integer', 'Boolean', 'String')."""
    if name in DERIVED:
        for target in DERIVED[name].targets:
            comp = target[0]
            if comp not in {c.name for c in system.components}:
                _fail(where, f"axis {name!r} needs a component {comp!r}, which system {system.name} lacks")
        return "Real"
    comp, dot, param = name.partition(".")
    if not dot:
        _fail(where, f"unknown axis {name!r} (expected Component.parameter or one of: {', '.join(DERIVED)})")
    kinds = {c.name: c.kind for c in system.components}
    if comp not in kinds:
        _fail(where, f"unknown axis {name!r}: no component {comp!r} (components: {', '.join(kinds)})")
    specs = parameter_types(kinds[comp])
    if param not in specs:
        _fail(where, f"unknown axis {name!r}: {comp} has no parameter {param!r} "
                     f"(parameters: {', '.join(specs) or 'none known'})")
    if param == "sample_period":
        rate = "compensator_rate_hz" if comp == COMPENSATOR else "controller_rate_hz"
        _fail(where, f"axis {name!r}: a sample period must equal the component's step size; use {rate!r}")
    return specs[param]


def _typed(value, type_name, where):
    """``value`` (a TOML value, never text for a number or a flag) as the type, or a BadUsageError."""
    if not (isinstance(value, str) and type_name != "String"):
        try:
            return coerce(value, type_name, where)
        except BadValueError as exc:
            raise BadUsageError(str(exc)) from None
    _fail(where, f"{value!r} is not {_ARTICLE[type_name]}")


_ARTICLE = {"Real": "a Real", "Integer": "an Integer", "Boolean": "a Boolean", "String": "a String"}


def _check_rate(name, value, system, where):
    comp = DERIVED[name].targets[0][0]
    if not value > 0:
        _fail(where, f"{value!r} Hz must be > 0")
    period, base = 1.0 / value, system.base_step
    n = round(period / base)
    if n < 1 or abs(n * base - period) > RATE_TOLERANCE * period:
        _fail(where, f"{value!r} Hz gives a {comp} step of {period!r} s, not a whole multiple of the "
                     f"{base!r} s base step")


# -- axis value lists ----------------------------------------------------------------

def _number(table, key, where, integer=False):
    if key not in table:
        _fail(where, f"missing key {key!r}")
    return _typed(table[key], "Integer" if integer else "Real", f"{where}.{key}")


def _only(table, allowed, where):
    if not isinstance(table, dict):
        _fail(where, f"expected a table, got {table!r}")
    for key in table:
        if key not in allowed:
            _fail(f"{where}.{key}", f"unknown key {key!r} (expected: {', '.join(allowed)})")


def _check_size(count, where):
    if count > MAX_RUNS:
        _fail(where, f"{count} runs: more than the limit of {MAX_RUNS} runs a sweep may hold "
                     "(MAX_RUNS; split the sweep, or check the step)")


def _range_values(table, type_name, where):
    _only(table, ("start", "stop", "step", "num"), where)
    integer = type_name == "Integer"
    start, stop = _number(table, "start", where, integer), _number(table, "stop", where, integer)
    if "num" in table:
        if "step" in table:
            _fail(where, "give step or num, not both")
        num = _number(table, "num", where, integer=True)
        if num < 1:
            _fail(f"{where}.num", f"{num!r} must be >= 1 (an empty axis)")
        if integer:
            _fail(where, "num is for Real axes; an Integer range takes a step")
        _check_size(num, f"{where}.num")
        return [float(v) for v in np.linspace(start, stop, num)]
    step = _number(table, "step", where, integer) if "step" in table else (1 if integer else None)
    if step is None:
        _fail(where, "a Real range needs step or num")
    if not step > 0:
        _fail(f"{where}.step", f"{step!r} must be > 0")
    ratio = (stop - start) / step
    if not math.isfinite(ratio):
        _fail(where, f"start {start!r}, stop {stop!r}, step {step!r}: not a finite number of runs")
    _check_size(ratio, where)
    count = math.floor(ratio * (1 + RANGE_TOLERANCE) + RANGE_TOLERANCE) + 1
    if count < 1:
        _fail(where, f"empty axis: stop {stop!r} < start {start!r}")
    _check_size(count, where)
    if integer:
        return [start + k * step for k in range(count)]
    return [round(start + k * step, 12) for k in range(count)]


def _random_values(table, type_name, where, name, default_seed):
    _only(table, ("distribution", "n", "seed", "low", "high", "mean", "std"), where)
    dist = table.get("distribution", "uniform")
    if dist not in DISTRIBUTIONS:
        _fail(f"{where}.distribution", f"{dist!r} is not one of {', '.join(DISTRIBUTIONS)}")
    for key in ("low", "high", "mean", "std"):
        if key in table and key not in DISTRIBUTIONS[dist]:
            _fail(f"{where}.{key}", f"not a parameter of the {dist!r} distribution "
                                    f"(it takes {', '.join(DISTRIBUTIONS[dist])})")
    if type_name not in ("Real", "Integer"):
        _fail(where, f"random values need a numeric axis; {name!r} is {type_name}")
    if (type_name == "Integer") != (dist == "integers"):
        hint = "use integers" if type_name == "Integer" else "integers is for Integer axes"
        _fail(f"{where}.distribution", f"{dist!r} does not fit the {type_name} axis {name!r} ({hint})")
    n = _number(table, "n", where, integer=True)
    if n < 1:
        _fail(f"{where}.n", f"{n!r} must be >= 1 (an empty axis)")
    _check_size(n, f"{where}.n")
    a, b = (_number(table, k, where, integer=dist == "integers") for k in DISTRIBUTIONS[dist])
    seed = _number(table, "seed", where, integer=True) if "seed" in table else None
    if seed is not None and seed < 0:
        _fail(f"{where}.seed", f"{seed!r} must be >= 0")
    # an axis without its own seed draws from (sweep seed, its name): independent streams per axis
    rng = np.random.default_rng(seed if seed is not None else [default_seed, zlib.crc32(name.encode())])
    if dist == "uniform":
        if not b > a:
            _fail(where, f"high {b!r} must be > low {a!r}")
        values = rng.uniform(a, b, n)
    elif dist == "loguniform":
        if not (b > a > 0):
            _fail(where, f"need 0 < low < high, got low {a!r}, high {b!r}")
        values = np.exp(rng.uniform(math.log(a), math.log(b), n))
    elif dist == "normal":
        if not b > 0:
            _fail(f"{where}.std", f"{b!r} must be > 0")
        values = rng.normal(a, b, n)
    else:
        if not b >= a:
            _fail(where, f"high {b!r} must be >= low {a!r}")
        return [int(v) for v in rng.integers(a, b, n, endpoint=True)]
    return [float(v) for v in values]


def _axis(name, entry, system, where, default_seed):
    type_name = _axis_type(name, system, where)
    random = False
    if isinstance(entry, list):
        raw = entry
    elif isinstance(entry, dict):
        _only(entry, ("values", "range", "random"), where)
        given = [k for k in ("values", "range", "random") if k in entry]
        if len(given) != 1:
            _fail(where, "give exactly one of values, range, random")
        kind = given[0]
        if kind == "values":
            raw = entry["values"]
            if not isinstance(raw, list):
                _fail(f"{where}.values", f"expected a list, got {raw!r}")
        elif kind == "range":
            raw = _range_values(entry["range"], type_name, f"{where}.range")
        else:
            raw = _random_values(entry["random"], type_name, f"{where}.random", name, default_seed)
            random = True
    else:
        _fail(where, f"expected a list of values or a table (values, range, random), got {entry!r}")
    if not raw:
        _fail(where, "empty axis")
    values = tuple(_typed(v, type_name, f"{where}[{i}]") for i, v in enumerate(raw))
    if name in DERIVED and DERIVED[name].how == "rate":
        for i, v in enumerate(values):
            _check_rate(name, v, system, f"{where}[{i}]")
    return Axis(name, values, random)


# -- building a run's system ---------------------------------------------------------

def _targets(name):
    """(how, [(component, parameter)]) that a setting writes."""
    if name in DERIVED:
        d = DERIVED[name]
        return d.how, list(d.targets)
    comp, _, param = name.partition(".")
    return "set", [(comp, param)]


def _check_conflicts(names, where):
    owner: dict[tuple[str, str], str] = {}
    for name in names:
        how, targets = _targets(name)
        if how == "scale":
            continue                # factors compose: they multiply the value set by the others
        for t in targets:
            if t in owner:
                _fail(where, f"{owner[t]!r} and {name!r} both set {t[0]}.{t[1]}")
            owner[t] = name


def build_system(base, settings: dict, t_end: float):
    """``base`` with ``settings`` ({axis name: value}) applied and the stop time set to ``t_end``.

    Direct settings first, then the factors of the scale axes on the resulting values (the
    base system's binding or the parameter's default when nothing set it).
    """
    overrides: dict[str, dict[str, Any]] = {}
    steps: dict[str, float] = {}
    scales: list = []
    for name, value in settings.items():
        how, targets = _targets(name)
        if how == "scale":
            scales.append((targets, value))
        elif how == "rate":
            comp = targets[0][0]
            n = round(1.0 / value / base.base_step)
            period = n * base.base_step
            steps[comp] = period
            overrides.setdefault(comp, {})["sample_period"] = period
        else:
            convert = DERIVED[name].convert if name in DERIVED else None
            for comp, param in targets:
                overrides.setdefault(comp, {})[param] = convert(value) if convert is not None else value
    kinds = {c.name: c for c in base.components}
    for targets, factor in scales:
        for comp, param in targets:
            current = overrides.get(comp, {}).get(param)
            if current is None:
                current = kinds[comp].parameters.get(param, defaults(kinds[comp].kind).get(param))
            overrides.setdefault(comp, {})[param] = float(current) * factor
    system = base.with_parameters(overrides).with_step_sizes(steps) if steps else base.with_parameters(overrides)
    return replace(system, stop_time=t_end)


# -- the file ------------------------------------------------------------------------

def _groups(combine, names, where):
    if combine == "product":
        return tuple((n,) for n in names)
    if combine == "zip":
        return (tuple(names),)
    if not (isinstance(combine, list) and all(isinstance(g, list) and g for g in combine)):
        _fail(where, f"{combine!r}: expected \"product\", \"zip\" or a list of axis-name lists")
    seen = []
    for g in combine:
        for n in g:
            if n not in names:
                _fail(where, f"{n!r} is not an axis (axes: {', '.join(names)})")
            if n in seen:
                _fail(where, f"axis {n!r} is in two groups")
            seen.append(n)
    missing = [n for n in names if n not in seen]
    if missing:
        _fail(where, f"axis {missing[0]!r} is in no group")
    return tuple(tuple(g) for g in combine)


def _points(axes, groups, where):
    by_name = {a.name: a for a in axes}
    blocks = []
    for g in groups:
        lengths = {n: len(by_name[n].values) for n in g}
        if len(set(lengths.values())) > 1:
            _fail(where, "zipped axes differ in length: " + ", ".join(f"{n} ({k})" for n, k in lengths.items()))
        blocks.append([{n: by_name[n].values[i] for n in g} for i in range(len(by_name[g[0]].values))])
    _check_size(math.prod(len(b) for b in blocks), where)
    points = []
    for i, combo in enumerate(itertools.product(*blocks)):
        merged = {}
        for part in combo:
            merged.update(part)
        points.append(Point(i, {a.name: merged[a.name] for a in axes}))    # columns in file order
    return tuple(points)


def builtin_specs() -> dict:
    """The example specs shipped with triwheel (``sweeps/examples``): {stem: path}."""
    from importlib import resources
    folder = resources.files(__package__).joinpath("examples")
    return {p.name[:-5]: p for p in folder.iterdir() if p.name.endswith(".toml")}


def resolve_spec_path(text) -> Path:
    """A SPEC argument as a file: the path itself, or the name of a shipped example spec."""
    path = Path(text)
    if path.is_file():
        return path
    shipped = builtin_specs()
    name = path.name[:-5] if path.name.endswith(".toml") else path.name
    if not path.exists() and len(path.parts) == 1 and name in shipped:
        return Path(str(shipped[name]))
    if path.exists():
        raise BadUsageError(f"{path}: not a file")
    raise BadUsageError(f"{path}: spec file not found (shipped specs: {', '.join(sorted(shipped))})")


def read_spec(path) -> SweepSpec:
    """Parse and check a SPEC file; :class:`BadUsageError` names the offending key."""
    path = resolve_spec_path(path)
    data = read_bounded(path, MAX_SPEC_BYTES, "sweep spec", error=BadUsageError)
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise BadUsageError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise BadUsageError(f"{path}: not UTF-8 text: {exc}") from None
    except RecursionError:
        raise BadUsageError(f"{path}: nested too deeply to be a sweep spec") from None
    return parse_spec(doc, path)


def parse_spec(doc: dict, path=Path("<spec>")) -> SweepSpec:
    """A SweepSpec from a parsed TOML document (``path``: for messages and relative system paths)."""
    path = Path(path)
    w = str(path)
    for key in doc:
        if key not in ("sweep", "fixed", "axes"):
            _fail(f"{w}: {key}", f"unknown table {key!r} (expected sweep, fixed, axes)")
    sweep = doc.get("sweep", {})
    _only(sweep, SWEEP_KEYS, f"{w}: sweep")
    name = sweep.get("name", path.stem)
    description = sweep.get("description", "")
    for key, value in (("name", name), ("description", description)):
        if not isinstance(value, str):
            _fail(f"{w}: sweep.{key}", f"{value!r} is not a string")
    if "system" in sweep:
        if not isinstance(sweep["system"], str):
            _fail(f"{w}: sweep.system", f"{sweep['system']!r} is not a string")
        sys_path = Path(sweep["system"]).expanduser()
        if not sys_path.is_absolute():
            sys_path = path.parent / sys_path
    else:
        sys_path = section_v_path()
    try:
        system, _ = load(sys_path)
    except (TriwheelError, CosimError) as exc:
        raise BadUsageError(f"{w}: sweep.system: {exc}") from None
    t_end = _typed(sweep["t_end"], "Real", f"{w}: sweep.t_end") if "t_end" in sweep else system.stop_time
    t_end = check_duration(t_end, system.start_time, f"{w}: sweep.t_end")
    if whole_steps(t_end - system.start_time, system.base_step) is None:
        _fail(f"{w}: sweep.t_end", f"{t_end!r} s is not a whole number of base steps {system.base_step!r} s")
    coupling = sweep.get("coupling", "sampled")
    if coupling not in COUPLINGS:
        _fail(f"{w}: sweep.coupling", f"{coupling!r} is not one of {', '.join(COUPLINGS)}")
    record = _typed(sweep.get("record_interval", DEFAULT_RECORD_INTERVAL), "Real", f"{w}: sweep.record_interval")
    if whole_steps(record, system.base_step) is None:
        _fail(f"{w}: sweep.record_interval", f"{record!r} s is not a whole multiple of the base step "
                                             f"{system.base_step!r} s")
    default_seed = _typed(sweep.get("seed", 0), "Integer", f"{w}: sweep.seed")
    if default_seed < 0:
        _fail(f"{w}: sweep.seed", f"{default_seed!r} must be >= 0")

    fixed_doc = doc.get("fixed", {})
    if not isinstance(fixed_doc, dict):
        _fail(f"{w}: fixed", f"expected a table, got {fixed_doc!r}")
    _unquoted(fixed_doc, system, f"{w}: fixed")
    fixed = {}
    for key, value in fixed_doc.items():
        where = f"{w}: fixed.{key}"
        fixed[key] = _typed(value, _axis_type(key, system, where), where)
        if key in DERIVED and DERIVED[key].how == "rate":
            _check_rate(key, fixed[key], system, where)

    axes_doc = doc.get("axes")
    if axes_doc is None:
        _fail(f"{w}: axes", "missing: a sweep needs at least one axis")
    if not isinstance(axes_doc, dict) or not axes_doc:
        _fail(f"{w}: axes", "expected a table with at least one axis")
    _unquoted(axes_doc, system, f"{w}: axes")
    axes = tuple(_axis(n, e, system, f"{w}: axes.{n}", default_seed) for n, e in axes_doc.items())
    names = [a.name for a in axes]
    for n in names:
        if n in fixed:
            _fail(f"{w}: fixed.{n}", f"{n!r} is also an axis")
    _check_conflicts(list(fixed) + names, f"{w}: axes")
    groups = _groups(sweep.get("combine", "product"), names, f"{w}: sweep.combine")
    points = _points(axes, groups, f"{w}: sweep.combine")
    return SweepSpec(path, name, description, system, float(t_end), coupling, record, fixed, axes, groups, points)
