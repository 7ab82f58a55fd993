"""The Python API: what a script or a notebook needs, re-exported by the ``triwheel`` package.

>>> import triwheel
>>> result = triwheel.simulate(t_end=2)                       # doctest: +SKIP
>>> result.summary["status"], result.results["time"][-1]     # doctest: +SKIP
('ok', 2.0)

Nothing is written unless ``out`` is given; errors in the input raise (``BadSystemError``,
``BadUsageError``, ``ParameterError`` ...), a run that fails returns its result with
``summary["status"] == "failed"`` and the rows up to the failure.
"""

from pathlib import Path

from ..core.system import System
from ..core.values import coerce
from .errors import BadUsageError
from .outputs import results_folder
from .section_v.scenario import DEFAULT_RECORD_INTERVAL, NOISE_PARAMETER, SEED_PARAMETER, load

__all__ = ["build_fmus", "export", "load_system", "simulate", "sweep"]


def load_system(path=None) -> System:
    """The system of an SSP file (.ssd, .ssp) or folder; None: the shipped Section V system."""
    return load(None if path is None else Path(path))[0]


def _system(system) -> System:
    return system if isinstance(system, System) else load_system(system)


def _with_parameters(system: System, parameters, types: dict) -> System:
    """``system`` with {"Component.parameter": value} applied, each value of the parameter's type."""
    overrides: dict = {}
    for key, value in (parameters or {}).items():
        comp, dot, name = str(key).partition(".")
        if not dot or comp not in types:
            raise BadUsageError(f"parameters: {key!r}: expected 'Component.parameter' with a component of "
                                f"{', '.join(types)}")
        if name not in types[comp]:
            raise BadUsageError(f"parameters: {key!r}: {comp} has no parameter {name!r} "
                                f"(parameters: {', '.join(types[comp])})")
        overrides.setdefault(comp, {})[name] = coerce(value, types[comp][name], f"parameters: {key}")
    return system.with_parameters(overrides)


def simulate(system=None, *, t_end=None, noise=False, seed=None, coupling="sampled", parameters=None,
             in_process=False, record_interval=None, out=None, progress=False, fmu_dir=None, overwrite=False):
    """Run a system (default: Section V) and return its result: ``.summary`` (the keys of
    summary.json), ``.results`` (a NumPy structured array, ``time`` then ``Component.variable``
    fields: the rows of results.csv), ``.out_dir`` and ``.exit_code``.

    ``parameters``: {"Component.parameter": value}; ``noise``/``seed``: the sensor's (as
    ``triwheel run --noise --seed``); ``out``: also write the results folder of ``triwheel run``
    there (refused if it holds files, unless ``overwrite``); ``fmu_dir``: where triwheel's FMUs are
    built (default: the user's cache folder).
    """
    from .progress import Progress
    from .section_v.run import check_run, fmu_library, run_system, with_fmus
    system = _system(system)
    if not in_process:
        system = with_fmus(system, fmu_dir)
    library = fmu_library()
    if in_process:
        from .section_v.models import parameter_types
        types = {c.name: parameter_types(c.kind) for c in system.components}
    else:
        from ..core.fmi import load_fmus
        types = {name: fmu.parameter_types() for name, fmu in load_fmus(system, library).items()}
    extra = dict(parameters or {})
    if noise:
        extra[".".join(NOISE_PARAMETER)] = True
    if seed is not None:
        extra[".".join(SEED_PARAMETER)] = seed
    system = _with_parameters(system, extra, types)
    interval = DEFAULT_RECORD_INTERVAL if record_interval is None else record_interval
    checked = check_run(system, t_end, interval, in_process, library, coupling)
    shown = Progress(enabled=bool(progress))
    if out is None:
        return run_system(system, None, coupling=coupling, in_process=in_process, library=library,
                          progress=shown, checked=checked, keep_results=True)
    with results_folder(out, "run", overwrite) as folder:
        return run_system(system, folder, coupling=coupling, in_process=in_process, library=library,
                          progress=shown, checked=checked, keep_results=True)


def build_fmus(out=None) -> Path:
    """The folder of triwheel's three FMUs, built first if need be (default: the user's cache)."""
    from .fmu_cache import ensure_built
    return ensure_built(out)


def export(system=None, out=None, *, exact_rates=False, parameter_files=False, fmu_dir=None, overwrite=False):
    """Write the portable bundle of a system (default: Section V) into ``out`` (default: a new
    results/bundle-<system>-<time>); returns the bundle's paths (``.ssp``, ``.fmus``, ``.readme`` ...)."""
    from .outputs import default_folder
    from .portability.export import export_bundle
    from .section_v.run import check_run, fmu_library, with_fmus
    system = with_fmus(_system(system), fmu_dir)
    library = fmu_library()
    check_run(system, library=library)
    with results_folder(out if out is not None else default_folder("bundle", system.name), "export",
                        overwrite) as folder:
        return export_bundle(system, folder, library, exact_rates=exact_rates, parameter_files=parameter_files)


def sweep(spec, out=None, *, workers=None, scheduler=None, resume=False, fmu_dir=None, plots=True,
          progress=False, overwrite=False) -> dict:
    """Run a sweep (a spec file, or the name of a shipped one) on Dask; returns its rows and files
    ({"rows", "table", "plots", "failed", "workers", "wall_time_s"})."""
    from .outputs import default_folder
    from .sweeps.engine import run_sweep
    from .sweeps.spec import read_spec
    spec = read_spec(spec)
    return run_sweep(spec, out if out is not None else default_folder("sweep", spec.name), scheduler=scheduler,
                     workers=workers, fmu_dir=fmu_dir, resume=resume, progress=progress, plots=plots,
                     overwrite=overwrite)
