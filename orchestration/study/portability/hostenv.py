"""``triwheel host-env``: the environment a non-Python FMI host needs for triwheel's FMUs.

pythonfmu's FMU binaries leave the Python C-API symbols unresolved and start an
interpreter in the host process on first instantiation. A C or C++ importer
(fmusim, a libcosim or Ecos command-line build, a tool's own importer) therefore
needs

- the shared libpython of the Python the FMUs are meant for, loaded before the FMU
  (``LD_PRELOAD``; the minor version must match: the scripts use its C API), and
- that Python's standard library (``PYTHONHOME``) and the site-packages holding
  numpy and scipy (``PYTHONPATH``), which the FMUs import at run time.

This module finds all three for the running interpreter and prints them as shell
lines. An interpreter built without ``--enable-shared`` has no libpython to preload:
the command says so and exits 1. It needs only the standard library: ``triwheel export``
puts a copy of it into the bundle as ``host_env.py`` (``python3 host_env.py [--format env]``).
"""

import os
import site
import sys
import sysconfig
from dataclasses import dataclass, field
from pathlib import Path

HELP = "print the environment lines a C/C++ FMI host needs to load the FMUs (libpython, PYTHONPATH)"

#: Packages the FMUs import at run time (pythonfmu itself travels inside each FMU).
RUNTIME_PACKAGES = ("numpy", "scipy")


@dataclass
class HostEnvironment:
    """What a non-Python host needs, for one interpreter; ``libpython`` is None if it has none."""

    python: str
    version: str                      # "3.11"
    libpython: str | None
    home: str
    path: list = field(default_factory=list)
    missing: list = field(default_factory=list)   # runtime packages this interpreter cannot import

    def variables(self) -> dict:
        """{name: value} of the environment variables, in the order to set them."""
        out = {}
        if self.libpython:
            out["LD_PRELOAD"] = self.libpython
        out["PYTHONHOME"] = self.home
        out["PYTHONPATH"] = os.pathsep.join(self.path)
        return out


def _loaded_libpython(version: str):
    """The libpython this process has mapped, if the interpreter is linked against a shared one."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            for line in maps:
                parts = line.split(None, 5)
                path = parts[5].strip() if len(parts) == 6 else ""
                name = os.path.basename(path)
                if name.startswith(f"libpython{version}") and ".so" in name and os.path.isfile(path):
                    return os.path.realpath(path)
    except OSError:
        pass
    return None


def find_libpython(version: str | None = None):
    """Path of the shared libpython of this interpreter's version, or None when there is none."""
    version = version or f"{sys.version_info.major}.{sys.version_info.minor}"
    loaded = _loaded_libpython(version)
    if loaded:
        return loaded
    var = sysconfig.get_config_var
    dirs = [d for d in (var("LIBDIR"), var("LIBPL")) if d]
    if var("LIBDIR") and var("MULTIARCH"):
        dirs.append(os.path.join(var("LIBDIR"), var("MULTIARCH")))
    names = [n for n in (var("INSTSONAME"), var("LDLIBRARY")) if n and ".so" in n]
    abi = sys.abiflags
    names += [f"libpython{version}{abi}.so.1.0", f"libpython{version}{abi}.so"]
    for d in dirs:
        for n in names:
            p = os.path.join(d, n)
            if os.path.isfile(p) and n.startswith(f"libpython{version}"):
                return os.path.realpath(p)
    return None


def _package_dir(name):
    import importlib.util
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        return None
    return str(Path(list(spec.submodule_search_locations)[0]).resolve().parent)


def host_environment() -> HostEnvironment:
    """The environment for the running interpreter."""
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    path, missing = [], []
    for name in RUNTIME_PACKAGES:
        d = _package_dir(name)
        if d is None:
            missing.append(name)
        elif d not in path:
            path.append(d)
    for d in [*site.getsitepackages(), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]:
        d = str(Path(d).resolve())
        if Path(d).is_dir() and d not in path:
            path.append(d)
    return HostEnvironment(python=sys.executable, version=version, libpython=find_libpython(version),
                           home=sys.base_prefix, path=path, missing=missing)


def _quote(value: str) -> str:
    import shlex
    return shlex.quote(value)


def env_lines(env: HostEnvironment, form: str = "sh") -> list:
    """The environment as ``export NAME=value`` (sh) or ``NAME=value`` (env) lines."""
    prefix = "export " if form == "sh" else ""
    return [f"{prefix}{k}={_quote(v) if form == 'sh' else v}" for k, v in env.variables().items()]


def add_arguments(parser) -> None:
    parser.add_argument("--format", choices=("sh", "env"), default="sh",
                        help="sh: 'export NAME=value' lines to source (default); env: NAME=value lines "
                             "for env(1), docker --env-file or systemd")


def run(args) -> int:
    env = host_environment()
    if env.libpython is None:
        print(f"host-env: error: {env.python} (Python {env.version}) has no shared libpython "
              f"(built without --enable-shared): a C/C++ host cannot load the FMUs with this interpreter. "
              f"Use a Python {env.version} built with --enable-shared (Debian: package libpython{env.version}; "
              f"pyenv: PYTHON_CONFIGURE_OPTS=--enable-shared) that has numpy and scipy, "
              f"and run this command with it.", file=sys.stderr)
        return 1
    if env.missing:
        print(f"host-env: error: {env.python} cannot import {', '.join(env.missing)}, which the FMUs "
              f"import at run time; install them into this interpreter first.", file=sys.stderr)
        return 1
    if args.format == "sh":
        print(f"# for a C/C++ FMI host loading pythonfmu FMUs with Python {env.version} ({env.python})")
    for line in env_lines(env, args.format):
        print(line)
    return 0


def main(argv=None) -> int:
    import argparse
    parser = argparse.ArgumentParser(description=HELP)
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
