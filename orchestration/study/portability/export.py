"""``triwheel export``: a portable bundle of a system for other co-simulation tools.

The bundle (``--out``) holds

- ``fmus/*.fmu``: the FMUs the system uses,
- ``<system>.ssp``: the SSP archive (``SystemStructure.ssd`` plus the FMUs under
  ``resources/``), written by :mod:`.ssp`: component step sizes as ``osp:StepSizeHint``,
  the base step as ``osp:FixedStepAlgorithm baseStepSize``, parameters as one inline
  ``ssv:ParameterSet`` per component, all named ``parameters`` (Ecos applies a set only
  when it is named at init; libcosim applies the first one it finds),
- ``OspSystemStructure.xml``: the same system in libcosim's own format
  (``Simulator stepSize``, ``InitialValues``, ``BaseStepSize``),
- ``run_engine.py``: runs the bundle in libcosim or Ecos and writes ``results.csv`` with
  the columns of ``triwheel run``,
- ``README.md``: how to run it in libcosim, Ecos and FMPy, and the environment a
  non-Python host needs.

What the engines need and this writer does (measured with libcosimpy 0.0.6 and
ecospy 0.7.2): the prefixes ``ssd:``, ``ssc:``, ``ssv:``, ``osp:`` declared on the
root (both match them literally); a connector with its type for every connected
variable (types and causalities taken from the FMUs' model descriptions); a base
step (libcosim crashes without one); parameter values of the FMU's declared type.
"""

import shutil
import string
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

from ...core.errors import BadSystemError
from ...core.fmi import FmuLibrary, load_fmus
from ...core.osp import OSP_NAME, osp_system_structure
from ...core.ssp import BASE_UNITS, connected_connectors, write_ssp
from ...core.system import System
from ...core.values import coerce
from ..outputs import safe_name, write_text
from ..section_v.run import fmu_library
from . import hostenv

RUNNER = "run_engine.py"
#: The bundle's copy of ``hostenv`` (no triwheel needed to run it).
HOST_ENV = "host_env.py"


#: The bundle README's requirements, for FMUs that run in the host's Python or carry their own.
ORDINARY_REQUIREMENTS = """The FMUs run Python code: in a Python host (libcosimpy, ecospy, FMPy) in that interpreter,
Python 3.11, 3.12 or 3.13 with numpy >= 2.0 (and scipy >= 1.13 for the compensator); in a C or
C++ host in an installed Python of those versions that the FMU finds itself (below). If
something is missing, the FMU's log says what at fmi2Instantiate."""
STANDALONE_REQUIREMENTS = """Standalone FMUs: each carries the Python interpreter and the packages it runs
with, and runs on Linux x86-64 where no Python is installed: in a C or C++ host it starts the
interpreter it carries; in a Python host of the same Python version it runs in the host's
interpreter (with the packages it carries where the host lacks them); in a Python host of
another version each instance runs in a process of its own (one round trip per FMI call)."""


def carries_python(fmu: Path) -> bool:
    """True for a standalone FMU (it carries an interpreter: ``triwheel build --standalone``)."""
    import zipfile
    with zipfile.ZipFile(fmu) as z:
        return any(n.startswith("binaries/linux64/python/lib/libpython") for n in z.namelist())


@dataclass
class Bundle:
    """Paths of what :func:`export_bundle` wrote."""

    out_dir: Path
    ssp: Path
    osp: Path
    fmus: dict          # component -> FMU path inside the bundle
    runner: Path
    readme: Path
    system: System      # the exported system (parameters cast to the FMUs' types)


@dataclass(frozen=True)
class _Facts:
    """What the export reads from the model descriptions of a system's FMUs."""

    paths: dict           # component -> FMU path
    variables: dict       # component -> {variable: (causality, type)}
    units: dict           # component -> {variable: unit name}
    definitions: dict     # unit name -> {base unit: exponent, "factor": f, "offset": o}
    any_step: dict        # component -> the FMU takes any communication step


def _fmu_facts(system: System, library: FmuLibrary) -> _Facts:
    paths, variables, units, definitions, any_step = {}, {}, {}, {}, {}
    fmus = load_fmus(system, library)
    for c in system.components:
        fmu = fmus[c.name]
        md = fmu.md
        paths[c.name] = fmu.path
        variables[c.name] = {v.name: (v.causality, v.type) for v in md.modelVariables}
        units[c.name] = {v.name: v.unit for v in md.modelVariables if v.unit}
        for u in md.unitDefinitions:
            b = u.baseUnit
            definitions[u.name] = {k: getattr(b, k) for k in (*BASE_UNITS, "factor", "offset")} if b else {}
        any_step[c.name] = bool(md.coSimulation.canHandleVariableCommunicationStepSize)
    return _Facts(paths, variables, units, definitions, any_step)


def at_base_step(system: System, any_step: dict) -> System:
    """Every component that takes any communication step communicates at the base step.

    A sampled FMU still samples at its own period (its ``sample_period`` parameter), but its
    new outputs reach the others one base step after it computed them, not one of its own
    periods: in an engine that moves values only between steps (libcosim, FMPy's SSP master),
    that is the smallest delay the coupling can add (docs/coupling.md).
    """
    return system.with_step_sizes({c.name: system.base_step for c in system.components if any_step[c.name]})


def _typed_system(system: System, variables: dict) -> System:
    """The system with every parameter checked against its FMU and given the declared type."""
    comps = []
    for c in system.components:
        params = {}
        for name, value in c.parameters.items():
            causality, vtype = variables[c.name].get(name, (None, None))
            if causality != "parameter":
                raise BadSystemError(f"{system.origin}: component {c.name}: its FMU has no parameter {name!r}")
            params[name] = coerce(value, vtype, f"{system.origin}: {c.name}.{name}")
        comps.append(replace(c, parameters=params))
    return replace(system, components=tuple(comps))


