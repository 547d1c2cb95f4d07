"""Plots of the robustness studies over the stages.

:func:`plot_stage_sweep` (the single-robot study, :mod:`etnav.study.stages_sweep`) draws
chosen metrics against one stage axis (noise level, delay...), one line per method, with
the cell's confidence interval as a shaded band, one column per initial distance.
:func:`plot_fleet_stage_sweep` does the same for the fleet study
(:mod:`etnav.study.fleet_stages_sweep`), one panel per fleet metric. They only select
and draw; the numbers come from the studies.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import LogLocator, NullFormatter, StrMethodFormatter

from .._validate import check_choice
from ..errors import ValidationError
from .labels import AXIS_LABELS, FLEET_AXIS_LABELS, FLEET_METRIC_LABELS, METRIC_LABELS

__all__ = ["AXIS_LABELS", "FLEET_AXIS_LABELS", "FLEET_METRIC_LABELS", "METRIC_LABELS",
           "plot_fleet_stage_sweep", "plot_stage_sweep"]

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
                # labels at 1, 2, 5 x 10^k, written 1, 2, 5, 10 (not 10^k): with labels
                # at the decades only, a panel spanning less than one (m_d from 1 to 9)
                # had a single labelled tick
                ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
                ax.yaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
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


def _key(v: Any) -> Any:
    return tuple(v) if isinstance(v, list | tuple | np.ndarray) else v


def plot_fleet_stage_sweep(df: Any, axis: str, *,
                           metrics: Sequence[str] = ("completed_fraction", "time_s",
                                                     "messages_per_robot_s"),
                           title: str | None = None, confidence: float = 0.95,
                           styles: Mapping[str, Mapping[str, Any]] | None = None) -> Figure:
    """Fleet metrics against one axis of the fleet study: a panel per metric, one line
    per method (``trigger/observer``), shaded bands for the confidence intervals.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`etnav.study.fleet_stages_sweep.fleet_stage_sweep`. Where other
        axes than ``axis`` take several values, the rows at their first value are drawn
        (and the title says so).
    axis : str
        One of :data:`FLEET_AXIS_LABELS`.
    metrics : sequence of str
        Keys of :data:`FLEET_METRIC_LABELS`, one panel each.
    title : str, optional
        Figure title; default names the scenario, the axis and the fixed values.
    confidence : float, default 0.95
        The intervals' level (the study's ``confidence``), for the legend.
    styles : mapping, optional
        Matplotlib line keywords per method label (``{"event/ekf": {"color": "C1"}}``);
        default one colour per method, the periodic ones dashed.
    """
    where = "plot_fleet_stage_sweep"
    axis = check_choice("axis", axis, tuple(FLEET_AXIS_LABELS), where=where)
    for m in metrics:
        check_choice("metrics", m, tuple(FLEET_METRIC_LABELS), where=where)
    if len(df) == 0:
        raise ValidationError("df", "an empty table", "rows of fleet_stage_sweep", where=where)
    if df[axis].isna().any():
        raise ValidationError("axis", axis, "an axis with values in the rows (the links "
                              "were not swept: loss and delay are None)", where=where)
    sel = np.ones(len(df), dtype=bool)
    fixed = []
    for other in FLEET_AXIS_LABELS:
        if other == axis or other not in df:
            continue
        col = df[other].map(_key)
        first = col.iloc[0]
        if col.nunique(dropna=False) > 1:
            fixed.append(f"{other} = {first}")
        sel &= (col == first).to_numpy() | (col.isna().to_numpy() & (first is None))
    d = df[sel]
    methods = list(dict.fromkeys(d["method"]))
    ncol = len(metrics)
    fig, axes = plt.subplots(1, ncol, figsize=(4.3 * ncol + 0.4, 4.2), squeeze=False)
    cmap = plt.get_cmap("tab10")
    for j, meth in enumerate(methods):
        s = d[d["method"] == meth]
        x = _x(s[axis])
        order = np.argsort(x)
        kw: dict[str, Any] = {"color": cmap(j % 10), "marker": "o", "ms": 3,
                              "ls": "--" if meth.startswith("periodic/") else "-"}
        kw.update((styles or {}).get(meth, {}))
        for c, m in enumerate(metrics):
            y, lo, hi = (s[k].to_numpy(np.float64)[order] for k in (m, f"{m}_lo", f"{m}_hi"))
            axes[0, c].plot(x[order], y, label=meth, **kw)
            axes[0, c].fill_between(x[order], lo, hi, color=kw["color"], alpha=0.2, lw=0)
    for c, m in enumerate(metrics):
        ax = axes[0, c]
        if m == "completed_fraction":
            ax.set_ylim(-0.03, 1.03)
        else:
            ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
        ax.set_ylabel(FLEET_METRIC_LABELS[m])
        ax.set_xlabel(FLEET_AXIS_LABELS[axis])
        if axis == "avoidance":  # on or off
            ax.set_xticks([0.0, 1.0], ["off", "on"])
            ax.set_xlim(-0.2, 1.2)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(4, len(methods)), fontsize=8,
               title=f"trigger/observer (band: {100 * confidence:g} % interval over "
               "repetitions)", title_fontsize=8, frameon=False)
    name = str(d["scenario"].iloc[0]) if "scenario" in d else "fleet"
    head = title if title is not None else (
        f"{name}: robustness against {axis}" + (f" ({', '.join(fixed)})" if fixed else ""))
    fig.suptitle(head, fontsize=11)
    fig.tight_layout(rect=(0, 0.1 + 0.03 * ((len(methods) - 1) // 4), 1, 1))
    return fig
