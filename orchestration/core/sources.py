"""FMU sources that are built, not shipped: which missing source files stand for an FMU folder's files."""

import os

#: Folders whose FMU files are built, not shipped: a source under one of them that does not exist
#: is looked up by file name in the FMU folder given to :func:`resolve_fmu` (see :func:`built_elsewhere`).
_BUILT_ELSEWHERE = set()


def built_elsewhere(folder) -> None:
    """Declare that the FMU sources under ``folder`` (a package's shipped system files) stand for
    FMUs that are built into an FMU folder. Any other missing source is an error."""
    _BUILT_ELSEWHERE.add(os.path.abspath(str(folder)))


def stands_for_built(source) -> bool:
    """True if ``source`` is a missing file under a folder declared by :func:`built_elsewhere`."""
    path = os.path.abspath(str(source))
    return not os.path.isfile(path) and any(path.startswith(root + os.sep) for root in _BUILT_ELSEWHERE)
