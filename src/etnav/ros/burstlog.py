"""Rate-limited warnings of the live link (:class:`BurstLog`): a refused message is
logged once per burst with a count, so that a flood of bad payloads or commands costs one
line a second, not one (or a traceback) per message.

The lines go to the ``etnav.ros`` logger at ``WARNING`` (without a logging
configuration, Python's last-resort handler prints the message alone on stderr).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

__all__ = ["LOGGER", "BurstLog"]

#: The live link's logger.
LOGGER = logging.getLogger("etnav.ros")


class BurstLog:
    """Warnings of a few kinds, each logged once per burst.

    The first event of a kind is logged at once; the next ones within ``period``
    seconds (``clock``'s) of the last logged one are counted, and the first event after
    that logs its message with how many came since (``... (and 41 more since the last
    line)``). :meth:`flush` logs what is still counted (at the end of a run).
    :attr:`counts` holds each kind's total. Safe to call from Zenoh's callback
    threads."""

    def __init__(self, who: str, *, period: float = 1.0,
                 logger: logging.Logger = LOGGER,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.who = who
        self.period = float(period)
        self.logger = logger
        self.clock = clock
        self.counts: dict[str, int] = {}
        self._last: dict[str, float] = {}  # when each kind was last logged
        self._held: dict[str, tuple[int, str]] = {}  # kind: unlogged count, last message
        self._lock = threading.Lock()

    def event(self, kind: str, message: str) -> None:
        """One event of ``kind`` (e.g. ``"garbage cmd_vel"``), described by ``message``."""
        with self._lock:
            self.counts[kind] = self.counts.get(kind, 0) + 1
            now = self.clock()
            held, _ = self._held.pop(kind, (0, ""))
            last = self._last.get(kind)
            if last is not None and now - last < self.period:
                self._held[kind] = (held + 1, message)
                return
            self._last[kind] = now
            more = f" (and {held} more since the last line)" if held else ""
            self.logger.warning("%s: %s: %s%s", self.who, kind, message, more)

    def flush(self) -> None:
        """Log the events counted but not logged yet, one line per kind."""
        with self._lock:
            for kind, (held, message) in sorted(self._held.items()):
                self.logger.warning("%s: %s: %d more (the last: %s)", self.who, kind, held,
                                    message)
                self._last[kind] = self.clock()
            self._held.clear()

    def total(self) -> int:
        """Events of every kind so far."""
        with self._lock:
            return sum(self.counts.values())
