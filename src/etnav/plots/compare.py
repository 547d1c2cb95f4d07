"""Figures of ``etnav compare``: the Pareto fronts of commands/s against motion quality
per distance, and the trajectories of the tuned pairs. The functions take the computed
tables (nothing is simulated here) and return Matplotlib figures."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["svg.hashsalt"] = "etnav"  # stable SVG ids: same results, same file

from collections.abc import Mapping, Sequence  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

__all__ = ["pareto_figure", "trajectory_figure"]

_MARKERS = "osD^vP*Xh<>"
_STYLES = ("-", "--", ":", "-.", (0, (5, 1)), (0, (1, 1)), (0, (3, 1, 1, 1)))


def _styles(names: Sequence[str], pool: Sequence[object]) -> dict[str, object]:
    return {n: pool[i % len(pool)] for i, n in enumerate(names)}


def pareto_figure(pareto: pd.DataFrame, tuned: pd.DataFrame) -> Figure:
    """Commands/s (x) against the mean motion score (y) of every grid point of every
    pair (dots: colour = trigger, marker = law), the non-dominated front over all pairs
    (black line), and each pair's tuned choice averaged over the headings (large, black
    edge). One panel per distance (columns) and priority (rows).

    Parameters
    ----------
    pareto : DataFrame
        :func:`etnav.study.compare_tables.pareto_table`.
    tuned : DataFrame
        ``priority, d, law, trigger, motion_score, tf``: the tuned choices' means.
    """
    pris = list(dict.fromkeys(pareto.priority))
    ds = sorted(pareto.d.unique())
    laws = list(dict.fromkeys(pareto.law))
    trigs = list(dict.fromkeys(pareto.trigger))
    colour = {t: f"C{i % 10}" for i, t in enumerate(trigs)}
    marker = _styles(laws, _MARKERS)
    fig = Figure(figsize=(3.6 * len(ds) + 2.2, 3.0 * len(pris) + 0.8))
    fig.subplots_adjust(left=0.08, right=0.80, bottom=0.09, top=0.92, wspace=0.22,
                        hspace=0.3)
    axes = fig.subplots(len(pris), len(ds), squeeze=False)
    for i, pr in enumerate(pris):
        for j, d in enumerate(ds):
            ax = axes[i][j]
            g = pareto[(pareto.priority == pr) & (pareto.d == d)]
            for (lw, tr), sub in g.groupby(["law", "trigger"], sort=False):
                ax.scatter(sub.tf, sub.motion_score, s=7, alpha=0.35, color=colour[tr],
                           marker=marker[lw], linewidths=0)  # type: ignore[arg-type]
            front = g[g.pareto].sort_values("tf")
            ax.step(front.tf, front.motion_score, where="post", color="k", lw=1)
            t = tuned[(tuned.priority == pr) & (tuned.d == d)]
            for r in t.itertuples():
                ax.scatter([r.tf], [r.motion_score], s=55, color=colour[r.trigger],
                           marker=marker[r.law], edgecolors="k",  # type: ignore[arg-type]
                           linewidths=0.8, zorder=3)
            ax.grid(alpha=0.3)
            ax.set_title(f"{pr}, d = {d:g} m", fontsize=10)
            if i == len(pris) - 1:
                ax.set_xlabel("commands/s")
            if j == 0:
                ax.set_ylabel("motion score (11), mean")
            finite = g.motion_score[np.isfinite(g.motion_score)]
            if len(finite):  # the interesting part: the upper quantiles
                lo = float(np.quantile(finite, 0.3))
                hi = float(finite.max())
                ax.set_ylim(lo - 0.05 * (hi - lo + 1e-9), hi + 0.05 * (hi - lo + 1e-9))
    handles = [Line2D([], [], ls="", marker="o", color=colour[t], label=t) for t in trigs]
    handles += [Line2D([], [], ls="", marker=marker[lw], color="0.4",  # type: ignore[arg-type]
                       label=lw) for lw in laws]
    handles += [Line2D([], [], color="k", lw=1, label="Pareto front")]
    fig.legend(handles=handles, loc="center right", fontsize=8, frameon=False)
    fig.suptitle("Commands/s against motion quality: every grid point, the front, "
                 "the tuned choices (large)")
    return fig


def trajectory_figure(paths: Mapping[str, Mapping[tuple[str, str], np.ndarray]]) -> Figure:
    """Paths ``(x, y)`` of the tuned pairs (colour = trigger, line style = law), one
    panel per condition.

    Parameters
    ----------
    paths : mapping
        Condition label -> ``{(law, trigger): X}`` with ``X`` the ``(k, 3)`` states.
    """
    conds = list(paths)
    laws = list(dict.fromkeys(lw for p in paths.values() for lw, _ in p))
    trigs = list(dict.fromkeys(tr for p in paths.values() for _, tr in p))
    colour = {tr: f"C{i % 10}" for i, tr in enumerate(trigs)}
    style = _styles(laws, _STYLES)
    fig = Figure(figsize=(4.0 * len(conds) + 1.6, 4.4))
    fig.subplots_adjust(left=0.06, right=0.86, bottom=0.12, top=0.88, wspace=0.25)
    axes = fig.subplots(1, len(conds), squeeze=False)[0]
    for ax, c in zip(axes, conds, strict=True):
        for (lw, tr), X in paths[c].items():
            ax.plot(X[:, 0], X[:, 1], color=colour[tr], ls=style[lw], lw=1.1)  # type: ignore[arg-type]
        ax.plot([0.0], [0.0], "k+", ms=10)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.set_title(c, fontsize=10)
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    handles = [Line2D([], [], color=colour[tr], label=tr) for tr in trigs]
    handles += [Line2D([], [], color="0.3", ls=style[lw], label=lw)  # type: ignore[arg-type]
                for lw in laws]
    fig.legend(handles=handles, loc="center right", fontsize=8, frameon=False)
    fig.suptitle("Tuned pairs (first priority): paths to the waypoint (+)")
    return fig
