"""What determines ``etnav compare``: the methods (laws and triggers, each with a
parameter grid, looked up by name in :mod:`etnav.registry`), the conditions, the
priorities, the held-out poses; their TOML form (round-trips) and their key.

A *method* is one entry ``[laws.NAME]`` or ``[triggers.NAME]``: ``kind`` (the registered
name; default ``NAME``) and one list of values per parameter (the grid is their
Cartesian product; one value = a fixed parameter). Values are numbers or strings
(``tie = ["hold"]``); a table (``inner = {kind = "event", alpha = 1.0}``) builds a
registered trigger with those fixed parameters (a wrapper's inner trigger). The law
``efimov`` is gridded as Section V does it, by ``k1``, ``k2_ratio``, ``eta_ratio``
(:meth:`etnav.Gains.from_ratios`): :data:`DERIVED`; a table that leaves one of them out
takes its default grid (:data:`DERIVED_GRID`), and a grid of ``k2`` or ``eta`` is refused.
An optional ``[fleet]`` table (:class:`~etnav.study.compare_fleet.FleetCompare`) adds a
fleet scenario over the avoidance and density axes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._validate import check_choice, check_real
from .._version import __version__
from ..config import dump_toml, load_toml
from ..errors import ConfigError, ValidationError
from ..laws.gains import Gains
from ..model.limits import Limits
from .compare_fleet import FleetCompare
from .settings import DEFAULT_DISTANCES, DEFAULT_HEADINGS, Priority, _grid, _priority

__all__ = ["COMPARE_FORMAT", "DEFAULT_LAWS", "DEFAULT_TRIGGERS", "DERIVED", "DERIVED_GRID",
           "CompareSettings", "Method"]

#: Version of the compare chunk layout (part of the key).
COMPARE_FORMAT = 1

_NAME = re.compile(r"^[a-z][a-z0-9_\-]*$")
Value = float | str | tuple[tuple[str, float | str], ...]


def _efimov(p: dict[str, Any], limits: Limits) -> dict[str, Any]:
    """(5)'s gains from ``k1``, ``k2_ratio``, ``eta_ratio`` (per-run arrays)."""
    g = Gains.from_ratios(p.pop("k1"), p.pop("k2_ratio"), p.pop("eta_ratio"), limits)
    return {**p, "k1": g.k1, "k2": g.k2, "eta": g.eta}


#: Laws whose grid is not in their own parameters: law kind -> (grid names, function
#: ``(values by name, limits) -> the law's parameters by name``).
DERIVED: dict[str, tuple[tuple[str, ...], Any]] = {
    "efimov": (("k1", "k2_ratio", "eta_ratio"), _efimov),
}
#: The default grid of each derived name (docs/compare.md): a method of that kind that
#: leaves one out takes it from here, as a settings file's missing key takes its default.
DERIVED_GRID: dict[str, dict[str, tuple[float, ...]]] = {
    "efimov": {"k1": (1.0, 2.0, 3.0, 5.0, 8.0, 12.0), "k2_ratio": (1.0, 1.5, 2.5),
               "eta_ratio": (1.0, 1.5)},
}
#: The law parameters a derived grid sets (a grid of them too would be overwritten).
_DERIVED_SETS = {"efimov": ("k2", "eta")}


@dataclass(frozen=True)
class Method:
    """One law or trigger of the comparison and its parameter grid.

    Parameters
    ----------
    name : str
        Label in the outputs (lower case, digits, ``-``, ``_``), e.g. ``"event-hold"``.
    kind : str
        Registered name (:func:`etnav.registry.get_law` / ``get_trigger``).
    grid : tuple of (param, values)
        Values per parameter (numbers, strings, or a nested trigger as a tuple of
        ``(key, value)`` pairs with a ``kind``); the grid is their Cartesian product in
        this order (the first parameter major).
    """

    name: str
    kind: str
    grid: tuple[tuple[str, tuple[Value, ...]], ...] = ()

    def __post_init__(self) -> None:
        w = f"Method({self.name!r})"
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ValidationError("name", self.name, "a lower-case name like 'event-hold'",
                                  where=w)
        if not isinstance(self.kind, str) or not self.kind:
            raise ValidationError("kind", self.kind, "a registered name", where=w)
        out = []
        for param, values in (self.grid.items() if isinstance(self.grid, Mapping)
                              else self.grid):
            out.append((param, _values(f"{self.name}.{param}", values, w)))
        if self.kind in DERIVED:
            out = _derived_grid(self.name, self.kind, out, w)
        object.__setattr__(self, "grid", tuple(out))

    @property
    def size(self) -> int:
        """Number of grid points."""
        return math.prod(len(v) for _, v in self.grid)

    @property
    def params(self) -> tuple[str, ...]:
        return tuple(p for p, _ in self.grid)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": self.kind}
        for p, vals in self.grid:
            d[p] = [dict(v) if isinstance(v, tuple) else v for v in vals]
        return d


