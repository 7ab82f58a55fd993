"""triwheel: FMI co-simulation of the hierarchical tracking controller of a tri-wheeled robot.

The Python API (``triwheel.simulate``, ``load_system``, ``export``, ``sweep``, ``build_fmus``;
``docs/api.md``), the version, and the packages: ``triwheel.components`` (the paper's
algorithms), ``triwheel.fmus`` (the FMUs), ``triwheel.core`` (a generic co-simulation core) and
``triwheel.study`` (the Section V study and the command line). Importing this package loads none
of them; each name is imported when first used.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("triwheel")
except PackageNotFoundError:           # a source tree that was never installed
    __version__ = "0+unknown"

_API = ("build_fmus", "export", "load_system", "simulate", "sweep")
__all__ = ["__version__", *_API]


def __getattr__(name):
    if name in _API:
        return getattr(import_module(".study.api", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
