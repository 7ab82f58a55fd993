"""Standalone FMUs: an ordinary triwheel FMU plus the interpreter and the packages it runs with.

A standalone FMU carries, from the building machine's Python (which must have a shared
libpython: pyenv's, Debian's ``libpython3.X``):

- ``binaries/linux64/python/lib/libpython3.X.so.1.0`` (debug symbols stripped) and the standard
  library under ``binaries/linux64/python/lib/python3.X/``, less what an FMU never runs
  (:data:`STDLIB_LEFT_OUT`: tests, GUI toolkits, installers, C headers, test extensions);
- ``resources/python3.X/``: the packages the FMU imports (numpy; scipy for the compensator), without
  tests, headers and type stubs; a package only one FMU carries (scipy) also pruned to the
  subpackages and extension modules a run of that FMU imports (:func:`imported_modules`, measured
  in a child process that runs the ordinary FMU). numpy is not pruned so: several FMUs in one
  process share the first one's copy, which must serve them all;
- ``binaries/linux64/fmi2_server`` (``front/fmi2_server.c``): runs an instance in a process of its
  own, with the carried interpreter, for a host whose Python is another version;
- ``.pyc`` files for all of that (unchecked hashes, so they are used as shipped: a host such as
  fmusim unzips the FMU anew each run, and compiling at run time would cost ~0.7 s each time).

The FMU's loader (``front/fmi2_loader.c``) starts the carried interpreter where no Python runs in
the process; in a Python host of the same version the FMU runs in the host's Python, which finds
the carried packages on ``resources/python3.X`` if it lacks its own (the slave script adds that
folder, appended, so a host's own numpy wins); in a Python host of another version each instance
runs out of process (the server). The model description is the ordinary FMU's.
"""

import compileall
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from ..components.errors import TriwheelError
from . import front, requirements

#: Folders and files of the standard library that no FMU runs (names at any depth, or top-level ones).
STDLIB_LEFT_OUT = ("test", "tests", "idle_test", "idlelib", "tkinter", "turtledemo", "turtle.py", "ensurepip",
                   "lib2to3", "pydoc_data", "site-packages", "dist-packages", "__pycache__", "distutils", "venv")
#: Extension modules of the standard library left out (tests, GUI, examples).
DYNLOAD_LEFT_OUT = ("_test", "_xxtest", "xxlimited", "_tkinter", "_ctypes_test", "_xxsubinterpreters")
#: File endings a running package never reads.
NEVER_READ = (".pyi", ".pxd", ".pyx", ".h", ".c", ".cpp", ".hpp", ".f", ".f90", ".a", ".lib", ".typed")
#: Folders inside the packages never imported at run time.
PACKAGE_LEFT_OUT = ("tests", "test", "__pycache__", "include", "_examples", "benchmarks")
#: Seconds of each FMU's own run whose imports decide what of numpy and scipy it carries.
TRACE_TIME = 1.0


class StandaloneError(TriwheelError, RuntimeError):
    """A standalone FMU cannot be made here (the message says why)."""


def why_not() -> str:
    """'' if this Python can give standalone FMUs its interpreter, else why not."""
    if front.why_not():
        return f"standalone FMUs need the C front and its loader: {front.why_not()}"
    if not front.build_libpython():
        return (f"this Python ({sys.executable}) has no shared libpython to carry (build it with "
                f"--enable-shared, or use Debian's python3 with libpython{sys.version_info[0]}."
                f"{sys.version_info[1]})")
    return ""


def _tag() -> str:
    return f"{sys.version_info.major}.{sys.version_info.minor}"


def python_facts() -> str:
    """What of this machine's Python goes into a standalone FMU (its digest changes with it)."""
    from importlib.metadata import version
    packages = " ".join(f"{n} {version(n)}" for n in sorted({n for need in requirements.NEEDS.values() for n in need}))
    return f"CPython {sys.version.split()[0]} {sysconfig.get_platform()} {packages}"


# -- what a run imports -------------------------------------------------------------------------
_TRACE = r"""
import json, sys
from fmpy import simulate_fmu
fmu, stop, step = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
simulate_fmu(fmu, stop_time=stop, output_interval=step, step_size=step)
files = [getattr(m, "__file__", None) for m in list(sys.modules.values())]
print(json.dumps({"modules": sorted(sys.modules), "extensions": sorted(f for f in files if f and f.endswith(".so"))}))
"""


def imported_modules(fmu: Path, step: float) -> dict:
    """What a Python has imported after running ``fmu`` (an ordinary FMU) for TRACE_TIME s at ``step``
    in FMPy (in a child process: the FMU's modules stay there): {"modules": names, "extensions":
    the files of the extension modules}."""
    stop = max(step, round(TRACE_TIME / step) * step)
    proc = subprocess.run([sys.executable, "-c", _TRACE, str(fmu), repr(stop), repr(step)], capture_output=True,
                          text=True, timeout=600)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
        raise StandaloneError(f"running {fmu.name} to see what it imports failed: {last}")
    import json
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _kept_subpackages(package: str, modules) -> set:
    """The first-level subpackages of ``package`` that a run imported (private ones included)."""
    return {m.split(".")[1] for m in modules if m.startswith(package + ".") and m.count(".") >= 1}


