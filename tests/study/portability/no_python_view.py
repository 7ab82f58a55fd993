"""A view of this machine in which no Python exists: for running FMUs as on a machine without one.

As root, ``unshare -m`` gives a private mount namespace; in it every Python installation is
covered (a tmpfs over each folder, /dev/null bound over each libpython and python binary), and
the command runs with a bare environment (``env -i PATH=/usr/bin:/bin HOME=/tmp``). Nothing
changes outside the namespace. Without root (or without ``unshare``) there is no such view:
:func:`why_not` says why, and the tests skip naming it.
"""

import glob
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

#: The environment of a command in the view: nothing of this process's ...
BARE_ENV = ("PATH=/usr/bin:/bin", "HOME=/tmp")
#: ... but the OpenBLAS settings of this machine (they choose OpenBLAS's kernels, whose last digits
#: differ: a run in the view equals one outside only with the same ones)
KEPT = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")


def environment() -> list:
    """NAME=value of a command's environment in the view."""
    return [*BARE_ENV, *(f"{k}={os.environ[k]}" for k in KEPT if k in os.environ)]


def folders() -> list:
    """The folders of every Python installation here (pyenv's root, this interpreter's prefixes, the system's)."""
    found = {os.environ.get("PYENV_ROOT") or str(Path.home() / ".pyenv"), sys.prefix, sys.base_prefix}
    for pattern in ("/usr/lib/python3*", "/usr/local/lib/python3*", "/usr/lib/python2*", "/opt/python*",
                    "/usr/local/python*"):
        found.update(glob.glob(pattern))
    system = {"/usr", "/usr/local", "/", ""}
    real = sorted({os.path.realpath(f) for f in found if f not in system and os.path.isdir(f)})
    return [f for f in real if not any(f.startswith(other + "/") for other in real)]   # a covered folder's too


def files() -> list:
    """Every libpython and python executable outside those folders."""
    found = set()
    for pattern in ("/usr/lib/x86_64-linux-gnu/libpython*", "/usr/lib/libpython*", "/usr/local/lib/libpython*",
                    "/lib/x86_64-linux-gnu/libpython*", "/usr/bin/python*", "/usr/local/bin/python*", "/bin/python*"):
        found.update(os.path.realpath(p) for p in glob.glob(pattern) if os.path.isfile(p) and not os.path.islink(p))
    return sorted(found)


def why_not() -> str:
    """'' if a view can be made here, else why not."""
    if os.geteuid() != 0:
        return "the no-Python view needs root (a mount namespace with the Python installations covered)"
    if not shutil.which("unshare") or not shutil.which("mount"):
        return "the no-Python view needs unshare and mount (util-linux)"
    probe = subprocess.run(["unshare", "-m", "true"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"unshare -m is refused here: {probe.stderr.strip()}"
    return ""


def script(command: list) -> str:
    """The shell script that covers every Python, then runs ``command`` with a bare environment."""
    lines = ["set -e"]
    lines += [f"mount -t tmpfs tmpfs {shlex.quote(f)}" for f in folders()]
    lines += [f"mount --bind /dev/null {shlex.quote(f)}" for f in files()]
    lines.append("exec env -i " + " ".join(shlex.quote(e) for e in environment()) + " "
                 + " ".join(shlex.quote(str(a)) for a in command))
    return "\n".join(lines)


def run(command: list, timeout: float = 600, cwd=None) -> subprocess.CompletedProcess:
    """``command`` in the view (a new one each call), its output captured."""
    return subprocess.run(["unshare", "-m", "sh", "-c", script(command)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)
