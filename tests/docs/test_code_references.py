"""The code the docs point to exists: every `path: name, name` reference of docs/equations.md names
a function, class or method (``Class.method``) of that file, and every path the docs name in code
spans is a file or folder of the repository."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))


def _defined(path: Path) -> set[str]:
    """Names a file defines at its top level, and Class.method for the methods of its classes."""
    tree = ast.parse(path.read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        if isinstance(node, ast.ClassDef):
            names |= {f"{node.name}.{f.name}" for f in node.body if isinstance(f, ast.FunctionDef)}
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names |= {t.id for t in targets if isinstance(t, ast.Name)}
    return names


def test_every_equation_points_to_code_that_exists():
    text = (ROOT / "docs" / "equations.md").read_text()
    references = re.findall(r"`([\w/]+\.py): ([\w., ]+)`", text)
    assert len(references) >= 15
    for path, names in references:
        defined = _defined(ROOT / path)
        for name in (n.strip() for n in names.split(",")):
            assert name in defined, f"docs/equations.md: {path} has no {name}"


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda d: d.name)
def test_every_path_the_docs_name_exists(document):
    """A code span that looks like a repository path (a folder of the repository, then more) is one."""
    tops = {"components", "fmus", "orchestration", "tests", "docs", ".ci"}
    for span in re.findall(r"`([^`\s]+)`", document.read_text()):
        path = span.split(":")[0].rstrip(".,")
        if "/" in path and path.split("/")[0] in tops and not any(c in path for c in "*<>{}$"):
            assert (ROOT / path).exists(), f"{document.name}: {path} does not exist"
