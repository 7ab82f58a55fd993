"""Build the triwheel FMUs with pythonfmu: one FMU per component, self-contained.

Each FMU carries, in ``resources/``, its slave script and a private copy of the
components and the glue under a package name unique to that FMU and build
(``triwheel_plant_lib_<digest>`` ...), so it runs in a Python that has numpy and
scipy but not triwheel, and several triwheel FMUs, even of different builds, load
together in one process (pythonfmu runs them all in the host's interpreter).
"""

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ..components.errors import TriwheelError
from . import front

#: Where ``triwheel build`` and ``triwheel run`` put the FMUs unless told otherwise (relative to the cwd).
DEFAULT_FMU_DIR = Path("build") / "fmus"
_HERE = Path(__file__).resolve().parent
_STAMP = "build-stamp.json"
#: The lock file builders of one FMU folder take in turn (``fcntl.flock``): one builds, the others wait.
_LOCK = ".build.lock"
#: Prefix of a builder's private staging folder inside the FMU folder (removed when it ends;
#: one left by a killed builder is removed by the next builder that holds the lock).
_STAGING = ".staging-"


class BuildError(TriwheelError, RuntimeError):
    """An FMU could not be built (the message names the FMU and the folder)."""


@dataclass(frozen=True)
class FmuSpec:
    """Model identifier (class name, .fmu name), slave script, private package name."""

    model: str
    script: str
    package: str


FMUS = (FmuSpec("KinematicCompensator", "triwheel_kinematic_compensator.py", "triwheel_kinematic_compensator_lib"),
        FmuSpec("DynamicController", "triwheel_dynamic_controller.py", "triwheel_dynamic_controller_lib"),
        FmuSpec("Plant", "triwheel_plant.py", "triwheel_plant_lib"))


def _components_dir() -> Path:
    from .. import components
    return Path(components.__file__).resolve().parent


