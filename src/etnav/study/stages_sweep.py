"""Single-robot robustness study: any grid over the stages (sensor noise, dropouts,
input delay, disturbance, slip) for chosen (law, trigger, observer) methods, with Monte
Carlo repetitions and 95 % confidence intervals per cell.

Vocabulary
----------
method
    A (law, trigger, observer) triple by registry names, written ``"efimov/event/ekf"``,
    with optional parameters for each (:class:`Method`).
axes
    ``noise_xy`` (m), ``noise_theta`` (rad), ``p_drop``, ``delay`` (s),
    ``disturbance`` ((m/s, rad/s) pairs) and ``slip`` (pairs): each a list of values;
    the grid is their cartesian product (:data:`AXES`).
cell
    One method, one value of every axis and one distance ``d``. A cell is one
    :func:`etnav.simulate` batch over the headings x repetitions, ``H * R`` runs: run
    ``j = r * H + i`` is repetition ``r`` of heading ``i``, all with the settings' one
    ``seed``. The stages draw from ``(seed, run index, tick, slot)``, so repetition
    ``r`` of one cell and of another use the same random numbers (common random
    numbers: the differences between cells are not blurred by different draws), and
    adding repetitions keeps the first ones.

Statistics
----------
For each repetition ``r`` the cell's numbers are averaged over the headings: the
converged fraction over all ``H`` runs, ``T``, ``m_s``, ``m_d``, ``m_h`` and messages/s
(``tf = updates / T``) over the runs that converged (a run that stalls has no meaningful
``T`` or ``m_d``). The repetitions are then independent and identically distributed,
and the cell reports the mean of the repetition means with a Student t interval,
``mean +- t_{(1+c)/2, n-1} s / sqrt(n)`` (``c = confidence``, ``n`` the repetitions
with a value, ``s`` their standard deviation). The t interval, not a bootstrap: it is
deterministic (no resampling seed), defined from ``n = 2``, and the repetition means
are averages of several runs (close to normal). With ``n < 2`` the interval is NaN; a
noise-free cell has zero width.

Resume
------
Rows are appended to a JSON-lines file as cells finish (one line each, flushed and
fsynced). Each row carries a ``key``: the SHA-256 of every setting the cell depends on
(the method with its built law, trigger and observer and all their parameters, the
cell's sensor and actuator, the initial poses, the seed, the repetitions, the limits,
``eps``, the confidence, :data:`ROW_FORMAT` and the etnav version). A rerun reuses only
rows whose key matches; a torn last line is dropped with a warning and recomputed.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import check_real
from .._version import __version__
from ..config import dump_toml, load_toml
from ..errors import ConfigError, ValidationError
from ..model.limits import Limits
from ..simulate import initial_pose, simulate
from ..stages import Actuator, Sensor, check_seed
from .methods import Method
from .robustness import _canon, run_rows

__all__ = ["AXES", "DEFAULT_HEADINGS_DEG", "METRICS", "ROW_FORMAT", "Method",
           "StageSweepSettings", "cell_key", "run_cell", "stage_sweep"]

#: Version of the row layout; part of every key.
ROW_FORMAT = 1
#: The stage axes of the grid, in the grid's order (the last varies fastest).
AXES = ("noise_xy", "noise_theta", "p_drop", "delay", "disturbance", "slip")
#: The numbers of a cell; each has a mean, ``_lo``, ``_hi`` and ``_n`` column.
METRICS = ("converged", "T", "m_s", "m_d", "m_h", "messages_per_s")
#: Default headings, deg: five evenly spaced in (0, 180) (the paper's 5..175 grid at
#: every fourth value; the law is symmetric in the heading's sign).
DEFAULT_HEADINGS_DEG = (10.0, 50.0, 90.0, 130.0, 170.0)
_PAIRS = ("disturbance", "slip")


def _axis(name: str, values: Any, check: Callable[[Any], Any] | None = None,
          w: str = "StageSweepSettings") -> tuple[Any, ...]:
    """The axis as a tuple of validated, distinct values (pairs for disturbance and
    slip): each checked by ``check`` (it raises :class:`ValidationError`), by default by
    the :class:`Sensor` or :class:`Actuator` field ``name``; errors are ``w``'s."""
    if isinstance(values, str | bytes) or not isinstance(values,
                                                              Sequence | np.ndarray):
        raise ValidationError(name, values, "a non-empty list of values", where=w)
    vals = list(values)
    if not vals:
        raise ValidationError(name, vals, "a non-empty list of values", where=w)
    out: list[Any] = []
    for j, v in enumerate(vals):
        try:
            if check is not None:
                x = check(v)
            elif name in ("noise_xy", "noise_theta", "p_drop"):
                x = getattr(Sensor(**{name: v}), name)
            else:
                x = getattr(Actuator(**{name: v}), name)
        except ValidationError as exc:
            raise ValidationError(f"{name}[{j}]", v, exc.allowed, where=w) from None
        if x in out:
            raise ValidationError(f"{name}[{j}]", v, "distinct values (it is repeated)",
                                  where=w)
        out.append(x)
    return tuple(out)


