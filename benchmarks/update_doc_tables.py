"""Paste each generated table file between its markers in the docs.

A doc (README.md or docs/*.md) holds a generated table as::

    <!-- table: tables/controller.md -->
    ...the text of docs/tables/controller.md...
    <!-- /table -->

with the path relative to the doc's own directory. The files are written by the benchmarks'
``--markdown PATH`` option. Usage::

    python benchmarks/update_doc_tables.py           # rewrite the text between the markers
    python benchmarks/update_doc_tables.py --check   # only report, exit 1 when out of date

``tests/test_doc_tables.py`` runs the check.
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

OPEN = re.compile(r"^<!-- table: (?P<path>\S+) -->[ \t]*$", re.M)
CLOSE = re.compile(r"^<!-- /table -->[ \t]*$", re.M)


class MarkerError(ValueError):
    """A table marker that is not closed, or closed without being opened."""


@dataclass(frozen=True)
class Block:
    """One marked table: the file it names and the text between the markers.

    ``start`` and ``end`` delimit the inner text in the doc (after the opening marker's line,
    before the closing marker).
    """

    doc: Path
    target: Path
    start: int
    end: int
    inner: str
    line: int


def docs(root: Path = ROOT) -> list[Path]:
    """The documents that may hold table markers."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def blocks(doc: Path, text: str | None = None) -> list[Block]:
    """Every marked table of ``doc``, in order."""
    text = doc.read_text(encoding="utf-8") if text is None else text
    found = []
    pos = 0
    while True:
        m = OPEN.search(text, pos)
        stray = CLOSE.search(text, pos, m.start() if m else len(text))
        if stray:
            raise MarkerError(f"{doc.name}:{text.count(chr(10), 0, stray.start()) + 1}:"
                              " '<!-- /table -->' without an opening table marker")
        if m is None:
            return found
        line = text.count("\n", 0, m.start()) + 1
        start = m.end() + 1
        close = CLOSE.search(text, start)
        nxt = OPEN.search(text, start)
        if close is None or (nxt is not None and nxt.start() < close.start()):
            raise MarkerError(f"{doc.name}:{line}: table marker for {m['path']!r} is not"
                              " closed by '<!-- /table -->'")
        found.append(Block(doc, (doc.parent / m["path"]).resolve(), start, close.start(),
                           text[start:close.start()], line))
        pos = close.end()


def expected_inner(target: Path) -> str:
    """What the text between the markers must be for ``target``: its content, with one
    blank line on each side."""
    return "\n" + target.read_text(encoding="utf-8").strip() + "\n\n"


def problems(doc: Path, text: str | None = None) -> list[str]:
    """One message per marked table of ``doc`` that names a missing file or differs from
    it (a marker error is a message too)."""
    try:
        found = blocks(doc, text)
    except MarkerError as exc:
        return [str(exc)]
    out = []
    for b in found:
        where = f"{doc.name}:{b.line}"
        if not b.target.is_file():
            out.append(f"{where}: table marker points at a missing file {b.target}")
        elif b.inner.strip() != b.target.read_text(encoding="utf-8").strip():
            out.append(f"{where}: the table differs from {b.target}; run"
                       " python benchmarks/update_doc_tables.py")
    return out


def update(doc: Path) -> bool:
    """Paste every marked table of ``doc``; True when the file changed. A marker naming a
    missing file is an error."""
    text = doc.read_text(encoding="utf-8")
    new, last = [], 0
    for b in blocks(doc, text):
        if not b.target.is_file():
            raise FileNotFoundError(f"{doc.name}:{b.line}: table marker points at a missing"
                                    f" file {b.target}")
        new += [text[last:b.start], expected_inner(b.target)]
        last = b.end
    new.append(text[last:])
    out = "".join(new)
    if out != text:
        doc.write_text(out, encoding="utf-8")
        return True
    return False


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true",
                    help="report the tables that are out of date; change nothing")
    args = ap.parse_args(argv)
    if args.check:
        msgs = [m for d in docs() for m in problems(d)]
        for m in msgs:
            print(m)
        return 1 if msgs else 0
    for d in docs():
        if update(d):
            print(f"updated {d.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
