"""Figures of ``etnav compare``: the Pareto fronts of commands/s against motion quality
per distance, and the trajectories of the tuned pairs, as small multiples (one panel per
trigger, or per law). The functions take the computed tables (nothing is simulated
here) and return Matplotlib figures."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
matplotlib.rcParams["svg.hashsalt"] = "etnav"  # stable SVG ids: same results, same file

from collections.abc import Mapping  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from ..study.score import pareto_front  # noqa: E402
from .style import PALETTE, marker_boxes, place_labels  # noqa: E402

__all__ = ["pareto_figure", "trajectory_figure"]

#: Share of the grid points at least inside the common x range of :func:`pareto_figure`,
#: which also reaches 1.25 times the largest tuned choice; the points beyond it (e.g. a
#: 10 Hz periodic rate) are counted in a note of their panel.
X_QUANTILE = 0.8


def _colours(names: list[str]) -> dict[str, str]:
    return {n: PALETTE[i % len(PALETTE)] for i, n in enumerate(names)}


def pareto_figure(pareto: pd.DataFrame, tuned: pd.DataFrame) -> Figure:
    """Commands/s (x) against the mean motion score (y): one panel per trigger
    (columns) and per priority and distance (rows). In a panel, every grid point of
    each law with that trigger (faint, colour = law), each pair's own front (line), the
    front over all pairs of the row (grey, dashed) and each pair's tuned choice averaged
    over the headings (large, black edge, labelled with the law).

    All panels share the x range (:data:`X_QUANTILE` of the grid points, every tuned
    choice with room to spare); the points beyond it are counted in their panel. The
    panels of a row share the y range.

    Parameters
    ----------
    pareto : DataFrame
        :func:`etnav.study.compare_tables.pareto_table`.
    tuned : DataFrame
        ``priority, d, law, trigger, motion_score, tf``: the tuned choices' means.
    """
    rows = list(dict.fromkeys(zip(pareto.priority, pareto.d, strict=True)))
    rows.sort(key=lambda r: (list(dict.fromkeys(pareto.priority)).index(r[0]), r[1]))
    laws = list(dict.fromkeys(pareto.law))
    trigs = list(dict.fromkeys(pareto.trigger))
    colour = _colours(laws)
    tf_all = pareto.tf[np.isfinite(pareto.tf)]
    xmax = 1.05 * max(float(np.quantile(tf_all, X_QUANTILE)) if len(tf_all) else 1.0,
                      1.25 * float(tuned.tf.max()) if len(tuned) else 0.0)
    h = 2.0 * len(rows) + 1.8  # in: 1.05 below the panels (x label, legend), 0.75 above
    fig = Figure(figsize=(2.35 * len(trigs) + 0.9, h))
    fig.subplots_adjust(left=0.075, right=0.99, bottom=1.05 / h, top=1 - 0.75 / h,
                        wspace=0.08, hspace=0.12)
    axes = fig.subplots(len(rows), len(trigs), squeeze=False, sharex=True, sharey="row")
    renderer = FigureCanvasAgg(fig).get_renderer()
    for i, (pr, d) in enumerate(rows):
        g = pareto[(pareto.priority == pr) & (pareto.d == d)]
        finite = g.motion_score[np.isfinite(g.motion_score)]
        t_row = tuned[(tuned.priority == pr) & (tuned.d == d)].motion_score
        if len(finite):  # the interesting part: the upper half, every tuned choice
            lo = min(float(np.quantile(finite, 0.5)), float(t_row.min()) if len(t_row)
                     else np.inf)
            hi = float(finite.max())
            lo -= 0.15 * (hi - lo)  # room below the lowest tuned choice for its label
            axes[i][0].set_ylim(lo - 0.06 * (hi - lo + 1e-9), hi + 0.06 * (hi - lo + 1e-9))
        front = g[g.pareto].sort_values("tf")
        for j, tr in enumerate(trigs):
            ax = axes[i][j]
            ax.set_xlim(0.0, xmax)
            ax.step(front.tf, front.motion_score, where="post", color="0.55", lw=0.9,
                    ls="--", zorder=2)
            gt = g[g.trigger == tr]
            for lw in laws:
                sub = gt[gt.law == lw]
                if not len(sub):
                    continue
                ax.scatter(sub.tf, sub.motion_score, s=4, alpha=0.12, color=colour[lw],
                           linewidths=0, zorder=1, rasterized=True)
                own = sub[pareto_front(sub.motion_score.to_numpy(), sub.tf.to_numpy())]
                own = own.sort_values("tf")
                ax.step(own.tf, own.motion_score, where="post", color=colour[lw], lw=1.3,
                        zorder=3)
            beyond = int(np.count_nonzero(gt.tf > xmax))
            if beyond:
                ax.text(0.98, 0.03, f"{beyond} points beyond\n{xmax:.1f} Hz (up to "
                        f"{float(gt.tf.max()):.1f})", transform=ax.transAxes, ha="right",
                        va="bottom", fontsize=6.5, color="0.3")
            t = tuned[(tuned.priority == pr) & (tuned.d == d) & (tuned.trigger == tr)]
            t = t.sort_values("motion_score", ascending=False)
            for r in t.itertuples():
                ax.scatter([r.tf], [r.motion_score], s=46, color=colour[str(r.law)],
                           edgecolors="k", linewidths=0.8, zorder=4)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
            if i == 0:
                ax.set_title(tr, fontsize=10)
            if i == len(rows) - 1:
                ax.set_xlabel("commands/s (Hz)", fontsize=8)
            if j == 0:
                ax.set_ylabel(f"{pr}, d = {d:g} m\nscore (11), mean", fontsize=8)
            fig_labels = [(r.tf, r.motion_score) for r in t.itertuples()]
            if fig_labels:
                place_labels(ax, renderer, fig_labels, [str(r.law) for r in t.itertuples()],
                             avoid=marker_boxes(ax, t.tf, t.motion_score, 5.0), skip=False,
                             fontsize=6.5, color="k",
                             bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none",
                                   "alpha": 0.75})
    handles: list[Line2D] = [Line2D([], [], color=colour[lw], lw=1.3, label=lw) for lw in laws]
    handles += [Line2D([], [], ls="", marker="o", ms=3, color="0.5", alpha=0.4,
                       label="grid point (faint)"),
                Line2D([], [], color="0.3", lw=1.3, label="front of the pair (law colour)"),
                Line2D([], [], color="0.55", lw=0.9, ls="--", label="front over all pairs"),
                Line2D([], [], ls="", marker="o", ms=7, mfc="0.8", mec="k",
                       label="tuned choice (labelled), mean over headings")]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 5), fontsize=8,
               frameon=False, title="law (colour)", title_fontsize=8)
    fig.suptitle("Commands/s against motion quality, one panel per trigger: grid points, "
                 "fronts, the tuned choices", fontsize=11, y=1 - 0.15 / h, va="top")
    return fig


def _arrow(ax: object, X: np.ndarray, length: float, colour: str) -> None:
    """The start pose: an arrow from the first position along the first heading."""
    x, y, th = (float(v) for v in X[0])
    ax.annotate("", xy=(x + length * np.cos(th), y + length * np.sin(th)), xytext=(x, y),  # type: ignore[attr-defined]
                arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.4,
                            "mutation_scale": 12}, zorder=5)


def trajectory_figure(paths: Mapping[str, Mapping[tuple[str, str], np.ndarray]], *,
                      priority: str | None = None) -> Figure:
    """Paths ``(x, y)`` of the tuned pairs: one panel per law (columns) and condition
    (rows), one line per trigger (colour; the first drawn widest, so that a path two
    triggers share shows both); the start pose as a black arrow along the
    initial heading, the waypoint as ``+``.

    Parameters
    ----------
    paths : mapping
        Condition label -> ``{(law, trigger): X}`` with ``X`` the ``(k, 3)`` states.
    priority : str, optional
        The priority the pairs were tuned for (the settings' first), named in the title.
    """
    conds = list(paths)
    laws = list(dict.fromkeys(lw for p in paths.values() for lw, _ in p))
    trigs = list(dict.fromkeys(tr for p in paths.values() for _, tr in p))
    colour = _colours(trigs)
    width = {tr: 2.6 - 1.6 * k / max(1, len(trigs) - 1) for k, tr in enumerate(trigs)}
    box = []  # per row: the (x, y) range shown, y at least 0.4 of x (thin paths stay thin)
    for c in conds:
        allxy = np.concatenate([X[:, :2] for X in paths[c].values()] or [np.zeros((1, 2))])
        lo, hi = allxy.min(axis=0), allxy.max(axis=0)
        span = max(float(np.max(hi - lo)), 0.5)
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) + 0.08 * span
        half[1] = max(half[1], 0.4 * half[0])
        box.append((mid - half, mid + half, span))
    pw = 3.1  # in, panel width; the height follows the row's range (equal scales)
    ratios = [float((hi[1] - lo[1]) / (hi[0] - lo[0])) for lo, hi, _ in box]
    h = pw * sum(ratios) + 0.45 * len(conds) + 1.75
    fig = Figure(figsize=((pw + 0.25) * len(laws) + 0.7, h))
    fig.subplots_adjust(left=0.7 / ((pw + 0.25) * len(laws) + 0.7), right=0.99,
                        bottom=1.05 / h, top=1 - 0.7 / h, wspace=0.12,
                        hspace=0.45 * len(conds) / max(1.0, pw * sum(ratios)))
    axes = fig.subplots(len(conds), len(laws), squeeze=False,
                        gridspec_kw={"height_ratios": ratios})
    for i, c in enumerate(conds):
        lo, hi, span = box[i]
        for j, lw in enumerate(laws):
            ax = axes[i][j]
            start = None
            for (plw, tr), X in paths[c].items():
                if plw != lw:
                    continue  # wide lines first: a path another trigger repeats shows
                ax.plot(X[:, 0], X[:, 1], color=colour[tr], lw=width[tr])
                start = X if start is None else start
            if start is not None:
                _arrow(ax, start, 0.12 * span, "k")
            ax.plot([0.0], [0.0], "k+", ms=10)
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
            ax.set_aspect("equal", adjustable="box")
            ax.xaxis.set_major_locator(MaxNLocator(5))
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
            if i == 0:
                ax.set_title(lw, fontsize=10)
            if i == len(conds) - 1:
                ax.set_xlabel("x (m)", fontsize=8)
            if j == 0:
                ax.set_ylabel(f"{c}\ny (m)" if len(conds) > 1 else "y (m)", fontsize=8)
    handles = [Line2D([], [], color=colour[tr], lw=width[tr], label=tr) for tr in trigs]
    handles += [Line2D([], [], ls="", marker=r"$\rightarrow$", ms=11, color="k",
                       label="start pose (heading)"),
                Line2D([], [], ls="", marker="+", ms=9, color="k", label="waypoint")]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 9), fontsize=8,
               frameon=False, title="trigger (colour)", title_fontsize=8)
    which = f"the {priority!r} priority" if priority else "the first priority"
    fig.suptitle(f"Paths of the tuned pairs, one panel per law: each pair's parameters "
                 f"chosen by score (11) for {which}\n(the first of the settings' "
                 "[priorities]; the same choices as compare.csv)", fontsize=10)
    return fig
