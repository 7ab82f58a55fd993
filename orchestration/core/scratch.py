"""Where a process puts its temporary files, and their removal on every exit Python sees.

A Dask worker's own folder, else the temp folder. Every folder made by :func:`make_folder` is
removed by :func:`remove_folder` or, at the latest, when the interpreter exits (also after an
exception, Ctrl-C, or SIGTERM turned into an exception by the caller). A process that Python
does not see end (SIGKILL, the OOM killer) cannot remove its folders: each holds a lock on an
owner file inside its folders while it lives, and the first :func:`make_folder` of a later
process removes the folders whose owner file nobody holds.
"""

import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

from .errors import ScratchSpaceError

try:
    import fcntl
except ImportError:                 # not POSIX: no owner files, nothing removed as left behind
    fcntl = None

#: The file in each folder made here that its process holds locked (``flock``) while it lives.
OWNER_FILE = ".triwheel-owner"
#: Folders made here start with this; only such folders are ever removed as left behind.
PREFIX = "triwheel_"
_PENDING = ".pending-"          # a folder's name until its owner file is held
_FOLDERS = {}                   # folder -> its locked owner file (None without fcntl)
_SWEPT = set()                  # where this process already looked for folders left behind


def scratch_dir() -> Path:
    """The Dask worker's local directory (Dask removes it with the worker, even one that was
    killed), or the system's temp folder outside a worker. Never imports Dask itself."""
    distributed = sys.modules.get("distributed")
    if distributed is not None:
        try:
            return Path(distributed.get_worker().local_directory)
        except (AttributeError, ValueError):       # not in a worker's task
            pass
    return Path(tempfile.gettempdir())


def make_folder(prefix: str, within=None) -> str:
    """A new temporary folder (in ``within``, default :func:`scratch_dir`), removed at exit;
    ``prefix`` starts with :data:`PREFIX`."""
    if not prefix.startswith(PREFIX):
        raise ValueError(f"temporary folder prefix {prefix!r} must start with {PREFIX!r}")
    where = scratch_dir() if within is None else Path(within)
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


def remove_folder(folder) -> None:
    """Remove a folder made by :func:`make_folder` now."""
    shutil.rmtree(folder, ignore_errors=True)
    owner = _FOLDERS.pop(str(folder), None)
    if owner is not None:
        owner.close()


def remove_left_behind(where) -> list:
    """Remove the folders in ``where`` made by processes that are gone (their owner file is not
    locked); the folders removed."""
    if fcntl is None:
        return []
    try:
        names = os.listdir(where)
    except OSError:
        return []
    removed = []
    for name in names:
        folder = os.path.join(where, name)
        if not name.startswith(PREFIX) or folder in _FOLDERS:
            continue
        try:
            with open(os.path.join(folder, OWNER_FILE), "rb") as fh:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)      # fails while its process lives
        except OSError:             # no owner file (not ours, or older), or held: keep it
            continue
        shutil.rmtree(folder, ignore_errors=True)
        removed.append(folder)
    return removed


def _hold(folder):
    """The owner file of ``folder``, created and locked for this process's lifetime (None where
    there is no ``fcntl``)."""
    if fcntl is None:
        return None
    fh = open(os.path.join(folder, OWNER_FILE), "wb")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        raise
    return fh


def fill(folder, fill_it, what: str) -> None:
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