def _floats(name: str, values: Any, low: float, high: float | None = None,
            low_open: bool = True) -> tuple[float, ...]:
    w = "StageSweepSettings"
    if isinstance(values, str | bytes) or np.ndim(values) != 1 or len(values) == 0:
        raise ValidationError(name, values, "a non-empty list of numbers", where=w)
    arr = check_real(name, list(values), low=low, high=high, low_open=low_open, where=w,
                     allow_array=True)
    out = tuple(float(v) for v in np.asarray(arr))
    if len(set(out)) != len(out):
        raise ValidationError(name, list(values), "distinct values", where=w)
    return out


@dataclass(frozen=True)
class StageSweepSettings:
    """Everything that determines a single-robot robustness study.

    Parameters
    ----------
    methods : sequence of Method or str, default ("efimov/event/none", "efimov/event/ekf")
    noise_xy, noise_theta, p_drop, delay : sequence of float, default (0,)
        Values of each axis: m, rad, probability in [0, 1), s.
    disturbance, slip : sequence of float or (u1, u2) pairs, default ((0, 0),), ((1, 1),)
        Disturbance bounds (m/s, rad/s) and slip factors (> 0).
    distances : sequence of float, default (0.5, 2, 5)
        Initial distances to the waypoint, m (> 0): the paper's.
    headings_deg : sequence of float, default :data:`DEFAULT_HEADINGS_DEG`
        Initial heading errors, deg, in [-180, 180].
    reps : int, default 10
        Monte Carlo repetitions per heading (>= 1; >= 2 for an interval).
    seed : int, default 0
        Seed of every cell's draws (:func:`etnav.simulate`).
    u1max, u2max : float, default 0.5, 1.65
        Velocity limits, m/s and rad/s.
    eps : float, default 0.1
        Radius of the target circle, m.
    confidence : float, default 0.95
        Level of the intervals, in (0, 1).
    """

    methods: tuple[Method, ...] = (Method("efimov", "event", "none"),
                                   Method("efimov", "event", "ekf"))
    noise_xy: tuple[float, ...] = (0.0,)
    noise_theta: tuple[float, ...] = (0.0,)
    p_drop: tuple[float, ...] = (0.0,)
    delay: tuple[float, ...] = (0.0,)
    disturbance: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    slip: tuple[tuple[float, float], ...] = ((1.0, 1.0),)
    distances: tuple[float, ...] = (0.5, 2.0, 5.0)
    headings_deg: tuple[float, ...] = DEFAULT_HEADINGS_DEG
    reps: int = 10
    seed: int = 0
    u1max: float = 0.5
    u2max: float = 1.65
    eps: float = 0.1
    confidence: float = 0.95

    def __post_init__(self) -> None:
        w = "StageSweepSettings"
        s = object.__setattr__
        ms = self.methods
        if isinstance(ms, str | Method) or not isinstance(ms, Sequence) or not ms:
            raise ValidationError("methods", ms, "a non-empty list of methods", where=w)
        built = tuple(m if isinstance(m, Method) else Method.parse(m) for m in ms)
        if len(set(built)) != len(built):
            raise ValidationError("methods", [m.label for m in built], "distinct methods",
                                  where=w)
        s(self, "methods", built)
        for a in AXES:
            s(self, a, _axis(a, getattr(self, a)))
        s(self, "distances", _floats("distances", self.distances, 0.0))
        s(self, "headings_deg", _floats("headings_deg", self.headings_deg, -180.0, 180.0,
                                             low_open=False))
        for f in ("reps", "seed"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < (f == "reps"):
                raise ValidationError(f, v, "an integer >= 1" if f == "reps" else
                                      "an integer >= 0", where=w)
        s(self, "reps", int(self.reps))
        s(self, "seed", check_seed(self.seed))
        Limits(self.u1max, self.u2max)  # validates them
        for f in ("u1max", "u2max", "eps"):
            s(self, f, float(check_real(f, getattr(self, f), low=0.0, where=w)))
        s(self, "confidence", float(check_real("confidence", self.confidence, low=0.0,
                                               high=1.0, high_open=True, where=w)))

    # --- cells ------------------------------------------------------------------------

    def stage_grid(self) -> list[dict[str, Any]]:
        """Every combination of the axes' values (``{axis: value}``), last axis fastest."""
        return [dict(zip(AXES, c, strict=True))
                for c in itertools.product(*(getattr(self, a) for a in AXES))]

    def cells(self) -> list[tuple[Method, dict[str, Any], float]]:
        """``(method, stages, distance)`` of every cell: method major, then the stage
        grid, then the distance."""
        return [(m, st, d) for m in self.methods for st in self.stage_grid()
                for d in self.distances]

    def poses(self, distance: float) -> np.ndarray:
        """The ``(R * H, 3)`` initial poses of a cell: run ``r * H + i`` is heading ``i``."""
        one = initial_pose(np.full(len(self.headings_deg), distance),
                           np.deg2rad(np.array(self.headings_deg)))
        return np.tile(one, (self.reps, 1))

    # --- files ------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """A TOML-ready dict (see :meth:`from_dict`)."""
        return {
            "methods": [m.to_dict() for m in self.methods],
            "axes": {a: [list(v) if a in _PAIRS else v for v in getattr(self, a)]
                     for a in AXES},
            "conditions": {"distances": list(self.distances),
                           "headings_deg": list(self.headings_deg)},
            "monte_carlo": {"reps": self.reps, "seed": self.seed,
                            "confidence": self.confidence},
            "simulation": {"u1max": self.u1max, "u2max": self.u2max, "eps": self.eps},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "settings"
                  ) -> StageSweepSettings:
        """Inverse of :meth:`to_dict`; missing keys take the defaults, unknown keys and
        bad values raise :class:`ConfigError` naming the table and the field."""
        tables = {"axes": AXES, "conditions": ("distances", "headings_deg"),
                  "monte_carlo": ("reps", "seed", "confidence"),
                  "simulation": ("u1max", "u2max", "eps")}
        if not isinstance(data, Mapping):
            raise ConfigError(where, data, "a table of tables")
        kw: dict[str, Any] = {}
        for tname, table in data.items():
            if tname == "methods":
                if not isinstance(table, list):
                    raise ConfigError("[[methods]]", table, "an array of tables", where=where)
                try:
                    kw["methods"] = tuple(Method.from_dict(m, f"methods[{j}]")
                                          for j, m in enumerate(table))
                except ValidationError as exc:
                    raise ConfigError(f"[[methods]].{exc.field}", exc.value, exc.allowed,
                                      where=where) from None
                continue
            if tname not in tables:
                raise ConfigError(f"[{tname}]", table, "one of methods, " + ", ".join(tables),
                                  where=where)
            if not isinstance(table, Mapping):
                raise ConfigError(f"[{tname}]", table, "a table", where=where)
            for key, v in table.items():
                if key not in tables[tname]:
                    raise ConfigError(f"[{tname}].{key}", v, "one of " +
                                      ", ".join(tables[tname]), where=where)
                kw[key] = v
        try:
            return cls(**kw)
        except ValidationError as exc:
            raise ConfigError(exc.field, exc.value, exc.allowed, where=where) from None

    def to_toml(self, path: str | Path) -> None:
        """Write the settings as TOML (atomically; floats round-trip exactly)."""
        dump_toml(self.to_dict(), path)

    @classmethod
    def from_toml(cls, path: str | Path) -> StageSweepSettings:
        return cls.from_dict(load_toml(path), where=str(path))

    def replace(self, **changes: Any) -> StageSweepSettings:
        """A copy with some fields changed; unknown names are errors."""
        names = {f.name for f in dataclasses.fields(self)}
        for k, v in changes.items():
            if k not in names:
                raise ValidationError(k, v, "a StageSweepSettings field: " +
                                      ", ".join(sorted(names)))
        return dataclasses.replace(self, **changes)


def _stages(st: Mapping[str, Any]) -> tuple[Sensor, Actuator]:
    return (Sensor(noise_xy=st["noise_xy"], noise_theta=st["noise_theta"], p_drop=st["p_drop"]),
            Actuator(disturbance=st["disturbance"], slip=st["slip"], delay=st["delay"]))


def cell_key(settings: StageSweepSettings, method: Method, stages: Mapping[str, Any],
             distance: float) -> str:
    """SHA-256 (hex) of everything the numbers of one cell depend on (module docstring).

    Settings that do not enter the cell (other methods, other axis values, other
    distances) do not enter the key, so changing them leaves this cell's rows valid."""
    law, trig, obs = method.build()
    sensor, actuator = _stages(stages)
    blob = json.dumps({
        "law": _canon(law), "trigger": _canon(trig), "observer": _canon(obs),
        "sensor": _canon(sensor), "actuator": _canon(actuator),
        "x0": _canon(settings.poses(distance)), "seed": settings.seed, "reps": settings.reps,
        "limits": _canon((settings.u1max, settings.u2max)), "eps": _canon(settings.eps),
        "confidence": _canon(settings.confidence), "format": ROW_FORMAT,
        "etnav": __version__}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def t_interval(x: np.ndarray, confidence: float) -> tuple[float, float, float, int]:
    """``(mean, lo, hi, n)`` of the finite values of ``x``: Student t interval."""
    from scipy import stats

    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        return math.nan, math.nan, math.nan, 0
    m = float(np.mean(x))
    if n < 2:
        return m, math.nan, math.nan, n
    half = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1) * np.std(x, ddof=1) / math.sqrt(n))
    return m, m - half, m + half, n


