"""Atomic file output: a result file is either complete or absent, never truncated.

A run killed (Ctrl-C, out of memory, a full disk) while writing leaves at most a
hidden temporary file ``.<name>.tmp-<pid>`` next to the target, never a truncated
file under the target's name that looks like a result.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text"]


def _temp_name(target: Path) -> Path:
    """Temporary name in the target's folder (same file system, so ``os.replace`` is atomic)."""
    return target.with_name(f".{target.name}.tmp-{os.getpid()}")


def _fsync(path: Path) -> None:
    """Flush the file's data to disk before the rename makes it visible."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path to write; rename it onto ``path`` when the block succeeds.

    Parameters
    ----------
    path
        The final file name.

    Yields
    ------
    Path
        A temporary file name in the same folder, ``.<name>.tmp-<pid>``. Write the
        whole result there (by any means: ``savefig``, ``write_text``...).

    Notes
    -----
    The temporary name does not end in the target's extension, so a writer that
    infers the format from the name (``Figure.savefig``) must be given it
    explicitly (``format="png"``). On success the temporary file is fsynced and
    moved onto ``path`` with ``os.replace``; if the block raises
    (``KeyboardInterrupt`` included) the temporary file is removed and ``path``
    is left as it was.
    """
    target = Path(path)
    temp = _temp_name(target)
    try:
        yield temp
        _fsync(temp)
        os.replace(temp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            temp.unlink()
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    Parameters
    ----------
    path
        The final file name.
    text
        The whole content.
    """
    with atomic_path(path) as temp:
        temp.write_text(text, encoding="utf-8")


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path
        The final file name.
    data
        The whole content.
    """
    with atomic_path(path) as temp:
        temp.write_bytes(data)
