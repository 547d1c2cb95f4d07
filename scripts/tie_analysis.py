"""Ties in (9) at the paper's Table I tuning: messages/s under ``tie="send"`` and
``tie="hold"``, and the fraction of checked ticks that are exact ties.

Runs the default sweep of Sections V-VI (``etnav.sweep()``, the gains and the ``(alpha,
gamma)`` pair that Table I reports for each condition and priority), then re-runs each
tuned event-triggered run under both readings of (9) and prints one JSON object:

* ``tf_hz``: the average triggering frequency per distance and priority (the mean over
  the 18 headings of ``updates / T``, as Table I's ``avg_tf_hz``), for ``send``, ``hold``
  and the paper;
* ``tie_fraction``: ticks where ``W(X, U(t_k)) == alpha W(X, U(t))`` holds exactly, over
  all ticks where (9) was checked (every tick but the first), summed over the headings;
  counted by a trigger that is (9) plus a counter in its state row, so the ties are the
  ones the engine itself sees (its ``W``, same bits);
* ``metrics_max_abs_diff``: the largest change of ``m_s``, ``m_d``, ``m_h`` between the
  readings;
* ``hold_retuned``: the ``hold`` reading with the ``(alpha, gamma)`` pair chosen again
  under it (the event sweep's 200 pairs re-run with ``tie="hold"`` at the same gains,
  scored by (11) as :mod:`etnav.study.chunk` does);
* the same for the ``dynamic`` trigger (defaults ``lam = 1``, ``theta = 1``, ``eta0 = 0``)
  and a ``deadband`` of 1e-6 around (9) as printed, at the same tuning.

Usage: ``python scripts/tie_analysis.py [--distances 0.5 2 5]`` (about a minute; the sweep
is the paper's grid).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numba as nb
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import etnav
from etnav.engine.kernel import mixed_order, run_batch
from etnav.laws import Efimov
from etnav.laws.base import law_rules
from etnav.study.score import best_index, score
from etnav.study.table1 import paper_table1
from etnav.triggers import (
    Deadband,
    Dynamic,
    SampledTrigger,
    params_matrix,
    rule_of,
    state_matrix,
)


@nb.njit(nogil=True, error_model="numpy")
def _counting(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
    # (9) exactly as etnav.engine.step.decide_event, plus two counters
    ts[0] += 1.0
    if Wh == tp[0] * Wn:
        ts[1] += 1.0
    if tp[1] != 0.0:
        return Wh > tp[0] * Wn
    return Wh >= tp[0] * Wn


@dataclass(frozen=True, eq=False)
class CountingEvent(SampledTrigger):
    """(9) with a state row ``[ticks checked, exact ties]``."""

    alpha: Any = 1.0
    gamma: Any = 1.0
    rate_hz: Any = 5.0
    tie: str = "send"
    name: ClassVar[str] = "counting-event"
    decide: ClassVar[Any] = _counting
    state_size: ClassVar[int] = 2

    def params(self) -> tuple[Any, ...]:
        return (self.alpha, float(self.tie == "hold"))


def run_counting(X: np.ndarray, law: Efimov, trig: CountingEvent) -> dict[str, np.ndarray]:
    """The engine's kernel called directly, so that the trigger's state row can be read
    back (``etnav.simulate`` keeps it internal); the same arguments ``simulate`` passes."""
    n = X.shape[0]
    law = law.with_v_weight(trig.gamma)
    law_u, law_w, law_id = law_rules(law)
    decide, kind = rule_of(trig)
    tp, ts = params_matrix(trig, n), state_matrix(trig, n)
    f = lambda v: np.full(n, float(v))  # noqa: E731
    out = {k: np.empty(n) for k in ("T", "s", "ih", "e0", "miet", "first", "last")}
    status, updates, ticks = np.empty(n, np.int8), np.empty(n, np.int64), np.empty(n, np.int64)
    final = np.empty((n, 3))
    run_batch(
        law_u, law_w, law_id, params_matrix(law, n), decide, kind, None, mixed_order(n),
        np.ascontiguousarray(X), f(0.5), f(1.65), f(0.1), f(0.2), f(200.0),
        np.full(n, np.iinfo(np.int64).max), 0.999 ** 2, tp, ts, False, False, status,
        out["T"], out["s"], out["ih"], out["e0"], final, updates, out["miet"], out["first"],
        out["last"], ticks, np.empty((1, 1, 3)), np.empty((1, 1, 2)), np.empty((1, 1), bool),
        None, 1, np.zeros((n, 2)), np.empty((1, 1, 12)), builtin=False)
    return {"status": status, "T": out["T"], "updates": updates, "checked": ts[:, 0],
            "ties": ts[:, 1]}


def retuned_hold(res: Any) -> dict[tuple[float, str], np.ndarray]:
    """TF of the best pair per condition under ``tie="hold"``, by (distance, priority)."""
    ev = res.event_runs.sort_values(["condition", "priority", "run"]).reset_index(drop=True)
    X = etnav.initial_pose(ev.d.to_numpy(), np.deg2rad(ev.heading_deg.to_numpy()))
    law = Efimov(gains=etnav.Gains(k1=ev.k1.to_numpy(), k2=ev.k2.to_numpy(),
                                   eta=ev.eta.to_numpy()))
    r = etnav.simulate(X, controller=law, trigger=etnav.EventTriggered(
        alpha=ev.alpha.to_numpy(), gamma=ev.gamma.to_numpy(), tie="hold"))
    pri = {p.name: p for p in res.settings.priorities}
    out: dict[tuple[float, str], list[float]] = {}
    for (_, pr), g in ev.groupby(["condition", "priority"], observed=True, sort=False):
        i = g.index.to_numpy()
        sc = score(r.m_s[i], r.m_d[i], r.m_h[i], r.converged[i], pri[str(pr)])
        b = best_index(sc)
        if b >= 0:
            out.setdefault((float(g.d.iloc[0]), str(pr)), []).append(float(r.tf[i[b]]))
    return {k: np.asarray(v) for k, v in out.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--distances", type=float, nargs="+", default=[0.5, 2.0, 5.0])
    args = ap.parse_args(argv)
    res = etnav.sweep(distances=args.distances)
    best = res.best[res.best.controller == "et"].sort_values(["priority", "d", "heading_deg"])
    paper = paper_table1()
    out: dict[str, Any] = {"tf_hz": {}, "tie_fraction": {}, "metrics_max_abs_diff": {},
                           "rows": len(best)}
    X = etnav.initial_pose(best.d.to_numpy(), np.deg2rad(best.heading_deg.to_numpy()))
    law = Efimov(gains=etnav.Gains(k1=best.k1.to_numpy(), k2=best.k2.to_numpy(),
                                   eta=best.eta.to_numpy()))
    alpha, gamma = best.alpha.to_numpy(), best.gamma.to_numpy()
    runs: dict[str, etnav.SimulationResult] = {}
    counts: dict[str, dict[str, np.ndarray]] = {}
    for tie in ("send", "hold"):
        trig = etnav.EventTriggered(alpha=alpha, gamma=gamma, tie=tie)
        runs[tie] = etnav.simulate(X, controller=law, trigger=trig)
        counts[tie] = run_counting(X, law, CountingEvent(alpha=alpha, gamma=gamma, tie=tie))
        # the counting trigger is (9): the same runs, bit for bit
        assert np.array_equal(counts[tie]["updates"], runs[tie].updates)
        assert np.array_equal(counts[tie]["T"], runs[tie].T)
    v_law = Efimov(gains=law.gains, gamma=gamma)  # dynamic has no gamma: the law's V
    runs["dynamic"] = etnav.simulate(X, controller=v_law, trigger=Dynamic(alpha=alpha))
    runs["deadband_1e-6"] = etnav.simulate(
        X, controller=law, trigger=Deadband(inner=etnav.EventTriggered(alpha=alpha,
                                                                       gamma=gamma)))
    retuned = retuned_hold(res)
    d_col, p_col = best.d.to_numpy(), best.priority.to_numpy()
    for d in args.distances:
        for pr in ("speed", "distance"):
            sel = (d_col == d) & (p_col == pr)
            key = f"{d:g}m.{pr}"
            tf = {}
            for name, r in runs.items():
                ok = sel & r.converged
                tf[name] = round(float(np.mean(r.tf[ok])), 4) if ok.any() else math.nan
            pp = paper[(paper.d_m == d) & (paper.priority == pr) & (paper.controller == "et")]
            tf["hold_retuned"] = round(float(np.mean(retuned[(d, pr)])), 4)
            tf["paper"] = float(pp.avg_tf_hz.iloc[0]) if len(pp) else math.nan
            tf["periodic"] = 5.0
            out["tf_hz"][key] = tf
            out["tie_fraction"][key] = {
                tie: round(float(c["ties"][sel].sum() / c["checked"][sel].sum()), 4)
                for tie, c in counts.items()}
            out["metrics_max_abs_diff"][key] = {
                m: float(np.max(np.abs(getattr(runs["send"], m)[sel]
                                       - getattr(runs["hold"], m)[sel])))
                for m in ("m_s", "m_d", "m_h")}
            out["tf_hz"][key]["dynamic_le_hold_runs"] = int(
                (runs["dynamic"].updates[sel] <= runs["hold"].updates[sel]).sum())
    out["alpha_1_share"] = round(float(np.mean(alpha == 1.0)), 4)
    out["converged"] = {k: int(r.converged.sum()) for k, r in runs.items()}
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
