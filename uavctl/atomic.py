"""Atomic file writes: write to a temporary name in the same folder, then rename over the target.

A run killed halfway leaves either the old file or the new one, never a half-written file.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success rename it to `path`, on failure delete it."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)  # mkstemp makes it private; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_json(path: str | Path, data: Any) -> None:
    write_text(path, json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n")


class WriteError(OSError):
    """Outputs that could not be written (a full disk, a lost mount): the message names the folder and why."""


class OutputDirError(ValueError):
    """An output folder that cannot be used (the message names the option, e.g. --out)."""


def ensure_output_dir(path: str | Path, option: str = "--out", create: bool = True) -> Path:
    """Create the output folder `path` (with its parents) and check that a file can be written in it.

    Called before any flight, so that a bad folder is an error at once rather than after the work: a
    path that is a file, lies under a file, is a dangling symbolic link, or is not writable raises
    OutputDirError naming `option`. The check writes and removes a file (permission bits do not tell
    the whole story: read-only mounts, or root). With `create` False nothing is created: a folder that
    does not exist yet is checked through its nearest existing parent.
    """
    p = Path(path)
    where = f"{option} {p}"
    if p.is_symlink() and not p.exists():
        raise OutputDirError(f"{where}: a symbolic link to {os.readlink(p)}, which does not exist")
    if p.exists() and not p.is_dir():
        raise OutputDirError(f"{where}: is a file, not a folder")
    existing = next(a for a in (p, *p.absolute().parents) if a.exists())
    if not existing.is_dir():
        raise OutputDirError(f"{where}: {existing} is a file, not a folder")
    try:
        if create:
            p.mkdir(parents=True, exist_ok=True)
            existing = p
        fd, probe = tempfile.mkstemp(dir=existing, prefix=".write-check.")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputDirError(f"{where}: cannot write there ({exc.strerror})") from None
    return p
