"""A results folder owned by one run (or sweep) at a time: a lock file held while it writes."""

import os
from contextlib import contextmanager
from pathlib import Path

from .errors import BadUsageError

#: The lock file in a results folder; its content is the owner's process id (for the message).
LOCK_NAME = ".triwheel.lock"


@contextmanager
def owned(out_dir, what="run"):
    """Hold ``out_dir``'s lock for the block; BadUsageError at once if another process holds it."""
    path = Path(out_dir) / LOCK_NAME
    try:
        import fcntl
    except ImportError:             # not POSIX: no lock
        yield
        return
    try:
        fh = open(path, "a+")
    except OSError as exc:
        raise BadUsageError(f"results folder {str(out_dir)!r} cannot be written: {exc.strerror}") from None
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            owner = fh.read().strip() or "?"
            raise BadUsageError(f"results folder {str(out_dir)!r} is in use by another {what} (process {owner}); "
                                "wait for it or choose another --out") from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
