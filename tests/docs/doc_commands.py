"""The commands the README and docs show, found as a reader finds them.

A command is a line of a fenced ``bash`` block (a line ending in ``\\`` continues on the next); a
``text`` block is a usage synopsis or output, not a command. Inline code in the prose that starts
with ``triwheel `` is a command too (it must parse; the blocks run). The README's and docs' blocks
are run as written by ``test_doc_commands``, each document in a folder of its own, its blocks in
order (a later block may use what an earlier one wrote).
"""

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: The documents whose commands are run: the README and every page of docs/.
DOCUMENTS = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
#: Commands that take minutes, not seconds: the documents that hold one run with the slow tests
#: (a run or an engine of at most SHORT_RUN_S simulated seconds is not one).
HEAVY = re.compile(r"pip install|^triwheel (run|report|sweep|compare|bench)\b(?!.*--(dry-run|help|quick))"
                   r"|run_engine\.py")
SHORT_RUN_S = 5.0
_T_END = re.compile(r"--t-end[= ]([\d.]+)")


def is_heavy(command: str) -> bool:
    """True if ``command`` takes minutes (see :data:`HEAVY`)."""
    if not HEAVY.search(command):
        return False
    short = _T_END.search(command)
    return not (short and re.match(r"^(triwheel (run|compare)|python3 \S*run_engine\.py)\b", command)
                and float(short.group(1)) <= SHORT_RUN_S)


@dataclass(frozen=True)
class Block:
    document: Path
    line: int               # of the opening fence, 1-based
    text: str

    @property
    def commands(self) -> list[str]:
        """The block's commands, continuation lines joined, comments and blank lines left out."""
        out, current = [], ""
        for raw in self.text.splitlines():
            line = raw.rstrip()
            if current:
                current += " " + line.strip()
            elif line.strip() and not line.strip().startswith("#"):
                current = line.strip()
            if current.endswith("\\"):
                current = current[:-1].rstrip()
                continue
            if current:
                out.append(current)
            current = ""
        return out

    @property
    def heavy(self) -> bool:
        return any(is_heavy(part.strip()) for c in self.commands for part in re.split(r"&&|\|\||;", c))


def bash_blocks(document: Path) -> list[Block]:
    """The ``bash`` blocks of a Markdown document, in order."""
    text = document.read_text()
    return [Block(document, text.count("\n", 0, m.start()) + 1, m.group(1))
            for m in re.finditer(r"^```bash\n(.*?)^```$", text, flags=re.S | re.M)]


def inline_triwheel_commands(document: Path) -> list[tuple[int, str]]:
    """(line, command) of each inline code span in the prose that is a triwheel command with
    arguments (a bare ``triwheel run`` names the command, as a title would)."""
    out = []
    in_block = False
    for number, line in enumerate(document.read_text().splitlines(), start=1):
        if line.startswith("```"):
            in_block = not in_block
            continue
        if not in_block:
            out += [(number, span) for span in re.findall(r"`(triwheel [^`]+)`", line) if len(span.split()) > 2]
    return out


def triwheel_arguments(command: str) -> list[str] | None:
    """The arguments of a ``triwheel ...`` command (shell words after ``triwheel``), or None if the
    command is not one (or is a usage synopsis with ``[...]`` or ``|`` alternatives)."""
    try:
        words = shlex.split(command, comments=True)
    except ValueError:
        return None
    if not words or words[0] != "triwheel" or any(w.startswith("[") or "|" in w or w.endswith("...") for w in words):
        return None
    return words[1:]
