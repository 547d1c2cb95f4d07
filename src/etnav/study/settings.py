"""Sections V and VI: gain sweeps scored with (11), the event-trigger sweep, and the
communication-weighted score with its Pareto view.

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
    gains. It is a pure function of the settings and the chunk id (:func:`run_chunk`).

Score (11) of candidate ``i`` among the candidates ``C`` of one condition that converged::

    w_s m_s[i] / max_C m_s - w_d m_d[i] / min_C m_d - w_h m_h[i] / min_C m_h
        - w_c tf[i] / min_C tf                                  (event sweep only)

Candidates that did not converge score ``-inf`` and never win. Ties go to the lowest
index in the grid order. The communication weight ``w_c`` (default 0 = the paper) only
enters the event-trigger sweep: the periodic controller's message rate is fixed by its
rate, so it is not a choice there.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from .._validate import check_choice, check_real
from ..config import construct, dump_toml, load_toml
from ..errors import ConfigError, ValidationError
from ..params import Gains, Limits
from ..simulate import SimulationResult, Status, initial_pose, simulate
from ..triggers import EventTriggered, Periodic

__all__ = [
    "CHUNK_FORMAT",
    "Priority",
    "SweepResult",
    "SweepSettings",
    "assemble",
    "best_index",
    "pareto_front",
    "pareto_table",
    "run_chunk",
    "score",
    "sweep",
    "tradeoff",
]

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
            "event": {"alpha": list(self.alpha), "gamma": list(self.gamma)},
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
                  "grid": ("k1", "k2_ratio", "eta_ratio"), "event": ("alpha", "gamma"),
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
        from .. import __version__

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


def _priority(name: str, table: Any, where: str) -> Priority:
    if not isinstance(table, Mapping):
        raise ConfigError(f"[priorities.{name}]", table, "a table of weights", where=where)
    allowed = ("w_s", "w_d", "w_h", "w_c")
    for k, v in table.items():
        if k not in allowed:
            raise ConfigError(f"[priorities.{name}].{k}", v, "one of " + ", ".join(allowed),
                              where=where)
    missing = [k for k in allowed[:3] if k not in table]
    if missing:
        raise ConfigError(f"[priorities.{name}].{missing[0]}", None, "a weight >= 0",
                          where=where)
    try:
        return Priority(name, **table)
    except ValidationError as exc:
        raise ConfigError(f"[priorities.{name}].{exc.field}", exc.value, exc.allowed,
                          where=where) from None


# --- the score (11) -------------------------------------------------------------------


def score(
    m_s: ArrayLike,
    m_d: ArrayLike,
    m_h: ArrayLike,
    ok: ArrayLike,
    weights: Priority,
    tf: ArrayLike | None = None,
) -> F:
    """Score (11) of each candidate, normalised over the valid candidates.

    Parameters
    ----------
    m_s, m_d, m_h : (..., n) arrays
        Speed, distance and heading indicators of ``n`` candidates of one condition
        (leading axes: independent conditions).
    ok : (..., n) bool array
        Which candidates may win (converged). The best values ``max m_s``, ``min m_d``,
        ``min m_h`` (and ``min tf``) are taken over these only.
    weights : Priority
        ``w_s``, ``w_d``, ``w_h`` (and ``w_c``, used only when ``tf`` is given).
    tf : (..., n) array, optional
        Triggering frequency, Hz; adds ``- w_c tf / min(tf)``.

    Returns
    -------
    (..., n) float64 array; ``-inf`` where ``ok`` is false.
    """
    m_s, m_d, m_h = (np.asarray(a, dtype=np.float64) for a in (m_s, m_d, m_h))
    ok = np.asarray(ok, dtype=bool) & np.isfinite(m_s) & np.isfinite(m_d) & np.isfinite(m_h)
    if tf is not None and weights.w_c != 0.0:
        tf_a = np.asarray(tf, dtype=np.float64)
        ok = ok & np.isfinite(tf_a)

    def best(a: F, fn: Any) -> F:
        with np.errstate(all="ignore"):
            return fn(np.where(ok, a, np.nan), axis=-1, keepdims=True)  # type: ignore[no-any-return]

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices: nothing converged
        out = (weights.w_s * (m_s / best(m_s, np.nanmax))
               - weights.w_d * (m_d / best(m_d, np.nanmin))
               - weights.w_h * (m_h / best(m_h, np.nanmin)))
        if tf is not None and weights.w_c != 0.0:
            out = out - weights.w_c * (tf_a / best(tf_a, np.nanmin))
    return np.where(ok, out, -np.inf)


def best_index(scores: ArrayLike) -> int:
    """Index of the best score; ties go to the lowest index; ``-1`` if every score is
    ``-inf`` (no candidate converged)."""
    a = np.asarray(scores, dtype=np.float64)
    if a.size == 0 or not np.isfinite(a).any():
        return -1
    return int(np.argmax(a))


def pareto_front(quality: ArrayLike, cost: ArrayLike) -> NDArray[np.bool_]:
    """Mask of the non-dominated candidates when ``quality`` is maximised and ``cost``
    minimised (both (n,) arrays). A candidate is dominated when another one is at least
    as good in both and strictly better in one; exact duplicates of a front point are
    all on the front. NaNs are never on the front."""
    q = np.asarray(quality, dtype=np.float64)
    c = np.asarray(cost, dtype=np.float64)
    if q.shape != c.shape or q.ndim != 1:
        raise ValidationError("quality.shape", q.shape, f"(n,) like cost {c.shape}")
    front = np.zeros(q.shape, bool)
    valid = np.flatnonzero(np.isfinite(q) & np.isfinite(c))
    if valid.size == 0:
        return front
    qv, cv = q[valid], c[valid]
    order = np.lexsort((-qv, cv))  # cost ascending, then quality descending
    best_q = -np.inf  # best quality among strictly cheaper candidates
    j = 0
    while j < order.size:
        k = j
        while k + 1 < order.size and cv[order[k + 1]] == cv[order[j]]:
            k += 1
        group = order[j : k + 1]
        gq = qv[group[0]]  # highest quality at this cost
        if gq > best_q:
            front[valid[group[qv[group] == gq]]] = True
            best_q = gq
        j = k + 1
    return front


# --- one chunk = one condition ----------------------------------------------------------


def _metrics(r: SimulationResult) -> dict[str, Any]:
    names = {int(s): s.name.lower() for s in Status}
    return {
        "status": pd.Categorical([names[int(v)] for v in r.status],
                                 categories=[names[int(s)] for s in Status]),
        "T": r.T, "s": r.s, "m_s": r.m_s, "m_d": r.m_d, "m_h": r.m_h,
        "updates": r.updates, "tf": r.tf, "min_iet": r.min_iet, "mean_iet": r.mean_iet,
    }


def run_chunk(settings: SweepSettings, chunk: int) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Run condition ``chunk``: the periodic gain sweep, then the event-trigger sweep at
    each priority's best gains. Pure: the same inputs give the same bits.

    Returns
    -------
    gains : DataFrame, ``settings.n_gains`` rows
        One row per gain set (``run`` = flat grid index): condition, parameters, metrics,
        status, ``score_<priority>`` and ``best_<priority>`` for each priority.
    event : DataFrame, ``n_pairs`` rows per priority whose gain sweep had a winner
        One row per ``(priority, alpha, gamma)``: the gains used, metrics, status,
        ``motion_score`` (11), ``score`` (11 with ``w_c``), ``best``.
    """
    d, head = settings.condition(chunk)
    k1, k2r, er, gains = settings.gain_grid()
    n = k1.size
    x0 = initial_pose(np.full(n, d), np.full(n, np.deg2rad(head)))
    lim = settings.limits
    per = simulate(x0, gains=gains, limits=lim, trigger=Periodic(settings.rate_hz),
                   eps=settings.eps, stop=settings.stop)  # type: ignore[arg-type]
    ok = per.converged
    cols: dict[str, Any] = {
        "condition": np.full(n, chunk, np.int32), "d": np.full(n, d),
        "heading_deg": np.full(n, head), "run": np.arange(n, dtype=np.int32),
        "k1": k1, "k2_ratio": k2r, "eta_ratio": er,
        "k2": np.asarray(gains.k2), "eta": np.asarray(gains.eta), **_metrics(per),
    }
    best: dict[str, int] = {}
    for p in settings.priorities:
        sc = score(per.m_s, per.m_d, per.m_h, ok, p)
        best[p.name] = best_index(sc)
        cols[f"score_{p.name}"] = sc
        cols[f"best_{p.name}"] = np.arange(n) == best[p.name]
    gains_df = pd.DataFrame(cols)

    a, g = settings.pair_grid()
    m = a.size
    winners = [p for p in settings.priorities if best[p.name] >= 0]
    idx = np.concatenate([np.full(m, best[p.name]) for p in winners]) if winners else (
        np.zeros(0, np.int64))
    nn = idx.size
    if nn:
        et = simulate(
            initial_pose(np.full(nn, d), np.full(nn, np.deg2rad(head))),
            gains=Gains(np.asarray(gains.k1)[idx], np.asarray(gains.k2)[idx],
                        np.asarray(gains.eta)[idx]),
            limits=lim,
            trigger=EventTriggered(alpha=np.tile(a, len(winners)),
                                   gamma=np.tile(g, len(winners)), rate_hz=settings.rate_hz),
            eps=settings.eps, stop=settings.stop,  # type: ignore[arg-type]
        )
        metrics = _metrics(et)
    else:  # no gain set converged: no event-trigger runs for this condition
        metrics = {k: np.asarray(v)[:0] for k, v in _metrics(per).items()}
        metrics["status"] = pd.Categorical([], categories=list(_status_names()))
    ecols: dict[str, Any] = {
        "condition": np.full(nn, chunk, np.int32), "d": np.full(nn, d),
        "heading_deg": np.full(nn, head),
        "priority": pd.Categorical(np.repeat([p.name for p in winners], m).tolist(),
                                   categories=list(settings.priority_names)),
        "run": np.tile(np.arange(m, dtype=np.int32), len(winners)),
        "gain_run": idx.astype(np.int32),
        "k1": k1[idx], "k2_ratio": k2r[idx], "eta_ratio": er[idx],
        "k2": np.asarray(gains.k2)[idx], "eta": np.asarray(gains.eta)[idx],
        "alpha": np.tile(a, len(winners)), "gamma": np.tile(g, len(winners)), **metrics,
    }
    motion = np.empty(nn)
    full = np.empty(nn)
    is_best = np.zeros(nn, bool)
    for j, p in enumerate(winners):
        sl = slice(j * m, (j + 1) * m)
        e_ok = np.asarray(ecols["status"][sl] == "converged")
        motion[sl] = score(ecols["m_s"][sl], ecols["m_d"][sl], ecols["m_h"][sl], e_ok,
                           dataclasses.replace(p, w_c=0.0))
        full[sl] = score(ecols["m_s"][sl], ecols["m_d"][sl], ecols["m_h"][sl], e_ok, p,
                         tf=ecols["tf"][sl])
        b = best_index(full[sl])
        if b >= 0:
            is_best[j * m + b] = True
    ecols.update(motion_score=motion, score=full, best=is_best)
    return gains_df, pd.DataFrame(ecols)


