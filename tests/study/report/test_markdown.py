"""docs/report.md is what the renderer makes of docs/report.json, and the renderer types no number."""

import ast
import copy
import json
import re
import subprocess
import sys
from pathlib import Path

from triwheel.study.report import claims as report_claims
from triwheel.study.report import document, markdown

DOCS = Path(__file__).parents[3] / "docs"
REPORT_JSON, REPORT_MD = DOCS / "report.json", DOCS / "report.md"


def test_docs_report_md_is_rendered_from_docs_report_json():
    numbers = json.loads(REPORT_JSON.read_text())
    assert markdown.render(numbers) == REPORT_MD.read_text()
    # the command docs/report.md names, as written (its output is the file)
    done = subprocess.run([sys.executable, "-m", "triwheel.study.report.markdown", "docs/report.json"],
                          cwd=DOCS.parent, capture_output=True, text=True, check=True)
    assert done.stdout == REPORT_MD.read_text()


def test_the_committed_claims_are_what_the_committed_numbers_give():
    numbers = json.loads(REPORT_JSON.read_text())
    assert report_claims.evaluate(numbers) == numbers["claims"]
    assert document.notes(numbers) == numbers["notes"]


def test_a_number_of_the_json_changes_the_markdown():
    numbers = json.loads(REPORT_JSON.read_text())
    changed = copy.deepcopy(numbers)
    changed["heldout"]["median_cm"] += 1.234
    assert markdown.render(changed) != markdown.render(numbers)
    assert "1.234" not in markdown.render(numbers)


#: Digits a template may hold: names (eq. (35), Fig. 5, Lemma 1, p95, theta_hat4, K_s1, fig6-7), the
#: interval's definition (95 %), and the constants of formulas and definitions (a^2, / 2, < 0, the
#: range [-1, 1] of the normalised outputs, a membership of 1, an output of 0, the exit codes).
ALLOWED = re.compile(r"[Ee]qs?\. \(\d+\)(-\(\d+\))?|eq\. \d+|\(\d+\)-\(\d+\)|Figs?\. \d( and \d|, \d)*|Lemmas? \d|"
                     r"fig\d-\d|[A-Za-z_]+\d+[A-Za-z_\d]*|95 %|95th|\[-1, 1\]|\(0\)|2nd|\^2|/ 2\b|- 1\b|"
                     r"[<>=]=? 0\b|(is|are) [01]\b|exit code is 0|; 2 for bad usage")


def _template_texts(module):
    """The literal text of a module's strings and f-strings (not their format specs, not docstrings)."""
    tree = ast.parse(Path(module.__file__).read_text())
    docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                  if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef)) and n.body
                  and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    specs = {id(v) for n in ast.walk(tree) if isinstance(n, ast.FormattedValue) and n.format_spec
             for v in ast.walk(n.format_spec)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings \
                and id(node) not in specs:
            yield node.value


def test_the_renderer_types_no_number():
    for module in (document, markdown):
        for text in _template_texts(module):
            rest = ALLOWED.sub("", text)
            assert not re.search(r"\d", rest), f"{module.__name__}: {text!r}"
