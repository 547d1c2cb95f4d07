"""Table I of the paper from a sweep: DataFrame, CSV and Markdown, and the comparison
with the paper's values.

Rows: each distance, priority and controller (``periodic``, ``et``). Columns, as in the
paper's ``table1.csv``: ``d_m, priority, controller, m_s_5, m_s_175, m_d_5, m_d_175,
m_h_5, m_h_175, avg_tf_hz`` -- each metric at the first and last heading of the sweep
(5 and 175 deg by default; the suffixes follow the settings) for the best gains of that
heading, and the event trigger's triggering frequency averaged over all headings (empty
for the periodic controller, as in the paper).
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..data import paper_table1_text
from .sweep import SweepResult
from .ties import hold_runs

__all__ = ["HOLD_COL", "PAPER_TABLE1_CSV", "comparable", "compare", "paper_table1", "table1",
           "to_markdown", "write_csv"]

#: The paper's Table I (min and max of each metric over 5..175 deg), as published:
#: the packaged ``etnav/data/paper_table1.csv`` (comment lines included).
PAPER_TABLE1_CSV = paper_table1_text()

_KEYS = ["d_m", "priority", "controller"]
_METRICS = ("m_s", "m_d", "m_h")
#: The column beyond the paper's: the ET's average TF under ``tie="hold"``.
HOLD_COL = "avg_tf_hold_hz"


def paper_table1() -> pd.DataFrame:
    """The paper's Table I as a DataFrame (columns as in ``table1.csv``)."""
    return pd.read_csv(io.StringIO(PAPER_TABLE1_CSV), comment="#")


def _fmt_deg(h: float) -> str:
    return f"{h:g}"


def table1(result: SweepResult, hold: bool = True) -> pd.DataFrame:
    """Our Table I from a sweep (one row per distance, priority, controller).

    With ``hold`` (the default), the column ``avg_tf_hold_hz`` ends the table: the mean
    TF of the chosen event-trigger parameters re-run with ``tie="hold"``, over the runs
    of that distance and priority that converged (empty for the periodic rows)."""
    s = result.settings
    held = hold_runs(result) if hold else None
    h0, h1 = s.headings_deg[0], s.headings_deg[-1]
    a, b = _fmt_deg(h0), _fmt_deg(h1)
    best = result.best
    rows = []
    for d in s.distances:
        for p in s.priority_names:
            for ctl in ("periodic", "et"):
                sel = best[(best.d == d) & (best.priority == p) & (best.controller == ctl)]
                first = sel[sel.heading_deg == h0].iloc[0]
                last = sel[sel.heading_deg == h1].iloc[0]
                row: dict[str, object] = {"d_m": d, "priority": p, "controller": ctl}
                for m in _METRICS:
                    row[f"{m}_{a}"] = float(first[m])
                    row[f"{m}_{b}"] = float(last[m])
                tf = sel.loc[sel.status == "converged", "tf"]
                row["avg_tf_hz"] = float(tf.mean()) if ctl == "et" and len(tf) else np.nan
                if held is not None:
                    h = held[(held.d == d) & (held.priority == p)
                             & (held.status == "converged")].tf
                    row[HOLD_COL] = float(h.mean()) if ctl == "et" and len(h) else np.nan
                rows.append(row)
    return pd.DataFrame(rows)


def comparable(result: SweepResult) -> bool:
    """Whether the sweep's headings start at 5 and end at 175 deg, as the paper's."""
    h = result.settings.headings_deg
    return h[0] == 5.0 and h[-1] == 175.0


def compare(ours: pd.DataFrame, paper: pd.DataFrame | None = None) -> pd.DataFrame:
    """Long comparison table: one row per (distance, priority, controller, column) with
    ``ours``, ``paper`` and ``rel_diff = ours / paper - 1`` (rows present in both)."""
    paper = paper_table1() if paper is None else paper
    value_cols = [c for c in paper.columns if c not in _KEYS]
    lo = ours.melt(id_vars=_KEYS, value_vars=value_cols, var_name="column", value_name="ours")
    lp = paper.melt(id_vars=_KEYS, value_vars=value_cols, var_name="column",
                    value_name="paper")
    lo["d_m"] = lo["d_m"].astype(float)
    lp["d_m"] = lp["d_m"].astype(float)
    out = lo.merge(lp, on=[*_KEYS, "column"], how="inner", sort=False)
    out = out.dropna(subset=["ours", "paper"], how="all").reset_index(drop=True)
    out["rel_diff"] = out["ours"] / out["paper"] - 1.0
    return out


