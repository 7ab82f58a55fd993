"""The core is generic: it imports nothing of the study, the components or the FMUs; no word of
the robot, of one exporting tool, of a cluster or of this command line appears in its source; and
importing it changes nothing of what it does (no registry another module fills)."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import triwheel.core as core

CORE = Path(core.__file__).resolve().parent
#: Words that would mean the core knows the Section V robot (component kinds, roles, variables).
ROBOT_WORDS = ("Plant", "DynamicController", "KinematicCompensator", "Compensator", "robot", "SectionV",
               "Section V", "tau1", "x_r", "theta_hat", "fuzzy", "wheel")
#: Words that would mean the core knows one FMU exporter, a cluster or this command line.
TOOL_WORDS = ("pythonfmu", "PythonFMU", "finalizePythonInterpreter", "dask", "Dask", "distributed",
              "triwheel build", "triwheel run", "--fmu-dir")
#: Packages of triwheel the core may not import.
FORBIDDEN = ("triwheel.components", "triwheel.fmus", "triwheel.study")


def _sources():
    files = sorted(CORE.rglob("*.py")) + sorted(CORE.rglob("*.c"))
    assert len(files) >= 15, files                       # the test reads the real core
    return files


def _imports(path):
    """Absolute names of every module the file imports (relative imports resolved)."""
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = ["triwheel", *path.relative_to(CORE.parent).parent.parts]    # the file's package
            if node.level:
                base = base[:len(base) - node.level + 1]
                out.append(".".join(base + ([node.module] if node.module else [])))
            else:
                out.append(node.module)
    return out


def test_the_core_imports_nothing_of_the_study_components_or_fmus():
    for path in _sources():
        if path.suffix != ".py":
            continue
        bad = [m for m in _imports(path) if m.startswith(FORBIDDEN)]
        assert not bad, f"{path.name} imports {bad}"


def test_no_word_of_the_robot_in_the_core():
    for path in _sources():
        text = path.read_text()
        found = [w for w in ROBOT_WORDS if re.search(rf"\b{re.escape(w)}\b", text)]
        assert not found, f"{path.name} names {found}"


def test_no_word_of_an_exporter_a_cluster_or_the_command_line_in_the_core():
    for path in _sources():
        text = path.read_text()
        found = [w for w in TOOL_WORDS if w in text]
        assert not found, f"{path.name} names {found}"


def test_importing_the_core_loads_nothing_else_of_triwheel():
    code = ("import sys, triwheel.core, triwheel.core.fmi.slave; "
            "print(sorted(m for m in sys.modules if m.startswith('triwheel') "
            "and not m.startswith('triwheel.core')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['triwheel']"