# -- copying -------------------------------------------------------------------------------------
def _copy_tree(src: Path, dst: Path, skip) -> None:
    for root, dirs, files in os.walk(src):
        rel = Path(root).relative_to(src)
        dirs[:] = sorted(d for d in dirs if not skip(rel / d, True))
        for name in sorted(files):
            if not skip(rel / name, False):
                (dst / rel).mkdir(parents=True, exist_ok=True)
                shutil.copy2(Path(root) / name, dst / rel / name)


def _stdlib_skip(rel: Path, is_dir: bool) -> bool:
    if rel.name in STDLIB_LEFT_OUT or rel.name.startswith("config-"):
        return True
    if rel.parts and rel.parts[0] == "lib-dynload" and not is_dir:
        return rel.name.startswith(DYNLOAD_LEFT_OUT)
    return not is_dir and rel.suffix in (".pyc", ".exe", ".a")


def _package_skip(keep: set | None, extensions: set | None):
    """Skip rule for a package folder: only the subpackages in ``keep`` (None: all) and of the extension
    modules only those in ``extensions`` (paths relative to the package folder; None: all); no tests,
    no headers."""
    def skip(rel: Path, is_dir: bool) -> bool:
        if rel.name in PACKAGE_LEFT_OUT:
            return True
        if not is_dir and (rel.suffix in NEVER_READ or rel.suffix == ".pyc"):
            return True
        if not is_dir and rel.suffix == ".so" and extensions is not None:
            return rel.as_posix() not in extensions
        if keep is not None and len(rel.parts) == 1 and is_dir:
            return rel.name not in keep
        return False
    return skip


def _package_dir(name: str) -> Path:
    import importlib.util
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise StandaloneError(f"{name} is not installed in {sys.executable}: a standalone FMU carries it")
    return Path(list(spec.submodule_search_locations)[0]).resolve()


def _stage_python(root: Path) -> None:
    """The interpreter: libpython (stripped) and the standard library, under root/lib/."""
    lib = root / "lib"
    lib.mkdir(parents=True)
    libpython = Path(front.build_libpython())
    target = lib / libpython.name
    shutil.copyfile(libpython, target)
    stdlib = Path(sysconfig.get_paths()["stdlib"]).resolve()
    _copy_tree(stdlib, lib / stdlib.name, _stdlib_skip)
    strip = shutil.which("strip")
    if strip:                 # debug symbols: 17 of libpython's 23 MB here (pyenv builds with -g)
        binaries = [target, *sorted((lib / stdlib.name / "lib-dynload").glob("*.so"))]
        subprocess.run([strip, "--strip-debug", *map(str, binaries)], check=True, capture_output=True)


def _stage_packages(folder: Path, model: str, imported: dict) -> list:
    """The packages ``model`` imports into ``folder``, pruned to what a run imported (``imported_modules``);
    the names of what was staged."""
    staged = []
    for name in requirements.NEEDS[model]:
        src = _package_dir(name)
        # a package that several FMUs carry (numpy) is imported once per process, from the first FMU's
        # copy, which must then serve every FMU: only a package that one FMU alone carries is pruned to
        # what its run imports
        alone = sum(name in needs for needs in requirements.NEEDS.values()) == 1
        keep = _kept_subpackages(name, imported["modules"]) if alone else None
        extensions = {Path(f).resolve().relative_to(src).as_posix() for f in imported["extensions"]
                      if Path(f).resolve().is_relative_to(src)} if alone else None
        _copy_tree(src, folder / name, _package_skip(keep, extensions))
        staged.append(name)
        for info in sorted(src.parent.glob(f"{name}-*.dist-info")):     # its version and its licenses
            _copy_tree(info, folder / info.name, lambda rel, is_dir: False)
        libs = src.parent / f"{name}.libs"          # the wheels' vendored shared libraries (OpenBLAS ...)
        if libs.is_dir():
            _copy_tree(libs, folder / libs.name, lambda rel, is_dir: False)
            staged.append(libs.name)
    return staged


def _compile(folder: Path) -> None:
    """.pyc beside every .py (in __pycache__), with unchecked hashes: used as shipped, never rewritten."""
    import py_compile
    # a file that does not compile (none is known) would stay as source only, compiled when imported
    compileall.compile_dir(str(folder), quiet=2, workers=1,
                           invalidation_mode=py_compile.PycInvalidationMode.UNCHECKED_HASH)


def make_standalone(fmu: Path, out: Path, model: str) -> Path:
    """Write the standalone FMU of the ordinary ``fmu`` (of ``model``) to ``out``."""
    from fmpy import read_model_description
    reason = why_not()
    if reason:
        raise StandaloneError(reason)
    modules = imported_modules(fmu, float(read_model_description(str(fmu)).defaultExperiment.stepSize))
    tag = f"python{_tag()}"
    with tempfile.TemporaryDirectory(prefix=f"triwheel_standalone_{model}_") as tmp_name:
        tmp = Path(tmp_name)
        with zipfile.ZipFile(fmu) as z:
            z.extractall(tmp)
        _stage_python(tmp / "binaries" / front.PLATFORM / "python")
        front.compile_server(tmp / "binaries" / front.PLATFORM / front.SERVER_NAME)
        _stage_packages(tmp / "resources" / tag, model, modules)
        _compile(tmp / "binaries" / front.PLATFORM / "python" / "lib")
        _compile(tmp / "resources")
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(out.name + ".partial")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            for path in sorted(p for p in tmp.rglob("*") if p.is_file()):
                z.write(path, path.relative_to(tmp).as_posix())
        from .build import normalize_zip
        normalize_zip(partial)
        os.replace(partial, out)
    return out
