"""Write measured tables into the docs: the text between ``<!-- generated: NAME -->`` and
``<!-- end: NAME -->`` in a Markdown file is replaced by what a benchmark renders from its
JSON, so a number in the docs is never copied by hand (issue 24)."""
from __future__ import annotations

import os
import re

__all__ = ["replace_block", "load_line"]


def replace_block(path, name, text):
    """Replace the generated block ``name`` of ``path`` by ``text`` (atomically)."""
    with open(path, encoding="utf-8") as fh:
        doc = fh.read()
    start, end = f"<!-- generated: {name} -->", f"<!-- end: {name} -->"
    pattern = re.compile(re.escape(start) + r".*?" + re.escape(end), re.S)
    if not pattern.search(doc):
        raise ValueError(f"{path} has no block {start} ... {end}")
    doc = pattern.sub(lambda _: f"{start}\n{text.rstrip()}\n{end}", doc)
    tmp = f"{path}.tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(doc)
    os.replace(tmp, path)


def load_line(doc):
    """'load average a / b at start / end' from a benchmark document's machine record."""
    m = doc.get("machine", {})
    a, b = m.get("loadavg_start"), m.get("loadavg_end")
    if a is None or b is None:
        return "load average not recorded"
    return f"load average {a[0]:.1f} at the start, {b[0]:.1f} at the end (2 cores)"
