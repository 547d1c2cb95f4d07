"""Atomic file writes: a result file is either complete or absent, never truncated.

Each writer puts the data in a temporary file in the destination's folder (named
``.<name>.tmp-<pid>``, so that it is on the same file system and hidden), flushes it to
the disk and ``os.replace``-s it onto the destination, which is atomic on POSIX and
Windows. A process killed mid-write leaves at most the hidden temporary file; the
destination keeps its previous content or does not exist.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text"]


def _tmp(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is flushed and renamed onto
    ``path``, on any exception (``KeyboardInterrupt`` included) it is removed.

    The temporary name does not end with ``path``'s suffix: writers that infer the format
    from the name (Matplotlib's ``savefig``) must be given the format explicitly.
    """
    dest = Path(path)
    tmp = _tmp(dest)
    try:
        yield tmp
        _fsync(tmp)
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, ``os.replace``)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (temporary file, fsync, ``os.replace``)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
