"""Plotly figures of the robustness studies over the stages, for the report page: one
figure per swept axis, each metric against that axis (as the study's PNGs,
:mod:`etnav.plots.robustness`), one line per method with its interval as a band; hover
a point for every setting of its cell and the metric with its interval.

Where the study sweeps several axes, each figure draws a line per method and value of
the other swept axes: those at the other axes' first values are shown (the PNG's
choice), the rest are in the legend (click to show them), up to :data:`MAX_LINES`
lines a figure. Nothing is computed beyond selecting what to draw.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from ._base import Folder
from ._plotly import _COLORS, Fig, _hover, _layout
from .read_stages import _key, _text

__all__ = ["FLEET_PANELS", "MAX_LINES", "SINGLE_PANELS", "fleet_stages", "single"]

#: Lines (method x values of the other swept axes) a figure draws at most; beyond it
#: only the lines at the other axes' first values (the table has every cell).
MAX_LINES = 24
#: The metrics drawn for the single-robot study (as ``plot_stage_sweep``'s default).
SINGLE_PANELS = ("converged", "T", "m_d", "messages_per_s")
#: The metrics drawn for the fleet study (as ``plot_fleet_stage_sweep``'s default).
FLEET_PANELS = ("completed_fraction", "time_s", "messages_per_robot_s")
_DASHES = ("solid", "dash", "dot", "dashdot", "longdash", "longdashdot")
_FRACTIONS = ("converged", "completed_fraction")


def _rgba(hex_color: str, alpha: float) -> str:
    r, g, b = (int(hex_color[i:i + 2], 16) for i in (1, 3, 5))
    return f"rgba({r},{g},{b},{alpha})"


def _x(df: pd.DataFrame, axis: str) -> tuple[np.ndarray, int | None]:
    """The x value of each row and, for a pair axis, the component drawn: u1, or u2
    where only u2 varies."""
    vals = df[axis].map(_key)
    if not isinstance(vals.iloc[0], tuple):
        return vals.to_numpy(np.float64), None
    arr = np.array(list(vals), dtype=np.float64)
    comp = 1 if np.unique(arr[:, 0]).size == 1 and np.unique(arr[:, 1]).size > 1 else 0
    return arr[:, comp], comp


def _shown(df: pd.DataFrame, axes: tuple[str, ...]) -> pd.DataFrame:
    """``df`` for the hover text: a pair as ``u1:u2``, an axis the fleet study left to
    the scenario (``None``) as ``scenario's``."""
    out = df.copy()
    for a in axes:
        if a in out.columns:
            out[a] = [("scenario's" if v is None else _text(v)) if isinstance(v, tuple) or
                      v is None else v for v in out[a].map(_key)]
    return out


def _figure(df: pd.DataFrame, axis: str, axes: list[str], *, all_axes: tuple[str, ...],
            panels: list[tuple[str, str]], columns: list[tuple[str, pd.Series]],
            x_label: str, hover: list[str], title: str, level: float | None,
            height: int) -> tuple[go.Figure, str]:
    """Metrics (rows ``panels``) against ``axis`` for each of ``columns`` (a title and a
    row mask: the single study's distances), one line per method and values of the
    other swept ``axes``. Returns the figure and a sentence on what is hidden."""
    others = [a for a in axes if a != axis]
    x_all, _ = _x(df, axis)
    shown = _shown(df, all_axes)
    methods = list(dict.fromkeys(df["method"].astype(str)))
    combo = df[others].map(_key).apply(tuple, axis=1) if others else pd.Series(
        [()] * len(df), index=df.index)
    combos = list(dict.fromkeys(combo))
    lines = [(m, c) for m in methods for c in combos]
    note = ""
    if len(lines) > MAX_LINES:
        lines = [(m, combos[0]) for m in methods]
        note = (f" Only the lines at the other axes' first values are drawn ({len(methods)} "
                f"of {len(methods) * len(combos)}; more than {MAX_LINES}): the table has "
                "every cell.")
    elif len(combos) > 1:
        note = (" Lines at other values of " + ", ".join(others) + " are in the legend: "
                "click an entry to show it.")
    side = len(columns) == 1  # the fleet's: the panels side by side, as its PNG

    def at(r: int, j: int) -> dict[str, int]:
        """Grid position of panel ``r`` in column ``j``."""
        return {"row": 1, "col": r + 1} if side else {"row": r + 1, "col": j + 1}

    if side:
        fig = make_subplots(rows=1, cols=len(panels), horizontal_spacing=0.08,
                            subplot_titles=[p[1] for p in panels])
    else:
        fig = make_subplots(rows=len(panels), cols=len(columns), shared_xaxes=True,
                            column_titles=[c[0] for c in columns], vertical_spacing=0.06,
                            horizontal_spacing=0.06)
    band = "band" if level is None else f"{100 * level:g} % interval"
    for meth, c in lines:
        color = _COLORS[methods.index(meth) % 10]
        dash = _DASHES[combos.index(c) % len(_DASHES)]
        name = meth + "".join(f", {a} = {_text(v)}" for a, v in zip(others, c, strict=True))
        visible: bool | str = True if c == combos[0] else "legendonly"
        for j, (_, mask) in enumerate(columns):
            sel = ((df["method"].astype(str) == meth).to_numpy() & mask.to_numpy()
                   & combo.map(lambda t, c=c: t == c).to_numpy(dtype=bool))
            order = np.argsort(x_all[sel], kind="stable")
            x = x_all[sel][order]
            rows = shown[sel].iloc[order]
            for r, (m, _) in enumerate(panels):
                y, lo, hi = (df.loc[sel, col].to_numpy(np.float64)[order]
                             for col in (m, f"{m}_lo", f"{m}_hi"))
                cd, tmpl = _hover(rows, [*hover, m, f"{m}_lo", f"{m}_hi", f"{m}_n"])
                fig.add_trace(go.Scatter(
                    x=x, y=y, mode="lines+markers", name=name, legendgroup=name,
                    showlegend=(r == 0 and j == 0), visible=visible,
                    marker={"size": 6, "color": color}, line={"color": color, "dash": dash},
                    customdata=cd, hovertemplate=tmpl), **at(r, j))
                ok = np.isfinite(lo) & np.isfinite(hi)
                if ok.any():
                    fig.add_trace(go.Scatter(
                        x=np.concatenate([x[ok], x[ok][::-1]]),
                        y=np.concatenate([hi[ok], lo[ok][::-1]]), fill="toself",
                        fillcolor=_rgba(color, 0.18), line={"width": 0}, mode="lines",
                        name=f"{name} ({band})", legendgroup=name, showlegend=False,
                        visible=visible, hoverinfo="skip"), **at(r, j))
    for r, (m, label) in enumerate(panels):
        if not side:
            fig.update_yaxes(title_text=label, title_font={"size": 11}, **at(r, 0))
        for j in range(len(columns)):
            if m in _FRACTIONS:
                fig.update_yaxes(range=[-0.03, 1.03], **at(r, j))
            else:
                fig.update_yaxes(rangemode="tozero" if side else "normal", **at(r, j))
            if side or r == len(panels) - 1:
                fig.update_xaxes(title_text=x_label, **at(r, j))
    _layout(fig, title, height, legend={"orientation": "h", "y": -0.25 if side else -0.06,
                                        "x": 0, "title": {"text": f"method (band: {band})"}})
    fig.update_layout(margin={"l": 80, "b": 150 if side else 110})
    return fig, note


