"""Atomic writes: a result on disk is either the old file or the whole new one.

``write_text_atomic`` replaces a file (temporary file, ``fsync``, ``os.replace``);
``append_line`` adds one record to a log with a single ``write`` on an
``O_APPEND`` descriptor and ``fsync``: a process killed at any point leaves
every earlier line whole.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "w") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
    return Path(path)


def append_line(path, line: str) -> None:
    """Append ``line`` (one line, no newline inside) to ``path`` in one ``write`` call."""
    if "\n" in line:
        raise ValueError("append_line writes one line; the text contains a newline")
    data = (line + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        written = os.write(fd, data)
        if written != len(data):  # pragma: no cover - a full disk
            raise OSError(f"wrote {written} of {len(data)} bytes to {path}")
        os.fsync(fd)
    finally:
        os.close(fd)
