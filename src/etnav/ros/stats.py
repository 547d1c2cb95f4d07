"""Running summaries of a long live run: counts and quantiles in bounded memory.

:class:`Quantiles` keeps a value stream (ms) as an HDR histogram (``hdrhistogram``,
3 significant digits: a quantile within 0.1 % of the exact one, in microseconds from 1
us to an hour) with the exact count, minimum and maximum, in a few tens of kB whatever
the number of values, instead of a list of every value. It travels between processes
as :meth:`Quantiles.to_dict` (the histogram in HdrHistogram's compressed, base64
encoding) and sketches of several processes add up with :meth:`Quantiles.merge`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

__all__ = ["CommandLog", "Quantiles", "report_dict"]

#: The largest value a histogram holds, ms (larger ones are counted at it).
HIGHEST_MS = 3.6e6


class Quantiles:
    """Quantiles of a stream of values in ms (see the module doc)."""

    def __init__(self) -> None:
        from hdrh.histogram import HdrHistogram

        self._h = HdrHistogram(1, int(HIGHEST_MS * 1e3), 3)
        self.count = 0
        self.min = math.inf
        self.max = -math.inf

    def add(self, values: float | Iterable[float]) -> None:
        """Count one value or several (ms); non-finite ones are left out."""
        if isinstance(values, float):  # (one value: a robot's command, a host's tick)
            if math.isfinite(values):
                self.count += 1
                self.min = min(self.min, values)
                self.max = max(self.max, values)
                self._h.record_value(int(min(max(round(values * 1e3), 1), HIGHEST_MS * 1e3)))
            return
        v = np.atleast_1d(np.asarray(values, dtype=np.float64))
        v = v[np.isfinite(v)]
        if v.size == 0:
            return
        self.count += int(v.size)
        self.min = min(self.min, float(v.min()))
        self.max = max(self.max, float(v.max()))
        us = np.clip(np.rint(v * 1e3), 1, HIGHEST_MS * 1e3).astype(np.int64)
        for u, c in zip(*np.unique(us, return_counts=True), strict=True):
            self._h.record_value(int(u), int(c))

    def merge(self, other: Quantiles) -> None:
        """Add the values counted by ``other`` (e.g. another process's sketch)."""
        if other.count == 0:
            return
        self._h.add(other._h)
        self.count += other.count
        self.min = min(self.min, other.min)
        self.max = max(self.max, other.max)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``{"count", "min", "max", "hdr"}`` (``hdr``: the histogram,
        HdrHistogram's base64 encoding; min and max None without values)."""
        return {"count": self.count, "min": self.min if self.count else None,
                "max": self.max if self.count else None,
                "hdr": self._h.encode().decode("ascii")}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Quantiles:
        """The sketch :meth:`to_dict` wrote."""
        q = cls()
        q.count = int(d["count"])
        if q.count:
            q._h.decode_and_add(d["hdr"].encode("ascii"))
            q.min, q.max = float(d["min"]), float(d["max"])
        return q

    def quantile(self, q: float) -> float | None:
        """The ``q`` quantile (0-100), ms; None without values. Values below 1 us count
        as 1 us."""
        if self.count == 0:
            return None
        return float(self._h.get_value_at_percentile(q)) * 1e-3

    def summary(self) -> dict[str, Any]:
        """``{"p50", "p99", "max"}`` (ms; None without values), as the summaries give."""
        if self.count == 0:
            return {"p50": None, "p99": None, "max": None}
        return {"p50": self.quantile(50), "p99": self.quantile(99), "max": self.max}


def report_dict(report: Any) -> dict[str, Any]:
    """A report dataclass (a robot's, a robot host's) as JSON-ready fields, each
    :class:`Quantiles` as its :meth:`Quantiles.to_dict`."""
    from dataclasses import fields

    return {f.name: (v.to_dict() if isinstance(v := getattr(report, f.name), Quantiles)
                     else v) for f in fields(report)}


class CommandLog:
    """Every command a robot process or host receives, as a row of the new CSV file
    ``path`` as it comes (``etnav robot --command-log``): ``seq,put_ns,arrival_ns,robot``
    (sequence number, the supervisor's put and the arrival in wall ns, the robot's index
    among the process's)."""

    def __init__(self, path: Any) -> None:
        from pathlib import Path

        self._f = Path(path).open("w", encoding="ascii")
        self._f.write("seq,put_ns,arrival_ns,robot\n")

    def row(self, seq: int, put_ns: int, arrival_ns: int, robot: int) -> None:
        self._f.write(f"{seq},{put_ns},{arrival_ns},{robot}\n")

    def close(self) -> None:
        self._f.close()
