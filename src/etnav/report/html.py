"""Write the report page: one self-contained HTML file (plotly.js, the figures and every
table's data embedded; nothing is fetched when it is opened).

Every table cell carries where its number comes from -- ``data-src`` (a file of the
folder, or the packaged paper table), ``data-row`` (the row in that file, 0-based) and
``data-col`` -- and ``data-value``, the exact value (``repr`` of the float), beside the
rounded text shown. So a reader (or a test) can check the page against the files.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .read import Folder, Table

__all__ = ["page"]

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0 auto;
max-width:1250px;padding:0 24px 60px;color:#222;line-height:1.45}
h1{margin-top:28px}h2{border-bottom:1px solid #ddd;padding-bottom:4px;margin-top:36px}
table{border-collapse:collapse;font-size:13px;margin:8px 0}
th,td{border:1px solid #ddd;padding:3px 7px;text-align:right;white-space:nowrap}
th{background:#f4f4f4;position:sticky;top:0}td.t{text-align:left}
td.paper{background:#f7f9ff;color:#335}.wrap{overflow:auto;max-height:520px}
pre{background:#f6f6f6;padding:10px;overflow:auto;font-size:12.5px}
.note{color:#555;font-size:14px}.fig{margin:10px 0 28px}
nav a{margin-right:14px}code{background:#f1f1f1;padding:1px 4px}
"""


