"""Atomic writes: a result on disk is either the old file or the whole new one.

``write_text_atomic`` replaces a file (a uniquely named temporary file beside
it, ``fsync``, ``os.replace``), so concurrent writers never share a temporary
and a reader sees one whole version; ``append_line`` adds one record to a log
with a single ``write`` on an ``O_APPEND`` descriptor and ``fsync``: a process
killed at any point leaves every earlier line whole, and a failed write (a
full disk) is cut back to the last whole line.  ``json_text`` is strict JSON
(NaN and ±inf become ``null``).  ``folder_path`` and ``file_path`` refuse, with a
``ValueError`` naming the argument, a path that cannot be the folder or the file it is meant to
be: an empty or blank text (which ``Path`` would read as the current folder), a NUL byte, an
existing file where a folder is meant, or an existing folder, FIFO, socket or device where a
file is to be written (a FIFO would block the writer).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path


def given_path(path, what: str) -> Path:
    """``path`` as a ``Path``: refuse a non-path, an empty or blank text and a NUL byte."""
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{what} must be a path (str or Path), got {type(path).__name__} {path!r}")
    text = os.fspath(path)
    if not text.strip():
        raise ValueError(f"{what} must be a path, got {text!r} (an empty path would mean the current folder; "
                         "write '.' for that)")
    if "\0" in text:
        raise ValueError(f"{what} must not contain a NUL byte, got {text!r}")
    return Path(text)


def folder_path(path, what: str = "folder") -> Path:
    """``path`` as a ``Path`` to a folder (existing or not); see the module docstring."""
    path = given_path(path, what)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{what} {path} is an existing file, not a folder")
    return path


def file_path(path, what: str = "file") -> Path:
    """``path`` as a ``Path`` where a file is to be written (a regular file or nothing yet)."""
    path = given_path(path, what)
    if path.is_dir():
        raise ValueError(f"{what} {path} is a folder, not a file: move it away or write elsewhere")
    if path.exists() and not path.is_file():
        raise ValueError(f"{what} {path} is not a regular file (a FIFO, socket or device): move it away or "
                         "write elsewhere")
    return path


def unwritable(folder: Path) -> str | None:
    """Why ``folder`` cannot be written in (``None``: it can): make it with its parents, then create
    and remove a probe file in it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".quantgraph-write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        return err.strerror or str(err)
    return None


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically
    (``path`` must not be a folder or other non-file: ``file_path``)."""
    path = file_path(path, "output file")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}")
    os.close(fd)
    tmp = Path(name)
    os.chmod(tmp, _mode_for(path))  # mkstemp makes 0600; keep the mode a plain open() would give
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _mode_for(path: Path) -> int:
    """The existing file's permissions, or ``0o666`` less the umask for a new one."""
    try:
        return path.stat().st_mode & 0o777
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_text_atomic(path, text: str | bytes) -> Path:
    """Write ``text`` (or raw bytes, written as they are) to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb" if isinstance(text, bytes) else "w") as handle:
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
        size = os.fstat(fd).st_size
        try:
            written = os.write(fd, data)
            if written != len(data):
                raise OSError(f"wrote {written} of {len(data)} bytes to {path} (is the disk full?)")
            os.fsync(fd)
        except OSError:
            with contextlib.suppress(OSError):  # take the partial line back; if that fails too,
                os.ftruncate(fd, size)          # the next sweep sets it aside
            raise
    finally:
        os.close(fd)


def plain_json(value):
    """``value`` with numpy arrays and scalars as lists and numbers, NaN and ±inf as ``None``."""
    if isinstance(value, dict):
        return {str(k): plain_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain_json(v) for v in value]
    if hasattr(value, "tolist"):
        return plain_json(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_text(value, **options) -> str:
    """Strict JSON of ``value`` (``plain_json`` first: no ``NaN`` token a strict parser rejects)."""
    return json.dumps(plain_json(value), allow_nan=False, **options)
