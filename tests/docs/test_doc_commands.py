"""Every command the README and docs show runs as written (``doc_commands`` says what a command is).

Each document's ``bash`` blocks run in order, in a fresh folder of their own, through ``bash -e``
with this test's Python first on PATH as ``python3`` (and its ``triwheel``) and the session's FMU
cache. A document with a command that takes minutes runs with the slow tests (CI runs them);
the others in the default run. The README's two commands are checked where they run: the test
command is the one ``.ci/run`` runs, and the main command runs in a fresh virtual environment.
"""

import json
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from triwheel.study.cli.main import build_parser

from .doc_commands import DOCUMENTS, ROOT, bash_blocks, inline_triwheel_commands, triwheel_arguments

README = ROOT / "README.md"
#: Minutes a document's blocks may take together (the report and the sweeps docs are the longest).
DOCUMENT_TIMEOUT_S = 1800


def _readme_commands():
    """The README's two commands: (main command, test command), the first two bash blocks."""
    blocks = bash_blocks(README)
    return blocks[0].commands, blocks[1].commands


def _shell_path(tmp_path: Path) -> dict:
    """An environment whose ``python3`` and ``triwheel`` are this test's."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    # wrappers, not links: a virtual environment's Python finds its packages from its own path
    commands = {"python3": [sys.executable], "triwheel": [sys.executable, "-m", "triwheel"]}
    for name, argv in commands.items():
        (bin_dir / name).write_text("#!/bin/sh\nexec " + " ".join(shlex.quote(a) for a in argv) + ' "$@"\n')
        (bin_dir / name).chmod(0o755)
    return {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}"}


def _run_blocks(document: Path, blocks, tmp_path: Path) -> None:
    work = tmp_path / "work"
    work.mkdir()
    env = _shell_path(tmp_path)
    for block in blocks:
        where = f"{document.relative_to(ROOT)}:{block.line}"
        proc = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", block.text], cwd=work, env=env,
                              capture_output=True, text=True, timeout=DOCUMENT_TIMEOUT_S)
        assert proc.returncode == 0, f"{where}: exit {proc.returncode}\n{proc.stdout[-1500:]}\n{proc.stderr[-1500:]}"
        assert "Traceback" not in proc.stderr, f"{where}: {proc.stderr[-1500:]}"


def _documents(heavy: bool):
    readme_blocks = {b.line for b in bash_blocks(README)[:2]}        # the two commands: below
    out = []
    for doc in DOCUMENTS:
        blocks = [b for b in bash_blocks(doc) if not (doc == README and b.line in readme_blocks)]
        if blocks and any(b.heavy for b in blocks) == heavy:
            out.append(pytest.param(doc, blocks, id=str(doc.relative_to(ROOT))))
    return out


@pytest.mark.fmu
@pytest.mark.parametrize("document, blocks", _documents(heavy=False))
def test_the_commands_of_a_document_run_as_written(document, blocks, fmu_dir, tmp_path):
    _run_blocks(document, blocks, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("document, blocks", _documents(heavy=True))
def test_the_long_commands_of_a_document_run_as_written(document, blocks, fmu_dir, tmp_path):
    _run_blocks(document, blocks, tmp_path)


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda d: str(d.relative_to(ROOT)))
def test_every_triwheel_command_shown_parses(document):
    """Inline commands in the prose, and those of every block: the options exist, the values parse."""
    commands = [(n, c) for n, c in inline_triwheel_commands(document)]
    commands += [(b.line, c) for b in bash_blocks(document) for c in b.commands]
    parser = build_parser()
    for line, command in commands:
        for part in command.replace("&&", ";").split(";"):
            arguments = triwheel_arguments(part.strip())
            if arguments is None:
                continue
            try:
                parser.parse_args(arguments)
            except SystemExit as exc:         # --help and --version exit 0 once parsed
                assert exc.code == 0, f"{document.name}:{line}: {part.strip()!r}"
            except Exception as exc:          # noqa: BLE001 - the parser's own error: the command is wrong
                pytest.fail(f"{document.name}:{line}: {part.strip()!r}: {exc}")


def test_the_readme_test_command_is_what_ci_runs():
    _, test_command = _readme_commands()
    assert len(test_command) == 1
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test_command[0] in ci, f"{test_command[0]!r} is not a line of .ci/run"


@pytest.mark.slow
def test_the_readme_main_command_runs_in_a_fresh_environment(tmp_path):
    """The first command, as written, from a copy of the repository, in a new virtual environment
    that sees this one's packages (so it installs triwheel itself and nothing from the network)."""
    (main_command,), _ = _readme_commands()
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    checkout = tmp_path / "triwheel"
    for name in filter(None, files.decode().split("\0")):
        if (ROOT / name).is_file():
            (checkout / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, checkout / name)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    # the new environment sees this one's packages after its own (a .pth file): only triwheel is installed
    where = "import sysconfig; print(sysconfig.get_path('purelib'))"
    purelib = subprocess.run([str(venv / "bin" / "python3"), "-c", where], capture_output=True, text=True,
                             check=True).stdout.strip()
    Path(purelib, "parent-environment.pth").write_text("\n".join(p for p in sys.path if p.endswith("-packages")) + "\n")
    env = {**os.environ, "PATH": f"{venv / 'bin'}{os.pathsep}{os.environ['PATH']}", "VIRTUAL_ENV": str(venv)}
    proc = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", main_command], cwd=checkout, env=env,
                          capture_output=True, text=True, timeout=DOCUMENT_TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = sorted((checkout / "results").glob("SectionV-*"))
    assert len(results) == 1
    summary = json.loads((results[0] / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["t_reached_s"] == 45.0
    assert str(venv) in proc.stderr + proc.stdout or (venv / "bin" / "triwheel").is_file()   # its own triwheel
