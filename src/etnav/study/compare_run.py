"""The runs of ``etnav compare``: which (law, trigger) pairs can run
(:func:`plan_compare`), and one chunk = one pair (:func:`run_pair`): its whole grid on
every condition, tuned per condition and priority by the score (11) with the
communication weight, then its tuned parameters on the held-out poses.

State reports
-------------
``reports`` counts the ticks at which the supervisor needed the robot's state
(:attr:`etnav.SimulationResult.reports`): every tick for a trigger that checks a
condition on the state (periodic, event, ...), only the send ticks for a trigger whose
class says ``reports_every_tick = False`` (``self``: a self-triggered supervisor
predicts the motion between sends).
``reports_per_s`` uses the same time base as ``tf`` (``reports * tf / updates``).

Held-out poses
--------------
``n_heldout`` poses from ``numpy.random.default_rng(seed)``: distance uniform in
``[d_min, d_max]``, bearing of the position and heading uniform in ``[-pi, pi)`` (drawn
in that order, one pose at a time, as ``rng.uniform(size=(n, 3))``). Each is run with
the parameters tuned at the nearest condition: the nearest distance in ``log d``, then
the nearest heading to ``|heading error|`` (the law's symmetry).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .. import registry
from ..errors import ValidationError
from ..simulate import Status, initial_pose, simulate
from .compare_fleet import deployed_point, fleet_rows
from .compare_settings import DERIVED, CompareSettings, Method
from .score import score
from .store import ChunkPlan

__all__ = ["TRAJECTORY_CONDITIONS", "ComparePlan", "heldout_poses", "path_conditions",
           "plan_compare", "reports_at_sends", "run_pair",
           "run_points"]

_STATUS = {int(s): s.name.lower() for s in Status}

#: Conditions whose tuned paths (first priority) a chunk records, for the trajectory
#: figure: (distance, heading) targets, each replaced by the nearest condition of the
#: settings (duplicates dropped).
TRAJECTORY_CONDITIONS = ((2.0, 45.0), (2.0, 135.0), (5.0, 175.0))
_METRICS = ("T", "s", "m_s", "m_d", "m_h", "tf")


@dataclass(frozen=True)
class ComparePlan:
    """The pairs that run (chunk ``c`` = ``pairs[c]``, indices into the settings'
    laws and triggers) and the notes on those that do not."""

    settings: CompareSettings
    pairs: tuple[tuple[int, int], ...]
    notes: tuple[str, ...] = ()

    @property
    def key(self) -> str:
        """Hash of the settings and the pairs that run (the chunk folder name)."""
        return self.settings.digest(extra=[self.pair_names(c) for c in range(len(self.pairs))])

    def to_dict(self) -> dict[str, Any]:
        """The settings' TOML dict and the pairs that run (for the chunk manifest)."""
        return {**self.settings.to_dict(),
                "pairs": [list(self.pair_names(c)) for c in range(len(self.pairs))]}

    def pair(self, c: int) -> tuple[Method, Method]:
        li, ti = self.pairs[c]
        return self.settings.laws[li], self.settings.triggers[ti]

    def pair_names(self, c: int) -> tuple[str, str]:
        lm, tm = self.pair(c)
        return lm.name, tm.name

    def n_rows(self, c: int) -> int:
        lm, tm = self.pair(c)
        return self.settings.n_conditions * lm.size * tm.size

    def chunk_plan(self) -> ChunkPlan:
        # the fleet frame only with a [fleet] table: the folders of settings without one
        # keep their chunks
        frames = ("runs", "heldout", "paths", *(("fleet",) if self.settings.fleet else ()))
        return ChunkPlan(len(self.pairs), frames, run_pair, self.n_rows, "compare pairs")


def _points(m: Method) -> list[dict[str, Any]]:
    names = m.params
    return [dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(v for _, v in m.grid))]


def _nested(v: Any, rate_hz: float) -> Any:
    """A nested trigger value (``((key, value), ...)`` with a ``kind``) built."""
    d = dict(v)
    kind = d.pop("kind")
    if "rate_hz" in registry.trigger_parameters(kind) and "rate_hz" not in d:
        d["rate_hz"] = rate_hz
    return registry.get_trigger(kind, **d)