def _status_names() -> tuple[str, ...]:
    """Names of :class:`etnav.Status` values as used in the ``status`` column."""
    return tuple(s.name.lower() for s in Status)


# --- assembling chunks into a result ----------------------------------------------------


_BEST_COLS = ["condition", "d", "heading_deg", "priority", "controller", "k1", "k2_ratio",
              "eta_ratio", "k2", "eta", "alpha", "gamma", "status", "T", "s", "m_s", "m_d",
              "m_h", "updates", "tf", "score", "messages_saved"]


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Result of :func:`sweep`.

    Attributes
    ----------
    settings : SweepSettings
    runs : DataFrame
        The gain sweep (periodic controller), one row per (condition, gain set); see
        :func:`run_chunk`. Sorted by ``condition``, then ``run``.
    event_runs : DataFrame
        The event-trigger sweep, one row per (condition, priority, alpha, gamma).
    best : DataFrame
        One row per (condition, priority, controller in {"periodic", "et"}): the chosen
        parameters and their metrics; ``messages_saved = 1 - updates_et /
        updates_periodic`` on the same condition and priority (ET rows).
    stats : dict
        How the chunks were obtained (``computed``, ``reused``, ``chunks``).
    """

    settings: SweepSettings
    runs: pd.DataFrame
    event_runs: pd.DataFrame
    best: pd.DataFrame
    stats: dict[str, Any] = field(default_factory=dict)

    def to_pandas(self) -> pd.DataFrame:
        """The tidy gain-sweep table (one row per run)."""
        return self.runs

    def best_for(self, priority: str, controller: str = "periodic") -> pd.DataFrame:
        """The ``best`` rows of one priority and controller, one per condition."""
        check_choice("priority", priority, self.settings.priority_names)
        check_choice("controller", controller, ("periodic", "et"))
        b = self.best
        return b[(b.priority == priority) & (b.controller == controller)].reset_index(drop=True)


def assemble(settings: SweepSettings,
             chunks: Sequence[tuple[pd.DataFrame, pd.DataFrame]],
             stats: dict[str, Any] | None = None) -> SweepResult:
    """Concatenate chunk tables (in chunk order) into a :class:`SweepResult`."""
    if len(chunks) != settings.n_conditions:
        raise ValidationError("chunks", len(chunks), f"{settings.n_conditions} chunk tables")
    runs = pd.concat([c[0] for c in chunks], ignore_index=True)
    events = pd.concat([c[1] for c in chunks], ignore_index=True)
    return SweepResult(settings, runs, events, _best_table(settings, runs, events),
                       dict(stats or {}))


def _best_table(s: SweepSettings, runs: pd.DataFrame, events: pd.DataFrame) -> pd.DataFrame:
    rows: list[dict[str, Any]] = []
    per_best = {p.name: runs[runs[f"best_{p.name}"]].set_index("condition")
                for p in s.priorities}
    ev_best = events[events["best"]].set_index(["condition", "priority"], drop=False)
    nan = float("nan")
    for c in range(s.n_conditions):
        d, h = s.condition(c)
        for p in s.priorities:
            base = {"condition": c, "d": d, "heading_deg": h, "priority": p.name}
            if c in per_best[p.name].index:
                r = per_best[p.name].loc[c]
                prow = {**base, "controller": "periodic",
                        **{k: r[k] for k in ("k1", "k2_ratio", "eta_ratio", "k2", "eta",
                                             "status", "T", "s", "m_s", "m_d", "m_h",
                                             "updates", "tf")},
                        "alpha": nan, "gamma": nan, "score": r[f"score_{p.name}"],
                        "messages_saved": 0.0}
            else:
                prow = {**base, "controller": "periodic", "status": "no_converged_candidate"}
            rows.append(prow)
            if (c, p.name) in ev_best.index:
                e = ev_best.loc[(c, p.name)]
                if isinstance(e, pd.DataFrame):
                    e = e.iloc[0]
                erow = {**base, "controller": "et",
                        **{k: e[k] for k in ("k1", "k2_ratio", "eta_ratio", "k2", "eta",
                                             "alpha", "gamma", "status", "T", "s", "m_s",
                                             "m_d", "m_h", "updates", "tf", "score")}}
                erow["messages_saved"] = 1.0 - float(e["updates"]) / float(prow["updates"])
            else:
                erow = {**base, "controller": "et", "status": "no_converged_candidate"}
            rows.append(erow)
    out = pd.DataFrame(rows, columns=_BEST_COLS)
    out["status"] = out["status"].astype(str)
    for col in ("updates",):
        out[col] = out[col].astype("Int64")
    for col in ("k1", "k2_ratio", "eta_ratio", "k2", "eta", "alpha", "gamma", "T", "s",
                "m_s", "m_d", "m_h", "tf", "score", "messages_saved"):
        out[col] = out[col].astype(np.float64)
    return out


# --- the front door -----------------------------------------------------------------------


def sweep(
    settings: SweepSettings | None = None,
    *,
    store: str | Path | None = None,
    scheduler: str | None = None,
    local_cluster: int | None = None,
    progress: bool = False,
    **changes: Any,
) -> SweepResult:
    """Run the gain sweep and the event-trigger sweep of Sections V and VI.

    Parameters
    ----------
    settings : SweepSettings, optional
        Default: the paper's grid (:class:`SweepSettings` defaults).
    store : path, optional
        Folder in which chunks are stored as they finish (Parquet); a later call with
        the same settings and store reuses them and computes only what is missing.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``) to send chunks to.
    local_cluster : int, optional
        Start this many local Dask worker processes for the sweep.
    progress : bool
        Show a progress bar (only on a terminal).
    **changes
        Field changes applied to ``settings`` (``distances=[2.0]``, ...).

    Returns
    -------
    SweepResult
    """
    from .reproduce import compute_chunks

    s = settings if settings is not None else SweepSettings()
    if not isinstance(s, SweepSettings):
        raise ValidationError("settings", s, "an etnav.tuning.SweepSettings")
    if changes:
        s = s.replace(**changes)
    chunks, stats = compute_chunks(s, store=store, scheduler=scheduler,
                                   local_cluster=local_cluster, progress=progress)
    return assemble(s, chunks, stats)


# --- beyond the paper: communication weight and Pareto view ------------------------------


def pareto_table(result: SweepResult) -> pd.DataFrame:
    """Motion quality against messages for every ``(alpha, gamma)`` pair, averaged over
    the headings of each distance and priority.

    Columns: ``d``, ``priority``, ``alpha``, ``gamma``, ``motion_score`` (mean of (11)
    without ``w_c`` over the headings; higher is better), ``tf`` (mean triggering
    frequency, Hz), ``converged`` (fraction of headings that converged), ``pareto``
    (non-dominated in (motion_score, tf) among pairs that converged everywhere),
    ``chosen`` (the pair chosen most often at this distance with the settings' ``w_c``).
    """
    ev = result.event_runs
    g = ev.assign(ok=ev["status"] == "converged",
                  ms=ev["motion_score"].where(np.isfinite(ev["motion_score"])))
    agg = (g.groupby(["d", "priority", "alpha", "gamma"], observed=True, sort=True)
           .agg(motion_score=("ms", "mean"), tf=("tf", "mean"), converged=("ok", "mean"))
           .reset_index())
    agg["pareto"] = False
    agg["chosen"] = False
    # the pair chosen at the most headings (ties: smallest alpha, then gamma)
    counts = (ev[ev["best"]].groupby(["d", "priority", "alpha", "gamma"], observed=True,
                                     sort=True).size().rename("n").reset_index())
    counts = counts.sort_values(["d", "priority", "n", "alpha", "gamma"],
                                ascending=[True, True, False, True, True], kind="stable")
    chosen = counts.drop_duplicates(["d", "priority"]).set_index(["d", "priority"])[
        ["alpha", "gamma"]]
    for (d, pr), grp in agg.groupby(["d", "priority"], observed=True, sort=True):
        full = grp["converged"].to_numpy() == 1.0
        q = np.where(full, grp["motion_score"].to_numpy(), np.nan)
        agg.loc[grp.index, "pareto"] = pareto_front(q, grp["tf"].to_numpy())
        if (d, pr) in chosen.index:
            a, gm = chosen.loc[(d, pr)]
            agg.loc[grp.index, "chosen"] = ((grp["alpha"] == a) & (grp["gamma"] == gm)).to_numpy()
    return agg


def tradeoff(result: SweepResult, w_c: Sequence[float] = (0.0, 0.05, 0.1, 0.2, 0.5, 1.0)
             ) -> pd.DataFrame:
    """What a communication weight buys: for each ``w_c`` and (distance, priority), the
    event-trigger pair chosen per heading by (11) with ``- w_c tf / min(tf)``, averaged
    over the headings.

    Columns: ``w_c``, ``d``, ``priority``, ``tf`` (mean TF of the chosen pairs, Hz),
    ``messages_saved`` (mean, against the periodic best on the same condition), ``m_s``,
    ``m_d``, ``m_h`` (means), ``motion_score`` (mean (11) without ``w_c``).
    """
    wcs = [float(check_real("w_c", w, low=0.0, low_open=False)) for w in w_c]
    ev = result.event_runs
    per = result.best[result.best.controller == "periodic"].set_index(["condition", "priority"])
    pri = {p.name: p for p in result.settings.priorities}
    rows = []
    for (c, pr), grp in ev.groupby(["condition", "priority"], observed=True, sort=True):
        ok = (grp["status"] == "converged").to_numpy()
        ms, md, mh, tf = (grp[k].to_numpy() for k in ("m_s", "m_d", "m_h", "tf"))
        up_p = float(per.loc[(c, pr), "updates"])
        for w in wcs:
            b = best_index(score(ms, md, mh, ok, dataclasses.replace(pri[pr], w_c=w), tf=tf))
            if b < 0:
                continue
            r = grp.iloc[b]
            rows.append({"w_c": w, "d": r["d"], "priority": pr, "tf": r["tf"],
                         "messages_saved": 1.0 - float(r["updates"]) / up_p,
                         "m_s": r["m_s"], "m_d": r["m_d"], "m_h": r["m_h"],
                         "motion_score": r["motion_score"]})
    t = pd.DataFrame(rows)
    return (t.groupby(["w_c", "d", "priority"], sort=True)
            .mean(numeric_only=True).reset_index())
