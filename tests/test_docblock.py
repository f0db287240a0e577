"""uavctl.docblock: generated blocks between <!-- NAME:start --> and <!-- NAME:end --> markers."""

from pathlib import Path

import pytest

from uavctl import docblock


def test_replace_swaps_only_the_named_block_and_read_returns_it() -> None:
    text = "a\n<!-- x:start -->\nold\n<!-- x:end -->\nb\n<!-- y:start -->\nkeep\n<!-- y:end -->\n"
    out = docblock.replace(text, "x", "new\nlines")
    assert out == "a\n<!-- x:start -->\nnew\nlines\n<!-- x:end -->\nb\n<!-- y:start -->\nkeep\n<!-- y:end -->\n"
    assert docblock.read(out, "x") == "new\nlines" and docblock.read(out, "y") == "keep"
    assert docblock.replace(out, "x", "old") == text


def test_a_missing_block_is_named_with_its_file() -> None:
    assert docblock.read("no markers", "x") is None
    with pytest.raises(ValueError, match=r"README.md: no <!-- x:start --> \.\.\. <!-- x:end --> block"):
        docblock.replace("no markers", "x", "body", "README.md")


def test_write_replaces_the_block_in_the_file(tmp_path: Path) -> None:
    doc = tmp_path / "doc.md"
    doc.write_text("head\n<!-- n:start -->\n1\n<!-- n:end -->\n", encoding="utf-8")
    docblock.write(doc, "n", "2")
    assert doc.read_text(encoding="utf-8") == "head\n<!-- n:start -->\n2\n<!-- n:end -->\n"
