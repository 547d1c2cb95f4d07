"""One chunk = one condition: the periodic gain sweep, its scores, then the event-trigger
sweep at each priority's best gains (:func:`run_chunk`). A chunk is a pure function of
the settings and the chunk id, so every executor (in-process, Dask) gives the same bits.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pandas as pd

from .. import registry
from ..simulate import SimulationResult, Status, initial_pose, simulate
from .score import best_index, score
from .settings import SweepSettings

__all__ = ["Tables", "run_chunk"]

#: Registered names of what a chunk runs: the paper's law (5), its periodic baseline and
#: the event trigger (9) (looked up in :mod:`etnav.registry`, like the CLI's names).
LAW, PERIODIC, EVENT = "efimov", "periodic", "event"

#: The two tables of one chunk: ``(gains, event)`` (see :func:`run_chunk`).
Tables = tuple[pd.DataFrame, pd.DataFrame]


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
    law = registry.get_law(LAW, k1=gains.k1, k2=gains.k2, eta=gains.eta)
    per = simulate(x0, controller=law, limits=lim,
                   trigger=registry.get_trigger(PERIODIC, rate_hz=settings.rate_hz),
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
            controller=registry.get_law(LAW, k1=np.asarray(gains.k1)[idx],
                                        k2=np.asarray(gains.k2)[idx],
                                        eta=np.asarray(gains.eta)[idx]),
            limits=lim,
            trigger=registry.get_trigger(EVENT, alpha=np.tile(a, len(winners)),
                                         gamma=np.tile(g, len(winners)),
                                         rate_hz=settings.rate_hz, tie=settings.tie),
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
