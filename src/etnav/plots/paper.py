"""Figures of the reproduction: the paper's Figure 1 and the Pareto view of the event
trigger. Each function takes computed results and returns a Matplotlib figure (nothing
is computed here; save it with ``fig.savefig``)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["svg.hashsalt"] = "etnav"  # stable SVG ids: same results, same file


import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..study.sweep import SweepResult  # noqa: E402
from .style import marker_boxes, place_labels  # noqa: E402

__all__ = ["figure1", "pareto_figure"]

#: (column, symbol, unit) of the gains of (5); units as in docs/notation.md
_GAINS = (("k1", r"$k_1$", "1/s"), ("k2", r"$k_2$", "1/s"), ("eta", r"$\eta$", r"1/rad$^2$"))

#: Front points labelled ``alpha/gamma`` per panel of :func:`pareto_figure`, at most.
LABELS = 5

#: Smallest y-range of a Figure 1 panel, as a fraction of the largest gain drawn in its
#: row: a nearly constant gain must look nearly constant, not like an oscillation.
MIN_SPAN = 0.25


def _span_at_least(lo: float, hi: float, span: float) -> tuple[float, float]:
    """``(lo, hi)`` widened symmetrically to at least ``span``."""
    if hi - lo >= span:
        return lo, hi
    mid = 0.5 * (lo + hi)
    return mid - 0.5 * span, mid + 0.5 * span


def figure1(result: SweepResult) -> Figure:
    """Figure 1: the best ``k1``, ``k2``, ``eta`` against the initial heading error.

    One panel per gain and distance: columns are the distances, rows the gains, first
    for the first priority (speed: top), then for the next (distance: below). The panels
    of a row share one y-range, at least :data:`MIN_SPAN` times the row's largest gain
    wide, so rows compare across distances and a gain that barely changes looks flat.
    """
    s = result.settings
    best = result.best[result.best.controller == "periodic"]
    nr, nc = 3 * len(s.priorities), len(s.distances)
    fig = Figure(figsize=(3.2 * nc + 1.2, 1.9 * nr + 0.8))
    fig.subplots_adjust(left=0.11, right=0.98, bottom=0.05, top=0.94, wspace=0.12, hspace=0.12)
    axes = fig.subplots(nr, nc, squeeze=False, sharex=True, sharey="row")
    for ip, pr in enumerate(s.priority_names):
        for ig, (col, label, unit) in enumerate(_GAINS):
            r = 3 * ip + ig
            row = best[best.priority == pr][col]
            lo, hi = float(row.min()), float(row.max())
            pad = 0.06 * (hi - lo)
            lo, hi = _span_at_least(lo - pad, hi + pad, MIN_SPAN * max(abs(lo), abs(hi)))
            for ic, d in enumerate(s.distances):
                ax = axes[r][ic]
                sel = best[(best.priority == pr) & (best.d == d)].sort_values("heading_deg")
                ax.plot(sel.heading_deg, sel[col], "o-", ms=3, lw=1,
                        color="C0" if ip == 0 else "C3")
                ax.grid(alpha=0.3)
                ax.set_ylim(lo, hi)
                if r == 0:
                    ax.set_title(f"d = {d:g} m")
                if ic == 0:
                    ax.set_ylabel(f"{pr}: {label} ({unit})")
                if r == nr - 1:
                    ax.set_xlabel(r"initial heading error $\tilde\theta_{init}$ (deg)")
    fig.suptitle("Best gains by score (11), periodic 5 Hz: "
                 + " (top) / ".join(s.priority_names) + " priority (bottom)")
    return fig


def pareto_figure(pareto: pd.DataFrame, *, rate_hz: float = 5.0) -> Figure:
    """Motion quality against triggering frequency for every ``(alpha, gamma)`` pair.

    Parameters
    ----------
    pareto : DataFrame
        :func:`etnav.study.analysis.pareto_table` output (means over the headings).
    rate_hz : float, default 5.0
        The tick rate (the periodic controller's): the caption says which share of the
        ticks the chosen pairs send at.

    One panel per priority (rows) and distance (columns): all pairs in grey, the
    non-dominated front in colour, the pair chosen with the settings' ``w_c`` as a
    labelled star. At most :data:`LABELS` front points, spread along the front, are
    labelled ``alpha/gamma``, each only where the label overlaps no other label, the
    star or a front point.
    """
    dists = sorted(pareto.d.unique())
    prs = list(dict.fromkeys(pareto.priority.astype(str)))
    fig = Figure(figsize=(4.2 * len(dists) + 0.5, 3.4 * len(prs) + 1.3))
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.21, top=0.9, wspace=0.22, hspace=0.45)
    axes = fig.subplots(len(prs), len(dists), squeeze=False)
    renderer = FigureCanvasAgg(fig).get_renderer()
    share: list[float] = []  # the chosen pairs' messages per tick
    for i, pr in enumerate(prs):
        for j, d in enumerate(dists):
            ax = axes[i][j]
            g = pareto[(pareto.priority.astype(str) == pr) & (pareto.d == d)]
            ax.scatter(g.tf, g.motion_score, s=6, color="0.7", label="all (alpha, gamma)")
            f = g[g.pareto].sort_values("tf")
            ax.plot(f.tf, f.motion_score, "o-", ms=4, color="C2", label="Pareto front")
            c = g[g.chosen]
            ax.plot(c.tf, c.motion_score, "*", ms=12, color="C3", label="chosen")
            ax.grid(alpha=0.3)
            ax.set_title(f"{pr}, d = {d:g} m", fontsize=10)
            ax.margins(x=0.07, y=0.08)  # the star stays inside the frame
            ax.autoscale_view()  # final limits before label positions are measured
            ax.set_xlabel("mean triggering frequency (Hz)", fontsize=9)
            if j == 0:
                ax.set_ylabel("mean score (11)\n(higher is better)", fontsize=9)
            avoid = marker_boxes(ax, f.tf, f.motion_score, 3.5)
            avoid += marker_boxes(ax, c.tf, c.motion_score, 8.0)
            # the star's label first (never skipped), then a few front points spread
            # along the front (every label would pile up where the front is dense)
            placed = place_labels(ax, renderer, list(zip(c.tf, c.motion_score, strict=True)),
                                  [f"chosen {r.alpha:g}/{r.gamma:g}" for r in c.itertuples()],
                                  avoid=avoid, skip=False, fontsize=7, color="C3",
                                  bbox={"boxstyle": "round,pad=0.15", "fc": "white",
                                        "ec": "none", "alpha": 0.8})
            rest = f[~f.chosen]
            pick = rest.iloc[np.unique(np.linspace(0, len(rest) - 1, min(len(rest), LABELS))
                                       .round().astype(int))] if len(rest) else rest
            avoid += [t.get_window_extent(renderer).expanded(1.05, 1.2) for t in placed]
            place_labels(ax, renderer, list(zip(pick.tf, pick.motion_score, strict=True)),
                         [f"{r.alpha:g}/{r.gamma:g}" for r in pick.itertuples()],
                         avoid=avoid, fontsize=6.5, color="0.15")
            share.extend(c.tf / rate_hz)
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Event trigger: motion quality against messages (labels alpha/gamma)")
    chosen = ""
    if share:
        lo, hi = 100 * min(share), 100 * max(share)
        med = 100 * float(np.median(share))
        span = f"{lo:.0f} %" if round(lo) == round(hi) else f"{lo:.0f}-{hi:.0f} %"
        chosen = (f"\nThe chosen pair (star) sends a command at {span} of the ticks (median "
                  f"{med:.0f} %):\nthe score (11) with the settings' w_c favours motion over "
                  "messages, so the pair it picks mostly sends at almost every tick, like "
                  "the periodic controller.")
    fig.text(0.07, 0.012,
             "Score (11) of a candidate: w_s m_s / max m_s - w_d m_d / min m_d - w_h m_h / "
             "min m_h, the max and min over the converged candidates of its condition, "
             "weights of the priority.\nEach point is one (alpha, gamma) pair: its mean "
             "score and mean triggering frequency over the headings. The largest possible "
             "score is w_s - w_d - w_h\n(speed: -0.2, distance: -0.6 with the default "
             f"weights); the periodic controller sends at {rate_hz:g} Hz, at every tick."
             + chosen, fontsize=8, va="bottom")
    return fig
