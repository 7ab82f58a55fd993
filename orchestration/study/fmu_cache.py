"""The FMU cache: triwheel's FMUs built once per build digest, the same from every working folder.

By default the FMUs live in ``$XDG_CACHE_HOME/triwheel/fmus/<digest>/`` (``~/.cache`` when
``XDG_CACHE_HOME`` is not set; ``TRIWHEEL_FMU_CACHE`` names another root), one folder per build
digest (the sources, pythonfmu's version, whether the C front is built here), so a folder never
holds FMUs of other sources. ``--fmu-dir DIR`` names a folder of the user's: the FMUs are built
there if it holds none or an earlier triwheel build; a folder that holds other FMUs is refused,
never built over.

A build happens in a staging folder under the folder's lock (concurrent first runs wait for one
build); each FMU is moved into place by a rename, and the stamp (``build-stamp.json``: digest and
each FMU's SHA-256) comes last. A reader trusts an FMU only if its hash is the stamp's: an
interrupted build, a truncated or replaced file is rebuilt, never used.
"""

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from ..core.files import LockFile, write_atomically
from ..fmus import front
from ..fmus.build import FMUS, BuildError, build_all, build_digest, standalone_digest
from .errors import BadUsageError

STAMP = "build-stamp.json"
#: Environment variable naming the cache's root folder (default: the XDG cache folder).
CACHE_VARIABLE = "TRIWHEEL_FMU_CACHE"
_LOCK = ".build.lock"
_STAGING = ".staging-"


def cache_root() -> Path:
    """The root of the FMU cache (see the module docstring)."""
    if os.environ.get(CACHE_VARIABLE):
        return Path(os.environ[CACHE_VARIABLE])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "triwheel" / "fmus"


def current_digest() -> str:
    """The digest of the build this machine makes now (with the C front where it can be built)."""
    return build_digest(not front.why_not())


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(1 << 20):
            h.update(chunk)
    return h.hexdigest()


def read_stamp(folder) -> dict | None:
    """The build stamp of ``folder`` (None if it has none that can be read)."""
    try:
        stamp = json.loads((Path(folder) / STAMP).read_text())
    except (OSError, ValueError):
        return None
    return stamp if isinstance(stamp, dict) else None


def up_to_date(folder, digest: str | None = None) -> bool:
    """True if every FMU in ``folder`` is of the build ``digest`` (default: this machine's) and is
    the file its stamp names (same SHA-256: not truncated, replaced or half-written)."""
    folder = Path(folder)
    stamp = read_stamp(folder)
    if stamp is None or stamp.get("digest") != (digest or current_digest()):
        return False
    hashes = stamp.get("sha256") or {}
    try:
        return all(hashes.get(f"{s.model}.fmu") == _sha256(folder / f"{s.model}.fmu") for s in FMUS)
    except OSError:
        return False


def _foreign(folder: Path) -> list:
    """FMU files in ``folder`` that no triwheel build put there (no stamp names them)."""
    stamp = read_stamp(folder) or {}
    ours = set(stamp.get("fmus") or []) if stamp.get("digest") else set()
    try:
        return sorted(p.name for p in folder.glob("*.fmu") if p.name not in ours)
    except OSError:
        return []


def ensure_built(fmu_dir=None, log=None, standalone: bool = False) -> Path:
    """The folder holding this machine's current build of the FMUs, built first if need be
    (``standalone``: the standalone FMUs, in a cache folder of their own digest)."""
    digest = standalone_digest() if standalone else current_digest()
    folder = Path(fmu_dir) if fmu_dir is not None else cache_root() / digest[:16]
    if up_to_date(folder, digest):
        return folder
    if fmu_dir is not None and folder.is_dir():
        foreign = _foreign(folder)
        if foreign:
            raise BadUsageError(f"--fmu-dir {folder}: holds FMUs that triwheel did not build ({', '.join(foreign)}); "
                                "triwheel builds its FMUs only into an empty folder or one of its own builds")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BuildError(f"FMU folder {str(folder)!r} cannot be created: {exc.strerror}") from None
    with LockFile(folder / _LOCK):
        if not up_to_date(folder, digest):          # another builder may have finished while we waited
            _build_locked(folder, digest, log, standalone)
    return folder


def _build_locked(folder: Path, digest: str, log, standalone: bool = False) -> None:
    for stale in folder.glob(_STAGING + "*"):          # left by a builder that was killed
        shutil.rmtree(stale, ignore_errors=True)
    staging = Path(tempfile.mkdtemp(prefix=_STAGING, dir=folder))
    try:
        build = build_all(staging, log=None, standalone=standalone)
        hashes = {p.name: _sha256(p) for p in build.paths}
        (folder / STAMP).unlink(missing_ok=True)       # from here on the folder holds no trusted build
        for p in build.paths:
            os.replace(p, folder / p.name)
            if log:
                reason = build.without_front.get(p.name)
                log(f"built {folder / p.name}" + (f" (without the C front: {reason})" if reason else ""))
        write_atomically(folder / STAMP, json.dumps(
            {"digest": build.digest, "fmus": [p.name for p in build.paths], "sha256": hashes,
             "without_fmi_front": build.without_front, "standalone": build.standalone}, indent=2) + "\n")
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    if build.digest != digest:
        raise BuildError(f"{folder}: the build came out as {build.digest[:12]}, expected {digest[:12]} "
                         f"(the C front: {', '.join(sorted(set(build.without_front.values()))) or 'built'})")
