"""docs/api.md and the README's Python examples run as written: each document's ```python blocks
are one doctest, in a folder of their own."""

import doctest
import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = [ROOT / "docs" / "api.md", ROOT / "README.md"]


def python_blocks(markdown: str) -> str:
    """The ```python blocks of a Markdown text, each ended by a blank line (doctest's end of output)."""
    return "\n\n".join(re.findall(r"^```python\n(.*?)^```$", markdown, flags=re.S | re.M))


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda d: d.name)
def test_the_python_examples_run_as_written(document, fmu_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                 # the examples write bundle/, seeds.toml and sweep/ here
    test = doctest.DocTestParser().get_doctest(python_blocks(document.read_text()), {}, document.name,
                                               str(document), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted >= 2 and result.failed == 0, f"{result.failed} of {result.attempted} examples failed"
