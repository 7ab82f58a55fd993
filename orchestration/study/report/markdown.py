"""docs/report.md from a report.json: the sections of ``document`` as Markdown, and how to make them.

    python -m triwheel.study.report.markdown docs/report.json > docs/report.md

prints the Markdown of a ``report.json`` (``triwheel report`` writes one in its folder; docs/report.json
is the default run's). Every number comes from the JSON: the renderer's own text has none.
"""

import json
import sys
from pathlib import Path

from .document import sections

HEAD = """# The report: `triwheel report`

```text
triwheel report [--out DIR] [--seeds N] [--scheduler ADDR] [--workers N] [--t-end S]
                [--fmu-dir DIR] [--no-progress] [--dry-run]
```

One command runs the Section V study and writes into `--out` (default `results/report-<time>/`)
`report.html` (self-contained, every figure embedded), `report.json` (every number, the claims),
`runs.json` (each run's metrics), `figures/*.png` and the rule files of the ablations; it prints the
claims. `--seeds N` sets the number of held-out seeds per kinematic law; `--t-end` shortens every
run (for a quick look: the claims' thresholds are meant for the full runs). The exit code is 0 when
the report is written, whatever the claims say; 2 for bad usage.

This file is generated: `python -m triwheel.study.report.markdown docs/report.json > docs/report.md`
renders the `report.json` of a default `triwheel report` (committed as docs/report.json), and a test
checks that the two agree. The figures are in the report's folder (`report.html`), not here.
"""


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _block(block) -> str:
    kind = block[0]
    if kind == "p":
        return block[1]
    if kind == "table":
        _, header, rows, _ = block
        lines = ["| " + " | ".join(_cell(h) for h in header) + " |", "|" + " --- |" * len(header)]
        lines += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
        return "\n".join(lines)
    if kind == "figure":
        return f"*Figure ({block[1]}.png in report.html): {block[2]}.*"
    raise ValueError(f"unknown block {kind!r}")


def render(numbers: dict) -> str:
    """The Markdown of a report's numbers (the dict of its report.json)."""
    parts = [HEAD.rstrip()]
    for sec in sections(numbers):
        parts.append(f"## {sec['title']}")
        parts += [_block(b) for b in sec["blocks"]]
    return "\n\n".join(parts) + "\n"


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m triwheel.study.report.markdown REPORT_JSON", file=sys.stderr)
        return 2
    try:
        numbers = json.loads(Path(args[0]).read_text())
    except (OSError, ValueError) as exc:
        print(f"triwheel: {args[0]}: cannot read the report's numbers ({exc})", file=sys.stderr)
        return 2
    sys.stdout.write(render(numbers))
    return 0


if __name__ == "__main__":
    sys.exit(main())