def _axis_label(labels: dict[str, str], df: pd.DataFrame, axis: str) -> str:
    from ..plots.labels import U2_LABELS

    _, comp = _x(df, axis)
    return U2_LABELS[axis] if comp == 1 else labels[axis]


def single(f: Folder) -> list[Fig]:
    """One figure per swept axis of the single-robot study: a row per metric, a column
    per initial distance."""
    from ..plots.labels import AXIS_LABELS, METRIC_LABELS
    from ..study.stages_sweep import AXES

    df = f.data.get("single")
    info = f.facts.get("robustness_single", {})
    if df is None or df.empty:
        return []
    out: list[Fig] = []
    dists = sorted(df["distance"].unique())
    hover = ["method", *AXES, "distance", "runs", "reps", "seed", "n_converged"]
    for axis in info.get("axes", []):
        fig, note = _figure(
            df, axis, info["axes"], all_axes=AXES,
            panels=[(m, METRIC_LABELS[m]) for m in SINGLE_PANELS],
            columns=[(f"d = {d:g} m", df["distance"] == d) for d in dists],
            x_label=_axis_label(AXIS_LABELS, df, axis), hover=hover,
            title=f"Single robot: robustness against {axis}", level=info.get("level"),
            height=210 * len(SINGLE_PANELS) + 200)
        out.append((f"Against {axis}", "Each metric against "
                    f"{axis} for each initial distance, one line per law/trigger/observer, "
                    "the shaded band its interval over the repetitions; hover a point for "
                    "its cell's settings, the mean, the interval (_lo, _hi) and the "
                    "repetitions with a value (_n)." + note, fig))
    return out


def fleet_stages(f: Folder) -> list[Fig]:
    """One figure per swept axis of the fleet study over the stages: a panel per fleet
    metric."""
    from ..plots.labels import FLEET_AXIS_LABELS, FLEET_METRIC_LABELS
    from ..study.fleet_stages_sweep import ALL_AXES

    df = f.data.get("stages")
    info = f.facts.get("robustness_stages", {})
    if df is None or df.empty:
        return []
    name = str(df["scenario"].iloc[0]) if "scenario" in df.columns else f.name
    hover = ["method", "params", "observer", *(a for a in ALL_AXES if a in df.columns),
             "mean_burst", "robots", "reps", "seed", "completed", "time_limit"]
    out: list[Fig] = []
    for axis in info.get("axes", []):
        fig, note = _figure(
            df, axis, info["axes"], all_axes=ALL_AXES,
            panels=[(m, FLEET_METRIC_LABELS[m]) for m in FLEET_PANELS],
            columns=[("", pd.Series(True, index=df.index))],
            x_label=_axis_label(FLEET_AXIS_LABELS, df, axis), hover=hover,
            title=f"{name}: robustness against {axis}", level=info.get("level"), height=520)
        out.append((f"Against {axis}", "Each fleet metric against "
                    f"{axis}, one line per trigger/observer, the shaded band its interval "
                    "over the repetitions; hover a point for its cell's settings, the mean, "
                    "the interval (_lo, _hi) and the repetitions with a value (_n)." + note,
                    fig))
    return out