def write_csv(table: pd.DataFrame, path: str | Path) -> None:
    """Write Table I with the paper's columns (distances as ``0.5``, ``2``, ``5``)."""
    t = table.copy()
    t["d_m"] = [f"{d:g}" for d in t["d_m"]]
    t.to_csv(path, index=False)


def _arrow(a: float, b: float) -> str:
    return "↘" if b < a else ("↗" if b > a else "→")


def _num(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.4f}"


def to_markdown(ours: pd.DataFrame, comparison: pd.DataFrame | None = None) -> str:
    """Table I in the paper's layout (``first ↘ last`` per metric). With a comparison,
    each value is followed by the paper's and the relative difference, and a summary of
    the largest differences per row group ends the text."""
    cols = [c for c in ours.columns if c not in _KEYS]
    hold = HOLD_COL in ours.columns
    ends = sorted({c.rsplit("_", 1)[1] for c in cols if c.startswith("m_")}, key=float)
    a, b = ends[0], ends[-1]
    ref = {} if comparison is None else {
        (r.d_m, r.priority, r.controller, r.column): (r.paper, r.rel_diff)
        for r in comparison.itertuples()
    }

    def cell(row: pd.Series, col: str) -> str:
        v = float(row[col])  # type: ignore[arg-type]
        txt = _num(v)
        ref_col = "avg_tf_hz" if col == HOLD_COL else col  # the paper has one TF column
        key = (float(row["d_m"]), row["priority"], row["controller"], ref_col)  # type: ignore[arg-type]
        if key in ref and math.isfinite(ref[key][0]):
            p, r = ref[key]
            if col == HOLD_COL:  # against the paper's TF, not the send reading's difference
                r = v / p - 1.0
            txt += f" ({_num(p)}, {100 * r:+.1f} %)"
        return txt

    head = ["d (m)", "priority", "controller", f"m_s {a}° → {b}°", f"m_d {a}° → {b}°",
            f"m_h {a}° → {b}°", "avg TF (Hz)"] + (["avg TF, tie hold (Hz)"] if hold else [])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, row in ours.iterrows():
        cells = [f"{row['d_m']:g}", str(row["priority"]), str(row["controller"])]
        for m in _METRICS:
            x0, x1 = float(row[f"{m}_{a}"]), float(row[f"{m}_{b}"])
            cells.append(f"{cell(row, f'{m}_{a}')} {_arrow(x0, x1)} {cell(row, f'{m}_{b}')}")
        cells.append(cell(row, "avg_tf_hz") or "-")
        if hold:
            cells.append(cell(row, HOLD_COL) or "-")
        lines.append("| " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    if comparison is not None and len(comparison):
        text += ("\nCells: ours (paper, relative difference). Largest |relative difference| "
                 "per group:\n\n")
        c = comparison.assign(group=comparison.controller + ", " + comparison.priority)
        for g, grp in c.groupby("group", sort=True):
            mm = grp[grp.column != "avg_tf_hz"]
            worst = mm.loc[mm.rel_diff.abs().idxmax()]
            text += (f"- {g}: metrics {100 * abs(worst.rel_diff):.2f} % "
                     f"({worst.column} at d = {worst.d_m:g} m)")
            tf = grp[grp.column == "avg_tf_hz"]
            if len(tf):
                text += f"; TF {', '.join(f'{v:.2f}' for v in tf.ours)} Hz " \
                        f"(paper {', '.join(f'{v:.2f}' for v in tf.paper)})"
                if hold:
                    sel = ours[(ours.controller == grp.controller.iloc[0])
                               & (ours.priority == grp.priority.iloc[0])]
                    text += f", {', '.join(f'{v:.2f}' for v in sel[HOLD_COL])} Hz with tie hold"
            text += "\n"
    return text
