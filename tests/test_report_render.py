"""Issue 25, section 3: the report renders what it shows.

* ``summary.md`` is rendered (headings and tables as elements, raw HTML escaped), not
  shown as Markdown source;
* table cells are written by column type (whole numbers as integers, floats to
  significant digits, text as it is) and wide tables scroll in their own box;
* settings files have their short arrays inline (the file as written, and the page),
  and still load to the same settings;
* the fleet animation's axes fit the paths and waypoints (a small margin);
* an interval of one repetition reads ``n/a (1 repetition)`` (page and command line).

The folders are made by the commands on small settings (the scenario of
``tests/test_report.py``, the compare study of ``tests/test_trust_report.py``); the
browser checks run in headless Chromium (the ``browser`` fixture of
``tests/test_report.py``).
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tomli_w
from test_report import MINI, browser  # noqa: F401  (browser: a fixture)
from typer.testing import CliRunner

from etnav.cli import app
from etnav.config import TOML_WIDTH, compact_toml
from etnav.report.html import _cell, column_kind, markdown
from etnav.study.compare_settings import CompareSettings, Method
from etnav.study.settings import SweepSettings
from etnav.study.stages_sweep import StageSweepSettings

runner = CliRunner()

#: A small compare study (as tests/test_trust_report.py's): one law, two triggers.
COMPARE = CompareSettings(
    laws=(Method("efimov", "efimov", {"k1": [2.0, 5.0], "k2_ratio": [1.5],  # type: ignore[arg-type]
                                      "eta_ratio": [1.0]}),),
    triggers=(Method("periodic", "periodic", {"rate_hz": [5.0]}),  # type: ignore[arg-type]
              Method("event", "event", {"alpha": [0.5], "gamma": [1.0]})),  # type: ignore[arg-type]
    distances=(0.5, 2.0, 5.0), headings_deg=(45.0, 135.0), n_heldout=2, seed=1)


def _ok(args: list[object]) -> str:
    r = runner.invoke(app, [str(a) for a in args])
    assert r.exit_code == 0, r.output
    return r.output


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    base = tmp_path_factory.mktemp("render")
    (base / "mini3.toml").write_text(MINI)
    COMPARE.to_toml(base / "compare.toml")
    out: dict[str, object] = {k: base / k for k in ("compare", "fleet", "single", "stages")}
    _ok(["compare", "--out", out["compare"], "--settings", base / "compare.toml",
         "--no-figures", "-q"])
    _ok(["fleet", base / "mini3.toml", "--out", out["fleet"], "-q", "--no-animation"])
    # one repetition: no interval
    out["single_cli"] = _ok(["robustness", "--single", "--distance", "0.5", "--heading",
                             "10,90", "--reps", "1", "--noise-xy", "0,0.01", "--out",
                             out["single"]])
    out["stages_cli"] = _ok(["robustness", base / "mini3.toml", "--noise-xy", "0,0.05",
                             "--reps", "1", "--out", out["stages"]])
    for k in ("compare", "fleet", "single", "stages"):
        _ok(["report", out[k]])
    return out


# --- the cell formatter -----------------------------------------------------------------


def _sig_ok(text: str, v: float, digits: int = 5) -> bool:
    """``text`` is ``v`` to ``digits`` significant digits (half a unit of the last)."""
    unit = 10.0 ** (math.floor(math.log10(abs(v))) - digits + 1)
    return abs(float(text) - v) <= 0.5 * unit * (1 + 1e-9)


def test_cells_are_written_by_column_type() -> None:
    df = pd.DataFrame({"heading_deg": [5.0, 95.0, 175.0], "mean_burst": [4.0, 4.0, 4.0],
                       "n": [1, 2, 30], "m_d": [1.00034, 1.2, 0.98765432],
                       "T": [12.3456789, 1234567.0, 0.000123456], "law": ["efimov", "a b",
                                                                         "x"],
                       "part": [0.5, np.nan, 2.0], "whole": [1.0, np.nan, -3.0]})
    kinds = {c: column_kind(df[c]) for c in df.columns}
    assert kinds == {"heading_deg": "int", "mean_burst": "int", "n": "int", "m_d": "float",
                     "T": "float", "law": "any", "part": "float", "whole": "int"}

    def shown(c: str, i: int) -> str:
        v = df[c].iloc[i]
        return _cell(v.item() if hasattr(v, "item") else v, kinds[c])[0]

    assert [shown("heading_deg", i) for i in range(3)] == ["5", "95", "175"]
    assert shown("mean_burst", 0) == "4"  # not 4.0000
    assert [shown("n", i) for i in range(3)] == ["1", "2", "30"]
    assert shown("m_d", 0) == "1.0003"  # 1.0003 is not 1
    assert shown("m_d", 1) == "1.2"  # no trailing zeros
    for c in ("m_d", "T"):
        for i in range(3):
            assert _sig_ok(shown(c, i), float(df[c].iloc[i])), (c, i, shown(c, i))
    assert [shown("law", i) for i in range(3)] == ["efimov", "a b", "x"]
    assert shown("part", 1) == shown("whole", 1) == "–"
    assert shown("whole", 2) == "-3"
    # the exact value beside the text is the float's repr, whatever is shown
    assert _cell(5.0, "int")[1] == "5.0" and _cell(1.00034, "float")[1] == "1.00034"
    assert _cell(math.nan, "float", "n/a (1 repetition)")[0] == "n/a (1 repetition)"
    assert _cell(True)[0] == "yes" and _cell([0.05, 0.1])[0] == "[0.05, 0.1]"


def test_markdown_is_rendered_safely() -> None:
    text = ("# Title\n\nSome *text* <script>alert(1)</script>\n\n"
            "<img src=x onerror=alert(2)>\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n"
            "[link](javascript:alert(3))\n")
    got = markdown(text)
    assert "<h4>Title</h4>" in got  # under the page's h3 of the file
    assert "<em>text</em>" in got
    assert "<script>" not in got and "&lt;script&gt;" in got
    assert "<img" not in got and "&lt;img" in got
    assert "javascript:" not in got.replace("[link](javascript:alert(3))", "")
    assert re.search(r'<div class="wrap"><table>\s*<thead>\s*<tr>\s*<th>a</th>', got)
    assert "<td>2</td>" in got


# --- the settings files ------------------------------------------------------------------


@pytest.mark.parametrize("settings", [SweepSettings(), CompareSettings(), COMPARE,
                                      StageSweepSettings()], ids=lambda s: type(s).__name__)
def test_settings_files_have_short_arrays_inline_and_load_the_same(settings: object,
                                                                    tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    settings.to_toml(p)  # type: ignore[attr-defined]
    text = p.read_text()
    assert type(settings).from_toml(p) == settings  # type: ignore[attr-defined]
    assert all(len(line) <= TOML_WIDTH for line in text.splitlines())
    # no line holds a lone number: arrays inline, or several values a line
    lone = [x for x in text.splitlines() if re.fullmatch(r"\s+-?[\d.e+-]+,", x)]
    assert lone == []
    # tomli_w's own text (every item a line) holds the same data
    plain = tomli_w.dumps(tomllib.loads(text))
    assert tomllib.loads(plain) == tomllib.loads(text)
    assert len(text.splitlines()) < len(plain.splitlines())


def test_the_default_k1_grid_takes_a_few_lines() -> None:
    grid = SweepSettings().k1
    assert len(grid) == 29
    text = compact_toml(tomli_w.dumps({"grid": {"k1": list(grid), "short": [1.0, 2.0]}}))
    lines = text.splitlines()
    assert "short = [1.0, 2.0]" in lines
    start = lines.index("k1 = [")
    end = lines.index("]", start)
    assert end - start - 1 <= 2  # the 29 values on 2 lines (29 lines before)
    assert tomllib.loads(text)["grid"]["k1"] == list(grid)


def test_compact_toml_keeps_every_kind_of_value() -> None:
    data = {"robots": [{"pose": [0.0, 0.0, 0.0], "waypoints": [[2.0, 0.0], [2.0, 2.0]]}],
            "strings": ["a,", "]b[", 'q"'], "empty": [], "deep": [[[1.0]]],
            "long": [[float(i) for i in range(40)]], "nan": [math.nan, 1.0],
            "tables": [{"a": [1, 2]}, 3]}
    plain = tomli_w.dumps(data)
    text = compact_toml(plain)
    assert tomli_w.dumps(tomllib.loads(text)) == plain  # the same data (NaN too)
    assert "waypoints = [[2.0, 0.0], [2.0, 2.0]]" in text
    assert 'strings = ["a,", "]b[", "q\\""]' in text and "deep = [[[1.0]]]" in text
    # text that is not tomli_w's (comments in an array) or no TOML is left as it is
    hand = "a = [\n    1, # one\n    2,\n]\n"
    assert compact_toml(hand) == hand
    assert compact_toml("a = [\n  1,\n") == "a = [\n  1,\n"


# --- the pages in headless Chromium -------------------------------------------------------


def _open(driver, folder: Path) -> None:  # type: ignore[no-untyped-def]
    driver.get((folder / "report.html").resolve().as_uri())
    driver.execute_script("return document.readyState")


def test_compare_page_renders_its_markdown(browser, made: dict[str, object]) -> None:  # noqa: F811
    folder = made["compare"]
    assert isinstance(folder, Path)
    _open(browser, folder)
    text = browser.execute_script("return document.body.innerText")
    raw = [x for x in text.splitlines() if x.lstrip().startswith("#") or "|---" in x
           or x.lstrip().startswith("|")]
    assert raw == []
    md = (folder / "summary.md").read_text()
    heads = [x.lstrip("#").strip() for x in md.splitlines() if x.startswith("#")]
    got = browser.execute_script(
        "return Array.from(document.querySelectorAll('div.md h4, div.md h5'))"
        ".map(h => h.textContent)")
    assert got == heads and len(heads) >= 3
    tables = browser.execute_script(
        "return Array.from(document.querySelectorAll('div.md table')).map(t => ["
        "Array.from(t.querySelectorAll('th')).map(c => c.textContent),"
        "t.querySelectorAll('tbody tr').length,"
        "getComputedStyle(t.parentElement).overflowX])")
    rows = [x for x in md.splitlines() if x.startswith("| ") and "---" not in x]
    header = [c.strip() for c in rows[0].strip("|").split("|")]
    assert len(tables) == len([x for x in md.splitlines() if x.startswith("|---")]) >= 2
    for th, n, overflow in tables:
        assert th == header and n >= 1 and overflow == "auto"
    assert sum(n for _, n, _ in tables) == len(rows) - len(tables)


def test_page_tables_write_numbers_by_type(browser, made: dict[str, object]) -> None:  # noqa: F811
    folder = made["compare"]
    assert isinstance(folder, Path)
    _open(browser, folder)
    df = pd.read_csv(folder / "compare.csv")
    cells = browser.execute_script(
        "return Array.from(document.querySelectorAll('td[data-src=\"compare.csv\"]')).map("
        "td => [td.dataset.row, td.dataset.col, td.textContent])")
    assert len(cells) == df.size
    whole = {c for c in df.columns if pd.api.types.is_numeric_dtype(df[c])
             and not pd.api.types.is_bool_dtype(df[c])
             and np.all(df[c].dropna() == np.round(df[c].dropna()))}
    assert {"heading_deg", "condition"} <= whole
    for row, col, text in cells:
        v = df[col].iloc[int(row)]
        if isinstance(v, float) and math.isnan(v):
            assert text == "–"
        elif col in whole:
            assert text == str(int(v)), (col, text)  # 45, not 45.0000
        elif isinstance(v, float | np.floating):
            assert _sig_ok(text, float(v)) and not re.search(r"\.\d*0$", text), (col, text)
        elif isinstance(v, bool | np.bool_):
            assert text == ("yes" if v else "no")
        else:
            assert text == str(v)
    # a wide table scrolls in its own box, the page does not
    box = browser.execute_script(
        "const t = document.getElementById('table0'); const w = t.parentElement;"
        "return [getComputedStyle(w).overflowX, t.scrollWidth > w.clientWidth,"
        "document.documentElement.scrollWidth <= window.innerWidth]")
    assert box == ["auto", True, True]


def test_settings_in_the_page_have_inline_arrays(browser, made: dict[str, object]) -> None:  # noqa: F811
    folder = made["compare"]
    assert isinstance(folder, Path)
    file = (folder / "settings.toml").read_text()
    assert CompareSettings.from_toml(folder / "settings.toml") == COMPARE
    assert "distances = [0.5, 2.0, 5.0]" in file and "k1 = [2.0, 5.0]" in file
    _open(browser, folder)
    pre = browser.execute_script(
        "const h = Array.from(document.querySelectorAll('h3')).find("
        "h => h.textContent === 'settings.toml'); let e = h.nextElementSibling;"
        "while (e.tagName !== 'PRE') e = e.nextElementSibling; return e.textContent")
    assert pre.strip() == file.strip()
    assert "headings_deg = [45.0, 135.0]" in pre.splitlines()


def test_fleet_animation_fits_the_paths(browser, made: dict[str, object]) -> None:  # noqa: F811
    folder = made["fleet"]
    assert isinstance(folder, Path)
    ticks = pd.read_parquet(folder / "mini3_event_ticks.parquet")
    legs = pd.read_parquet(folder / "mini3_event_legs.parquet")
    x = np.concatenate([ticks.x, legs.wx])
    y = np.concatenate([ticks.y, legs.wy])
    pad = 0.05 * max(np.ptp(x), np.ptp(y), 1.0)
    _open(browser, folder)
    for fig in ("fig0", "fig1"):  # the animation, the paths
        xr, yr = browser.execute_script(
            f"const g = document.getElementById('{fig}');"
            "return [g._fullLayout.xaxis.range, g._fullLayout.yaxis.range]")
        for r, v in ((xr, x), (yr, y)):
            assert v.min() - pad - 1e-9 <= r[0] <= v.min(), (fig, r, v.min())
            assert v.max() <= r[1] <= v.max() + pad + 1e-9, (fig, r, v.max())
        # one metre the same length on both axes (the plot area shrinks, not the range)
        px = browser.execute_script(
            f"const l = document.getElementById('{fig}')._fullLayout;"
            "return [l.xaxis._length / (l.xaxis.range[1] - l.xaxis.range[0]),"
            "l.yaxis._length / (l.yaxis.range[1] - l.yaxis.range[0])]")
        assert px[0] == pytest.approx(px[1], rel=0.02)


@pytest.mark.parametrize("kind", ["single", "stages"])
def test_one_repetition_reads_na(browser, made: dict[str, object], kind: str) -> None:  # noqa: F811
    folder = made[kind]
    assert isinstance(folder, Path)
    cli = made[f"{kind}_cli"]
    assert isinstance(cli, str)
    assert "nan" not in cli and "n/a (1 repetition)" in cli and "1 repetition)" in cli
    assert "repetitions)" not in cli.splitlines()[-1]
    _open(browser, folder)
    text = browser.execute_script("return document.body.innerText")
    assert "1 repetitions" not in text and "nan" not in text.lower().split()
    cells = browser.execute_script(
        "return Array.from(document.querySelectorAll('td[data-src]')).map("
        "td => [td.dataset.col, td.dataset.value, td.textContent])")
    bounds = [c for c in cells if c[0].endswith(("_lo", "_hi"))]
    assert bounds and all(v == "NaN" and t == "n/a (1 repetition)" for _, v, t in bounds)
    assert "the mean over 1 repetition " in text