def rep_means(result: Any, reps: int) -> dict[str, np.ndarray]:
    """Per-repetition means (module docstring) of a cell's result, ``{metric: (R,)}``."""
    conv = np.asarray(result.converged, dtype=np.float64).reshape(reps, -1)
    out = {"converged": conv.mean(axis=1)}
    ok = conv > 0.5
    for m, col in (("T", result.T), ("m_s", result.m_s), ("m_d", result.m_d),
                   ("m_h", result.m_h), ("messages_per_s", result.tf)):
        v = np.where(ok, np.asarray(col, dtype=np.float64).reshape(reps, -1), np.nan)
        with np.errstate(invalid="ignore"):
            cnt = np.isfinite(v).sum(axis=1)
            out[m] = np.where(cnt > 0, np.nansum(v, axis=1) / np.maximum(cnt, 1), np.nan)
    return out


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def run_cell(settings: StageSweepSettings, method: Method, stages: Mapping[str, Any],
             distance: float) -> dict[str, Any]:
    """Run one cell and return its row (without the key): counts and, per metric, the
    mean, interval bounds and number of repetitions with a value (NaN as ``None``)."""
    law, trig, obs = method.build()
    sensor, actuator = _stages(stages)
    res = simulate(settings.poses(distance), controller=law, trigger=trig,
                   limits=Limits(settings.u1max, settings.u2max), eps=settings.eps,
                   sensor=sensor, actuator=actuator, observer=obs, seed=settings.seed,
                   throw=False)
    st = np.asarray(res.status)
    row: dict[str, Any] = {
        "method": method.label, "law": method.law, "trigger": method.trigger,
        "observer": method.observer,
        **{a: list(v) if a in _PAIRS else v for a, v in stages.items()},
        "distance": distance, "runs": int(st.size), "reps": settings.reps,
        "seed": settings.seed, "n_converged": int((st == 0).sum()),
        "n_stalled": int((st == 3).sum()), "n_time_limit": int((st == 1).sum()),
    }
    for m, x in rep_means(res, settings.reps).items():
        mean, lo, hi, n = t_interval(x, settings.confidence)
        row.update({m: _num(mean), f"{m}_lo": _num(lo), f"{m}_hi": _num(hi), f"{m}_n": n})
    return row


