"""Fixtures shared by the test modules."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest


@pytest.fixture
def plugin_source(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Callable[[str, str], str]]:
    """`write(module, source)`: `source` as a module importable by that name for this test (as a user's plug-in
    file in the current directory is), forgotten from sys.modules after the test; returns the module name."""
    written: list[str] = []

    def write(module: str, source: str) -> str:
        (tmp_path / f"{module}.py").write_text(source)
        monkeypatch.syspath_prepend(str(tmp_path))
        written.append(module)
        return module

    yield write
    for module in written:
        sys.modules.pop(module, None)
