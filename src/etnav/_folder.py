"""An output folder while a command writes into it: one writer (the lock), no dead
writers' temporaries, no output outside it.

Every command that writes into a folder (``etnav reproduce``, ``tune --store``,
``compare``, ``fleet --out``, ``robustness``, ``report`` into its folder) holds
:func:`folder_lock` for the whole write. The lock file ``<folder>/.lock`` holds the
writer's pid and command as JSON (``{"pid": 123, "command": "robustness"}``); a second
live writer is refused with :class:`FolderInUseError` naming the holder's command, and
a lock left by a dead process is taken over. An older etnav's lock (the pid alone, as
its ``reproduce`` and ``compare`` wrote it) is read too.

When the lock is taken, the hidden temporaries of :mod:`etnav._atomic`
(``.<name>.tmp-<pid>``, and ``.<stem>.tmp-<pid>.<ext>`` of the animation writers) whose
writer is dead are removed (:func:`remove_dead_temporaries`): a killed run leaves them.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from .errors import EtnavError, ValidationError

__all__ = ["LOCK", "SAFE_NAME", "FolderInUseError", "check_safe_name", "folder_lock",
           "out_path", "pid_alive", "remove_dead_temporaries"]

#: The lock file's name in a folder.
LOCK = ".lock"

#: A hidden temporary of a writer: ``.<name>.tmp-<pid>``, maybe with a suffix after it.
_TEMP = re.compile(r"^\..+\.tmp-(?P<pid>[0-9]+)(?:\.[A-Za-z0-9]+)?$")

#: A name that goes into output file names (a scenario's ``name``): a letter or digit,
#: then letters, digits, ``.``, ``_``, ``-``; never ``..`` (no path, nothing hidden).
SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
_SAFE_TEXT = ("a name of letters, digits, '.', '_' and '-' that starts with a letter or "
              "digit and has no '..' (it names the output files)")

# folders this process holds: resolved path -> [thread id, depth] (a command's own
# writers nest: etnav reproduce's CLI holds the lock around the study that takes it too)
_HELD: dict[Path, list[int]] = {}
_HELD_LOCK = threading.Lock()


class FolderInUseError(EtnavError, RuntimeError):
    """Another live process (or thread) is writing into the output folder (it holds the
    lock)."""


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (a lock or temporary of a dead one is stale)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def _read_lock(lock: Path) -> tuple[int, str] | None:
    """``(pid, command)`` of a lock file; ``None`` if there is none, pid -1 if it is
    unreadable (being written, or torn). An older etnav's lock holds the pid alone:
    only ``reproduce`` and ``compare`` wrote one."""
    try:
        text = lock.read_text(encoding="utf-8").strip()
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError):
        return -1, ""
    try:
        if text.isdigit():
            return int(text), "reproduce or compare"
        data = json.loads(text)
        return int(data["pid"]), str(data.get("command", "command"))
    except (ValueError, TypeError, KeyError):
        return -1, ""


def _in_use(folder: Path, lock: Path, pid: int, command: str) -> FolderInUseError:
    return FolderInUseError(
        f"{folder} is in use by another etnav {command} (pid {pid}, lock file {lock}); wait "
        "for it to finish or use another --out (delete the lock file only if no such "
        "process is running)")


@contextlib.contextmanager
def folder_lock(folder: str | Path, command: str) -> Iterator[Path]:
    """Hold ``folder/.lock`` for the block, as the writer ``command`` (``"robustness"``).

    The folder must exist. The lock is created exclusively; a live holder raises
    :class:`FolderInUseError` (its command named), a dead holder's lock is taken over.
    Taking it removes the dead writers' temporaries (:func:`remove_dead_temporaries`).
    The same thread may take it again inside the block (it is held once).
    """
    folder = Path(folder)
    key = folder.resolve()
    me, thread = os.getpid(), threading.get_ident()
    lock = folder / LOCK
    with _HELD_LOCK:
        held = _HELD.get(key)
        if held is not None and held[0] == thread:
            held[1] += 1
            nested = True
        else:
            nested = False
    if nested:
        try:
            yield lock
        finally:
            with _HELD_LOCK:
                _HELD[key][1] -= 1
        return
    _acquire(folder, lock, command)
    with _HELD_LOCK:
        _HELD[key] = [thread, 1]
    try:
        remove_dead_temporaries(folder)
        yield lock
    finally:
        with _HELD_LOCK:
            del _HELD[key]
        got = _read_lock(lock)
        if got is not None and got[0] == me:
            with contextlib.suppress(FileNotFoundError):
                lock.unlink()


def _acquire(folder: Path, lock: Path, command: str) -> None:
    me = os.getpid()
    for _ in range(50):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            got = _read_lock(lock)
            if got is None:  # released meanwhile
                continue
            pid, holder = got
            if pid == -1:
                # being written by its owner (microseconds) or left torn by a dead one
                with contextlib.suppress(FileNotFoundError):
                    if time.time() - lock.stat().st_mtime < 10.0:
                        time.sleep(0.1)
                        continue
            elif pid == me or pid_alive(pid):  # (pid == me: another thread of ours)
                raise _in_use(folder, lock, pid, holder) from None
            # a dead owner's lock: take it over unless someone else did meanwhile
            if _read_lock(lock) == got:
                with contextlib.suppress(FileNotFoundError):
                    lock.unlink()
            continue
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(json.dumps({"pid": me, "command": command}) + "\n")
        return
    raise FolderInUseError(f"{folder}: could not take the lock file {lock}; retry")


def remove_dead_temporaries(folder: str | Path) -> list[Path]:
    """Remove the hidden temporary files in ``folder`` (not below it) whose writer's pid
    is not alive; keep the live ones (and this process's). Returns those removed.

    Called under :func:`folder_lock`: no other etnav writer is in the folder then. (A pid
    reused by an unrelated process keeps its temporary: a stale file is kept rather than
    a live one removed.)
    """
    removed: list[Path] = []
    me = os.getpid()
    try:
        entries = list(Path(folder).iterdir())
    except FileNotFoundError:
        return removed
    for p in entries:
        m = _TEMP.match(p.name)
        if m is None or not p.is_file() or p.is_symlink():
            continue
        pid = int(m["pid"])
        if pid != me and not pid_alive(pid):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                removed.append(p)
    return removed


def out_path(folder: str | Path, name: str, *, field: str = "name") -> Path:
    """``folder / name``, refused (:class:`~etnav.errors.ValidationError` naming
    ``field``) unless it stays inside ``folder``: a plain file name, no separator, no
    ``..`` (every output of a command goes into its ``--out``)."""
    base = os.path.normpath(os.path.abspath(folder))
    full = os.path.normpath(os.path.join(base, name))
    if (not name or os.path.isabs(name) or os.path.dirname(full) != base
            or name != os.path.basename(full)):
        raise ValidationError(field, name, f"a file name inside {folder} (no folder part, "
                              "no '..')")
    return Path(folder) / name


def check_safe_name(field: str, value: object, *, where: str = "", hint: str = "") -> str:
    """``value`` if it is a name :data:`SAFE_NAME` allows (and no ``..``), else a
    :class:`~etnav.errors.ValidationError` naming ``field``, the value and the pattern
    (``hint`` appended: where the name came from)."""
    if not isinstance(value, str) or SAFE_NAME.match(value) is None or ".." in value:
        raise ValidationError(field, value, _SAFE_TEXT + hint, where=where)
    return value