def _build(kind_of: str, m: Method, pts: list[dict[str, Any]], idx: np.ndarray,
           s: CompareSettings, scalar: bool = False) -> Any:
    """The law or trigger of method ``m`` for the runs ``idx`` (points ``pts[idx]``,
    one fixed value of every non-numeric parameter); ``scalar``: of the one point
    ``idx[0]``, with scalar parameters (a fleet's)."""
    p: dict[str, Any] = {}
    for name in m.params:
        vals = [pts[i][name] for i in idx]
        if isinstance(vals[0], float):
            p[name] = vals[0] if scalar else np.asarray(vals, dtype=np.float64)
        elif isinstance(vals[0], tuple):
            p[name] = _nested(vals[0], s.rate_hz)
        else:
            p[name] = vals[0]
    if kind_of == "law":
        if m.kind in DERIVED:
            p = DERIVED[m.kind][1](p, s.limits)
        return registry.get_law(m.kind, **p)
    # a wrapper (deadband) takes its rate from the trigger it wraps (given above)
    if ("rate_hz" not in p and "inner" not in p
            and "rate_hz" in registry.trigger_parameters(m.kind)):
        p["rate_hz"] = s.rate_hz
    return registry.get_trigger(m.kind, **p)


def reports_at_sends(trigger: Any) -> bool:
    """Whether ``trigger`` needs the state only at its sends (see the module doc)."""
    return not getattr(type(trigger), "reports_every_tick", True)


def _groups(pts: list[dict[str, Any]], idx: np.ndarray) -> dict[tuple[Any, ...], np.ndarray]:
    """Runs ``idx`` split by their non-numeric values (one build per group)."""
    keys = [tuple(v for v in pts[i].values() if not isinstance(v, float)) for i in idx]
    out: dict[tuple[Any, ...], list[int]] = {}
    for j, k in enumerate(keys):
        out.setdefault(k, []).append(j)
    return {k: np.asarray(v) for k, v in out.items()}


def run_points(s: CompareSettings, lm: Method, tm: Method, x0: np.ndarray,
               li: np.ndarray, ti: np.ndarray, record: bool = False) -> dict[str, Any]:
    """Run ``x0[j]`` with law point ``li[j]`` and trigger point ``ti[j]`` of the pair.

    Returns the metric arrays (``status`` names, ``T, s, m_s, m_d, m_h, updates, tf,
    reports, reports_per_s``) and, with ``record``, ``trajectories`` (a list)."""
    n = len(x0)
    lp, tp = _points(lm), _points(tm)
    out: dict[str, Any] = {k: np.full(n, np.nan) for k in (*_METRICS, "reports_per_s")}
    out["updates"] = np.zeros(n, np.int64)
    out["reports"] = np.zeros(n, np.int64)
    out["status"] = np.empty(n, object)
    trajs: list[Any] = [None] * n
    for _, gl in _groups(lp, li).items():
        for _, gt in _groups(tp, ti[gl]).items():
            j = gl[gt]
            law = _build("law", lm, lp, li[j], s)
            trig = _build("trigger", tm, tp, ti[j], s)
            r = simulate(x0[j], controller=law, trigger=trig, limits=s.limits, eps=s.eps,
                         stop=s.stop, record=record)  # type: ignore[arg-type]
            for k in _METRICS:
                out[k][j] = getattr(r, k)
            out["updates"][j] = r.updates
            rep = getattr(r, "reports", None)
            if rep is None:  # an engine without report counts: the same rule here
                rep = r.updates if reports_at_sends(trig) else r.n_ticks
            out["reports"][j] = rep
            out["status"][j] = [_STATUS[int(v)] for v in r.status]
            if record:
                for a, b in enumerate(j):
                    trajs[b] = r.trajectory(a)
    with np.errstate(invalid="ignore", divide="ignore"):
        out["reports_per_s"] = np.where(out["updates"] > 0,
                                        out["reports"] * out["tf"] / out["updates"], np.nan)
    if record:
        out["trajectories"] = trajs
    return out


