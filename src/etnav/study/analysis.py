"""Beyond the paper: what the event trigger's ``(alpha, gamma)`` pairs cost in messages
against their motion quality (:func:`pareto_table`), and what a communication weight
``w_c`` in (11) buys (:func:`tradeoff`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import pandas as pd

from .._validate import check_real
from .score import best_index, pareto_front, score
from .sweep import SweepResult

__all__ = ["pareto_table", "tradeoff"]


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