def _connectors(system: System, variables: dict, declared: dict | None) -> dict:
    """A connector for every input and output of every FMU (engines such as FMPy's SSP master
    record only connectors), checked against the connections."""
    out = {c.name: dict((declared or {}).get(c.name, {})) for c in system.components}
    for comp, names in variables.items():
        for var, (causality, vtype) in names.items():
            if causality in ("input", "output"):
                out[comp].setdefault(var, (causality, vtype))
    for comp, decl in connected_connectors(system).items():
        for var, (kind, _) in decl.items():
            causality, vtype = variables[comp].get(var, (None, None))
            if causality is None:
                raise BadSystemError(f"{system.origin}: component {comp}: its FMU has no variable {var!r}")
            if causality != kind:
                raise BadSystemError(f"{system.origin}: {comp}.{var} is connected as an {kind} "
                                     f"but its FMU declares it {causality}")
            out[comp][var] = (kind, vtype)
    for conn in system.connections:
        a = out[conn.start_component][conn.start_variable][1]
        b = out[conn.end_component][conn.end_variable][1]
        if a != b:
            raise BadSystemError(f"{system.origin}: connection {conn}: type mismatch ({a} -> {b})")
    return out


def _readme(system: System, ssp_name: str, fmus: dict, exact_rates: bool) -> str:
    """The bundle's README: what is in it and how to run it, nothing of the exporting machine."""
    template = string.Template(resources.files(__package__).joinpath("bundle", "README.template.md")
                               .read_text(encoding="utf-8"))
    factors = system.step_factors()
    rates = "\n".join(f"| {c.name} | `fmus/{Path(fmus[c.name]).name}` | {c.step_size!r} s (x{factors[c.name]}) | "
                      + (", ".join(f"`{k}={v!r}`" for k, v in c.parameters.items()) or "defaults") + " |"
                      for c in system.components)
    if exact_rates:
        note = ("Each FMU communicates at its own step size. An engine that moves values only between "
                "steps delays each FMU's outputs by one of its steps.")
    else:
        note = ("Every FMU that takes any step communicates at the base step; the sampled ones still "
                "sample at their own period (their `sample_period` parameter) and hold their outputs "
                "in between, so an engine adds one base step of delay, not one of their periods.")
    plant = min(system.components, key=lambda c: c.step_size)     # the FMPy example: the fastest FMU
    from .compare import steering_time_constant
    standalone = all(carries_python(Path(p)) for p in fmus.values())
    return template.substitute(
        tau_ms=f"{steering_time_constant(system) * 1e3:.3g}",
        requirements=STANDALONE_REQUIREMENTS if standalone else ORDINARY_REQUIREMENTS,
        name=system.name, ssp=ssp_name, base_step=repr(system.base_step),
        stop=repr(system.stop_time) if system.stop_time is not None else "(none)", rates=rates,
        rates_note=note, plant_fmu=f"fmus/{Path(fmus[plant.name]).name}", plant_step=repr(plant.step_size))


def export_bundle(system: System, out_dir, library: FmuLibrary | None = None, connectors: dict | None = None,
                  exact_rates: bool = False, parameter_files: bool = False) -> Bundle:
    """Write the portable bundle of ``system`` (whose FMU sources are files) into ``out_dir``, a
    folder the caller owns (``outputs.results_folder``); nothing is written outside it.

    By default every FMU that takes any step communicates at the base step (:func:`at_base_step`);
    ``exact_rates`` keeps each at its own step size. ``parameter_files``: the parameter bindings as
    one ``.ssv`` file per component in the archive instead of inline parameter sets."""
    out_dir = Path(out_dir)
    facts = _fmu_facts(system, library or fmu_library())
    paths, variables = facts.paths, facts.variables
    system = _typed_system(system, variables)
    if not exact_rates:
        system = at_base_step(system, facts.any_step)
    decl = {comp: {name: (*kt, facts.units[comp].get(name)) for name, kt in d.items()}
            for comp, d in _connectors(system, variables, connectors).items()}
    names: dict = {}
    for path in paths.values():
        name = safe_name(path.stem, "fmu") + ".fmu"
        other = names.setdefault(name, path)
        if other.resolve() != path.resolve():
            raise BadSystemError(f"{system.origin}: two different FMUs are named {name} ({other}, {path})")
    (out_dir / "fmus").mkdir(parents=True, exist_ok=True)
    copied = {}
    for name, path in names.items():
        shutil.copyfile(path, out_dir / "fmus" / name)
        copied[path.resolve()] = out_dir / "fmus" / name
    fmus = {comp: copied[path.resolve()] for comp, path in paths.items()}
    ssp = write_ssp(system, out_dir / f"{safe_name(system.name)}.ssp", fmus, decl, units=facts.definitions,
                    parameter_files=parameter_files)
    osp = out_dir / OSP_NAME
    osp.write_bytes(osp_system_structure(system, {c: f"fmus/{p.name}" for c, p in fmus.items()}, variables))
    runner = out_dir / RUNNER
    runner.write_bytes(resources.files(__package__).joinpath("bundle", RUNNER).read_bytes())
    runner.chmod(0o755)
    (out_dir / HOST_ENV).write_bytes(Path(hostenv.__file__).read_bytes())   # standard library only
    readme = out_dir / "README.md"
    write_text(readme, _readme(system, ssp.name, fmus, exact_rates))
    return Bundle(out_dir, ssp, osp, fmus, runner, readme, system)
