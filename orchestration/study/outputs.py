"""Where triwheel writes: results folders owned by one command at a time, output names made safe,
strict JSON written whole.

Every command that writes a folder (run, sweep, report, compare, export, bench) takes it through
:func:`results_folder`, which is the one rule for ``--out``: a new or empty folder is taken; an
existing folder that holds anything is refused unless the user says ``--overwrite`` (then the
files triwheel writes are replaced and nothing else is touched); a folder another command
holds is refused at once. Names that come from inputs (a system's name) become file names
through :func:`safe_name` only, so no input can point a file outside the folder. Default
folders are new each time (:func:`default_folder`): two commands started in the same second
get two folders.
"""

import json
import math
import os
import re
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path

from ..core.files import LockFile, write_atomically
from .errors import BadUsageError

#: The lock file in a results folder while a command owns it; its note is the owner's process id.
LOCK_NAME = ".triwheel.lock"
#: Where default results folders go (relative to the working folder).
RESULTS_ROOT = Path("results")
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def safe_name(text, fallback: str = "system") -> str:
    """``text`` as one file-name part: letters, digits, '.', '_' and '-' only (runs of anything else
    become '_'), no leading dot, at most 64 characters; ``fallback`` if nothing is left."""
    name = _UNSAFE.sub("_", str(text)).lstrip(".")[:64].strip("_")
    return name or fallback


def default_folder(kind: str, name: str = "") -> Path:
    """A new folder ``results/<kind>-<name>-<time>`` (``-2``, ``-3`` ... added while taken), made now."""
    stem = "-".join(p for p in (safe_name(kind), safe_name(name, "") if name else "",
                                f"{datetime.now():%Y%m%d-%H%M%S}") if p)
    try:
        RESULTS_ROOT.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadUsageError(f"{RESULTS_ROOT}: the results folder cannot be created: {exc.strerror}") from None
    for n in range(1, 1000):
        folder = RESULTS_ROOT / (stem if n == 1 else f"{stem}-{n}")
        try:
            folder.mkdir()
            return folder
        except FileExistsError:
            continue
        except OSError as exc:
            raise BadUsageError(f"{folder}: cannot be created: {exc.strerror}") from None
    raise BadUsageError(f"{RESULTS_ROOT}: no free folder name for {stem!r}")


def check_out(out) -> Path:
    """``out`` (an ``--out`` value) as a path; BadUsageError for an empty one."""
    if out is None or str(out).strip() == "":
        raise BadUsageError("--out '': expected a folder name (an empty path would be the working folder)")
    return Path(out)


@contextmanager
def results_folder(out, what: str = "run", overwrite: bool = False, keep=None, inputs=()):
    """Own the folder ``out`` for the block (see the module docstring); yields its path.

    ``keep``: a function of the folder's entry names that is True when the folder may be taken
    without ``--overwrite`` although it is not empty (a sweep to resume). ``inputs``: files the
    command reads; the folder may not hold them (a run into its own system's folder).
    """
    out = check_out(out)
    if out.exists() and not out.is_dir():
        raise BadUsageError(f"--out {out}: exists and is not a folder")
    for source in inputs:
        source = Path(source)
        if source.exists() and out.exists() and (source.resolve() == out.resolve()
                                                  or out.resolve() in source.resolve().parents):
            raise BadUsageError(f"--out {out}: holds the input {source}; choose a folder of its own for the results")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadUsageError(f"--out {out}: cannot be created: {exc.strerror}") from None
    lock = LockFile(out / LOCK_NAME)
    try:
        taken = lock.take(wait=False, note=str(os.getpid()))
    except OSError as exc:
        raise BadUsageError(f"--out {out}: cannot be written: {exc.strerror or exc}") from None
    if not taken:
        raise BadUsageError(f"--out {out}: is in use by another {what} (process {lock.holder() or '?'}); "
                            "wait for it or choose another folder")
    try:
        entries = [e for e in os.listdir(out) if e != LOCK_NAME]
        if entries and not overwrite and not (keep and keep(entries)):
            shown = ", ".join(sorted(entries)[:3]) + (" ..." if len(entries) > 3 else "")
            raise BadUsageError(f"--out {out}: already holds files ({shown}); choose a new folder, or pass "
                                "--overwrite to replace what triwheel writes there")
        yield out
    finally:
        lock.release()


def strict(value):
    """``value`` with every non-finite float as None and numpy values as Python's (strict JSON:
    RFC 8259 has no NaN or Infinity, which ``jq``, JavaScript and most JSON libraries refuse)."""
    if isinstance(value, float):                   # numpy.float64 is a float too
        return float(value) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if hasattr(value, "tolist"):                   # numpy arrays and the other numpy scalars
        return strict(value.tolist())
    return value


def dumps(data, **options) -> str:
    """``data`` as strict JSON text (``options`` as for :func:`json.dumps`)."""
    return json.dumps(strict(data), allow_nan=False, **options)


def write_json(path, data, sort_keys=False, indent=2) -> None:
    """Write ``data`` as strict JSON, whole or not at all (a temporary file, then a rename)."""
    write_atomically(path, dumps(data, indent=indent, sort_keys=sort_keys) + "\n")


def write_text(path, text: str) -> None:
    """Write a text file whole or not at all."""
    write_atomically(path, text)


def save_figure(fig, path, **options) -> Path:
    """Save a matplotlib figure whole or not at all (never a 0-byte or cut PNG)."""
    import io
    buffer = io.BytesIO()
    fig.savefig(buffer, format=Path(path).suffix.lstrip(".") or "png", **options)
    write_atomically(path, buffer.getvalue())
    return Path(path)
