"""Gains scheduled by condition: :class:`GainSchedule`, the Section V result as a table of
the best gains by initial distance and heading error, interpolated between its nodes.

The paper tunes one gain set per condition ``(d, heading)`` and priority (Section V) and
one event-trigger pair ``(alpha, gamma)`` at those gains (Section VI); ``etnav
reproduce`` writes them to ``best.csv``. A schedule reads that table (or the one shipped
with etnav, :meth:`GainSchedule.default`) and gives, for any distance and heading error,
the gains of (5) and the trigger's ``alpha``, ``gamma``: a mission picks each leg's gains
from the pose at the start of the leg (:func:`etnav.study.mission.run_missions`).

Interpolation
-------------
Bilinear in ``(d, |heading error|)`` (m, rad) on the tuned grid, each of ``k1, k2, eta,
alpha, gamma`` on its own: in the cell ``i`` with ``g[i] <= v < g[i + 1]`` at the
normalised distances ``y0, y1``, ``v00 (1 - y0)(1 - y1) + v01 (1 - y0) y1 + v10 y0 (1 -
y1) + v11 y0 y1``, summed left to right. That is SciPy's ``RegularGridInterpolator``
(``method="linear"``) in its operation order (the tests check it against SciPy), computed
by the fleet engine's compiled lookup (:mod:`etnav.engine.fleet_schedule`), so a fleet
and :func:`~etnav.study.mission.run_missions` schedule the same bits, on every CPU. Outside
the grid the query is clamped to its edge: distances below the smallest (above the
largest) tuned distance take the gains of the smallest (largest); heading errors below 5
deg or above 175 deg (the default grid) those of the end headings. The law (5) is
symmetric under the reflection ``y -> -y, theta -> -theta``, so the heading error's sign
is dropped.

Bounds (7)-(8)
--------------
Every node is checked against (7)-(8) for the schedule's limits (a node that violates
them is a :class:`~etnav.errors.ValidationError`). The interpolated set is a convex
combination of four nodes with the same weights for every field, and both bounds are
preserved by such a combination: ``k2_min = sqrt(2) k1 u1max / u2max`` is linear in
``k1``, and while (8) holds ``eta_min = exp(-1) (k1 u1max / u2max)^2`` is convex in
``k1`` (the other term of (7)'s max is negative), so ``sum w_i eta_i > sum w_i
eta_min(k1_i) >= eta_min(sum w_i k1_i)``. The projection below is therefore a guard: it
moves a set only when round-off or other limits than the schedule's (``limits=``) put
it outside. It is the nearest point of the closed region shrunk by ``1e-9`` relative,
field by field at fixed ``k1``: ``k2 <- max(k2, (1 + 1e-9) k2_min(k1))``, then ``eta <-
max(eta, (1 + 1e-9) eta_min(k1, k2))`` (the same margin as :meth:`Gains.from_ratios`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from .._validate import check_choice, check_real, dataclass_eq
from ..config import dump_toml, load_toml
from ..data import data_path
from ..engine import fleet_schedule as _fs
from ..errors import ConfigError, ValidationError
from ..model.limits import Limits
from ..triggers.event import EventTriggered
from . import efimov_math as control
from .gains import Gains

__all__ = ["FIELDS", "MARGIN", "PRIORITIES", "GainSchedule", "project", "resolve_schedule"]

F = NDArray[np.float64]

#: The scheduled fields, in table order; ``alpha`` and ``gamma`` are optional.
FIELDS = ("k1", "k2", "eta", "alpha", "gamma")

#: Relative margin inside the strict bounds (7)-(8) of a projected set.
MARGIN = _fs.MARGIN  # 1e-9, the compiled lookup's

#: Priorities of the schedules shipped with etnav (``etnav/data/schedule_<name>.csv``).
PRIORITIES = ("speed", "distance")

_CSV_COLS = ("priority", "u1max", "u2max", "d_m", "heading_deg", *FIELDS)
_W = "GainSchedule"


def _rows(names: tuple[str, ...], *arrays: ArrayLike) -> tuple[tuple[int, ...], list[F]]:
    """The arrays broadcast together, as contiguous float64 rows (N,), and their shape
    (the first array that does not broadcast with those before it is named)."""
    a64 = [np.asarray(a, dtype=np.float64) for a in arrays]
    shape: tuple[int, ...] = ()
    for n, a in zip(names, a64, strict=True):
        try:
            shape = np.broadcast_shapes(shape, a.shape)
        except ValueError:
            raise ValidationError(f"{n}.shape", a.shape, f"a shape that broadcasts with "
                                  f"{shape}", where=_W) from None
    return shape, [np.ascontiguousarray(np.broadcast_to(a, shape)).ravel() for a in a64]


def project(k1: ArrayLike, k2: ArrayLike, eta: ArrayLike, limits: Limits | None = None
            ) -> tuple[F, F, F]:
    """The gains moved inside (8), then (7), by the smallest change at fixed ``k1``.

    ``k2 <- max(k2, (1 + MARGIN) k2_min(k1))``; ``eta <- max(eta, (1 + MARGIN)
    eta_min(k1, k2))``. Sets that satisfy the bounds with the margin are returned as
    they are (bit for bit). Shapes broadcast; 1/s, 1/s, 1/rad^2. Computed by the fleet
    engine's compiled projection (:func:`etnav.engine.fleet_schedule.project_many`):
    NumPy's ``log`` would give other last bits on a CPU with other SIMD kernels.
    """
    lim = Limits() if limits is None else limits
    shape, (k1a, k2a, eta_a, u1, u2) = _rows(("k1", "k2", "eta", "limits.u1max",
                                             "limits.u2max"), k1, k2, eta, lim.u1max,
                                            lim.u2max)
    out = np.empty((k1a.size, 3))
    _fs.project_many(k1a, k2a, eta_a, u1, u2, out)
    return tuple(out[:, f].reshape(shape) for f in range(3))  # type: ignore[return-value]


def resolve_schedule(schedule: GainSchedule | str | Path | None) -> GainSchedule | None:
    """A schedule from its object, ``"default"`` (the shipped speed table), a shipped
    priority's name (``"speed"``, ``"distance"``) or a ``.csv`` / ``.toml`` file."""
    if schedule is None or isinstance(schedule, GainSchedule):
        return schedule
    if isinstance(schedule, str) and schedule in ("default", *PRIORITIES):
        return GainSchedule.default("speed" if schedule == "default" else schedule)
    if isinstance(schedule, str | Path):
        p = Path(schedule)
        if p.suffix == ".csv":
            return GainSchedule.from_csv(p)
        if p.suffix == ".toml":
            return GainSchedule.from_toml(p)
    raise ValidationError("schedule", schedule, "a GainSchedule, 'default', "
                          f"{', '.join(map(repr, PRIORITIES))}, or a .csv / .toml file")