def _param_cols(prefix: str, m: Method, idx: np.ndarray) -> dict[str, Any]:
    pts = _points(m)
    cols: dict[str, Any] = {}
    for name in m.params:
        vals = [pts[i][name] for i in idx]
        if vals and isinstance(vals[0], tuple):
            vals = [_describe(v) for v in vals]
        cols[f"{prefix}_{name}"] = vals
    return cols


def _describe(v: tuple[tuple[str, Any], ...]) -> str:
    d = dict(v)
    kind = d.pop("kind")
    return f"{kind}(" + ", ".join(f"{k}={x:g}" if isinstance(x, float) else f"{k}={x}"
                                  for k, x in d.items()) + ")"


def heldout_poses(s: CompareSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x0 (n, 3), nearest condition (n,), |heading error| deg (n,))`` of the
    held-out poses (see the module doc)."""
    rng = np.random.default_rng(s.seed)
    u = rng.uniform(size=(s.n_heldout, 3))
    d = s.d_min + (s.d_max - s.d_min) * u[:, 0]
    bearing = -math.pi + 2.0 * math.pi * u[:, 1]
    th = -math.pi + 2.0 * math.pi * u[:, 2]
    x0 = np.stack([d * np.cos(bearing), d * np.sin(bearing), th], axis=1)
    # heading error: the heading against the direction to the waypoint (the origin)
    err = np.angle(np.exp(1j * (th - np.arctan2(-x0[:, 1], -x0[:, 0]))))
    head = np.rad2deg(np.abs(err))
    i_d = np.argmin(np.abs(np.log(d)[:, None] - np.log(np.asarray(s.distances))[None]), axis=1)
    i_h = np.argmin(np.abs(head[:, None] - np.asarray(s.headings_deg)[None]), axis=1)
    return x0, i_d * len(s.headings_deg) + i_h, head


def path_conditions(s: CompareSettings) -> list[int]:
    """The conditions nearest to :data:`TRAJECTORY_CONDITIONS` (distinct, in order)."""
    out: list[int] = []
    for d, h in TRAJECTORY_CONDITIONS:
        i_d = int(np.argmin(np.abs(np.log(np.asarray(s.distances)) - math.log(d))))
        i_h = int(np.argmin(np.abs(np.asarray(s.headings_deg) - h)))
        c = i_d * len(s.headings_deg) + i_h
        if c not in out:
            out.append(c)
    return out


def run_pair(plan: ComparePlan, c: int) -> tuple[pd.DataFrame, ...]:
    """Chunk ``c``: pair ``plan.pair(c)`` on its grid and the held-out poses. Pure.

    Returns
    -------
    runs : DataFrame, ``n_conditions * n_law_points * n_trigger_points`` rows
        ``law, trigger, condition, d, heading_deg, law_point, trigger_point``, the
        parameters (``law_<name>``, ``trigger_<name>``), ``status``, metrics,
        ``updates, reports, reports_per_s``, and per priority ``tune_<name>`` (the
        score (11) with ``w_c``, normalised over this pair's grid at the condition)
        and ``best_<name>`` (the tuned choice: its argmax, ties to the lowest index,
        conditions with no converged candidate have none).
    heldout : DataFrame, ``n_heldout * n_priorities`` rows
        ``pose, x0, y0, theta0, d, heading_deg, condition`` (the nearest), ``priority``,
        the pair and parameters used, ``status``, metrics, ``updates, reports,
        reports_per_s`` (``status = "no_tuned_parameters"`` where the nearest
        condition has no tuned choice).
    paths : DataFrame
        ``law, trigger, condition, tick, x, y, theta``: the states of the tuned
        choice of the first priority at :func:`path_conditions`, every 0.05 s
        (``tick`` numbers them).
    fleet : DataFrame, only with a ``[fleet]`` table
        One row per cell (:func:`etnav.study.compare_fleet.fleet_rows`): the pair, the
        priority, the deployed point and its parameters, the cell, ``status`` and
        :data:`~etnav.study.compare_fleet.FLEET_METRICS`.
    """
    s = plan.settings
    lm, tm = plan.pair(c)
    nc, nl, nt = s.n_conditions, lm.size, tm.size
    ic, il, it = (a.astype(np.int64) for a in np.unravel_index(np.arange(nc * nl * nt),
                                                                 (nc, nl, nt)))
    cond = np.array([s.condition(k) for k in range(nc)])
    x0 = initial_pose(cond[ic, 0], np.deg2rad(cond[ic, 1]))
    res = run_points(s, lm, tm, x0, il, it)
    cols: dict[str, Any] = {
        "law": lm.name, "trigger": tm.name, "condition": ic.astype(np.int32),
        "d": cond[ic, 0], "heading_deg": cond[ic, 1], "law_point": il.astype(np.int32),
        "trigger_point": it.astype(np.int32), **_param_cols("law", lm, il),
        **_param_cols("trigger", tm, it), **res,
    }
    ok = (res["status"] == "converged").reshape(nc, nl * nt)
    best_point: dict[str, np.ndarray] = {}
    scores: dict[str, np.ndarray] = {}
    for p in s.priorities:
        m_s, m_d, m_h, tf = (res[k].reshape(nc, nl * nt) for k in ("m_s", "m_d", "m_h", "tf"))
        sc = score(m_s, m_d, m_h, ok, p, tf=tf)
        b = np.where(np.isfinite(sc).any(axis=1), np.argmax(sc, axis=1), -1)
        best_point[p.name] = b
        scores[p.name] = sc
        is_best = np.zeros((nc, nl * nt), bool)
        is_best[np.flatnonzero(b >= 0), b[b >= 0]] = True
        cols[f"tune_{p.name}"] = sc.ravel()
        cols[f"best_{p.name}"] = is_best.ravel()
    runs = pd.DataFrame(cols)
    out = (runs, _heldout(plan, c, best_point), _paths(plan, c, best_point))
    if s.fleet is None:
        return out
    return (*out, _fleet(plan, c, scores))


def _fleet(plan: ComparePlan, c: int, scores: dict[str, np.ndarray]) -> pd.DataFrame:
    """The fleet rows of pair ``c`` with its deployed point (:mod:`.compare_fleet`)."""
    s = plan.settings
    assert s.fleet is not None
    lm, tm = plan.pair(c)
    pr = s.fleet.priority or s.priorities[0].name
    b = deployed_point(scores[pr])
    li, ti = (b // tm.size, b % tm.size) if b >= 0 else (-1, -1)
    head: dict[str, Any] = {"law": lm.name, "trigger": tm.name, "priority": pr,
                            "law_point": li, "trigger_point": ti}
    if b < 0:
        return fleet_rows(s.fleet, None, None, head)
    il, it = np.array([li]), np.array([ti])
    head |= {k: v[0] for k, v in {**_param_cols("law", lm, il),
                                  **_param_cols("trigger", tm, it)}.items()}
    law = _build("law", lm, _points(lm), il, s, scalar=True)
    trig = _build("trigger", tm, _points(tm), it, s, scalar=True)
    return fleet_rows(s.fleet, law, trig, head)


def _paths(plan: ComparePlan, c: int, best_point: dict[str, np.ndarray]) -> pd.DataFrame:
    s = plan.settings
    lm, tm = plan.pair(c)
    b = best_point[s.priorities[0].name]
    conds = [k for k in path_conditions(s) if b[k] >= 0]
    frames = [pd.DataFrame({"law": pd.Series([], dtype=object),
                            "trigger": pd.Series([], dtype=object),
                            "condition": pd.Series([], dtype=np.int32),
                            **{k: pd.Series([], dtype=float)
                               for k in ("tick", "x", "y", "theta")}})]
    if conds:
        dh = np.array([s.condition(k) for k in conds])
        x0 = initial_pose(dh[:, 0], np.deg2rad(dh[:, 1]))
        got = run_points(s, lm, tm, x0, b[conds] // tm.size, b[conds] % tm.size, record=True)
        for k, tr in zip(conds, got["trajectories"], strict=True):
            X = tr.dense(0.05)[1]  # the exact arcs between ticks, every 0.05 s
            frames.append(pd.DataFrame({"law": lm.name, "trigger": tm.name,
                                        "condition": np.full(len(X), k, np.int32),
                                        "tick": np.arange(len(X), dtype=float),
                                        "x": X[:, 0], "y": X[:, 1], "theta": X[:, 2]}))
    return pd.concat(frames, ignore_index=True)


def _heldout(plan: ComparePlan, c: int, best_point: dict[str, np.ndarray]) -> pd.DataFrame:
    s = plan.settings
    lm, tm = plan.pair(c)
    nt = tm.size
    x0, near, head = heldout_poses(s)
    n = len(x0)
    frames = []
    for p in s.priorities:
        flat = best_point[p.name][near]
        have = flat >= 0
        li, ti = np.where(have, flat // nt, 0), np.where(have, flat % nt, 0)
        res: dict[str, Any] = {k: np.full(n, np.nan) for k in (*_METRICS, "reports_per_s")}
        res["updates"] = np.zeros(n, np.int64)
        res["reports"] = np.zeros(n, np.int64)
        res["status"] = np.full(n, "no_tuned_parameters", object)
        if have.any():
            got = run_points(s, lm, tm, x0[have], li[have], ti[have])
            for k, v in got.items():
                res[k][have] = v
        frames.append(pd.DataFrame({
            "pose": np.arange(n, dtype=np.int32), "x0": x0[:, 0], "y0": x0[:, 1],
            "theta0": x0[:, 2], "d": np.hypot(x0[:, 0], x0[:, 1]), "heading_deg": head,
            "condition": near.astype(np.int32), "priority": p.name, "law": lm.name,
            "trigger": tm.name, "law_point": np.where(have, li, -1).astype(np.int32),
            "trigger_point": np.where(have, ti, -1).astype(np.int32),
            **{k: [None if not h else v for v, h in zip(vals, have, strict=True)]
               for k, vals in {**_param_cols("law", lm, li),
                               **_param_cols("trigger", tm, ti)}.items()},
            **res,
        }))
    return pd.concat(frames, ignore_index=True)


def plan_compare(s: CompareSettings) -> ComparePlan:
    """The pairs of ``s`` that can run now, and a note on each that cannot.

    A law or trigger whose ``kind`` is not registered is skipped (with a note); a pair
    whose trigger needs the law's ``W`` while the law has none is skipped. A grid that
    names a parameter the registered law or trigger does not take is an error.

    Raises
    ------
    ValidationError
        Naming ``[laws.NAME].param`` (or ``[triggers.NAME].param``).
    """
    notes: list[str] = []
    built: dict[tuple[str, int], Any] = {}
    for kind_of, methods, table, params_of in (
            ("law", s.laws, registry.laws(), registry.law_parameters),
            ("trigger", s.triggers, registry.triggers(), registry.trigger_parameters)):
        for i, m in enumerate(methods):
            if m.kind not in table:
                notes.append(f"{kind_of} `{m.name}` (kind `{m.kind}`) is not registered: "
                             "skipped")
                continue
            allowed = params_of(m.kind)
            if kind_of == "law" and m.kind in DERIVED:
                allowed = (*DERIVED[m.kind][0], *allowed)
            for name in m.params:
                if name not in allowed:
                    raise ValidationError(f"[{kind_of}s.{m.name}].{name}", name,
                                          "a parameter of " + repr(m.kind) + ": "
                                          + ", ".join(allowed))
            pts = _points(m)
            try:  # every grid value checked by the law or trigger itself
                for g in _groups(pts, np.arange(len(pts))).values():
                    obj = _build(kind_of, m, pts, g, s)
                    built.setdefault((kind_of, i), obj)
            except ValidationError as exc:
                f = exc.field.split("[", 1)[0]  # "alpha[3]": a run of this check's batch
                raise ValidationError(f"[{kind_of}s.{m.name}].{f}", exc.value,
                                      exc.allowed) from None
    pairs = []
    for li in range(len(s.laws)):
        for ti in range(len(s.triggers)):
            law, trig = built.get(("law", li)), built.get(("trigger", ti))
            if law is None or trig is None:
                continue
            if getattr(trig, "needs_W", False) and not law.has_W:
                notes.append(f"pair `{s.laws[li].name}` x `{s.triggers[ti].name}`: the "
                             "trigger needs the law's W, which it has not: skipped")
                continue
            pairs.append((li, ti))
    return ComparePlan(s, tuple(pairs), tuple(notes))
