"""Ctrl-C (SIGINT) on the live link as a flag: the run ends at its next tick, and the
run's last steps (the end message, the bag's last part) finish, instead of a
``KeyboardInterrupt`` in the middle of them."""

from __future__ import annotations

import signal
import threading
from typing import Any

__all__ = ["on_sigint", "restore_sigint"]


def on_sigint() -> tuple[list[bool], Any]:
    """A flag that SIGINT sets instead of raising ``KeyboardInterrupt``, and the handler
    it replaced (main thread only; elsewhere the flag stays False and nothing changes)."""
    flag = [False]
    if threading.current_thread() is not threading.main_thread():
        return flag, None
    return flag, signal.signal(signal.SIGINT, lambda *_: flag.__setitem__(0, True))


def restore_sigint(prev: Any) -> None:
    """Put back the handler :func:`on_sigint` replaced (None: nothing to do)."""
    if prev is not None:
        signal.signal(signal.SIGINT, prev)