def _sources():
    comp = _components_dir()
    files = sorted(p for p in comp.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    own = ["__init__.py", "glue.py", "variables.py", "front_contract.py", "requirements.py", "build.py",
           "front.py"] + [f.script for f in FMUS]
    files += sorted(_HERE / name for name in own)
    files.append(front.SOURCE)
    return comp, files


def source_digest() -> str:
    """SHA-256 over the sources an FMU is built from; a changed digest means the FMUs are out of date."""
    comp, files = _sources()
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    import pythonfmu
    h.update(pythonfmu.__version__.encode())
    return h.hexdigest()


def build_digest(with_front: bool) -> str:
    """The digest of one kind of build: the sources and whether the FMUs carry the C front.

    FMUs with and without the front behave differently (fmi2Error, exit, state machine), so they
    differ in digest, in their private package names (its first 10 digits) and so in GUID."""
    return hashlib.sha256(f"{source_digest()} {'with' if with_front else 'without'} the C front".encode()).hexdigest()


def _stage_package(root: Path, spec: FmuSpec, package: str) -> Path:
    pkg = root / package
    shutil.copytree(_components_dir(), pkg / "components", ignore=shutil.ignore_patterns("__pycache__"))
    (pkg / "fmus").mkdir()
    for name in ("glue.py", "variables.py", "front_contract.py", "requirements.py"):
        shutil.copy2(_HERE / name, pkg / "fmus" / name)
    (pkg / "fmus" / "__init__.py").write_text('"""FMU glue (private copy)."""\n')
    (pkg / "__init__.py").write_text(f'"""Private copy of triwheel for the {spec.model} FMU."""\n')
    return pkg


#: How the child process that builds an FMU reports on the C front (fmus/front.py).
_FRONT_REPORT = "triwheel-front:"


def build_fmu(spec: FmuSpec, out_dir: Path, front_binary=None) -> tuple:
    """Build one FMU into ``out_dir`` (in a child process): (its path, '' or why the C front is not in it).

    pythonfmu imports the slave script to write the model description; doing that in
    a child keeps those modules (whose files are deleted after the build) out of this
    process, where a later FMU instance would otherwise pick them up. ``front_binary``: the
    C front compiled already (``front.compiled``); None: the child compiles it.
    """
    out_dir = Path(out_dir).resolve()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BuildError(f"FMU folder {str(out_dir)!r} cannot be created: {exc.strerror}") from None
    code = "import sys; from triwheel.fmus.build import _build_here; _build_here(*sys.argv[1:])"
    proc = subprocess.run([sys.executable, "-c", code, spec.model, str(out_dir), str(front_binary or "")],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["no message"])[-1]
        raise BuildError(f"building {spec.model}.fmu in {out_dir} failed: {last}")
    return out_dir / f"{spec.model}.fmu", _front_report(proc.stdout)


def _front_report(stdout: str) -> str:
    """'' if the child put the C front into the FMU, else why not."""
    for line in stdout.splitlines():
        if line.startswith(_FRONT_REPORT):
            return line[len(_FRONT_REPORT):].strip()
    return "the build did not report on the C front"


def _build_here(model: str, out_dir: str, front_binary: str = "") -> None:
    """Stage the sources with build-unique module names and run pythonfmu (called in a child process)."""
    from pythonfmu import FmuBuilder
    spec = next(s for s in FMUS if s.model == model)
    with tempfile.TemporaryDirectory(prefix=f"triwheel_{spec.model}_") as tmp, \
            tempfile.TemporaryDirectory(prefix="triwheel_front_") as front_tmp:
        tmp = Path(tmp)
        binary, reason = (front_binary, "") if front_binary else front.compiled(Path(front_tmp))
        tag = build_digest(not reason)[:10]
        # names unique to this build, so FMUs of different builds can share a process
        package, script_name = f"{spec.package}_{tag}", f"{Path(spec.script).stem}_{tag}.py"
        script = tmp / script_name
        script.write_text((_HERE / spec.script).read_text().replace(spec.package, package))
        _stage_package(tmp, spec, package)
        path = FmuBuilder.build_FMU(script, dest=Path(out_dir) / f"{spec.model}.fmu", project_files=[tmp / package],
                                    canGetAndSetFMUstate=True, canSerializeFMUstate=True)
        print(_FRONT_REPORT, front.attach(Path(path), spec.model, binary) if binary else reason, flush=True)
    normalize_zip(Path(path))


#: Timestamp of every entry in a built FMU, so that rebuilding the same sources gives the same bytes.
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def normalize_zip(fmu: Path) -> None:
    """Rewrite the FMU with sorted entries, fixed timestamps and permissions: byte-reproducible."""
    with zipfile.ZipFile(fmu) as z:
        items = sorted((i.filename, z.read(i)) for i in z.infolist() if not i.is_dir())
    tmp = fmu.with_name(f".{fmu.name}.{os.getpid()}.tmp")
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in items:
                info = zipfile.ZipInfo(name, ZIP_DATE)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                z.writestr(info, data)
        os.replace(tmp, fmu)            # atomic: the FMU is the old file or the whole new one
    finally:
        tmp.unlink(missing_ok=True)


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@contextmanager
def _build_lock(out_dir: Path):
    """Hold the FMU folder's build lock (blocking): concurrent builders take turns."""
    try:
        import fcntl
    except ImportError:             # not POSIX: no lock (the atomic renames still hold)
        yield
        return
    with open(out_dir / _LOCK, "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _write_atomically(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def build_all(out_dir=DEFAULT_FMU_DIR, log=print) -> list:
    """Build every FMU into ``out_dir``; writes a stamp with the source digest and each FMU's SHA-256.

    Safe against concurrent builders and interruptions: the builder holds the folder's lock,
    builds into a private staging folder, removes the stamp, moves each FMU into place with an
    atomic rename and writes the stamp last. A reader (``up_to_date``) trusts an FMU only if its
    hash is the stamp's, so no half-written or mixed state is ever taken for a build.
    """
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BuildError(f"FMU folder {str(out_dir)!r} cannot be created: {exc.strerror}") from None
    with _build_lock(out_dir):
        return _build_locked(out_dir, log)


def _build_locked(out_dir: Path, log) -> list:
    for stale in out_dir.glob(_STAGING + "*"):          # left by a builder that was killed
        shutil.rmtree(stale, ignore_errors=True)
    staging = Path(tempfile.mkdtemp(prefix=_STAGING, dir=out_dir))
    try:
        built, without_front = [], {}
        with tempfile.TemporaryDirectory(prefix="triwheel_front_") as tmp:
            binary, _ = front.compiled(Path(tmp))      # once for all FMUs (each child says why not, if not)
            for spec in FMUS:
                path, reason = build_fmu(spec, staging, binary)
                built.append(path)
                if reason:
                    without_front[path.name] = reason
        hashes = {p.name: _sha256(p) for p in built}
        (out_dir / _STAMP).unlink(missing_ok=True)       # from here on the folder holds no trusted build
        paths = []
        for p in built:
            os.replace(p, out_dir / p.name)
            paths.append(out_dir / p.name)
            if log:
                reason = without_front.get(p.name)
                log(f"built {out_dir / p.name}" + (f" (without the C front: {reason})" if reason else ""))
        _write_atomically(out_dir / _STAMP, json.dumps(
            {"digest": build_digest(not without_front), "fmus": [p.name for p in paths], "sha256": hashes,
             "without_fmi_front": without_front}, indent=2) + "\n")
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return paths


def up_to_date(out_dir=DEFAULT_FMU_DIR) -> bool:
    """True if every FMU in ``out_dir`` was built from the current sources, with the C front if one
    can be built here (``TRIWHEEL_NO_FMI_FRONT`` set or not), and is the file the stamp names
    (same SHA-256: not truncated, not replaced, not half-written)."""
    out_dir = Path(out_dir)
    try:
        stamp = json.loads((out_dir / _STAMP).read_text())
        hashes = stamp.get("sha256") or {}
        if stamp.get("digest") != build_digest(not front.why_not()):
            return False
        return all(hashes.get(f"{s.model}.fmu") == _sha256(out_dir / f"{s.model}.fmu") for s in FMUS)
    except (OSError, ValueError, AttributeError):
        return False


def ensure_built(out_dir=DEFAULT_FMU_DIR, log=print) -> Path:
    """Build the FMUs if missing, damaged or out of date; return the directory. Concurrent callers
    wait for one build (the lock) and then find it up to date."""
    out_dir = Path(out_dir)
    if up_to_date(out_dir):
        return out_dir
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BuildError(f"FMU folder {str(out_dir)!r} cannot be created: {exc.strerror}") from None
    with _build_lock(out_dir):
        if not up_to_date(out_dir):         # another builder may have finished while we waited
            _build_locked(out_dir, log)
    return out_dir
