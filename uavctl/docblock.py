"""Generated blocks of Markdown files: the lines between `<!-- NAME:start -->` and `<!-- NAME:end -->`.

Every generated number in README.md and docs/ sits in such a block, written by the command that computes it
(`write`); a test renders the block again and compares it with `read`, so a document and the command behind
its numbers cannot drift apart unnoticed. Standard library only: the tests that compare import nothing heavy.
"""

from __future__ import annotations

import re
from pathlib import Path


def markers(name: str) -> tuple[str, str]:
    """The start and end marker lines of block `name`."""
    return f"<!-- {name}:start -->", f"<!-- {name}:end -->"


def _find(text: str, name: str) -> re.Match[str] | None:
    start, end = markers(name)
    return re.search(rf"{re.escape(start)}\n(.*?)\n{re.escape(end)}", text, re.S)


def read(text: str, name: str) -> str | None:
    """The body of block `name` (the lines between its markers), or None if `text` has no such block."""
    m = _find(text, name)
    return m.group(1) if m else None


def replace(text: str, name: str, body: str, where: str | Path = "the text") -> str:
    """`text` with the body of block `name` replaced by `body`; ValueError naming `where` if there is none."""
    m = _find(text, name)
    if m is None:
        start, end = markers(name)
        raise ValueError(f"{where}: no {start} ... {end} block")
    return text[: m.start(1)] + body + text[m.end(1) :]


def write(path: Path, name: str, body: str) -> None:
    """Replace the body of block `name` in the file at `path`, atomically (a reader sees the old or the new)."""
    from uavctl.atomic import write_text

    write_text(path, replace(path.read_text(encoding="utf-8"), name, body, path))
