"""Small Plotly helpers the report's figure modules share (:mod:`etnav.report.figures`,
:mod:`etnav.report.figures_stages`)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import plotly.graph_objects as go

#: ``(title, caption, figure)``; the figure a ``go.Figure`` or its dict (the animation:
#: frames as plain dicts, written without validation).
Fig = tuple[str, str, "go.Figure | dict[str, Any]"]

_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")


def _hover(df: pd.DataFrame, cols: list[str]) -> tuple[np.ndarray, str]:
    """``customdata`` and a ``hovertemplate`` that list ``cols`` of each row."""
    cols = [c for c in cols if c in df.columns]
    lines = []
    for i, c in enumerate(cols):
        num = pd.api.types.is_float_dtype(df[c])
        lines.append(f"{c} = %{{customdata[{i}]{':.4g' if num else ''}}}")
    return df[cols].to_numpy(dtype=object), "<br>".join(lines) + "<extra></extra>"


def _layout(fig: go.Figure, title: str, height: int, **kw: Any) -> go.Figure:
    fig.update_layout(title={"text": title, "font": {"size": 15}}, height=height,
                      template="plotly_white", margin={"l": 70, "r": 30, "t": 80, "b": 60},
                      hovermode="closest", **kw)
    return fig
