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

from ..config import compact_toml
from .read import Folder, Table

__all__ = ["DIGITS", "column_kind", "markdown", "page"]

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0 auto;
max-width:1250px;padding:0 24px 60px;color:#222;line-height:1.45}
h1{margin-top:28px}h2{border-bottom:1px solid #ddd;padding-bottom:4px;margin-top:36px}
table{border-collapse:collapse;font-size:13px;margin:8px 0}
th,td{border:1px solid #ddd;padding:3px 7px;text-align:right;white-space:nowrap}
th{background:#f4f4f4;position:sticky;top:0}td.t{text-align:left}
td.paper{background:#f7f9ff;color:#335}.wrap{overflow:auto;max-height:520px;max-width:100%}
.md .wrap{max-height:none}.md td,.md th{text-align:left}
pre{background:#f6f6f6;padding:10px;overflow:auto;font-size:12.5px}
.note{color:#555;font-size:14px}.fig{margin:10px 0 28px}
nav a{margin-right:14px}code{background:#f1f1f1;padding:1px 4px}
"""


def _plain_value(v: Any) -> Any:
    """A NumPy scalar or array as Python's (an array, as a parquet list cell: a list)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v.item() if hasattr(v, "item") else v


#: Significant digits of a float cell (1.0003 is not 1; the exact value is data-value).
DIGITS = 5


def column_kind(col: pd.Series) -> str:
    """How a column's numbers are written: ``"int"`` for an integer column, or a float
    column whose values are all whole numbers (a heading of 5.0 deg shows ``5``),
    ``"float"`` for the other float columns, ``"any"`` for the rest (each cell by its
    own type: text as it is)."""
    if pd.api.types.is_bool_dtype(col):
        return "any"
    if pd.api.types.is_integer_dtype(col):
        return "int"
    if pd.api.types.is_float_dtype(col):
        x = col.to_numpy(dtype=np.float64)
        x = x[np.isfinite(x)]
        whole = x.size > 0 and bool(np.all(x == np.round(x))) and bool(np.all(np.abs(x) < 1e15))
        return "int" if whole else "float"
    return "any"


def _cell(v: Any, kind: str = "any", missing: str = "–") -> tuple[str, str, bool]:
    """``(shown text, exact value, is text)`` of a cell of a column of ``kind``
    (:func:`column_kind`); a missing value shows ``missing``. A list (a (u1, u2) pair of
    the studies over the stages) shows ``[0.05, 0.1]``, its exact value the JSON list."""
    if isinstance(v, list | tuple):
        items = [float(x) for x in v]
        return ("[" + ", ".join(f"{x:.4g}" for x in items) + "]",
                json.dumps([x if math.isfinite(x) else None for x in items]), True)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return missing, "NaN", missing != "–"
    if isinstance(v, bool):
        return ("yes" if v else "no"), str(v), True
    if isinstance(v, int):
        return str(v), str(v), False
    if isinstance(v, float):
        if kind == "int" and math.isfinite(v):
            return str(int(v)), repr(v), False
        return f"{v:.{DIGITS}g}", repr(v), False
    return str(v), str(v), True


def _table(t: Table, tid: str) -> str:
    df = t.frame
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    kinds = {c: column_kind(df[c]) for c in df.columns}
    body = []
    for i in range(len(df)):
        cells = []
        for c in df.columns:
            src, scol = t.origin[c]
            row = t.rows[src][i]
            v = _plain_value(df[c].iloc[i])
            shown, exact, text = _cell(v, kinds[c], t.missing.get(c, "–"))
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


def markdown(text: str) -> str:
    """The HTML of a Markdown file of the folder (``summary.md``): CommonMark with tables,
    raw HTML in it escaped (the text comes from a file), headings moved down three levels
    to sit under the file's own ``<h3>``, each table in a box that scrolls sideways."""
    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    tokens = md.parse(text)
    for tok in tokens:
        if tok.type in ("heading_open", "heading_close"):
            tok.tag = f"h{min(6, int(tok.tag[1]) + 3)}"
    md.add_render_rule("table_open", lambda *_: '<div class="wrap"><table>\n')
    md.add_render_rule("table_close", lambda *_: "</table></div>\n")
    return md.renderer.render(tokens, md.options, {})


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
    for name, text in folder.texts:  # summary.md
        parts.append(f'<h3>{html.escape(name)}</h3><div class="md">{markdown(text)}</div>')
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
        shown = compact_toml(text)  # a file of an older etnav: one array item a line
        if shown != text:
            note += ('<p class="note">Shown with its arrays written inline (the same '
                     "settings as the file).</p>")
        parts.append(f"<h3>{html.escape(name)}</h3>{note}<pre>{html.escape(shown)}</pre>")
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
