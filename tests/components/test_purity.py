"""components/ stays FMI-free: no module imports fmpy or pythonfmu."""

import ast
from pathlib import Path

COMPONENTS = Path(__file__).parents[2] / "components"


def test_components_import_no_fmi_library():
    offenders = []
    for path in COMPONENTS.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            offenders += [f"{path.name}: {n}" for n in names if n.split(".")[0] in ("fmpy", "pythonfmu")]
    assert list(COMPONENTS.rglob("*.py")) and offenders == []
