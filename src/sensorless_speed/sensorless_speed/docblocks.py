"""Measured numbers in the README and docs sit in blocks that a command writes.

A block is::

    <!-- generated: make compare (2026-12-22) -->
    ...what the command wrote...
    <!-- end generated -->

The marker names the command that writes the block and the day it last did; nothing
between the markers is typed by hand. The commands (``make compare``, ``make
reproduce``, ``make bags``, the benchmarks) call :func:`write_block`; the test suite
checks that every block is well formed and that the cheap ones equal what their
command gives now (``test/integration/test_doc_blocks.py``).
"""

from __future__ import annotations

import datetime
import re
import sys
from dataclasses import dataclass
from pathlib import Path

END = "<!-- end generated -->"
_BEGIN = re.compile(r"<!-- generated: (?P<command>.+?)(?: \((?P<date>\d{4}-\d{2}-\d{2})\))? -->")


@dataclass(frozen=True)
class Block:
    """One generated block of a text."""

    command: str
    date: str | None
    content: str
    #: character offsets of the content (between the two marker lines)
    start: int
    end: int


def blocks(text: str) -> list[Block]:
    """Every generated block of ``text``, in order; ValueError names a block left open."""
    out = []
    pos = 0
    while (m := _BEGIN.search(text, pos)) is not None:
        start = m.end() + 1 if text[m.end() : m.end() + 1] == "\n" else m.end()
        end = text.find(END, start)
        nxt = _BEGIN.search(text, start)
        if end < 0 or (nxt is not None and nxt.start() < end):
            raise ValueError(f"the block of {m['command']!r} has no {END}")
        out.append(Block(m["command"], m["date"], text[start:end].rstrip("\n"), start, end))
        pos = end + len(END)
    return out


def replace_block(text: str, command: str, content: str, date: str | None = None) -> str:
    """``text`` with the block of ``command`` holding ``content`` (dated ``date``,
    default today); KeyError when the text has no block of that command."""
    date = date or datetime.date.today().isoformat()
    for b in blocks(text):
        if b.command == command:
            head = text[: b.start].rstrip("\n")
            head = head[: head.rfind("<!-- generated:")]
            marker = f"<!-- generated: {command} ({date}) -->"
            return f"{head}{marker}\n{content.rstrip()}\n{text[b.end :]}"
    raise KeyError(f"no block of {command!r}")


def write_block(path: str | Path, command: str, content: str) -> bool:
    """Write ``content`` into the block of ``command`` in the file at ``path``; False
    (the file unchanged) when it has no such block or does not exist."""
    path = Path(path)
    if not path.is_file():
        return False
    try:
        path.write_text(replace_block(path.read_text(), command, content))
    except KeyError:
        return False
    return True


def publish(lines: list[str], doc: str | Path, command: str) -> int:
    """Print a benchmark's lines and write them into ``doc``'s block of ``command`` (a
    note on stderr when it did); the exit status, 0."""
    text = "\n".join(lines)
    print(text)
    if write_block(doc, command, text):
        print(f"{doc} updated", file=sys.stderr)
    return 0
