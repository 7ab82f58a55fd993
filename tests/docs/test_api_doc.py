"""docs/api.md runs as written: its ```python blocks are one doctest, in a folder of their own."""

import doctest
import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.fmu

API_DOC = Path(__file__).resolve().parents[2] / "docs" / "api.md"


def python_blocks(markdown: str) -> str:
    """The ```python blocks of a Markdown text, each ended by a blank line (doctest's end of output)."""
    return "\n\n".join(re.findall(r"^```python\n(.*?)^```$", markdown, flags=re.S | re.M))


def test_the_api_doc_examples_run_as_written(fmu_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                 # the examples write bundle/, seeds.toml and sweep/ here
    test = doctest.DocTestParser().get_doctest(python_blocks(API_DOC.read_text()), {}, "docs/api.md",
                                               str(API_DOC), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.attempted >= 20 and result.failed == 0, f"{result.failed} of {result.attempted} examples failed"
