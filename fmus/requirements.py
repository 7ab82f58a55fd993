"""What an FMU needs of the Python that runs it, checked before anything else is imported.

pythonfmu runs the FMU's code in the host's interpreter (a Python host's own, or the libpython a
C host preloads). When that Python is too old, or lacks numpy or scipy, the import that fails
first is somewhere deep in the components; this check names the real missing piece instead, in
the ImportError that pythonfmu passes to the host's logger. Standard library only, and syntax
that any Python 3 parses, so the message also reaches a host with an old Python.
"""

import importlib.util
import sys

#: The oldest Python the FMUs run on: the components read their rule file with tomllib (3.11).
PYTHON_MIN = (3, 11)
#: The oldest numpy and scipy the FMUs are tested with (as the package's own requirements).
PACKAGES_MIN = {"numpy": (2, 0), "scipy": (1, 13)}
#: What each FMU imports at run time (the plant and the controller need no scipy).
NEEDS = {"Plant": ("numpy",), "DynamicController": ("numpy",), "KinematicCompensator": ("numpy", "scipy")}


def _version(module_name):
    """(major, minor) of an installed package, or None if it cannot be read."""
    try:
        from importlib.metadata import version
        return tuple(int(part) for part in version(module_name).split(".")[:2])
    except Exception:       # noqa: BLE001 - no metadata, or a version that is not numeric
        return None


def missing(model, python=None, find=None, version=None):
    """What this Python lacks for the FMU ``model``: a list of sentences, empty if nothing."""
    python = python or tuple(sys.version_info[:3])
    find = find or importlib.util.find_spec
    version = version or _version
    here = f"Python {'.'.join(map(str, python))} ({sys.executable or 'embedded'})"
    if tuple(python[:2]) < PYTHON_MIN:
        return [f"the {model} FMU needs Python >= {'.'.join(map(str, PYTHON_MIN))}; this host runs {here}"]
    out = []
    for name in NEEDS.get(model, ("numpy", "scipy")):
        floor = PACKAGES_MIN[name]
        if find(name) is None:
            out.append(f"the {model} FMU needs {name} >= {'.'.join(map(str, floor))}, which {here} cannot "
                       f"import (install it into that Python, or point the host to one that has it)")
            continue
        found = version(name)
        if found is not None and found < floor:
            out.append(f"the {model} FMU needs {name} >= {'.'.join(map(str, floor))}; {here} has "
                       f"{'.'.join(map(str, found))}")
    return out


def check(model):
    """Raise ImportError naming everything this Python lacks for the FMU ``model``."""
    problems = missing(model)
    if problems:
        raise ImportError("; ".join(problems))
