"""Plots of the single-robot robustness study (:mod:`etnav.study.stages_sweep`).

:func:`plot_stage_sweep` draws chosen metrics against one stage axis (noise level,
delay...), one line per method, with the cell's confidence interval as a shaded band,
one column per initial distance. It only selects and draws; the numbers come from
:func:`etnav.study.stages_sweep.stage_sweep`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter, ScalarFormatter

from .._validate import check_choice
from ..errors import ValidationError

__all__ = ["AXIS_LABELS", "METRIC_LABELS", "plot_stage_sweep"]

#: x-axis label of each stage axis, with its unit.
AXIS_LABELS = {
    "noise_xy": "position noise std noise_xy (m)",
    "noise_theta": "heading noise std noise_theta (rad)",
    "p_drop": "dropout probability p_drop",
    "delay": "input delay tau (s)",
    "disturbance": "disturbance bound d1 on u1 (m/s)",
    "slip": "slip factor s1 on u1",
}
#: y-axis label of each metric, with its unit.
METRIC_LABELS = {
    "converged": "converged fraction",
    "T": "time to the eps circle T (s)",
    "m_s": "speed indicator m_s",
    "m_d": "distance indicator m_d",
    "m_h": "heading indicator m_h",
    "messages_per_s": "messages per second (1/s)",
}


def _x(values: Any) -> np.ndarray:
    """The axis values as numbers; a pair (disturbance, slip) is drawn at its u1 value."""
    return np.array([v[0] if isinstance(v, list | tuple | np.ndarray) else v for v in values],
                    dtype=np.float64)


def plot_stage_sweep(df: Any, axis: str, *, metrics: Sequence[str] = ("converged", "T",
                                                                       "m_d", "messages_per_s"),
                     title: str | None = None, confidence: float = 0.95,
                     styles: Mapping[str, Mapping[str, Any]] | None = None,
                     min_converged: float | None = None, logy: Sequence[str] = ()) -> Figure:
    """Metrics against one stage axis: a row per metric, a column per distance, one
    line per method, shaded bands for the confidence intervals.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`etnav.study.stages_sweep.stage_sweep`. Where other axes than
        ``axis`` take several values, the rows at their first value are drawn (and the
        title says so).
    axis : str
        One of :data:`AXIS_LABELS`.
    metrics : sequence of str
        Keys of :data:`METRIC_LABELS`, one row of panels each.
    title : str, optional
        Figure title; default names the axis and the fixed values.
    confidence : float, default 0.95
        The intervals' level (the study's ``confidence``), for the legend.
    styles : mapping, optional
        Matplotlib line keywords per method label (``{"efimov/event/ekf": {"color":
        "C1", "ls": "--"}}``); default one colour per method, solid.
    min_converged : float, optional
        Draw the metrics other than the converged fraction only for cells where at
        least this fraction of the runs converged (a mean over the few runs that still
        arrive says little about the method).
    logy : sequence of str
        Metrics drawn on a logarithmic axis.
    """
    axis = check_choice("axis", axis, tuple(AXIS_LABELS), where="plot_stage_sweep")
    for m in metrics:
        check_choice("metrics", m, tuple(METRIC_LABELS), where="plot_stage_sweep")
    if len(df) == 0:
        raise ValidationError("df", "an empty table", "rows of stage_sweep")
    sel = np.ones(len(df), dtype=bool)
    fixed = []
    for other in AXIS_LABELS:
        if other == axis or other not in df:
            continue
        col = df[other].map(lambda v: tuple(v) if isinstance(v, list | tuple) else v)
        first = col.iloc[0]
        if col.nunique() > 1:
            fixed.append(f"{other} = {first}")
        sel &= (col == first).to_numpy()
    d = df[sel]
    dists = sorted(d["distance"].unique())
    methods = list(dict.fromkeys(d["method"]))
    fig, axes = plt.subplots(len(metrics), len(dists), figsize=(3.9 * len(dists) + 1.0,
                                                                2.6 * len(metrics) + 0.9),
                             squeeze=False, sharex=True)
    cmap = plt.get_cmap("tab10")
    for c, dist in enumerate(dists):
        for j, meth in enumerate(methods):
            s = d[(d["distance"] == dist) & (d["method"] == meth)]
            x = _x(s[axis])
            order = np.argsort(x)
            x = x[order]
            for r, m in enumerate(metrics):
                ax = axes[r, c]
                y, lo, hi = (s[c].to_numpy(np.float64)[order].copy()
                             for c in (m, f"{m}_lo", f"{m}_hi"))
                if min_converged is not None and m != "converged":
                    few = ~(s["converged"].to_numpy(np.float64)[order] >= min_converged)
                    y[few] = lo[few] = hi[few] = np.nan
                kw: dict[str, Any] = {"color": cmap(j % 10), "ls": "-", "marker": "o",
                                      "ms": 3}
                kw.update((styles or {}).get(meth, {}))
                ax.plot(x, y, label=meth, **kw)
                ax.fill_between(x, lo, hi, color=kw["color"], alpha=0.2, lw=0)
        for r, m in enumerate(metrics):
            ax = axes[r, c]
            if m == "converged":
                ax.set_ylim(-0.03, 1.03)
            if m in logy:
                ax.set_yscale("log")
                ax.yaxis.set_major_formatter(ScalarFormatter())  # 1, 10, 100, not 10^k
                ax.yaxis.set_minor_formatter(NullFormatter())
            ax.grid(alpha=0.3)
            if c == 0:
                ax.set_ylabel(METRIC_LABELS[m])
            if r == 0:
                ax.set_title(f"d = {dist:g} m")
            if r == len(metrics) - 1:
                ax.set_xlabel(AXIS_LABELS[axis])
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(methods)), fontsize=8,
               title=f"law/trigger/observer (band: {100 * confidence:g} % interval over "
               "repetitions)",
               title_fontsize=8, frameon=False)
    note = ("" if min_converged is None else
            f"; other metrics where >= {100 * min_converged:g} % converged")
    head = title + note if title is not None else (
        f"robustness against {axis}" + (f" ({', '.join(fixed)})" if fixed else "") + note)
    fig.suptitle(head, fontsize=11)
    fig.tight_layout(rect=(0, 0.06 + 0.01 * (len(methods) // 4), 1, 1))
    return fig
