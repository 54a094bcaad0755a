"""Atomic file writes: write a temporary file beside the target, then :func:`os.replace` it.

A reader never sees a half-written file, and an interrupted write leaves the previous file
intact. The temporary file is created like any new file (``open``), so the result gets the usual
permissions (umask), unlike :func:`tempfile.mkstemp`'s 0600.
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Callable
from pathlib import Path

__all__ = ["atomic_write", "atomic_write_text"]


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> Path:
    """Call ``write(tmp_path)`` on a new temporary file next to ``path``, then replace ``path``
    with it; on any error the temporary file is removed and the error re-raised."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    directory.mkdir(parents=True, exist_ok=True)
    tmp = directory / f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.tmp"
    with open(tmp, "xb"):
        pass
    try:
        write(str(tmp))
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def atomic_write_text(
    path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8", newline: str | None = None
) -> Path:
    """Write ``text`` to ``path`` atomically (a temporary file in the same directory, then
    renamed over ``path``).

    Args:
        path: the file to write.
        text: its content.
        encoding: text encoding of the file.
        newline: passed to :func:`open` (None: ``\\n`` written as the platform's line ending).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.
    """

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding=encoding, newline=newline) as handle:
            handle.write(text)

    return atomic_write(path, write)
