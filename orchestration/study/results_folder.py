"""A results folder owned by one run (or sweep) at a time: a lock file held while it writes."""

import os
from contextlib import contextmanager
from pathlib import Path

from .errors import BadUsageError

try:
    import fcntl
except ImportError:                 # not POSIX: no lock
    fcntl = None

#: The lock file in a results folder while a run owns it; its content is the owner's process id
#: (for the message). The owner removes it when it ends; one left by a killed owner is taken over.
LOCK_NAME = ".triwheel.lock"
#: Attempts to take the lock when the file is removed under us (its owner ended as we opened it).
ATTEMPTS = 5


def make_out_dir(out_dir) -> Path:
    """``out_dir`` created if need be; BadUsageError naming it if it cannot be."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadUsageError(f"--out {out_dir}: cannot be created: {exc.strerror}") from None
    return out_dir


@contextmanager
def owned(out_dir, what="run"):
    """Hold ``out_dir``'s lock for the block; BadUsageError at once if another process holds it."""
    path = Path(out_dir) / LOCK_NAME
    if fcntl is None:
        yield
        return
    fh = _take(path, out_dir, what)
    with fh:
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        try:
            yield
        finally:
            path.unlink(missing_ok=True)    # while still locked: whoever opened it retries on the next file
            fcntl.flock(fh, fcntl.LOCK_UN)


def _take(path: Path, out_dir, what):
    """The lock file, opened and locked, that is still the one at ``path``."""
    for _ in range(ATTEMPTS):
        try:
            fh = open(path, "a+")
        except OSError as exc:
            raise BadUsageError(f"results folder {str(out_dir)!r} cannot be written: {exc.strerror}") from None
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            owner = fh.read().strip() or "?"
            fh.close()
            raise BadUsageError(f"results folder {str(out_dir)!r} is in use by another {what} (process {owner}); "
                                "wait for it or choose another --out") from None
        try:
            if os.stat(path).st_ino == os.fstat(fh.fileno()).st_ino:
                return fh
        except FileNotFoundError:
            pass
        fh.close()                          # its owner removed it as we opened it: take the next one
    raise BadUsageError(f"results folder {str(out_dir)!r}: could not take its lock file {LOCK_NAME} "
                        f"in {ATTEMPTS} attempts (other processes keep taking it)")
