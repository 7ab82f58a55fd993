"""Tests that need a Debian package skip, with the package named, where it is missing.

CI installs the packages and sets ``TRIWHEEL_REQUIRE_SYSTEM_PACKAGES=1``: there a missing one
fails the test instead, so the README's test command passes on a fresh machine without root
while CI still runs everything.
"""

import ctypes
import os
import shutil

import pytest

#: Set (to 1) by CI after it installed the Debian packages: a test whose package is missing
#: then fails instead of being skipped.
REQUIRE_VARIABLE = "TRIWHEEL_REQUIRE_SYSTEM_PACKAGES"
#: What each system requirement is, how to find it, and the Debian package that brings it.
SYSTEM_PACKAGES = {
    "gcc": ("a C compiler", lambda: shutil.which("gcc") or shutil.which("cc"), "gcc libc6-dev"),
    "libtbb12": ("Intel TBB (Ecos needs libtbb.so.12)", lambda: _loadable("libtbb.so.12"), "libtbb12"),
}


def _loadable(name):
    """The shared library ``name`` if the dynamic loader finds it."""
    try:
        ctypes.CDLL(name)
    except OSError:
        return None
    return name


def require(what: str):
    """Skip (or, with TRIWHEEL_REQUIRE_SYSTEM_PACKAGES=1, fail) when a system package is missing."""
    text, probe, package = SYSTEM_PACKAGES[what]
    if probe():
        return
    message = f"needs {text}: apt-get install {package}"
    if os.environ.get(REQUIRE_VARIABLE, "") not in ("", "0"):
        pytest.fail(f"{message} ({REQUIRE_VARIABLE} is set)")
    pytest.skip(message)
