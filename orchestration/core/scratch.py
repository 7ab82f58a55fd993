"""Where a process puts its temporary files, and their removal on every exit Python sees.

A Dask worker's own folder, else the temp folder. Every folder made by :func:`make_folder` is
removed by :func:`remove_folder` or, at the latest, when the interpreter exits (also after an
exception, Ctrl-C, or SIGTERM turned into an exception by the caller).
"""

import atexit
import shutil
import sys
import tempfile
from pathlib import Path

from .errors import ScratchSpaceError

_FOLDERS = set()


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
    """A new temporary folder (in ``within``, default :func:`scratch_dir`), removed at exit."""
    where = scratch_dir() if within is None else Path(within)
    try:
        folder = tempfile.mkdtemp(prefix=prefix, dir=where)
    except OSError as exc:
        raise ScratchSpaceError(f"cannot make a temporary folder in {where}: {exc.strerror or exc}") from None
    _FOLDERS.add(folder)
    return folder


def remove_folder(folder) -> None:
    """Remove a folder made by :func:`make_folder` now."""
    shutil.rmtree(folder, ignore_errors=True)
    _FOLDERS.discard(str(folder))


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
        shutil.rmtree(folder, ignore_errors=True)
    _FOLDERS.clear()