def _derived_grid(name: str, kind: str, grid: list[tuple[str, tuple[Value, ...]]], where: str
                  ) -> list[tuple[str, tuple[Value, ...]]]:
    """A derived kind's grid with every derived name: a missing one takes its default
    grid (:data:`DERIVED_GRID`), in :data:`DERIVED`'s order before the other
    parameters; a grid that names them all keeps its own order."""
    given = dict(grid)
    for param in _DERIVED_SETS.get(kind, ()):
        if param in given:
            raise ValidationError(f"{name}.{param}", list(given[param]),
                                  f"no {param} grid for kind {kind!r}: it is gridded by "
                                  f"{', '.join(DERIVED[kind][0])} (Gains.from_ratios)",
                                  where=where)
    names = DERIVED[kind][0]
    if all(n in given for n in names):
        return grid
    head = [(n, given[n] if n in given else DERIVED_GRID[kind][n]) for n in names]
    return head + [(p, v) for p, v in grid if p not in names]


def _values(field: str, values: Any, where: str) -> tuple[Value, ...]:
    if isinstance(values, str | Mapping) or not isinstance(values, Sequence):
        values = [values]
    if not values:
        raise ValidationError(field, list(values), "a non-empty list of values", where=where)
    out: list[Value] = []
    for v in values:
        if isinstance(v, Mapping):
            if "kind" not in v or not isinstance(v["kind"], str):
                raise ValidationError(field, dict(v), "a table with a registered 'kind'",
                                      where=where)
            out.append(tuple((str(k), _scalar(f"{field}.{k}", x, where)) for k, x in v.items()))
        elif isinstance(v, tuple) and all(isinstance(x, tuple) for x in v):
            out.append(v)
        else:
            out.append(_scalar(field, v, where))
    kinds = {type(v) for v in out}
    if len(kinds) > 1:
        raise ValidationError(field, list(values), "values of one type", where=where)
    return tuple(out)


def _scalar(field: str, v: Any, where: str) -> float | str:
    if isinstance(v, str):
        return v
    return float(check_real(field, v, where=where))


def _methods(kind: str, table: Any, where: str) -> tuple[Method, ...]:
    if not isinstance(table, Mapping):
        raise ConfigError(f"[{kind}]", table, "a table of methods", where=where)
    out = []
    for name, t in table.items():
        if not isinstance(t, Mapping):
            raise ConfigError(f"[{kind}.{name}]", t, "a table of parameter lists", where=where)
        t = dict(t)
        k = t.pop("kind", name)
        try:
            out.append(Method(name, k, tuple(t.items())))
        except ValidationError as exc:
            f = exc.field if exc.field in ("name", "kind") else exc.field.split(".", 1)[-1]
            raise ConfigError(f"[{kind}.{name}].{f}", exc.value, exc.allowed,
                              where=where) from None
    return tuple(out)


def _default_methods(kind: str, table: dict[str, dict[str, Any]]) -> tuple[Method, ...]:
    return _methods(kind, table, "defaults")


#: Default law grids, keyed by name (a law that is not registered is skipped with a note).
DEFAULT_LAWS = _default_methods("laws", {
    "efimov": {k: list(v) for k, v in DERIVED_GRID["efimov"].items()},
    "aicardi": {"ke": [0.25, 0.5, 1.0, 2.0, 4.0], "ka": [1.0, 2.0, 4.0, 8.0]},
    "move-to-point": {"kv": [0.25, 0.5, 1.0, 2.0, 4.0], "kh": [1.0, 2.0, 4.0, 8.0]},
    "turn-then-go": {"e_go": [0.1, 0.25, 0.5, 1.0], "kh": [1.0, 2.0, 4.0, 8.0]},
})

#: Default trigger grids, keyed by name (``rate_hz`` defaults to ``[simulation]``'s).
DEFAULT_TRIGGERS = _default_methods("triggers", {
    "periodic": {"rate_hz": [1.0, 2.0, 5.0, 10.0]},
    "event": {"alpha": [0.25, 0.5, 0.75, 1.0], "gamma": [1.0, 5.0, 20.0], "tie": ["send"]},
    "event-hold": {"kind": "event", "alpha": [0.25, 0.5, 0.75, 1.0],
                   "gamma": [1.0, 5.0, 20.0], "tie": ["hold"]},
    "deadband": {"inner": [{"kind": "event", "alpha": 1.0, "gamma": 1.0, "tie": "send"}],
                 "du1": [1e-6, 1e-3, 1e-2], "du2": [1e-6, 1e-3, 1e-2]},
    "relative": {"sigma": [0.05, 0.1, 0.2, 0.4], "heading_weight": [0.0, 0.25]},
    "dynamic": {"alpha": [0.5, 1.0], "lam": [0.5, 2.0], "theta": [1.0, 10.0],
                "eta0": [0.1]},
    "self": {"alpha": [0.25, 0.5, 0.75, 1.0], "gamma": [1.0, 5.0, 20.0], "tie": ["hold"]},
})

