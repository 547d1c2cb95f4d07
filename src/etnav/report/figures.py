"""Plotly figures of an output folder (:class:`etnav.report.read.Folder`), for the report
page. Each function takes the folder's tables and returns ``[(title, caption, Figure)]``;
nothing is computed beyond selecting what to draw. Every point's hover text names its
parameters (so no labels pile up on the plot), and every axis has its unit.

Only SVG traces (``go.Scatter``, ``go.Bar``) are used: a page must render where WebGL
does not (a headless browser, a remote desktop).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from . import figures_stages
from ._plotly import _COLORS, Fig, _hover, _layout
from .read import Folder

__all__ = ["FRAMES", "MARGIN", "TRAIL_S", "figures", "plan_bounds"]

#: Frames of the fleet animation at most (evenly spaced ticks).
FRAMES = 120
#: Seconds of past path drawn behind each robot in the fleet animation.
TRAIL_S = 3.0
#: Smallest y-range of a Figure 1 row, as a fraction of its largest gain (as
#: :data:`etnav.plots.paper.MIN_SPAN`).
MIN_SPAN = 0.25
#: Robots drawn with trails in the animation at most (more make the page heavy).
TRAIL_ROBOTS = 100
#: Margin of the fleet's plan views around the paths and waypoints, as a fraction of the
#: larger side of their box.
MARGIN = 0.05
#: Width (px) of a figure's plotting area in the page (about the page's width less the
#: margins): the plan views' heights are set from it.
PLOT_WIDTH = 1100


def plan_bounds(x: Any, y: Any) -> tuple[list[float], list[float]]:
    """The x and y ranges (m) of a plan view of the points ``(x, y)``: their box with
    :data:`MARGIN` of its larger side (at least 1 m) added on each side."""
    xs, ys = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    ok = np.isfinite(xs) & np.isfinite(ys)
    xs, ys = xs[ok], ys[ok]
    lo, hi = np.array([xs.min(), ys.min()]), np.array([xs.max(), ys.max()])
    pad = MARGIN * max(float(np.max(hi - lo)), 1.0)
    return [float(lo[0] - pad), float(hi[0] + pad)], [float(lo[1] - pad), float(hi[1] + pad)]


def _plan_axes(fig: go.Figure, xr: list[float], yr: list[float]) -> int:
    """Set the plan view's axes to the ranges ``xr``, ``yr`` at one scale (1 m the same on
    both); return the plotting area's height (px) that fits them at :data:`PLOT_WIDTH`.
    ``constrain="domain"``: where the aspect leaves room, the axis is drawn shorter
    instead of its range widened (Plotly's default widens it: empty metres around the
    paths)."""
    fig.update_xaxes(title_text="x (m)", range=xr, constrain="domain")
    fig.update_yaxes(title_text="y (m)", range=yr, scaleanchor="x", scaleratio=1,
                     constrain="domain")
    aspect = (yr[1] - yr[0]) / (xr[1] - xr[0])
    return int(np.clip(PLOT_WIDTH * aspect, 320, 640))


def _figure1(f: Folder) -> Fig | None:
    best = f.data.get("best")
    if best is None:
        return None
    best = best[best.controller == "periodic"]
    prs = list(dict.fromkeys(best.priority.astype(str)))
    ds = sorted(best.d.unique())
    gains = (("k1", "k1 (1/s)"), ("k2", "k2 (1/s)"), ("eta", "eta (1/rad²)"))
    fig = make_subplots(rows=3 * len(prs), cols=len(ds), shared_xaxes=True,
                        column_titles=[f"d = {d:g} m" for d in ds],
                        vertical_spacing=0.025, horizontal_spacing=0.05)
    cd, tmpl = _hover(best, ["d", "heading_deg", "priority", "k1", "k2", "eta", "k2_ratio",
                             "eta_ratio", "score", "m_s", "m_d", "m_h", "T"])
    idx = {k: i for i, k in enumerate(best.index)}
    for ip, pr in enumerate(prs):
        for ig, (col, label) in enumerate(gains):
            r = 3 * ip + ig + 1
            # one y-range a row, at least MIN_SPAN x its largest gain wide (as the PNG):
            # a gain that barely changes must look flat, not like an oscillation
            vals = best.loc[best.priority == pr, col]
            lo, hi = float(vals.min()), float(vals.max())
            lo, hi = lo - 0.06 * (hi - lo), hi + 0.06 * (hi - lo)
            span = MIN_SPAN * max(abs(lo), abs(hi))
            if hi - lo < span:
                mid = 0.5 * (lo + hi)
                lo, hi = mid - 0.5 * span, mid + 0.5 * span
            fig.update_yaxes(range=[lo, hi], row=r)
            for ic, d in enumerate(ds):
                sel = best[(best.priority == pr) & (best.d == d)].sort_values("heading_deg")
                fig.add_trace(go.Scatter(
                    x=sel.heading_deg, y=sel[col], mode="lines+markers",
                    marker={"size": 5}, line={"color": _COLORS[ip % 10], "width": 1.5},
                    name=f"{pr} priority", legendgroup=pr, showlegend=(ig == 0 and ic == 0),
                    customdata=cd[[idx[k] for k in sel.index]], hovertemplate=tmpl),
                    row=r, col=ic + 1)
            fig.update_yaxes(title_text=f"{pr}: {label}", row=r, col=1,
                             title_font={"size": 11})
    for ic in range(len(ds)):
        fig.update_xaxes(title_text="initial heading error (deg)", row=3 * len(prs),
                         col=ic + 1)
    _layout(fig, "Figure 1: best gains against the initial heading error (periodic, 5 Hz)",
            170 * 3 * len(prs) + 160, legend={"orientation": "h", "y": -0.06, "x": 0})
    return ("Figure 1", "The gains of (5) chosen by score (11) for each condition, as the "
            "paper's Figure 1; hover a point for its condition, gains and metrics.", fig)


def _table1_vs_paper(f: Folder) -> Fig | None:
    ours, paper = f.data.get("table1"), f.data.get("paper")
    if ours is None or paper is None:
        return None
    keys = ["d_m", "priority", "controller"]
    cols = [c for c in ours.columns if c not in keys and c in paper.columns]
    long = ours.melt(id_vars=keys, value_vars=cols, var_name="column", value_name="ours").merge(
        paper.melt(id_vars=keys, value_vars=cols, var_name="column", value_name="paper"),
        on=[*keys, "column"]).dropna(subset=["ours", "paper"])
    if long.empty:
        return None
    groups = [("m_s", "speed m_s (1)"), ("m_d", "distance m_d (1)"), ("m_h", "heading m_h (1)"),
              ("avg_tf", "triggering frequency (Hz)")]
    fig = make_subplots(rows=1, cols=4, subplot_titles=[g[1] for g in groups],
                        horizontal_spacing=0.07)
    for j, (pre, _) in enumerate(groups):
        g = long[long.column.str.startswith(pre)]
        if g.empty:
            continue
        lo = float(min(g.ours.min(), g.paper.min()))
        hi = float(max(g.ours.max(), g.paper.max()))
        pad = 0.05 * (hi - lo or 1.0)
        fig.add_trace(go.Scatter(x=[lo - pad, hi + pad], y=[lo - pad, hi + pad], mode="lines",
                                 line={"color": "#999", "dash": "dot", "width": 1},
                                 name="ours = paper", showlegend=(j == 0), hoverinfo="skip"),
                      row=1, col=j + 1)
        for k, ctl in enumerate(("periodic", "et")):
            s = g[g.controller == ctl]
            cd, tmpl = _hover(s, ["d_m", "priority", "controller", "column", "ours", "paper"])
            fig.add_trace(go.Scatter(x=s.paper, y=s.ours, mode="markers",
                                     marker={"size": 7, "color": _COLORS[k],
                                             "symbol": "circle" if k == 0 else "diamond"},
                                     name=ctl, legendgroup=ctl, showlegend=(j == 0),
                                     customdata=cd, hovertemplate=tmpl), row=1, col=j + 1)
        fig.update_xaxes(title_text="paper", row=1, col=j + 1)
    fig.update_yaxes(title_text="ours", row=1, col=1)
    _layout(fig, "Table I: our values against the paper's", 430,
            legend={"orientation": "h", "y": -0.25, "x": 0})
    return ("Table I against the paper", "Each point is one cell of Table I (hover for its "
            "row and column); on the dotted line ours equals the paper's.", fig)


def _pareto(f: Folder) -> Fig | None:
    par = f.data.get("pareto")
    if par is None or par.empty:
        return None
    prs = list(dict.fromkeys(par.priority.astype(str)))
    ds = sorted(par.d.unique())
    fig = make_subplots(rows=len(prs), cols=len(ds), vertical_spacing=0.12,
                        subplot_titles=[f"{p}, d = {d:g} m" for p in prs for d in ds])
    cols = ["d", "priority", "alpha", "gamma", "tf", "motion_score", "converged", "pareto",
            "chosen"]
    for i, pr in enumerate(prs):
        for j, d in enumerate(ds):
            g = par[(par.priority.astype(str) == pr) & (par.d == d)]
            for name, sel, style in (
                    ("all (alpha, gamma)", g, {"size": 5, "color": "#bbb"}),
                    ("Pareto front", g[g.pareto].sort_values("tf"), {"size": 7,
                                                                      "color": _COLORS[2]}),
                    ("chosen", g[g.chosen], {"size": 14, "color": _COLORS[1],
                                             "symbol": "star"})):
                cd, tmpl = _hover(sel, cols)
                fig.add_trace(go.Scatter(
                    x=sel.tf, y=sel.motion_score,
                    mode="lines+markers" if name == "Pareto front" else "markers",
                    marker=style, line={"color": _COLORS[2], "width": 1}, name=name,
                    legendgroup=name, showlegend=(i == 0 and j == 0), customdata=cd,
                    hovertemplate=tmpl), row=i + 1, col=j + 1)
            fig.update_xaxes(title_text="mean triggering frequency (Hz)", row=i + 1, col=j + 1)
        fig.update_yaxes(title_text="mean score (11)", row=i + 1, col=1)
    _layout(fig, "Event trigger: motion quality against messages", 330 * len(prs) + 120,
            legend={"orientation": "h", "y": -0.12, "x": 0})
    return ("Pareto view", "Every (alpha, gamma) pair of the event trigger; hover a point for "
            "alpha and gamma (higher score is better).", fig)


def _robustness(f: Folder) -> Fig | None:
    df = f.data.get("robustness")
    if df is None or df.empty:
        return None
    panels = (("time_s", "fleet completion time (s)"),
              ("messages_per_robot_s", "messages per robot per second (1/s)"),
              ("completed_fraction", "missions completed (fraction)"))
    df = df.assign(completed_fraction=df["completed"] / df["robots"])
    fig = make_subplots(rows=1, cols=3, horizontal_spacing=0.08,
                        subplot_titles=[p[1] for p in panels])
    delays = sorted(df["delay"].unique())
    cols = ["trigger", "params", "loss", "delay", "mean_burst", "completed", "robots", "time_s",
            "messages_per_robot_s", "watchdog_stops", "lost_commands", "lost_reports"]
    for trig in sorted(df["trigger"].unique()):
        for j, d in enumerate(delays):
            s = df[(df["trigger"] == trig) & (df["delay"] == d)].sort_values("loss")
            cd, tmpl = _hover(s, cols)
            name = f"{trig}, delay {d * 1000:g} ms"
            for c, (col, _) in enumerate(panels):
                fig.add_trace(go.Scatter(
                    x=s["loss"], y=s[col], mode="lines+markers", name=name, legendgroup=name,
                    showlegend=(c == 0), marker={"size": 6, "color": _COLORS[j % 10]},
                    line={"color": _COLORS[j % 10],
                          "dash": "dash" if trig == "periodic" else "solid"},
                    customdata=cd, hovertemplate=tmpl), row=1, col=c + 1)
    for c, (_, lab) in enumerate(panels):
        fig.update_xaxes(title_text="loss rate (bursty, both links)", row=1, col=c + 1)
        fig.update_yaxes(title_text=lab, row=1, col=c + 1, rangemode="tozero")
    fig.update_yaxes(range=[0, 1.05], row=1, col=3)
    _layout(fig, f"{f.name}: robustness to loss and delay", 470,
            legend={"orientation": "h", "y": -0.28, "x": 0})
    return ("Robustness", "One line per trigger and delay (each way; dashed: periodic, solid: "
            "event-triggered); hover a point for its cell's settings and results.", fig)


def _compare(f: Folder) -> Fig | None:
    df = f.data.get("compare")
    if df is None or df.empty:
        return None
    num = [c for c in df.columns if pd.api.types.is_numeric_dtype(df[c])]

    def pick(names: tuple[str, ...], other: str | None = None) -> str | None:
        for n in names:
            if n in df.columns:
                return n
        rest = [c for c in num if c != other]
        return rest[0] if rest else None

    x = pick(("commands_per_s", "commands/s", "tf", "messages_per_s"))
    y = pick(("score", "motion_score", "m_s"), x)
    if x is None or y is None:
        return None
    law = next((c for c in ("law", "controller") if c in df.columns), None)
    group = [c for c in (law, "trigger") if c is not None and c in df.columns]
    fig = go.Figure()
    parts = df.groupby(group, sort=True) if group else [("all", df)]
    for k, (key, g) in enumerate(parts):
        cd, tmpl = _hover(g, list(df.columns))
        label = " / ".join(str(v) for v in (key if isinstance(key, tuple) else (key,)))
        fig.add_trace(go.Scatter(x=g[x], y=g[y], mode="markers", name=label,
                                 marker={"size": 7, "color": _COLORS[k % 10]},
                                 customdata=cd, hovertemplate=tmpl))
    unit = {"commands_per_s": " (1/s)", "reports_per_s": " (1/s)", "tf": " (Hz)",
            "T": " (s)", "s": " (m)", "m_s": " (1)", "m_d": " (1)", "m_h": " (1)"}
    fig.update_xaxes(title_text=x + unit.get(x, ""))
    fig.update_yaxes(title_text=y + unit.get(y, ""))
    _layout(fig, f"Methods compared: {y} against {x}", 520,
            legend={"title": {"text": " / ".join(group) or "runs"}})
    return ("Methods compared", "One point per row of compare.csv; hover for every column.", fig)


def _world_map(f: Folder) -> Any:
    """The map of the fleet run's scenario (its copy in the folder), or None (no world,
    or a copy that does not load: the page is drawn without it)."""
    from ..errors import EtnavError
    from ..fleet.scenario import load_scenario

    copy = f.path / f"{f.name}_scenario.toml"
    try:
        world = load_scenario(copy).world if copy.is_file() else None
    except (EtnavError, OSError):
        return None
    return None if world is None else world.grid


def _fleet_paths(f: Folder) -> Fig | None:
    ticks = f.data.get("ticks")
    legs = f.data.get(f"{f.summary.get('trigger', 'event')}_legs")
    if ticks is None:
        return None
    fig = go.Figure()
    grid = _world_map(f)
    if grid is not None:  # occupied cells, at most ~250 across (the page stays light)
        k = max(1, int(np.ceil(max(grid.shape) / 250)))
        occ = (grid.state == 100)[: grid.shape[0] // k * k, : grid.shape[1] // k * k]
        occ = occ.reshape(occ.shape[0] // k, k, occ.shape[1] // k, k).any(axis=(1, 3))
        (x0, y0) = grid.to_world([0.0, 0.0])
        d = grid.resolution * k
        fig.add_trace(go.Heatmap(z=occ.astype(np.int8), x0=x0 + d / 2, dx=d, y0=y0 + d / 2,
                                 dy=d, colorscale=[[0, "rgba(0,0,0,0)"], [1, "#444"]],
                                 showscale=False, hoverinfo="skip", name="map"))
    for r, g in ticks.groupby("robot", sort=True):
        step = max(1, len(g) // 400)  # at most ~400 points a path: the page stays light
        g = g.iloc[::step]
        fig.add_trace(go.Scatter(
            x=g.x, y=g.y, mode="lines", line={"width": 1.2, "color": _COLORS[int(r) % 10]},
            name=f"robot {r}", showlegend=False, customdata=g[["robot", "t"]].to_numpy(),
            hovertemplate="robot %{customdata[0]}<br>t = %{customdata[1]:.1f} s<br>"
                          "x = %{x:.2f} m<br>y = %{y:.2f} m<extra></extra>"))
    if legs is not None:
        cd, tmpl = _hover(legs, ["robot", "leg", "wx", "wy", "reached", "T", "updates"])
        fig.add_trace(go.Scatter(x=legs.wx, y=legs.wy, mode="markers", name="waypoint",
                                 marker={"size": 8, "symbol": "circle-open", "color": "#444"},
                                 customdata=cd, hovertemplate=tmpl))
    first = ticks[ticks.t == ticks.t.min()]
    fig.add_trace(go.Scatter(x=first.x, y=first.y, mode="markers", name="start",
                             marker={"size": 9, "symbol": "triangle-up", "color": "black"},
                             customdata=first[["robot"]].to_numpy(),
                             hovertemplate="start of robot %{customdata[0]}<extra></extra>"))
    xy = [ticks[["x", "y"]].to_numpy()] + ([] if legs is None else [legs[["wx", "wy"]]
                                                                      .to_numpy()])
    if grid is not None:
        xy.append(np.array([grid.to_world([0.0, 0.0]), grid.to_world(grid.shape)]))
    pts = np.concatenate(xy)
    plot_h = _plan_axes(fig, *plan_bounds(pts[:, 0], pts[:, 1]))
    _layout(fig, f"{f.name}: paths ({f.summary.get('trigger', '')} trigger)", plot_h + 140)
    return ("Paths", "Every robot's path with its waypoints" + (
        " on the scenario's map (occupied cells dark)" if grid is not None else "") +
        "; hover a path for the robot and the time.", fig)


def _fleet_animation(f: Folder) -> Fig | None:
    ticks = f.data.get("ticks")
    if ticks is None:
        return None
    times = np.sort(ticks.t.unique())
    h = float(times[1] - times[0]) if len(times) > 1 else 1.0
    shown = times[:: max(1, int(np.ceil(len(times) / FRAMES)))]
    by_t = {t: g.sort_values("robot") for t, g in ticks[ticks.t.isin(shown)].groupby("t")}
    n_rob = ticks.robot.nunique()
    trail_ticks = max(1, round(TRAIL_S / h))
    pos = None
    if n_rob <= TRAIL_ROBOTS:
        full = ticks.sort_values(["robot", "t"])
        pos = full[["x", "y"]].to_numpy().reshape(n_rob, len(times), 2)

    def frame_data(t: float) -> list[dict[str, Any]]:
        """The three animated traces at tick time ``t``, as plain dicts: Plotly's
        validation of 100+ frames of objects would take most of the report's time."""
        g = by_t[t]
        state = np.where(g.watchdog, "watchdog stop", np.where(g.retired, "done", "moving"))
        color = np.where(g.watchdog, _COLORS[1], np.where(g.retired, _COLORS[2], _COLORS[0]))
        # an arrow head along the heading (Plotly's angle: degrees clockwise from up)
        robots = {
            "type": "scatter", "x": g.x.tolist(), "y": g.y.tolist(), "mode": "markers",
            "name": "robot (arrow: heading)",
            "marker": {"symbol": "arrow", "size": 15, "color": color.tolist(),
                       "angle": (90.0 - np.degrees(g.theta.to_numpy())).tolist()},
            "customdata": [[int(r), float(th), str(st)] for r, th, st
                           in zip(g.robot, g.theta, state, strict=True)],
            "hovertemplate": "robot %{customdata[0]}<br>x = %{x:.2f} m<br>y = %{y:.2f} m<br>"
                             "theta = %{customdata[1]:.2f} rad<br>%{customdata[2]}"
                             "<extra></extra>"}
        s = g[g.sent]
        sent = {"type": "scatter", "x": s.x.tolist(), "y": s.y.tolist(), "mode": "markers",
                "name": "message sent", "showlegend": False, "hoverinfo": "skip",
                "marker": {"symbol": "circle-open", "size": 20, "color": "#ff7f0e",
                           "line": {"width": 2}}}
        xs: list[float | None] = []
        ys: list[float | None] = []
        if pos is not None:
            k = round(t / h)
            for i in range(n_rob):
                seg = pos[i, max(0, k - trail_ticks):k + 1]
                xs += [*seg[:, 0].tolist(), None]
                ys += [*seg[:, 1].tolist(), None]
        trail = {"type": "scatter", "x": xs, "y": ys, "mode": "lines",
                 "name": f"trail (last {TRAIL_S:g} s)", "opacity": 0.5, "hoverinfo": "skip",
                 "line": {"color": _COLORS[0], "width": 1}}
        return [trail, sent, robots]

    legs = f.data.get(f"{f.summary.get('trigger', 'event')}_legs")
    fig = go.Figure(data=[go.Scatter(**{k: v for k, v in d.items() if k != "type"})
                          for d in frame_data(shown[0])])
    if legs is not None:
        fig.add_trace(go.Scatter(x=legs.wx, y=legs.wy, mode="markers", name="waypoint",
                                 marker={"size": 7, "symbol": "circle-open", "color": "#999"},
                                 hoverinfo="skip"))
    # legend entries that stay while the animated traces change (or are empty)
    for name, marker in (("message sent (ring)", {"symbol": "circle-open", "size": 14,
                                                  "color": "#ff7f0e", "line": {"width": 2}}),
                         ("watchdog stop", {"symbol": "arrow", "size": 12, "color": _COLORS[1]}),
                         ("mission done", {"symbol": "arrow", "size": 12, "color": _COLORS[2]})):
        fig.add_trace(go.Scatter(x=[None], y=[None], mode="markers", name=name, marker=marker,
                                 hoverinfo="skip"))
    # the paths' and waypoints' box: the robots stay inside it at every frame
    xy = [ticks[["x", "y"]].to_numpy()] + ([] if legs is None else [legs[["wx", "wy"]]
                                                                      .to_numpy()])
    pts = np.concatenate(xy)
    plot_h = _plan_axes(fig, *plan_bounds(pts[:, 0], pts[:, 1]))
    dur = 100
    fig.update_layout(
        updatemenus=[{"type": "buttons", "x": 0, "y": -0.12, "xanchor": "left",
                      "direction": "left", "buttons": [
                          {"label": "Play", "method": "animate",
                           "args": [None, {"frame": {"duration": dur, "redraw": False},
                                           "fromcurrent": True, "transition": {"duration": 0}}]},
                          {"label": "Pause", "method": "animate",
                           "args": [[None], {"frame": {"duration": 0, "redraw": False},
                                             "mode": "immediate"}]}]}],
        sliders=[{"x": 0.12, "y": -0.08, "len": 0.88, "currentvalue": {"prefix": "t = ",
                                                                        "suffix": " s"},
                  "steps": [{"label": f"{t:.1f}", "method": "animate",
                             "args": [[f"{t:.1f}"], {"frame": {"duration": 0, "redraw": False},
                                                     "mode": "immediate"}]} for t in shown]}])
    _layout(fig, f"{f.name}: the fleet over time ({f.summary.get('trigger', '')} trigger)",
            plot_h + 220,
            legend={"orientation": "h", "y": 1.0, "yanchor": "bottom", "x": 0})
    fig.update_layout(margin={"b": 140})
    out = fig.to_dict()
    out["frames"] = [{"name": f"{t:.1f}", "data": frame_data(t), "traces": [0, 1, 2]}
                     for t in shown]
    return ("Animation", "Press Play or drag the slider (simulated time, s). Arrow heads "
            "point along each robot's heading (blue moving, red held by the watchdog, green "
            "done); orange rings mark the robots sent a command at that tick.", out)


