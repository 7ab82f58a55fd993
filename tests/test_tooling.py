"""The tooling that keeps the code as it is: ruff (pyflakes, pycodestyle, bugbear, isort) and mypy
(strict for the core and the components), with the configuration in pyproject.toml."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The package as installed, from the source folders (``package-dir`` in pyproject.toml).
PACKAGE = {"triwheel": "orchestration", "triwheel/components": "components", "triwheel/fmus": "fmus"}


def test_ruff_finds_nothing():
    proc = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", str(ROOT)], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:]


def _package_tree(into: Path) -> Path:
    """The ``triwheel`` package as pyproject.toml installs it, made of links to the source folders
    (mypy checks it as installed, whether this checkout is installed editable or not)."""
    top = into / "triwheel"
    top.mkdir(parents=True)
    for entry in (ROOT / PACKAGE["triwheel"]).iterdir():
        if entry.name != "__pycache__":
            (top / entry.name).symlink_to(entry)
    for name in ("components", "fmus"):
        (top / name).symlink_to(ROOT / PACKAGE[f"triwheel/{name}"])
    return into


@pytest.mark.slow
def test_mypy_finds_nothing(tmp_path):
    tree = _package_tree(tmp_path / "tree")
    proc = subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
                           "--cache-dir", str(tmp_path / "cache")], capture_output=True, text=True, cwd=tree,
                          env={"MYPYPATH": str(tree), "PATH": "/usr/bin:/bin"}, timeout=1200)
    assert proc.returncode == 0, proc.stdout[-5000:]
