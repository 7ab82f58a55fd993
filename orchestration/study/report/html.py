"""The page of ``triwheel report``: the sections of ``document`` as one self-contained HTML file, the
figures embedded as base64 PNG."""

import base64
import html
from pathlib import Path

from .document import sections

STYLE = """body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0;font-size:0.85em}td,th{border:1px solid #bbb;padding:4px 8px;
vertical-align:top}th{background:#eee}.pass{background:#d8f5d8}.fail{background:#f8d0d0}
img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}figcaption{font-size:0.85em;color:#555}"""

#: Section ids in order: the tests check that each is on the page.
SECTIONS = ("summary", "claims", "heldout", "baselines", "ablations", "adaptation", "sensitivities", "fig5", "fig6-7",
            "internals", "robustness", "notes", "method")


def _e(text) -> str:
    return html.escape(str(text))


def image(path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img alt="{_e(Path(path).stem)}" src="data:image/png;base64,{data}">'


def _block(block, figures) -> str:
    kind = block[0]
    if kind == "p":
        return f"<p>{_e(block[1])}</p>"
    if kind == "table":
        _, header, rows, classes = block
        out = ["<table><tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr>"]
        for i, r in enumerate(rows):
            cls = f' class="{classes[i]}"' if classes and classes[i] else ""
            out.append(f"<tr{cls}>" + "".join(f"<td>{_e(c)}</td>" for c in r) + "</tr>")
        return "\n".join(out) + "</table>"
    if kind == "figure":
        _, name, caption = block
        if name not in figures:
            return f"<p><em>{_e(caption)}: not drawn</em></p>"
        return f"<figure>{image(figures[name])}<figcaption>{_e(caption)}</figcaption></figure>"
    raise ValueError(f"unknown block {kind!r}")


def page(numbers: dict, figures: dict) -> str:
    """The HTML text of the report from its numbers and {figure name: PNG path}."""
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>triwheel report</title>"
             f"<style>{STYLE}</style></head><body>",
             "<h1>triwheel report: Section V of Tsai, Wang &amp; Chang, every claim with a falsifier</h1>"]
    for sec in sections(numbers):
        body = "\n".join(_block(b, figures) for b in sec["blocks"])
        parts.append(f'<section id="{sec["id"]}"><h2>{_e(sec["title"])}</h2>\n{body}\n</section>')
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
