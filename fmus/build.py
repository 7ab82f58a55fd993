"""Build the triwheel FMUs with pythonfmu: one FMU per component, self-contained.

Each FMU carries, in ``resources/``, its slave script and a private copy of the
components and the glue under a package name unique to that FMU and build
(``triwheel_plant_lib_<digest>`` ...), so it runs in a Python that has numpy and
scipy but not triwheel, and several triwheel FMUs, even of different builds, load
together in one process (pythonfmu runs them all in the host's interpreter).
"""

import hashlib
import shutil
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..components.errors import TriwheelError
from . import documentation, front

_HERE = Path(__file__).resolve().parent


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
           "front.py", "documentation.py"] + [f.script for f in FMUS]
    files += sorted(_HERE / name for name in own)
    files += [front.SOURCE, front.LOADER_SOURCE, front.SERVER_SOURCE, front.SOURCE.with_name("fmi2_remote.h"),
              front.SOURCE.with_name("fmi2_table.h")]
    return comp, files


def source_digest() -> str:
    """SHA-256 over the sources an FMU is built from; a changed digest means the FMUs are out of date."""
    comp, files = _sources()
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    import pythonfmu

    from .glue import triwheel_version
    h.update(f"pythonfmu {pythonfmu.__version__} triwheel {triwheel_version()}".encode())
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
    with tempfile.TemporaryDirectory(prefix=f"triwheel_{spec.model}_") as tmp_name, \
            tempfile.TemporaryDirectory(prefix="triwheel_front_") as front_tmp:
        tmp = Path(tmp_name)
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
    normalize_zip(Path(path), lambda entries: documentation.add_to(entries, spec.model, _sources()[1]))


#: Timestamp of every entry in a built FMU, so that rebuilding the same sources gives the same bytes.
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def normalize_zip(fmu: Path, edit: Callable[[dict[str, bytes]], None] | None = None) -> None:
    """Rewrite the FMU (in its build folder) with sorted entries, fixed timestamps and permissions:
    byte-reproducible. ``edit`` may change the entries ({name: bytes}) first, in the same rewrite."""
    with zipfile.ZipFile(fmu) as z:
        entries = {i.filename: z.read(i) for i in z.infolist() if not i.is_dir()}
    if edit is not None:
        edit(entries)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in sorted(entries.items()):
            info = zipfile.ZipInfo(name, ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, data)


def standalone_digest() -> str:
    """The digest of a standalone build: the ordinary build's, what of this Python the FMUs carry
    (version, numpy, scipy) and the standalone builder itself."""
    from . import standalone
    own = (_HERE / "standalone.py").read_bytes()
    return hashlib.sha256(f"{build_digest(True)} standalone {standalone.python_facts()} ".encode() + own).hexdigest()


@dataclass(frozen=True)
class Build:
    """What :func:`build_all` made: the FMU files, their build digest, and for each FMU without the
    C front the reason."""

    paths: tuple
    digest: str
    without_front: dict
    standalone: bool = False


def build_all(out_dir, log=print, standalone: bool = False) -> Build:
    """Build every FMU into the folder ``out_dir`` (created; FMUs of the same names replaced).

    ``standalone``: each FMU carries this Python's interpreter and the packages it imports
    (``standalone.py``); raises BuildError where that cannot be done (no shared libpython, no C front)."""
    if standalone:
        return _build_standalone(Path(out_dir), log)
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BuildError(f"FMU folder {str(out_dir)!r} cannot be created: {exc.strerror}") from None
    built, without_front = [], {}
    with tempfile.TemporaryDirectory(prefix="triwheel_front_") as tmp:
        binary, _ = front.compiled(Path(tmp))      # once for all FMUs (each child says why not, if not)
        for spec in FMUS:
            path, reason = build_fmu(spec, out_dir, binary)
            built.append(path)
            if reason:
                without_front[path.name] = reason
            if log:
                log(f"built {path}" + (f" (without the C front: {reason})" if reason else ""))
    return Build(tuple(built), build_digest(not without_front), without_front)


def _build_standalone(out_dir: Path, log) -> Build:
    from .standalone import StandaloneError, make_standalone, why_not
    reason = why_not()
    if reason:
        raise BuildError(f"no standalone FMUs: {reason}")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BuildError(f"FMU folder {str(out_dir)!r} cannot be created: {exc.strerror}") from None
    built = []
    with tempfile.TemporaryDirectory(prefix="triwheel_ordinary_") as tmp:
        ordinary = build_all(tmp, log=None)
        if ordinary.without_front:
            raise BuildError(f"no standalone FMUs: built without the C front ({ordinary.without_front})")
        for spec, path in zip(FMUS, ordinary.paths, strict=True):
            try:
                out = make_standalone(path, out_dir / path.name, spec.model)
            except StandaloneError as exc:
                raise BuildError(f"standalone {path.name}: {exc}") from None
            built.append(out)
            if log:
                log(f"built {out} (standalone, {out.stat().st_size / 1e6:.1f} MB)")
    return Build(tuple(built), standalone_digest(), {}, standalone=True)
