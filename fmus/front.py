"""Put triwheel's C front (``front/fmi2_front.c``) in front of pythonfmu's library in a built FMU.

The FMU's ``<id>.so`` is the loader (``front/fmi2_loader.c``), which references no Python symbol:
it finds a Python for the FMU (the one in the process, the one a standalone FMU carries, or an
installed libpython) and then loads the front, ``<id>_front.so``. The front passes every message to
the host's logger as data, finalizes Python at exit in C hosts, keeps a Python thread state for
each host thread, enforces the FMI 2.0 state machine, checks the GUID and the FMU states a host
passes, returns fmi2Error for refused calls, decodes resource URIs, and forwards every call to
pythonfmu's library, which stays in the FMU as ``<id>_pythonfmu.so``. Its contract with the glue
and with pythonfmu is ``front_contract.py``, checked here (:func:`why_not`). It is compiled here,
for the platform of this machine, with the C compiler and the Python headers of this interpreter;
where either is missing (or :data:`DISABLE_VARIABLE` is set) the FMU keeps pythonfmu's library
alone, without those guarantees. docs/fmus.md gives the reasons.
"""

import os
import shutil
import subprocess
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from . import front_contract

SOURCE = Path(__file__).resolve().parent / "front" / "fmi2_front.c"
#: The loader (``<id>.so``): finds Python for the front, then loads it (``<id>`` + FRONT_SUFFIX).
LOADER_SOURCE = SOURCE.with_name("fmi2_loader.c")
#: The front is renamed to <id> + this (the loader loads it from beside itself).
FRONT_SUFFIX = "_front.so"
#: A standalone FMU's server (``binaries/linux64/fmi2_server``): runs an instance out of process
#: for a host whose Python is another version than the carried one.
SERVER_SOURCE = SOURCE.with_name("fmi2_server.c")
SERVER_NAME = "fmi2_server"
#: Set to 1 to build FMUs with pythonfmu's library alone (for comparison, or a host that needs it).
DISABLE_VARIABLE = "TRIWHEEL_NO_FMI_FRONT"
#: pythonfmu's library is renamed to <id> + this (the front loads it from beside itself).
REAL_SUFFIX = "_pythonfmu.so"
#: The platform folder this front is built for (pythonfmu 0.7.0 on Linux writes only this one).
PLATFORM = "linux64"


def _fmi_headers():
    """fmpy's copy of the FMI 2.0 headers (fmi2Functions.h ...)."""
    import fmpy
    folder = Path(fmpy.__file__).resolve().parent / "c-code"
    return folder if (folder / "fmi2Functions.h").is_file() else None


def why_not() -> str:
    """Why no front can be built here ('' when it can)."""
    if os.environ.get(DISABLE_VARIABLE, "") not in ("", "0"):
        return f"{DISABLE_VARIABLE} is set"
    if sysconfig.get_platform() != "linux-x86_64":
        return f"the front is built for linux64 only (this is {sysconfig.get_platform()})"
    if not (shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")):
        return "no C compiler (cc or gcc)"
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        return f"no Python headers (Python.h not in {include})"
    if _fmi_headers() is None:
        return "fmpy's FMI 2.0 headers (fmpy/c-code) are missing"
    return front_contract.check()


#: The Python 3 minor versions an ordinary FMU's loader looks for (requirements.PYTHON_MIN on, as tested).
PYTHON_MINORS = (11, 12, 13)


def build_libpython() -> str:
    """The shared libpython of the building Python ('' if it has none): the loader tries it first."""
    import sys
    var = sysconfig.get_config_var
    name = var("INSTSONAME") or f"libpython{sys.version_info.major}.{sys.version_info.minor}.so.1.0"
    for folder in (var("LIBDIR"), os.path.join(var("LIBDIR") or "", var("MULTIARCH") or "")):
        path = Path(folder or "", name)
        if folder and var("Py_ENABLE_SHARED") and path.is_file():
            return str(path.resolve())
    return ""


def _cc() -> str:
    cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if cc is None:
        raise RuntimeError("no C compiler (cc or gcc)")
    return cc


def compile_loader(out: Path) -> None:
    """Compile the loader into the shared library ``out`` (no Python headers: it references no Python symbol)."""
    libpython = build_libpython()
    if '"' in libpython or "\\" in libpython:
        libpython = ""
    minors = "{" + ", ".join(map(str, PYTHON_MINORS)) + "}"
    cmd = [_cc(), "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-Wall", "-Wno-format-truncation",
           f"-I{_fmi_headers()}", f'-DBUILD_LIBPYTHON="{libpython}"', f"-DPYTHON_MINORS={minors}",
           str(LOADER_SOURCE), "-o", str(out), "-ldl", "-lpthread"]
    _run_compiler(cmd, LOADER_SOURCE)


def compile_server(out: Path) -> None:
    """Compile a standalone FMU's server (an executable) into ``out``."""
    cmd = [_cc(), "-O2", "-Wall", f"-I{_fmi_headers()}", str(SERVER_SOURCE), "-o", str(out), "-ldl"]
    _run_compiler(cmd, SERVER_SOURCE)


def _run_compiler(cmd: list, source: Path) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {source.name} failed: {(proc.stderr.strip() or 'no message')[:500]}")


def compile_front(out: Path) -> None:
    """Compile the front into the shared library ``out`` (raises RuntimeError with the compiler's message)."""
    cmd = [_cc(), "-O2", "-shared", "-fPIC", "-fvisibility=hidden", "-Wall",
           f"-I{sysconfig.get_paths()['include']}", f"-I{_fmi_headers()}", str(SOURCE), "-o", str(out), "-ldl",
           "-lpthread"]
    _run_compiler(cmd, SOURCE)


def compiled(folder: Path):
    """The front and the loader compiled once into ``folder`` for several FMUs: (the front's path, '') or
    (None, why not); the loader is ``fmi2_loader.so`` beside the front."""
    reason = why_not()
    if reason:
        return None, reason
    out = Path(folder) / "fmi2_front.so"
    try:
        compile_front(out)
        compile_loader(out.with_name("fmi2_loader.so"))
    except RuntimeError as exc:
        return None, str(exc)
    return out, ""


def attach(fmu: Path, model_identifier: str, binary=None) -> str:
    """Add the front to the FMU file ``fmu``; returns '' when added, else the reason it was not.

    ``binary``: the front already compiled (:func:`compiled`); None compiles it here."""
    reason = why_not()
    if reason:
        return reason
    name = f"binaries/{PLATFORM}/{model_identifier}.so"
    with zipfile.ZipFile(fmu) as z:
        entries = {i.filename: z.read(i) for i in z.infolist() if not i.is_dir()}
    if name not in entries:
        return f"{fmu.name} has no {name}"
    if binary is None:
        with tempfile.TemporaryDirectory(prefix="triwheel_front_") as tmp:
            built, reason = compiled(Path(tmp))
            front_bytes = built.read_bytes() if built else None
            loader_bytes = built.with_name("fmi2_loader.so").read_bytes() if built else None
    else:
        front_bytes = Path(binary).read_bytes()
        loader_bytes = Path(binary).with_name("fmi2_loader.so").read_bytes()
    if front_bytes is None or loader_bytes is None:    # an unusual compiler: the FMU still works without the front
        return reason
    entries[f"binaries/{PLATFORM}/{model_identifier}{REAL_SUFFIX}"] = entries[name]
    entries[f"binaries/{PLATFORM}/{model_identifier}{FRONT_SUFFIX}"] = front_bytes
    entries[name] = loader_bytes
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        for entry, data in entries.items():
            z.writestr(entry, data)
    return ""
