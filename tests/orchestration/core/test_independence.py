"""The core names no model: it imports nothing of the study, the components or the FMUs, and no
word of the robot appears in its source."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import triwheel.orchestration.core as core

CORE = Path(core.__file__).resolve().parent
#: Words that would mean the core knows the Section V robot (component kinds, roles, variables).
ROBOT_WORDS = ("Plant", "DynamicController", "KinematicCompensator", "Compensator", "robot", "SectionV",
               "Section V", "tau1", "x_r", "theta_hat", "fuzzy", "wheel")
#: Packages of triwheel the core may not import.
FORBIDDEN = ("triwheel.components", "triwheel.fmus", "triwheel.orchestration.study")


def _sources():
    files = sorted(CORE.glob("*.py")) + sorted(CORE.glob("*.c"))
    assert len(files) >= 10, files                       # the test reads the real core
    return files


def _imports(path):
    """Absolute names of every module the file imports (relative imports resolved)."""
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = "triwheel.orchestration.core".split(".")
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


def test_importing_the_core_loads_nothing_else_of_triwheel():
    code = ("import sys, triwheel.orchestration.core, triwheel.orchestration.core.fmu_slave; "
            "print(sorted(m for m in sys.modules if m.startswith('triwheel') "
            "and not m.startswith('triwheel.orchestration.core')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['triwheel', 'triwheel.orchestration']"