#: The priorities of Section V with a communication weight.
SPEED_C = Priority("speed", 0.4, 0.3, 0.3, 0.05)
DISTANCE_C = Priority("distance", 0.2, 0.65, 0.15, 0.05)


@dataclass(frozen=True)
class CompareSettings:
    """Everything that determines ``etnav compare`` (saved as ``settings.toml``).

    Parameters
    ----------
    laws, triggers : sequence of Method
        The methods and their grids (defaults :data:`DEFAULT_LAWS`,
        :data:`DEFAULT_TRIGGERS`); every law is paired with every trigger.
    distances, headings_deg : sequence of float
        The tuning conditions (the paper's 0.5, 2, 5 m x 5, 15, ..., 175 deg).
    priorities : sequence of Priority
        Weights of (11); ``w_c`` (default 0.05) weighs commands/s.
    u1max, u2max, eps, rate_hz, stop
        As in :class:`~etnav.study.settings.SweepSettings`; ``rate_hz`` is every
        sampled trigger's rate unless its grid sets ``rate_hz``.
    n_heldout : int, default 100
        Held-out random poses.
    seed : int, default 2026
        Seed of ``numpy.random.default_rng`` for the held-out poses.
    d_min, d_max : float, default 0.5, 5.0
        Held-out distances are uniform in ``[d_min, d_max]`` m; the bearing of the
        position and the heading are uniform on the circle.
    fleet : FleetCompare, optional
        The ``[fleet]`` table: every pair's deployed point on a fleet scenario over the
        avoidance and density axes (:mod:`etnav.study.compare_fleet`); None: no fleet.
    """

    laws: tuple[Method, ...] = DEFAULT_LAWS
    triggers: tuple[Method, ...] = DEFAULT_TRIGGERS
    distances: tuple[float, ...] = DEFAULT_DISTANCES
    headings_deg: tuple[float, ...] = DEFAULT_HEADINGS
    priorities: tuple[Priority, ...] = (SPEED_C, DISTANCE_C)
    u1max: float = 0.5
    u2max: float = 1.65
    eps: float = 0.1
    rate_hz: float = 5.0
    stop: str = "crossing"
    n_heldout: int = 100
    seed: int = 2026
    d_min: float = 0.5
    d_max: float = 5.0
    fleet: FleetCompare | None = None

    def __post_init__(self) -> None:
        w = "CompareSettings"
        s = object.__setattr__
        for f in ("laws", "triggers"):
            v = getattr(self, f)
            if isinstance(v, Method) or not isinstance(v, Sequence) or not v or not all(
                    isinstance(m, Method) for m in v):
                raise ValidationError(f, v, "a non-empty sequence of Method", where=w)
            names = [m.name for m in v]
            if len(set(names)) != len(names):
                raise ValidationError(f, names, "distinct names", where=w)
            s(self, f, tuple(v))
        s(self, "distances", _grid("distances", self.distances, low=0.0))
        s(self, "headings_deg", _grid("headings_deg", self.headings_deg, low=0.0, high=180.0,
                                      high_open=True))
        pr = self.priorities
        if isinstance(pr, Priority) or not isinstance(pr, Sequence) or not pr or not all(
                isinstance(p, Priority) for p in pr):
            raise ValidationError("priorities", pr, "a non-empty sequence of Priority", where=w)
        if len({p.name for p in pr}) != len(pr):
            raise ValidationError("priorities", [p.name for p in pr], "distinct names", where=w)
        s(self, "priorities", tuple(pr))
        for f in ("u1max", "u2max", "eps", "rate_hz", "d_min", "d_max"):
            s(self, f, float(check_real(f, getattr(self, f), low=0.0, where=w)))
        if self.d_max < self.d_min:
            raise ValidationError("d_max", self.d_max, f">= d_min = {self.d_min}", where=w)
        s(self, "stop", check_choice("stop", self.stop, ("crossing", "tick"), where=w))
        for f, low in (("n_heldout", 0), ("seed", 0)):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValidationError(f, v, f"an integer >= {low}", where=w)
        fc = self.fleet
        if fc is not None:
            if not isinstance(fc, FleetCompare):
                raise ValidationError("fleet", fc, "None or an etnav FleetCompare", where=w)
            if fc.priority is not None and fc.priority not in {p.name for p in pr}:
                raise ValidationError("fleet.priority", fc.priority, "one of the priorities: "
                                      + ", ".join(p.name for p in pr), where=w)

    @property
    def limits(self) -> Limits:
        return Limits(self.u1max, self.u2max)

    @property
    def n_conditions(self) -> int:
        return len(self.distances) * len(self.headings_deg)

    def condition(self, c: int) -> tuple[float, float]:
        """``(d, heading_deg)`` of condition ``c`` (distance-major)."""
        nh = len(self.headings_deg)
        return self.distances[c // nh], self.headings_deg[c % nh]

    # --- files --------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """A TOML-ready dict (see :meth:`from_dict`)."""
        return {
            "conditions": {"distances": list(self.distances),
                           "headings_deg": list(self.headings_deg)},
            "simulation": {"u1max": self.u1max, "u2max": self.u2max, "eps": self.eps,
                           "rate_hz": self.rate_hz, "stop": self.stop},
            "heldout": {"n": self.n_heldout, "seed": self.seed, "d_min": self.d_min,
                        "d_max": self.d_max},
            "priorities": {p.name: {"w_s": p.w_s, "w_d": p.w_d, "w_h": p.w_h, "w_c": p.w_c}
                           for p in self.priorities},
            "laws": {m.name: m.to_dict() for m in self.laws},
            "triggers": {m.name: m.to_dict() for m in self.triggers},
            **({} if self.fleet is None else {"fleet": self.fleet.to_dict()}),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "settings") -> CompareSettings:
        """Inverse of :meth:`to_dict`; missing tables and keys take the defaults, unknown
        ones and bad values raise :class:`ConfigError` naming the table and field."""
        plain = {"conditions": {"distances": "distances", "headings_deg": "headings_deg"},
                 "simulation": {k: k for k in ("u1max", "u2max", "eps", "rate_hz", "stop")},
                 "heldout": {"n": "n_heldout", "seed": "seed", "d_min": "d_min",
                             "d_max": "d_max"}}
        names = (*plain, "priorities", "laws", "triggers", "fleet")
        if not isinstance(data, Mapping):
            raise ConfigError(where, data, "a table of tables")
        kw: dict[str, Any] = {}
        origin: dict[str, str] = {}
        for tname, table in data.items():
            if tname not in names:
                raise ConfigError(f"[{tname}]", table, "one of " + ", ".join(names), where=where)
            if not isinstance(table, Mapping):
                raise ConfigError(f"[{tname}]", table, "a table", where=where)
            if tname == "priorities":
                kw["priorities"] = tuple(_priority(n, t, where, (SPEED_C, DISTANCE_C))
                                         for n, t in table.items())
            elif tname in ("laws", "triggers"):
                kw[tname] = _methods(tname, table, where)
            elif tname == "fleet":
                kw["fleet"] = FleetCompare.from_table(table, where)
                origin["fleet.priority"] = "[fleet].priority"
            else:
                for key, v in table.items():
                    if key not in plain[tname]:
                        raise ConfigError(f"[{tname}].{key}", v,
                                          "one of " + ", ".join(plain[tname]), where=where)
                    kw[plain[tname][key]] = v
                    origin[plain[tname][key]] = f"[{tname}].{key}"
        try:
            return cls(**kw)
        except ValidationError as exc:
            base = exc.field.split("[", 1)[0]  # "headings_deg[0]": an entry of a list
            f = origin[base] + exc.field[len(base):] if base in origin else exc.field
            raise ConfigError(f, exc.value, exc.allowed, where=where) from None

    def to_toml(self, path: str | Path) -> None:
        """Write the settings as TOML (floats round-trip exactly)."""
        dump_toml(self.to_dict(), path)

    @classmethod
    def from_toml(cls, path: str | Path) -> CompareSettings:
        """Read settings written by :meth:`to_toml` (or by hand)."""
        return cls.from_dict(load_toml(path), where=str(path))

    def digest(self, extra: Any = None) -> str:
        """Hash of the settings, :data:`COMPARE_FORMAT`, the etnav version and ``extra``."""
        blob = json.dumps({"settings": self.to_dict(), "format": COMPARE_FORMAT,
                           "etnav": __version__, "extra": extra}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def replace(self, **changes: Any) -> CompareSettings:
        """A copy with some fields changed; unknown names are errors."""
        names = {f.name for f in dataclasses.fields(self)}
        for k, v in changes.items():
            if k not in names:
                raise ValidationError(k, v, "a CompareSettings field: " + ", ".join(sorted(names)))
        return dataclasses.replace(self, **changes)