def _fleet_robots(f: Folder) -> Fig | None:
    fig = go.Figure()
    trig = str(f.summary.get("trigger", "event"))
    for k, label in enumerate(dict.fromkeys((trig, "periodic"))):
        df = f.data.get(f"{label}_robots")
        if df is None:
            continue
        cd, tmpl = _hover(df, ["robot", "status", "T", "s", "m_s", "messages", "updates",
                               "keepalives", "watchdog_stops", "lost_down", "lost_up"])
        fig.add_trace(go.Scatter(x=df["T"], y=df["messages"], mode="markers", name=label,
                                 marker={"size": 8, "color": _COLORS[k]}, customdata=cd,
                                 hovertemplate=tmpl))
    if not fig.data:
        return None
    fig.update_xaxes(title_text="mission time T (s)")
    fig.update_yaxes(title_text="messages to the robot (whole mission)", rangemode="tozero")
    _layout(fig, f"{f.name}: messages against mission time, per robot", 460,
            legend={"title": {"text": "trigger"}})
    return ("Robots", "One point per robot and trigger; hover for the robot's numbers.", fig)


_BY_KIND: dict[str, tuple[Callable[[Folder], Fig | list[Fig] | None], ...]] = {
    "reproduce": (_table1_vs_paper, _figure1, _pareto),
    "fleet": (_fleet_animation, _fleet_paths, _fleet_robots),
    "robustness": (_robustness,),
    "robustness_stages": (figures_stages.fleet_stages,),
    "robustness_single": (figures_stages.single,),
    "compare": (_compare,),
}


def _views(folder: Folder) -> list[tuple[str, str, Folder]]:
    """``(kind, label, view)`` of each study: the view is ``folder`` with that study's
    kind, name, data and facts (:attr:`Folder.parts`), what the figure functions of its
    kind read."""
    if not folder.parts:  # a Folder made by hand: one study a kind, its data shared
        return [(kind, label, folder)
                for kind, label in folder.studies or ((folder.kind, folder.name),)]
    return [(s.kind, s.label, dataclasses.replace(folder, kind=s.kind, name=s.name,
                                                  data=s.data, facts={s.kind: s.facts}))
            for s in folder.parts]


def figures(folder: Folder) -> list[Fig]:
    """The figures of ``folder``, in page order: ``[(title, caption, Figure)]``; those
    of each study it holds (:attr:`Folder.parts`: several studies of one kind each draw
    their own), titled by the study where there are several."""
    out: list[Fig] = []
    views = _views(folder)
    for kind, label, view in views:
        for fn in _BY_KIND[kind]:
            got = fn(view)
            for title, caption, fig in [] if got is None else \
                    got if isinstance(got, list) else [got]:
                out.append((f"{label}: {title}" if len(views) > 1 else title, caption,
                            fig))
    return out
