"""Files the core reads and writes: bounded reads, zip archives checked before use, atomic writes,
lock files.

Every named input (a system file, a parameter file, an FMU, an archive) is read through
:func:`read_bounded` or checked by :func:`check_archive` first, so that no input is read
whole without a bound. Outputs that replace an earlier file are written by
:func:`write_atomically` (a temporary file, then a rename: the old file or the whole new
one, never half of either). :class:`LockFile` is the one lock of the package: an ``flock``
on a file, held by one process at a time.
"""

import os
import stat
import zipfile
import zlib
from collections.abc import Iterable
from pathlib import Path, PurePosixPath
from typing import IO

from .errors import BadSystemError

#: A path given as text or as a path object.
StrPath = str | os.PathLike[str]

try:
    import fcntl
except ImportError:                 # not POSIX: locks are not taken (the atomic renames still hold)
    fcntl = None                    # type: ignore[assignment]

#: Bit 0 of a zip entry's general-purpose flags: the entry is encrypted.
_ENCRYPTED = 0x1


def read_bounded(path: StrPath, limit: int, what: str, error: type[Exception] = BadSystemError) -> bytes:
    """The bytes of the file ``path``, at most ``limit`` of them; ``error`` names the file and
    ``what`` it is when it is missing, not a regular file, larger, or unreadable."""
    path = Path(path)
    try:
        if not stat.S_ISREG(path.stat().st_mode):       # a FIFO or a device would block or never end
            raise error(f"{path}: {what} is {'a folder' if path.is_dir() else 'not a regular file'}")
        with path.open("rb") as fh:
            data: bytes = fh.read(limit + 1)
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except OSError as exc:
        raise error(f"{path}: {what} cannot be read: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise error(f"{path}: {what} is larger than the limit of {limit} bytes")
    return data


def check_archive(path: StrPath, label: object, limit: int, what: str, crc: bool = True) -> None:
    """Refuse a zip archive that is larger than ``limit`` bytes (the file, and its entries
    uncompressed), not a zip, has an entry outside its extraction folder or an encrypted one, or
    (``crc``) a damaged entry. ``label`` names the archive and ``what`` its kind in messages."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise BadSystemError(f"{label}: {what} cannot be read: {exc.strerror or exc}") from None
    if size > limit:
        raise BadSystemError(f"{label}: the {what} is {size} bytes, more than the limit of {limit} bytes")
    if not zipfile.is_zipfile(path):
        raise BadSystemError(f"{label}: not an {what} (not a zip archive)")
    try:
        with zipfile.ZipFile(path) as zf:
            check_entries(label, zf.infolist(), limit, what)
            bad = zf.testzip() if crc else None        # reads every entry: CRC and deflate data
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, ValueError, RuntimeError) as exc:
        raise BadSystemError(f"{label}: damaged {what} ({type(exc).__name__}: {exc})") from None
    if bad is not None:
        raise BadSystemError(f"{label}: damaged {what}: entry {bad!r} fails its CRC check")


def check_entries(label: object, infos: Iterable[zipfile.ZipInfo], limit: int, what: str) -> None:
    """No entry outside the extraction folder (absolute, ``..``, a drive), none encrypted, and at
    most ``limit`` bytes uncompressed in all."""
    infos = list(infos)
    for info in infos:
        p = PurePosixPath(info.filename.replace("\\", "/"))
        if p.is_absolute() or ".." in p.parts or (p.parts and ":" in p.parts[0]):
            raise BadSystemError(f"{label}: entry {info.filename!r} escapes the {what}; refusing to extract")
        if info.flag_bits & _ENCRYPTED:
            raise BadSystemError(f"{label}: entry {info.filename!r} is encrypted; an {what} cannot be")
    total = sum(i.file_size for i in infos)
    if total > limit:
        raise BadSystemError(f"{label}: its entries hold {total} bytes uncompressed, more than the "
                             f"limit of {limit} bytes; refusing to extract")


def write_atomically(path: StrPath, data: bytes | str) -> None:
    """Write ``data`` to ``path`` through a temporary file beside it and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data.encode("utf-8") if isinstance(data, str) else data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


class LockFile:
    """An exclusive ``flock`` on the file ``path``, held by one process at a time.

    :meth:`take` returns False at once when another process holds it (``wait=False``) or waits
    for it. The holder may write a note into it (its process id, for messages) and removes the
    file when it lets go, while still holding it; a process that opened the file just before
    sees that its file is no longer the one at ``path`` and takes the next one.
    """

    ATTEMPTS = 5

    def __init__(self, path: StrPath):
        self.path = Path(path)
        self._fh: IO[str] | None = None

    @property
    def held(self) -> bool:
        return self._fh is not None

    def take(self, wait: bool = False, note: str = "") -> bool:
        """Hold the lock; False if another process holds it and ``wait`` is False. OSError if the
        file cannot be made."""
        if fcntl is None:
            return True
        for _ in range(self.ATTEMPTS):
            fh = open(self.path, "a+")
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
            except OSError:
                fh.close()
                return False
            try:
                same = os.stat(self.path).st_ino == os.fstat(fh.fileno()).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._fh = fh
                if note:
                    fh.seek(0)
                    fh.truncate()
                    fh.write(note)
                    fh.flush()
                return True
            fh.close()                      # its holder removed it as we opened it: take the next one
        raise OSError(f"{self.path}: could not take the lock in {self.ATTEMPTS} attempts "
                      "(other processes keep taking it)")

    def holder(self) -> str:
        """The note of whoever holds the lock ('' if none can be read)."""
        try:
            return self.path.read_text().strip()
        except OSError:
            return ""

    def release(self, remove: bool = True) -> None:
        fh, self._fh = self._fh, None
        if fh is None:
            return
        if remove:
            self.path.unlink(missing_ok=True)       # while still held (see the class docstring)
        if fcntl is not None:
            fcntl.flock(fh, fcntl.LOCK_UN)
        fh.close()

    def __enter__(self) -> "LockFile":
        if not self.held:
            self.take(wait=True)
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def abandoned(path: StrPath) -> bool:
    """True if the lock file ``path`` exists and no process holds it (its holder was killed)."""
    if fcntl is None:
        return False
    try:
        with open(path, "rb") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:                 # missing, or held
        return False
    return True