def _axis(name: str, v: Any, low: float, high: float | None) -> F:
    a = check_real(name, v, low=low, high=high, low_open=False, where=_W, allow_array=True)
    a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    if a.size < 2 or not np.all(np.diff(a) > 0):
        raise ValidationError(name, a.tolist(), "at least 2 strictly increasing values",
                              where=_W)
    return a


def _table(name: str, v: Any, shape: tuple[int, int], low: float, high: float | None) -> F:
    try:
        a = np.array(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError(name, v, f"a {shape} array of numbers", where=_W) from None
    if a.shape != shape:
        raise ValidationError(f"{name}.shape", a.shape, f"{shape}: (distances, headings_deg)",
                              where=_W)
    with np.errstate(invalid="ignore"):
        bad = ~np.isfinite(a) | (a <= low) | (False if high is None else a > high)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        rng = f"({low:g}, {'inf)' if high is None else f'{high:g}]'}"
        raise ValidationError(f"{name}[{i}, {j}]", float(a[i, j]), f"a finite number in {rng}",
                              where=_W)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class GainSchedule:
    """Tuned gains of (5) (and the event trigger's ``alpha``, ``gamma``) on a grid of
    initial distance and heading error, interpolated between the nodes (module notes).

    Parameters
    ----------
    distances : (n_d,) array
        Tuned distances, m (>= 0, strictly increasing, at least 2).
    headings_deg : (n_h,) array
        Tuned heading errors, deg (in [0, 180], strictly increasing, at least 2).
    k1, k2, eta : (n_d, n_h) arrays
        The gains at each node, 1/s, 1/s, 1/rad^2 (> 0); every node must satisfy (7)-(8)
        for ``u1max``, ``u2max``.
    alpha, gamma : (n_d, n_h) arrays, optional
        The event trigger's tuned ``alpha`` (in (0, 1]) and ``gamma`` (> 0); both or
        neither. ``None``: the schedule tunes the law only.
    u1max, u2max : float, default 0.5, 1.65
        The velocity limits the table was tuned for, m/s and rad/s.
    priority : str, default ""
        Label of the score's priority the table was tuned for (``"speed"``...).
    """

    distances: Any
    headings_deg: Any
    k1: Any
    k2: Any
    eta: Any
    alpha: Any = None
    gamma: Any = None
    u1max: float = 0.5
    u2max: float = 1.65
    priority: str = ""

    def __post_init__(self) -> None:
        s = object.__setattr__
        d = _axis("distances", self.distances, 0.0, None)
        h = _axis("headings_deg", self.headings_deg, 0.0, 180.0)
        d.setflags(write=False)
        h.setflags(write=False)
        s(self, "distances", d)
        s(self, "headings_deg", h)
        shape = (d.size, h.size)
        for f in ("k1", "k2", "eta"):
            s(self, f, _table(f, getattr(self, f), shape, 0.0, None))
        if (self.alpha is None) != (self.gamma is None):
            missing = "alpha" if self.alpha is None else "gamma"
            raise ValidationError(missing, None, "a table when the other of alpha, gamma "
                                  "is given (both or neither)", where=_W)
        if self.alpha is not None:
            s(self, "alpha", _table("alpha", self.alpha, shape, 0.0, 1.0))
            s(self, "gamma", _table("gamma", self.gamma, shape, 0.0, None))
        for f in ("u1max", "u2max"):
            s(self, f, check_real(f, getattr(self, f), low=0.0, where=_W))
        if not isinstance(self.priority, str):
            raise ValidationError("priority", self.priority, "a string label", where=_W)
        k2m = control.k2_min(self.k1, self.u1max, self.u2max)
        etam = control.eta_min(self.k1, self.k2, self.u1max, self.u2max)
        for f, val, bound, cond in (("k2", self.k2, k2m, 8), ("eta", self.eta, etam, 7)):
            bad = ~(val > bound)
            if bad.any():
                i, j = np.argwhere(bad)[0]
                raise ValidationError(
                    f"{f}[{i}, {j}]", float(val[i, j]),
                    f"a value above {bound[i, j]:.6g}: condition ({cond}) at d = {d[i]:g} m, "
                    f"heading {h[j]:g} deg, u1max = {self.u1max:g}, u2max = {self.u2max:g}",
                    where=_W)
        # the heading axis in radians, so that a query deg2rad(node) hits the node exactly
        hr = np.deg2rad(h)
        hr.setflags(write=False)
        s(self, "_h_rad", hr)
        # the compiled lookup's table (engine.fleet_schedule): NaN alpha, gamma untuned
        tab = np.full((d.size, h.size, _fs.NFIELD), np.nan)
        for k, name in enumerate(self.fields):
            tab[:, :, k] = getattr(self, name)
        tab.setflags(write=False)
        s(self, "_tab", tab)

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]

    # --- derived ------------------------------------------------------------------------

    @property
    def fields(self) -> tuple[str, ...]:
        """The scheduled fields: ``k1, k2, eta`` and, if tuned, ``alpha, gamma``."""
        return FIELDS if self.tunes_trigger else FIELDS[:3]

    @property
    def tunes_trigger(self) -> bool:
        """Whether the table holds the event trigger's ``alpha`` and ``gamma``."""
        return self.alpha is not None

    @property
    def limits(self) -> Limits:
        """The limits the table was tuned for."""
        return Limits(self.u1max, self.u2max)

    # --- lookup -------------------------------------------------------------------------

    def values(self, distance: ArrayLike, heading_error: ArrayLike, *,
               limits: Limits | None = None) -> dict[str, F]:
        """The scheduled fields at ``(distance, heading_error)``, clamped to the grid,
        interpolated, and projected inside (7)-(8) for ``limits`` (module notes).

        Parameters
        ----------
        distance : float or (N,) array
            Distance to the waypoint, m (finite, >= 0).
        heading_error : float or (N,) array
            Heading error ``e``, rad, in ``[-pi, pi]``; only ``|e|`` matters.
        limits : Limits, optional
            The limits to project for; default the schedule's own.

        Returns
        -------
        dict
            ``{field: (N,) array}`` for :attr:`fields` (N = 1 for scalars).
        """
        d = check_real("distance", distance, low=0.0, low_open=False, where=_W,
                       allow_array=True)
        e = check_real("heading_error", heading_error, low=-np.pi, high=np.pi,
                       low_open=False, where=_W, allow_array=True)
        if limits is not None and not isinstance(limits, Limits):
            raise ValidationError("limits", limits, "an etnav.Limits or None", where=_W)
        lim = self.limits if limits is None else limits
        shape, (da, ea, u1, u2) = _rows(("distance", "heading_error", "limits.u1max",
                                         "limits.u2max"), np.atleast_1d(d), e, lim.u1max,
                                        lim.u2max)
        # the fleet engine's compiled lookup (module notes), projected for ``lim``, with
        # the round-off guard alpha <= 1 (a convex combination stays in range)
        res = np.empty((da.size, _fs.NFIELD))
        _fs.lookup_many(self.distances, self._h_rad, self._tab,  # type: ignore[attr-defined]
                        da, ea, u1, u2, res)
        return {f: res[:, k].reshape(shape) for k, f in enumerate(self.fields)}

    def gains(self, distance: ArrayLike, heading_error: ArrayLike, *,
              limits: Limits | None = None) -> Gains:
        """The scheduled :class:`Gains` (fields (N,) arrays), see :meth:`values`."""
        v = self.values(distance, heading_error, limits=limits)
        return Gains(k1=v["k1"], k2=v["k2"], eta=v["eta"])

    def trigger(self, distance: ArrayLike, heading_error: ArrayLike,
                base: EventTriggered | None = None) -> EventTriggered:
        """``base`` (default :class:`EventTriggered`) with the scheduled ``alpha`` and
        ``gamma`` ((N,) arrays); ``base`` itself if the schedule does not tune them."""
        base = EventTriggered() if base is None else base
        if not isinstance(base, EventTriggered):
            raise ValidationError("base", base, "an etnav.EventTriggered or None", where=_W)
        if not self.tunes_trigger:
            return base
        v = self.values(distance, heading_error)
        return dataclasses.replace(base, alpha=v["alpha"], gamma=v["gamma"])

    # --- construction and files -----------------------------------------------------------

    @classmethod
    def default(cls, priority: str = "speed") -> GainSchedule:
        """The schedule shipped with etnav: ``etnav reproduce`` at its default settings,
        event-trigger rows of ``priority`` (``"speed"`` or ``"distance"``); made by
        ``scripts/make_schedule.py``."""
        priority = check_choice("priority", priority, PRIORITIES, where=f"{_W}.default")
        return cls.from_csv(data_path(f"schedule_{priority}.csv"))

    @classmethod
    def from_best(cls, best: pd.DataFrame, priority: str = "speed", controller: str = "et",
                  *, u1max: float = 0.5, u2max: float = 1.65) -> GainSchedule:
        """From the ``best`` table of a sweep (``SweepResult.best``, ``best.csv``): the
        rows of ``priority`` and ``controller`` (``"et"``: with ``alpha``, ``gamma``;
        ``"periodic"``: the law only). Every condition must have a tuned set."""
        w = f"{_W}.from_best"
        controller = check_choice("controller", controller, ("et", "periodic"), where=w)
        if not isinstance(best, pd.DataFrame):
            raise ValidationError("best", type(best).__name__, "a pandas DataFrame", where=w)
        need = {"d", "heading_deg", "priority", "controller", "k1", "k2", "eta"}
        if not need <= set(best.columns):
            raise ValidationError("best.columns", sorted(set(need) - set(best.columns)),
                                  "the columns of a sweep's best table", where=w)
        names = sorted(set(best["priority"].astype(str)))
        priority = check_choice("priority", priority, tuple(names), where=w)
        rows = best[(best["priority"].astype(str) == priority)
                    & (best["controller"] == controller)]
        rows = rows.rename(columns={"d": "d_m"})
        return cls._from_long(rows, priority, u1max, u2max, controller == "et", w)

    @classmethod
    def from_reproduce(cls, folder: str | Path, priority: str = "speed",
                       controller: str = "et") -> GainSchedule:
        """From an ``etnav reproduce`` output folder: its ``best.csv``, with the limits of
        its ``settings.toml`` (``[simulation] u1max, u2max``)."""
        o = Path(folder)
        settings = load_toml(o / "settings.toml")
        sim = settings.get("simulation", {})
        try:
            best = pd.read_csv(o / "best.csv")
        except FileNotFoundError:
            raise ConfigError("folder", str(o), "an etnav reproduce folder with best.csv"
                              ) from None
        return cls.from_best(best, priority, controller, u1max=sim.get("u1max", 0.5),
                             u2max=sim.get("u2max", 1.65))

    @classmethod
    def _from_long(cls, rows: pd.DataFrame, priority: str, u1max: Any, u2max: Any,
                   trig: bool, where: str) -> GainSchedule:
        """From one row per node (columns ``d_m``, ``heading_deg`` and the fields)."""
        d = np.unique(rows["d_m"].to_numpy(np.float64))
        h = np.unique(rows["heading_deg"].to_numpy(np.float64))
        if len(rows) != d.size * h.size or rows.duplicated(["d_m", "heading_deg"]).any():
            raise ConfigError("rows", len(rows), f"one row per (d_m, heading_deg) node of a "
                              f"full grid ({d.size} x {h.size})", where=where)
        grid = rows.set_index(["d_m", "heading_deg"]).sort_index()
        tab: dict[str, Any] = {}
        for f in FIELDS if trig else FIELDS[:3]:
            a = grid[f].to_numpy(np.float64).reshape(d.size, h.size)
            if not np.isfinite(a).all():
                i, j = np.argwhere(~np.isfinite(a))[0]
                raise ConfigError(f"{f}[{i}, {j}]", float(a[i, j]),
                                  f"a tuned value (d = {d[i]:g} m, heading {h[j]:g} deg has "
                                  "none: no converged candidate?)", where=where)
            tab[f] = a
        return cls(d, h, **tab, u1max=u1max, u2max=u2max, priority=priority)

    def to_frame(self) -> pd.DataFrame:
        """One row per node (distance-major): the CSV's columns."""
        dd, hh = np.meshgrid(self.distances, self.headings_deg, indexing="ij")
        n = dd.size
        cols: dict[str, Any] = {"priority": [self.priority] * n, "u1max": np.full(n, self.u1max),
                                "u2max": np.full(n, self.u2max), "d_m": dd.ravel(),
                                "heading_deg": hh.ravel()}
        for f in FIELDS:
            v = getattr(self, f)
            cols[f] = np.full(n, np.nan) if v is None else v.ravel()
        return pd.DataFrame(cols, columns=list(_CSV_COLS))

    def to_csv(self, path: str | Path) -> None:
        """Write the table, one row per node (:meth:`to_frame`); floats round-trip."""
        self.to_frame().to_csv(path, index=False, float_format=None)

    @classmethod
    def from_csv(cls, path: str | Path) -> GainSchedule:
        """Read a table written by :meth:`to_csv` (empty ``alpha``, ``gamma``: untuned)."""
        w = f"{_W}.from_csv({Path(path).name})"
        try:
            t = pd.read_csv(path, keep_default_na=True)
        except FileNotFoundError:
            raise ConfigError("file", str(path), "an existing CSV file") from None
        missing = [c for c in _CSV_COLS if c not in t.columns]
        extra = [c for c in t.columns if c not in _CSV_COLS]
        if missing or extra:
            raise ConfigError("columns", list(t.columns), f"exactly {', '.join(_CSV_COLS)}",
                              where=w)
        if len(t) == 0:
            raise ConfigError("rows", 0, "one row per node", where=w)
        meta = {}
        for c in ("priority", "u1max", "u2max"):
            col = t[c].astype("string").fillna("") if c == "priority" else t[c]
            u = col.unique()
            if len(u) != 1:
                raise ConfigError(c, list(u), "the same value on every row", where=w)
            meta[c] = u[0]
        trig = bool(t["alpha"].notna().any() or t["gamma"].notna().any())
        try:
            return cls._from_long(t, str(meta["priority"]), float(meta["u1max"]),
                                  float(meta["u2max"]), trig, w)
        except ValidationError as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(exc.field, exc.value, exc.allowed, where=w) from None

    def to_toml(self, path: str | Path) -> None:
        """Write ``priority``, ``[limits]``, ``[grid]`` and ``[gains]`` (2-D lists)."""
        gains = {f: getattr(self, f).tolist() for f in self.fields}
        dump_toml({"priority": self.priority,
                   "limits": {"u1max": self.u1max, "u2max": self.u2max},
                   "grid": {"distances": self.distances.tolist(),
                            "headings_deg": self.headings_deg.tolist()},
                   "gains": gains}, path)

    @classmethod
    def from_toml(cls, path: str | Path) -> GainSchedule:
        """Read a file written by :meth:`to_toml`; unknown keys are errors."""
        w = f"{_W}.from_toml({Path(path).name})"
        t = load_toml(path)
        allowed = {"": {"priority", "limits", "grid", "gains"},
                   "limits": {"u1max", "u2max"}, "grid": {"distances", "headings_deg"},
                   "gains": set(FIELDS)}
        for table, keys in allowed.items():
            sub = t if table == "" else t.get(table, {})
            if not isinstance(sub, dict):
                raise ConfigError(table, sub, "a table", where=w)
            for k in sub:
                if k not in keys:
                    name = f"{table}.{k}" if table else k
                    raise ConfigError(name, sub[k], "one of " + ", ".join(sorted(keys)),
                                      where=w)
        grid, gains, lim = t.get("grid", {}), t.get("gains", {}), t.get("limits", {})
        try:
            return cls(grid.get("distances"), grid.get("headings_deg"), gains.get("k1"),
                       gains.get("k2"), gains.get("eta"), gains.get("alpha"),
                       gains.get("gamma"), u1max=lim.get("u1max", 0.5),
                       u2max=lim.get("u2max", 1.65), priority=t.get("priority", ""))
        except ValidationError as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(exc.field, exc.value, exc.allowed, where=w) from None
