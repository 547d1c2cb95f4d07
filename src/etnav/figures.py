"""Figures of the reproduction: the paper's Figure 1 and the Pareto view of the event
trigger. Each function takes computed results and returns a Matplotlib figure (nothing
is computed here; save it with ``fig.savefig``)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["svg.hashsalt"] = "etnav"  # stable SVG ids: same results, same file

import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .tuning import SweepResult  # noqa: E402

__all__ = ["figure1", "pareto_figure"]

_GAINS = (("k1", r"$k_1$"), ("k2", r"$k_2$"), ("eta", r"$\eta$"))


def figure1(result: SweepResult) -> Figure:
    """Figure 1: the best ``k1``, ``k2``, ``eta`` against the initial heading error.

    One panel per gain and distance: columns are the distances, rows the gains, first
    for the first priority (speed: top), then for the next (distance: below).
    """
    s = result.settings
    best = result.best[result.best.controller == "periodic"]
    nr, nc = 3 * len(s.priorities), len(s.distances)
    fig = Figure(figsize=(3.2 * nc + 1.0, 1.9 * nr + 0.8))
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.05, top=0.94, wspace=0.28, hspace=0.12)
    axes = fig.subplots(nr, nc, squeeze=False, sharex=True)
    for ip, pr in enumerate(s.priority_names):
        for ig, (col, label) in enumerate(_GAINS):
            r = 3 * ip + ig
            for ic, d in enumerate(s.distances):
                ax = axes[r][ic]
                sel = best[(best.priority == pr) & (best.d == d)].sort_values("heading_deg")
                ax.plot(sel.heading_deg, sel[col], "o-", ms=3, lw=1,
                        color="C0" if ip == 0 else "C3")
                ax.grid(alpha=0.3)
                if r == 0:
                    ax.set_title(f"d = {d:g} m")
                if ic == 0:
                    ax.set_ylabel(f"{pr}: {label}")
                if r == nr - 1:
                    ax.set_xlabel(r"$\tilde\theta_{init}$ (deg)")
    fig.suptitle("Best gains by (11): " + " (top) / ".join(s.priority_names) + " (bottom)")
    return fig


def pareto_figure(pareto: pd.DataFrame) -> Figure:
    """Motion quality against triggering frequency for every ``(alpha, gamma)`` pair.

    Parameters
    ----------
    pareto : DataFrame
        :func:`etnav.tuning.pareto_table` output (means over the headings).

    One panel per priority (rows) and distance (columns): all pairs in grey, the
    non-dominated front in colour (labelled ``alpha/gamma``), the pair chosen with the
    settings' ``w_c`` as a star.
    """
    dists = sorted(pareto.d.unique())
    prs = list(dict.fromkeys(pareto.priority.astype(str)))
    fig = Figure(figsize=(4.0 * len(dists) + 0.5, 3.3 * len(prs) + 0.5))
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.1, top=0.9, wspace=0.22, hspace=0.35)
    axes = fig.subplots(len(prs), len(dists), squeeze=False)
    for i, pr in enumerate(prs):
        for j, d in enumerate(dists):
            ax = axes[i][j]
            g = pareto[(pareto.priority.astype(str) == pr) & (pareto.d == d)]
            ax.scatter(g.tf, g.motion_score, s=6, color="0.7", label="all (alpha, gamma)")
            f = g[g.pareto].sort_values("tf")
            ax.plot(f.tf, f.motion_score, "o-", ms=4, color="C2", label="Pareto front")
            span = max(float(g.tf.max() - g.tf.min()), 1e-9)
            last = -float("inf")
            for r in f.itertuples():  # label front points at least 6 % of the axis apart
                if r.tf - last < 0.06 * span:
                    continue
                last = r.tf
                ax.annotate(f"{r.alpha:g}/{r.gamma:g}", (r.tf, r.motion_score), fontsize=6,
                            xytext=(2, 2), textcoords="offset points")
            c = g[g.chosen]
            ax.plot(c.tf, c.motion_score, "*", ms=12, color="C3", label="chosen")
            ax.grid(alpha=0.3)
            ax.set_title(f"{pr}, d = {d:g} m", fontsize=10)
            if i == len(prs) - 1:
                ax.set_xlabel("mean triggering frequency (Hz)")
            if j == 0:
                ax.set_ylabel("mean motion score (11)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Event trigger: motion quality against messages (labels alpha/gamma)")
    return fig