def _plain_value(v: Any) -> Any:
    """A NumPy scalar or array as Python's (an array, as a parquet list cell: a list)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v.item() if hasattr(v, "item") else v


def _cell(v: Any) -> tuple[str, str, bool]:
    """``(shown text, exact value, is text)`` of a cell; a list (a (u1, u2) pair of the
    studies over the stages) shows ``[0.05, 0.1]``, its exact value the JSON list."""
    if isinstance(v, list | tuple):
        items = [float(x) for x in v]
        return ("[" + ", ".join(f"{x:.4g}" for x in items) + "]",
                json.dumps([x if math.isfinite(x) else None for x in items]), True)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "–", "NaN", False
    if isinstance(v, bool):
        return ("yes" if v else "no"), str(v), True
    if isinstance(v, int):
        return str(v), str(v), False
    if isinstance(v, float):
        # 4 decimals as the paper's Table I (1.0003 is not 1); very large or small: 4 digits
        small = v != 0.0 and (abs(v) < 1e-3 or abs(v) >= 1e5)
        return (f"{v:.4g}" if small or not math.isfinite(v) else f"{v:.4f}"), repr(v), False
    return str(v), str(v), True


def _table(t: Table, tid: str) -> str:
    df = t.frame
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = []
    for i in range(len(df)):
        cells = []
        for c in df.columns:
            src, scol = t.origin[c]
            row = t.rows[src][i]
            v = _plain_value(df[c].iloc[i])
            shown, exact, text = _cell(v)
            if row < 0:  # the source has no such row (the paper lacks this condition)
                shown, exact = "", ""
            klass = ' class="paper"' if c.endswith(" paper") else (' class="t"' if text else "")
            cells.append(f'<td{klass} data-src="{html.escape(src)}" data-row="{row}" '
                         f'data-col="{html.escape(scol)}" data-value="{html.escape(exact)}">'
                         f"{html.escape(shown)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    note = f'<p class="note">{html.escape(t.note)}</p>' if t.note else ""
    return (f'<h3>{html.escape(t.title)}</h3>{note}<div class="wrap"><table id="{tid}">'
            f"<thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table></div>")


def _data_json(sources: dict[str, pd.DataFrame]) -> str:
    """Every source table as JSON (``{name: {columns, data}}``, floats exact, NaN as
    null), for reuse."""

    def val(v: Any) -> Any:
        v = _plain_value(v)
        if isinstance(v, list | tuple):
            return [val(x) for x in v]
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v if v is None or isinstance(v, bool | int | float | str) else str(v)

    blob = {k: {"columns": [str(c) for c in v.columns],
                "data": [[val(x) for x in row] for row in v.itertuples(index=False)]}
            for k, v in sources.items()}
    return json.dumps(blob).replace("</", "<\\/")  # no early end of the script element


def _kv(rows: dict[str, Any]) -> str:
    return "<table>" + "".join(
        f'<tr><td class="t">{html.escape(str(k))}</td><td class="t">{html.escape(str(v))}</td>'
        "</tr>" for k, v in rows.items()) + "</table>"


def page(folder: Folder, figs: list[tuple[str, str, Any]], *, title: str | None = None) -> str:
    """The report page of ``folder`` with ``figs`` (``(title, caption, plotly Figure)``)."""
    import plotly.io as pio
    from plotly.offline import get_plotlyjs

    from .._version import __version__

    studies = folder.studies or ((folder.kind, folder.name),)
    if title is None and folder.kind.startswith("robustness"):
        title = "etnav robustness: " + " + ".join(label for _, label in studies)
    title = title or (f"etnav {folder.kind}" + ("" if folder.name == folder.kind
                                                 else f": {folder.name}"))
    kinds = ", ".join(dict.fromkeys(k for k, _ in studies))  # a kind may have several
    parts = [f"<h1>{html.escape(title)}</h1>",
             f'<p class="note">Report of the folder <code>{html.escape(str(folder.path))}'
             f"</code> ({kinds}), made by etnav {__version__}. Figures are "
             "interactive: hover a point for its parameters, drag to zoom, double-click to "
             "reset.</p>",
             *([f'<p class="note" id="studies">This folder holds {len(studies)} studies ('
                + html.escape("; ".join(label for _, label in studies)) + "): the page "
                "shows all of them, each figure and table titled by its study, and the "
                "command that reruns each.</p>"] if len(studies) > 1 else []),
             '<nav><a href="#figures">Figures</a><a href="#tables">Tables</a>'
             '<a href="#settings">Settings and versions</a><a href="#rerun">Rerun</a></nav>']
    parts.append('<h2 id="figures">Figures</h2>')
    for i, (ftitle, caption, fig) in enumerate(figs):
        div = pio.to_html(fig, full_html=False, include_plotlyjs=False, div_id=f"fig{i}",
                          config={"displaylogo": False, "responsive": True},
                          auto_play=False, validate=False)
        parts.append(f'<div class="fig"><h3>{html.escape(ftitle)}</h3>'
                     f'<p class="note">{html.escape(caption)}</p>{div}</div>')
    if not figs:
        parts.append('<p class="note">This folder has nothing to draw.</p>')
    parts.append('<h2 id="tables">Tables</h2>')
    for i, t in enumerate(folder.tables):
        parts.append(_table(t, f"table{i}"))
    for name, text in folder.texts:
        parts.append(f"<h3>{html.escape(name)}</h3><pre>{html.escape(text)}</pre>")
    parts.append('<h2 id="settings">Settings and versions</h2>')
    if folder.summary:
        keep = {k: v for k, v in folder.summary.items() if not isinstance(v, int | float)
                or isinstance(v, bool)}
        if keep:
            parts.append("<h3>Run</h3>" + _kv(keep))
    for name, text in folder.settings:
        used = [st.label for st in folder.parts if name in st.settings]
        note = (f'<p class="note">The settings of: {html.escape("; ".join(used))}.</p>'
                if len(folder.parts) > 1 and used else "")
        parts.append(f"<h3>{html.escape(name)}</h3>{note}<pre>{html.escape(text)}</pre>")
    if not folder.settings:
        parts.append('<p class="note">The folder has no settings file.</p>')
    parts.append(f'<h3>Versions</h3><p class="note">{html.escape(folder.versions_from)}.'
                 f"</p>{_kv(folder.versions)}")
    parts.append("<h3>Files</h3>" + "".join(
        f'<p class="note files">{html.escape(n)}.</p>' for n in folder.notes) if folder.notes
        else '<h3>Files</h3><p class="note files">Every file read matches the size and '
        "SHA-256 etnav recorded when it wrote it.</p>")
    reruns = folder.reruns or (("", folder.rerun, folder.rerun_from),)
    parts.append('<h2 id="rerun">Rerun</h2>')
    for i, (label, cmd, src) in enumerate(reruns):
        head = f"<h3>{html.escape(label)}</h3>" if len(reruns) > 1 else ""
        pid = "rerun-command" if i == 0 else f"rerun-command-{i}"
        parts.append(f'{head}<p class="note">The command ({html.escape(src)}); stored '
                     "results are reused where the command supports it.</p>"
                     f'<pre id="{pid}" class="rerun">{html.escape(cmd)}</pre>')
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style>"
            f"<script>{get_plotlyjs()}</script></head><body>{''.join(parts)}"
            f'<script type="application/json" id="etnav-data">{_data_json(folder.sources)}'
            "</script></body></html>\n")


def write(text: str, out: str | Path) -> Path:
    """Write the page atomically (a half-written page never replaces an older one)."""
    from .._atomic import atomic_write_text

    p = Path(out)
    atomic_write_text(p, text)
    return p
