"""Where a process puts its temporary files: a Dask worker's own folder, else the temp folder."""

import sys
import tempfile
from pathlib import Path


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
