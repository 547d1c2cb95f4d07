"""What determines a sweep of Sections V and VI: the grids, the priorities (weights of
the score (11)) and the simulation settings, their TOML form and their hash (the key
under which chunks are stored).

Vocabulary
----------
condition
    One initial situation ``(d, heading)``: the robot at distance ``d`` (m) from the
    waypoint with initial heading error ``heading`` (deg), :func:`etnav.initial_pose`.
    Conditions are numbered distance-major: ``condition = i_d * n_headings + i_heading``.
gain set
    One ``(k1, k2 / k2_min, eta / eta_min)`` of the grid; numbered ``run`` in the grid
    order ``k1`` major, then ``k2_ratio``, then ``eta_ratio`` (C order).
chunk
    The unit of work: one condition. A chunk runs every gain set periodically, scores
    them for each priority, then runs the ``(alpha, gamma)`` grid at each priority's best
    gains. It is a pure function of the settings and the chunk id
    (:func:`etnav.study.chunk.run_chunk`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import check_choice, check_real
from .._version import __version__
from ..config import construct, dump_toml, load_toml
from ..errors import ConfigError, ValidationError
from ..laws.gains import Gains
from ..model.limits import Limits
from ..triggers.event import TIES

__all__ = ["CHUNK_FORMAT", "DISTANCE", "SPEED", "Priority", "SweepSettings"]

F = NDArray[np.float64]

#: Version of the chunk layout; part of :attr:`SweepSettings.key`, so a change of the
#: stored columns or of the scoring invalidates stored chunks.
CHUNK_FORMAT = 1


def _rounded(values: Iterable[float]) -> tuple[float, ...]:
    return tuple(float(v) for v in np.round(np.asarray(list(values), dtype=np.float64), 12))


DEFAULT_DISTANCES = (0.5, 2.0, 5.0)
DEFAULT_HEADINGS = _rounded(range(5, 180, 10))
DEFAULT_K1 = _rounded(np.arange(2, 31) / 2.0)
DEFAULT_K2_RATIO = _rounded(np.linspace(1.0, 3.0, 21))
DEFAULT_ETA_RATIO = _rounded(np.linspace(1.0, 2.0, 11))
DEFAULT_ALPHA = _rounded(np.arange(1, 11) / 10.0)
DEFAULT_GAMMA = _rounded(range(1, 21))

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True)
class Priority:
    """Weights of the score (11) for one priority.

    Parameters
    ----------
    name : str
        Lower-case identifier (``"speed"``, ``"distance"``); used in column names.
    w_s, w_d, w_h : float
        Weights of the speed, distance and heading indicators (>= 0).
    w_c : float, default 0.0
        Weight of the triggering frequency (messages per second) in the event-trigger
        sweep (>= 0). 0 reproduces the paper, which picks ``alpha``, ``gamma`` by motion
        quality alone.
    """

    name: str
    w_s: float
    w_d: float
    w_h: float
    w_c: float = 0.0

    def __post_init__(self) -> None:
        w = f"Priority({self.name!r})"
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ValidationError("name", self.name, "a lower-case identifier like 'speed'",
                                  where="Priority")
        for f in ("w_s", "w_d", "w_h", "w_c"):
            v = check_real(f, getattr(self, f), low=0.0, low_open=False, where=w)
            object.__setattr__(self, f, v)
        if self.w_s + self.w_d + self.w_h == 0.0:
            raise ValidationError("w_s + w_d + w_h", 0.0, "a positive sum", where=w)


SPEED = Priority("speed", 0.4, 0.3, 0.3)
DISTANCE = Priority("distance", 0.2, 0.65, 0.15)


def _grid(name: str, values: Any, *, low: float, high: float | None = None,
          low_open: bool = True, high_open: bool = False) -> tuple[float, ...]:
    where = "SweepSettings"
    if isinstance(values, str | bytes) or np.ndim(values) == 0:
        raise ValidationError(name, values, "a non-empty list of numbers", where=where)
    arr = check_real(name, list(values), low=low, high=high, low_open=low_open,
                     high_open=high_open, where=where, allow_array=True)
    arr = np.asarray(arr)
    if arr.size == 0:
        raise ValidationError(name, list(values), "a non-empty list of numbers", where=where)
    if arr.size > 1 and not np.all(np.diff(arr) > 0):
        raise ValidationError(name, arr.tolist(), "strictly increasing values", where=where)
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class SweepSettings:
    """Everything that determines a sweep (and its stored chunks), with the notes'
    defaults. Saved as ``settings.toml`` by ``etnav reproduce``.

    Parameters
    ----------
    distances : sequence of float, default (0.5, 2, 5)
        Initial distances ``d`` to the waypoint, m (> 0), increasing.
    headings_deg : sequence of float, default 5, 15, ..., 175
        Initial heading errors, deg, in (0, 180), increasing.
    k1 : sequence of float, default 1, 1.5, ..., 15 (29 values)
        Gain ``k1`` grid, 1/s (> 0).
    k2_ratio : sequence of float, default linspace(1, 3, 21)
        ``k2 / k2_min`` grid (>= 1; 1 is nudged inside (8) by :meth:`Gains.from_ratios`).
    eta_ratio : sequence of float, default linspace(1, 2, 11)
        ``eta / eta_min`` grid (>= 1; 1 is nudged inside (7)).
    alpha : sequence of float, default 0.1, 0.2, ..., 1.0
        Event-trigger ``alpha`` grid, in (0, 1].
    gamma : sequence of float, default 1, 2, ..., 20
        Event-trigger ``gamma`` grid (> 0).
    tie : {"send", "hold"}, default "send"
        Reading of a tie in (9) for the event sweep (:class:`etnav.EventTriggered`):
        ``"send"`` is (9) as printed (``>=``), ``"hold"`` the strict reading (``>``).
        Part of the key, so the two readings' chunks never mix.
    priorities : sequence of Priority, default (speed (0.4, 0.3, 0.3), distance (0.2, 0.65, 0.15))
        Weight sets of (11); every run is scored for each.
    u1max, u2max : float, default 0.5, 1.65
        Velocity limits, m/s and rad/s (:class:`etnav.Limits`).
    eps : float, default 0.1
        Stopping radius, m.
    rate_hz : float, default 5.0
        Rate of the periodic controller and of the event-trigger checks, Hz.
    stop : {"crossing", "tick"}, default "crossing"
        End of a run (see :func:`etnav.simulate`).
    """

    distances: tuple[float, ...] = DEFAULT_DISTANCES
    headings_deg: tuple[float, ...] = DEFAULT_HEADINGS
    k1: tuple[float, ...] = DEFAULT_K1
    k2_ratio: tuple[float, ...] = DEFAULT_K2_RATIO
    eta_ratio: tuple[float, ...] = DEFAULT_ETA_RATIO
    alpha: tuple[float, ...] = DEFAULT_ALPHA
    gamma: tuple[float, ...] = DEFAULT_GAMMA
    tie: str = "send"
    priorities: tuple[Priority, ...] = (SPEED, DISTANCE)
    u1max: float = 0.5
    u2max: float = 1.65
    eps: float = 0.1
    rate_hz: float = 5.0
    stop: str = "crossing"

    def __post_init__(self) -> None:
        w = "SweepSettings"
        s = object.__setattr__
        s(self, "distances", _grid("distances", self.distances, low=0.0))
        s(self, "headings_deg", _grid("headings_deg", self.headings_deg, low=0.0, high=180.0,
                                      high_open=True))
        s(self, "k1", _grid("k1", self.k1, low=0.0))
        s(self, "k2_ratio", _grid("k2_ratio", self.k2_ratio, low=1.0, low_open=False))
        s(self, "eta_ratio", _grid("eta_ratio", self.eta_ratio, low=1.0, low_open=False))
        s(self, "alpha", _grid("alpha", self.alpha, low=0.0, high=1.0))
        s(self, "gamma", _grid("gamma", self.gamma, low=0.0))
        s(self, "tie", check_choice("tie", self.tie, TIES, where=w))
        pr = self.priorities
        if isinstance(pr, Priority) or not isinstance(pr, Sequence) or not pr or not all(
            isinstance(p, Priority) for p in pr
        ):
            raise ValidationError("priorities", pr, "a non-empty sequence of Priority",
                                  where=w)
        names = [p.name for p in pr]
        if len(set(names)) != len(names):
            raise ValidationError("priorities", names, "distinct names", where=w)
        s(self, "priorities", tuple(pr))
        for f in ("u1max", "u2max", "eps", "rate_hz"):
            s(self, f, check_real(f, getattr(self, f), low=0.0, where=w))
        s(self, "stop", check_choice("stop", self.stop, ("crossing", "tick"), where=w))

    # --- derived ----------------------------------------------------------------------

    @property
    def limits(self) -> Limits:
        return Limits(self.u1max, self.u2max)

    @property
    def n_conditions(self) -> int:
        """Number of conditions = number of chunks."""
        return len(self.distances) * len(self.headings_deg)

    @property
    def n_gains(self) -> int:
        """Gain sets per condition."""
        return len(self.k1) * len(self.k2_ratio) * len(self.eta_ratio)

    @property
    def n_pairs(self) -> int:
        """``(alpha, gamma)`` pairs per condition and priority."""
        return len(self.alpha) * len(self.gamma)

    @property
    def priority_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.priorities)

    def condition(self, chunk: int) -> tuple[float, float]:
        """``(d, heading_deg)`` of condition ``chunk``."""
        if not 0 <= chunk < self.n_conditions:
            raise ValidationError("chunk", chunk, f"an integer in [0, {self.n_conditions})")
        nh = len(self.headings_deg)
        return self.distances[chunk // nh], self.headings_deg[chunk % nh]

    def gain_grid(self) -> tuple[F, F, F, Gains]:
        """Flat ``(k1, k2_ratio, eta_ratio)`` arrays of shape ``(n_gains,)`` in the grid
        order, and the corresponding :class:`Gains` (read-only arrays, computed once per
        settings)."""
        return _gain_grid(self)

    def pair_grid(self) -> tuple[F, F]:
        """Flat ``(alpha, gamma)`` arrays of shape ``(n_pairs,)``, ``alpha`` major."""
        a, g = np.meshgrid(np.array(self.alpha), np.array(self.gamma), indexing="ij")
        return a.ravel(), g.ravel()

    # --- files ------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """A TOML-ready dict (see :meth:`from_dict`)."""
        return {
            "conditions": {"distances": list(self.distances),
                           "headings_deg": list(self.headings_deg)},
            "grid": {"k1": list(self.k1), "k2_ratio": list(self.k2_ratio),
                     "eta_ratio": list(self.eta_ratio)},
            "event": {"alpha": list(self.alpha), "gamma": list(self.gamma), "tie": self.tie},
            "simulation": {"u1max": self.u1max, "u2max": self.u2max, "eps": self.eps,
                           "rate_hz": self.rate_hz, "stop": self.stop},
            "priorities": {p.name: {"w_s": p.w_s, "w_d": p.w_d, "w_h": p.w_h, "w_c": p.w_c}
                           for p in self.priorities},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "settings") -> SweepSettings:
        """Inverse of :meth:`to_dict`; missing keys take the defaults, unknown keys and
        bad values raise :class:`ConfigError` naming the table and field."""
        tables = {"conditions": ("distances", "headings_deg"),
                  "grid": ("k1", "k2_ratio", "eta_ratio"), "event": ("alpha", "gamma", "tie"),
                  "simulation": ("u1max", "u2max", "eps", "rate_hz", "stop"),
                  "priorities": None}
        if not isinstance(data, Mapping):
            raise ConfigError(where, data, "a table of tables")
        kw: dict[str, Any] = {}
        for tname, table in data.items():
            if tname not in tables:
                raise ConfigError(f"[{tname}]", table, "one of " + ", ".join(tables),
                                  where=where)
            if not isinstance(table, Mapping):
                raise ConfigError(f"[{tname}]", table, "a table", where=where)
            if tname == "priorities":
                kw["priorities"] = tuple(_priority(n, t, where) for n, t in table.items())
                continue
            for key, v in table.items():
                if key not in tables[tname]:  # type: ignore[operator]
                    raise ConfigError(f"[{tname}].{key}", v,
                                      "one of " + ", ".join(tables[tname]),  # type: ignore[arg-type]
                                      where=where)
                kw[key] = v
        return construct(cls, kw, where=where)  # type: ignore[no-any-return]

    def to_toml(self, path: str | Path) -> None:
        """Write the settings as TOML (floats round-trip exactly)."""
        dump_toml(self.to_dict(), path)

    @classmethod
    def from_toml(cls, path: str | Path) -> SweepSettings:
        """Read settings written by :meth:`to_toml` (or by hand)."""
        return cls.from_dict(load_toml(path), where=str(path))

    @property
    def key(self) -> str:
        """Hash of the settings and :data:`CHUNK_FORMAT` (and the etnav version): the
        name under which chunks are stored. Equal settings give equal keys."""
        blob = json.dumps({"settings": self.to_dict(), "format": CHUNK_FORMAT,
                           "etnav": __version__}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def replace(self, **changes: Any) -> SweepSettings:
        """A copy with some fields changed; unknown names are errors."""
        names = {f.name for f in dataclasses.fields(self)}
        for k, v in changes.items():
            if k not in names:
                raise ValidationError(k, v, "a SweepSettings field: " + ", ".join(sorted(names)))
        return dataclasses.replace(self, **changes)


@functools.lru_cache(maxsize=4)
def _gain_grid(s: SweepSettings) -> tuple[F, F, F, Gains]:
    k1, k2r, er = np.meshgrid(np.array(s.k1), np.array(s.k2_ratio), np.array(s.eta_ratio),
                              indexing="ij")
    k1, k2r, er = k1.ravel(), k2r.ravel(), er.ravel()
    for a in (k1, k2r, er):
        a.setflags(write=False)
    return k1, k2r, er, Gains.from_ratios(k1, k2r, er, s.limits)


def _priority(name: str, table: Any, where: str,
              defaults: tuple[Priority, ...] = (SPEED, DISTANCE)) -> Priority:
    """``[priorities.NAME]`` of a settings file. A missing weight takes its default: that
    of the default priority of the same name in ``defaults`` (``speed``, ``distance``),
    else 0 (an indicator left out of (11))."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"[priorities.{name}]", table, "a table of weights", where=where)
    allowed = ("w_s", "w_d", "w_h", "w_c")
    for k, v in table.items():
        if k not in allowed:
            raise ConfigError(f"[priorities.{name}].{k}", v, "one of " + ", ".join(allowed),
                              where=where)
    base = next((p for p in defaults if p.name == name), None)
    weights = {k: table[k] if k in table else 0.0 if base is None else getattr(base, k)
               for k in allowed}
    try:
        return Priority(name, **weights)
    except ValidationError as exc:
        missing = ", ".join(k for k in allowed if k not in table)
        raise ConfigError(f"[priorities.{name}].{exc.field}", exc.value,
                          exc.allowed + (f" (the missing {missing} taken as "
                                         f"{'0' if base is None else 'the default'})"
                                         if missing else ""), where=where) from None
