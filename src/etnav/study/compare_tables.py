"""The tables of ``etnav compare`` from its chunks: the tuned choices (``compare.csv``),
the held-out runs, the Pareto table and ``summary.md``.

Scores across methods
---------------------
Each pair is tuned with (11) normalised over its own grid (Section V's machinery,
``tune_<priority>``). To compare methods, the scores are normalised over the methods:

* ``score`` (``compare.csv``, ``heldout.csv``): (11) with ``w_c``, normalised over the
  tuned choices of every pair at that condition (held out: on that pose) and priority;
  the best method scores highest. Non-converged runs score ``-inf`` (in the means, a
  pair's mean is over its converged conditions; ``converged`` says how many).
* ``motion_score`` (``pareto.csv``): (11) without ``w_c``, normalised over every
  candidate of every pair at the condition, for the Pareto fronts of commands/s
  against motion quality.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from .compare_settings import CompareSettings
from .score import pareto_front

__all__ = ["heldout_table", "motion_scores", "pareto_table", "summary_md", "tuned_table"]

_KEEP = ["T", "s", "m_s", "m_d", "m_h", "tf", "reports_per_s", "updates", "reports"]


def _rescore(df: pd.DataFrame, by: Sequence[str], s: CompareSettings, col: str,
             with_c: bool) -> np.ndarray:
    """(11) of each row of ``df`` normalised within its group ``by`` (+ ``priority``):
    :func:`etnav.study.score.score` vectorised over the groups (same formula, same
    ``-inf`` for runs that did not converge)."""
    if not len(df):
        return np.zeros(0)
    keys = [df[k] for k in (*by, "priority")]
    pri = {p.name: p for p in s.priorities}
    w = {f: df["priority"].map({n: getattr(p, f) for n, p in pri.items()}).to_numpy(float)
         for f in ("w_s", "w_d", "w_h", "w_c")}
    if not with_c:
        w["w_c"] = np.zeros(len(df))
    m = {k: df[k].to_numpy(float) for k in ("m_s", "m_d", "m_h", "tf")}
    ok = (df["status"] == "converged").to_numpy() & np.isfinite(m["m_s"]) & np.isfinite(
        m["m_d"]) & np.isfinite(m["m_h"])
    ok &= (w["w_c"] == 0.0) | np.isfinite(m["tf"])

    def best(k: str, how: str) -> np.ndarray:
        v = pd.Series(np.where(ok, m[k], np.nan), index=df.index)
        return v.groupby(keys, sort=False).transform(how).to_numpy(float)

    with np.errstate(all="ignore"):
        sc = (w["w_s"] * m["m_s"] / best("m_s", "max") - w["w_d"] * m["m_d"] / best("m_d", "min")
              - w["w_h"] * m["m_h"] / best("m_h", "min"))
        sc = sc - np.where(w["w_c"] != 0.0, w["w_c"] * m["tf"] / best("tf", "min"), 0.0)
    return np.where(ok, sc, -np.inf)


def tuned_table(s: CompareSettings, runs: pd.DataFrame, pairs: Sequence[tuple[str, str]]
                ) -> pd.DataFrame:
    """``compare.csv``: one row per law x trigger x priority x condition (the tuned
    choice; ``status = "no_converged_candidate"`` where the grid has none)."""
    frames = []
    params = [c for c in runs.columns if c.startswith(("law_", "trigger_"))
              and c not in ("law_point", "trigger_point")]
    for p in s.priorities:
        t = runs[runs[f"best_{p.name}"]]
        t = t.assign(priority=p.name, tune_score=t[f"tune_{p.name}"])
        frames.append(t)
    t = pd.concat(frames, ignore_index=True)
    # every (pair, priority, condition), the missing ones marked
    full = pd.DataFrame([{"law": lw, "trigger": tr, "priority": p.name, "condition": c,
                          "d": s.condition(c)[0], "heading_deg": s.condition(c)[1]}
                         for lw, tr in pairs for p in s.priorities
                         for c in range(s.n_conditions)])
    cols = ["law", "trigger", "priority", "condition"]
    t = full.merge(t.drop(columns=["d", "heading_deg"]), on=cols, how="left")
    t["status"] = t["status"].fillna("no_converged_candidate")
    t["score"] = _rescore(t, ["condition"], s, "score", True)
    keep = [*cols, "d", "heading_deg", "law_point", "trigger_point", *params, "status",
            *_KEEP, "tune_score", "score"]
    return t[keep]


def heldout_table(s: CompareSettings, heldout: pd.DataFrame) -> pd.DataFrame:
    """The held-out runs with ``score`` across the pairs on each pose and priority."""
    h = heldout.reset_index(drop=True)
    return h.assign(score=_rescore(h, ["pose"], s, "score", True))


def motion_scores(s: CompareSettings, runs: pd.DataFrame) -> pd.DataFrame:
    """Per priority, every run's ``motion_score`` (normalised over every pair's
    candidates at the condition): ``law, trigger, condition, d, law_point,
    trigger_point, priority, motion_score, tf, converged``."""
    base = runs[["law", "trigger", "condition", "d", "law_point", "trigger_point", "status",
                 "m_s", "m_d", "m_h", "tf"]]
    frames = [base.assign(priority=p.name) for p in s.priorities]
    m = pd.concat(frames, ignore_index=True)
    m["motion_score"] = _rescore(m, ["condition"], s, "motion_score", False)
    m["converged"] = m.status == "converged"
    return m[["law", "trigger", "priority", "condition", "d", "law_point", "trigger_point",
              "motion_score", "tf", "converged"]]


def pareto_table(s: CompareSettings, motion: pd.DataFrame) -> pd.DataFrame:
    """Mean motion score and commands/s over the headings of each distance, per
    priority, pair and grid point; ``pareto``: non-dominated (higher score, fewer
    commands/s) among the points of every pair that converged at every heading."""
    g = motion.assign(ms=motion.motion_score.where(np.isfinite(motion.motion_score)))
    agg = (g.groupby(["priority", "d", "law", "trigger", "law_point", "trigger_point"],
                     sort=True)
           .agg(motion_score=("ms", "mean"), tf=("tf", "mean"), converged=("converged", "mean"))
           .reset_index())
    agg["pareto"] = False
    for _, idx in agg.groupby(["priority", "d"]).indices.items():
        grp = agg.iloc[idx]
        q = np.where(grp.converged.to_numpy() == 1.0, grp.motion_score.to_numpy(), np.nan)
        agg.loc[agg.index[idx], "pareto"] = pareto_front(q, grp.tf.to_numpy())
    return agg


def _fmt(v: float, nd: int = 3) -> str:
    return "-" if not math.isfinite(v) else f"{v:.{nd}f}"


def summary_frame(s: CompareSettings, tuned: pd.DataFrame, held: pd.DataFrame,
                  motion: pd.DataFrame) -> pd.DataFrame:
    """Per priority and pair: mean score, motion score, commands/s, reports/s, converged
    conditions, worst condition, held-out mean score and converged fraction."""
    rows: list[dict[str, Any]] = []
    keys = ["law", "trigger", "priority", "condition", "law_point", "trigger_point"]
    chosen = tuned[keys].dropna().astype({"law_point": np.int32, "trigger_point": np.int32,
                                          "condition": np.int32})
    tuned_motion = motion.astype({"law_point": np.int32, "trigger_point": np.int32,
                                  "condition": np.int32}).merge(chosen, on=keys)
    for (pr, lw, tr), g in tuned.groupby(["priority", "law", "trigger"], sort=False):
        ok = g.status == "converged"
        sc = g.score.where(np.isfinite(g.score))
        worst = g.loc[sc.idxmin()] if sc.notna().any() else None
        hd = held[(held.priority == pr) & (held.law == lw) & (held.trigger == tr)]
        hs = hd.score.where(np.isfinite(hd.score))
        tm = tuned_motion[(tuned_motion.priority == pr) & (tuned_motion.law == lw)
                          & (tuned_motion.trigger == tr)].motion_score
        rows.append({
            "priority": pr, "law": lw, "trigger": tr, "mean_score": float(sc.mean()),
            "motion_score": float(tm[np.isfinite(tm)].mean()) if len(tm) else math.nan,
            "commands_per_s": float(g.tf[ok].mean()),
            "reports_per_s": float(g.reports_per_s[ok].mean()),
            "converged": int(ok.sum()), "conditions": len(g),
            "worst": ("none converged" if worst is None else
                      f"{worst.d:g} m, {worst.heading_deg:g}° ({worst.score:.3f})"),
            "heldout_score": float(hs.mean()) if len(hs) else math.nan,
            "heldout_converged": float((hd.status == "converged").mean()) if len(hd)
            else math.nan,
        })
    out = pd.DataFrame(rows)
    if len(out):
        out = out.sort_values(["priority", "mean_score"], ascending=[True, False],
                              kind="stable").reset_index(drop=True)
    return out


def summary_md(s: CompareSettings, summary: pd.DataFrame, notes: Sequence[str],
               fleet: pd.DataFrame | None = None) -> str:
    """``summary.md``: one table per priority (pairs by mean score), the notes, then
    the fleet table (with a ``[fleet]`` table)."""
    text = ("# etnav compare: summary\n\n"
            f"{s.n_conditions} tuning conditions ({', '.join(f'{d:g}' for d in s.distances)} m"
            f" x {len(s.headings_deg)} headings), {s.n_heldout} held-out poses (seed "
            f"{s.seed}). Score: (11) with w_c, normalised over the tuned pairs of each "
            "condition (higher is better; mean over converged conditions). Motion: (11) "
            "without w_c over every candidate. Commands/s and reports/s: means over the "
            "converged conditions.\n")
    head = ("| law | trigger | mean score | motion score | commands/s | reports/s | "
            "converged | worst condition | held-out score | held-out converged |")
    for p in s.priorities:
        w = f"w_s, w_d, w_h, w_c = {p.w_s:g}, {p.w_d:g}, {p.w_h:g}, {p.w_c:g}"
        text += f"\n## Priority {p.name} ({w})\n\n{head}\n|" + "---|" * 10 + "\n"
        for r in summary[summary.priority == p.name].itertuples():
            text += (f"| {r.law} | {r.trigger} | {_fmt(r.mean_score)} | "
                     f"{_fmt(r.motion_score)} | {_fmt(r.commands_per_s, 2)} | "
                     f"{_fmt(r.reports_per_s, 2)} | {r.converged}/{r.conditions} | {r.worst} | "
                     f"{_fmt(r.heldout_score)} | "
                     f"{_fmt(100 * r.heldout_converged, 0)} % |\n")
    if notes:
        text += "\n## Not compared\n\n" + "".join(f"- {n}\n" for n in notes)
    if s.fleet is not None and fleet is not None and len(fleet):
        text += fleet_md(s, fleet)
    return text


def fleet_md(s: CompareSettings, fleet: pd.DataFrame) -> str:
    """The fleet section of ``summary.md``: one row per pair and cell (pairs in the
    order of the settings, the cells in :meth:`FleetCompare.cells` order)."""
    fc = s.fleet
    assert fc is not None
    pr = fc.priority or s.priorities[0].name
    r0 = fleet.iloc[0]
    text = (f"\n## Fleet: {r0.scenario}\n\nEvery pair with its deployed point (the best "
            f"mean score of priority {pr} over the conditions) on `{fc.scenario}`, "
            f"{fc.reps} run(s) per cell from seed {r0.seed}. Completed: share of the "
            "missions; messages: commands sent per robot per second; gap: the smallest "
            "distance between two footprints at a tick (m, negative: overlap); filter: "
            "share of the robot-samples the safety filter changed the command.\n\n"
            "| law | trigger | robots | filter (margin, sense m) | completed | mean mission s "
            "| messages/robot/s | collisions | smallest gap m | filter active | deadlocks "
            "(unresolved) | replans |\n|" + "---|" * 12 + "\n")
    for r in fleet.itertuples():
        if r.status != "ran":
            text += (f"| {r.law} | {r.trigger} | {r.fleet_size} | - | no deployable point "
                     "|" + " - |" * 7 + "\n")
            continue
        filt = f"on ({r.margin:g}, {r.sense_radius:g})" if r.avoidance else "off"
        text += (f"| {r.law} | {r.trigger} | {r.fleet_size} | {filt} | "
                 f"{_fmt(100 * r.completed_fraction, 0)} % | {_fmt(r.mean_mission_s, 1)} | "
                 f"{_fmt(r.messages_per_robot_s, 2)} | {r.collisions:g} | "
                 f"{_fmt(r.min_gap_m)} | {_fmt(100 * r.filter_active_share, 1)} % | "
                 f"{r.deadlocks:g} ({r.unresolved_deadlocks:g}) | {r.replans:g} |\n")
    return text
