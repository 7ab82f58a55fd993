"""Temporary folders (FMU extractions, an archive's contents), removed on every exit Python sees.

They are made in the temp folder (``tempfile.gettempdir()``: ``TMPDIR``, or what the
application sets ``tempfile.tempdir`` to). Every folder made by :func:`make_folder` is
removed by :func:`remove_folder` or, at the latest, when the interpreter exits (also after an
exception, Ctrl-C, or SIGTERM turned into an exception by the caller). A process that Python
does not see end (SIGKILL, the OOM killer) cannot remove its folders: each holds a lock on an
owner file inside its folders while it lives, and the first :func:`make_folder` of a later
process removes the folders whose owner file nobody holds.
"""

import atexit
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from .errors import ScratchSpaceError
from .files import LockFile, StrPath, abandoned

#: The file in each folder made here that its process holds locked (``flock``) while it lives.
OWNER_FILE = ".triwheel-owner"
#: Folders made here start with this; only such folders are ever removed as left behind.
PREFIX = "triwheel_"
_PENDING = ".pending-"          # a folder's name until its owner file is held
_FOLDERS: dict[str, LockFile] = {}     # folder -> its held owner file
_SWEPT: set[str] = set()        # where this process already looked for folders left behind


def make_folder(prefix: str, within: StrPath | None = None) -> str:
    """A new temporary folder (in ``within``, default the temp folder), removed at exit;
    ``prefix`` starts with :data:`PREFIX`."""
    if not prefix.startswith(PREFIX):
        raise ValueError(f"temporary folder prefix {prefix!r} must start with {PREFIX!r}")
    where = Path(tempfile.gettempdir()) if within is None else Path(within)
    if str(where) not in _SWEPT:
        _SWEPT.add(str(where))
        remove_left_behind(where)
    try:
        pending = tempfile.mkdtemp(prefix=_PENDING + prefix, dir=where)
        owner = _hold(pending)
        folder = os.path.join(where, os.path.basename(pending)[len(_PENDING):])
        os.rename(pending, folder)           # only now can another process see it as a folder of ours
    except OSError as exc:
        raise ScratchSpaceError(f"cannot make a temporary folder in {where}: {exc.strerror or exc}") from None
    _FOLDERS[folder] = owner
    return folder


def remove_folder(folder: StrPath) -> None:
    """Remove a folder made by :func:`make_folder` now."""
    shutil.rmtree(folder, ignore_errors=True)
    owner = _FOLDERS.pop(str(folder), None)
    if owner is not None:
        owner.release(remove=False)


def remove_left_behind(where: StrPath) -> list[str]:
    """Remove the folders in ``where`` made by processes that are gone (their owner file is not
    locked); the folders removed."""
    try:
        names = os.listdir(where)
    except OSError:
        return []
    removed = []
    for name in names:
        folder = os.path.join(where, name)
        if not name.startswith(PREFIX) or folder in _FOLDERS:
            continue
        if abandoned(os.path.join(folder, OWNER_FILE)):   # no owner file (not ours), or held: kept
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
    return removed


def _hold(folder: StrPath) -> LockFile:
    """The owner file of ``folder``, created and held for this process's lifetime."""
    owner = LockFile(os.path.join(folder, OWNER_FILE))
    if not owner.take(wait=False):
        raise OSError(f"{folder}: its owner file is held by another process")
    return owner


def fill(folder: StrPath, fill_it: Callable[[], object], what: str) -> None:
    """Run ``fill_it()`` that writes into ``folder``; a full or failing disk removes the folder and
    raises :class:`ScratchSpaceError` naming ``what`` and the folder."""
    try:
        fill_it()
    except (OSError, shutil.Error) as exc:
        remove_folder(folder)
        detail = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)[:200]
        raise ScratchSpaceError(f"cannot write {what} to {Path(folder).parent}: {detail}") from None


@atexit.register
def _remove_all() -> None:
    for folder in list(_FOLDERS):
        remove_folder(folder)