def _cell_row(settings: StageSweepSettings, cells: Sequence[Any], j: int) -> dict[str, Any]:
    """Cell ``j``'s row (a module-level function: it runs on Dask)."""
    method, stages, d = cells[j]
    return run_cell(settings, method, stages, d)


def stage_sweep(settings: StageSweepSettings, *, out: str | Path | None = None,
                progress: Callable[[int, int], None] | None = None,
                scheduler: str | None = None, local_cluster: int | None = None) -> Any:
    """Run every cell of ``settings`` (reusing finished ones from ``out``).

    Parameters
    ----------
    settings : StageSweepSettings
    out : path, optional
        JSON-lines file: each cell's row is appended (flushed, fsynced) as it finishes;
        rows already there are reused when their ``key`` matches (module docstring).
    progress : callable, optional
        ``progress(done, total)`` after each cell.
    scheduler, local_cluster : optional
        Run the missing cells on Dask: a scheduler's address or a local cluster of that
        many worker processes (:func:`etnav.study.robustness.run_rows`); the same rows.

    Returns
    -------
    pandas.DataFrame
        One row per cell in :meth:`StageSweepSettings.cells` order: the method, the
        stage values (``disturbance`` and ``slip`` as ``[u1, u2]`` lists), ``distance``,
        the status counts, ``<metric>``, ``<metric>_lo``, ``<metric>_hi``,
        ``<metric>_n`` for each of :data:`METRICS`, and ``key``.
    """
    import pandas as pd

    if not isinstance(settings, StageSweepSettings):
        raise ValidationError("settings", settings, "a StageSweepSettings")
    cells = settings.cells()
    keys = [cell_key(settings, *c) for c in cells]
    rows = run_rows(keys, functools.partial(_cell_row, settings, cells), out, progress,
                    scheduler=scheduler, local_cluster=local_cluster)
    df = pd.DataFrame(rows)
    for m in METRICS:
        for c in (m, f"{m}_lo", f"{m}_hi"):
            df[c] = pd.to_numeric(df[c], errors="coerce").astype(float)  # None: NaN
    return df
