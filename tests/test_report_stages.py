"""``etnav report`` of the robustness studies over the stages: the fleet study
(``etnav robustness SCENARIO --noise-xy ...``), the single-robot study (``--single``)
and a folder holding the loss x delay study beside the fleet study over the stages.

The folders are made by the commands themselves (a 2-robot scenario, 2 repetitions,
2 values an axis). Checked: the kinds found; every table cell and the embedded data
equal the parquet files (read by pandas here); each figure draws, per swept axis, the
table's means and intervals; the rerun commands in the page (from the run file, from
settings.toml, or rebuilt from the table) rerun to the same table, key for key; and,
in a headless Chromium (skipped, naming the binary, where there is none), that the
pages render and the browser's numbers are the files'.
"""

from __future__ import annotations

import html
import json
import math
import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scenarios import TINY
from test_report import _JS_CELLS, _Cells, browser  # noqa: F401  (browser: a fixture)
from typer.testing import CliRunner

from etnav.cli import app
from etnav.report.figures import figures
from etnav.report.read import detect_kind, detect_kinds, read_folder

runner = CliRunner()


#: The table file of each folder's study over the stages.
TABLE = {"stages": "tiny_robustness_stages.parquet", "single": "single_robustness.parquet",
         "mixed": "tiny_robustness_stages.parquet"}
SINGLE_AXES = ("noise_xy", "noise_theta", "p_drop", "delay", "disturbance", "slip")
FLEET_AXES = ("loss", "delay", "noise_xy", "noise_theta", "p_drop", "tau", "disturbance",
              "slip")
SINGLE_METRICS = ("converged", "T", "m_s", "m_d", "m_h", "messages_per_s")
FLEET_METRICS = ("completed_fraction", "time_s", "mean_mission_s", "messages", "updates",
                 "messages_per_robot_s", "watchdog_stops")


def _ok(args: list[str]) -> str:
    r = runner.invoke(app, [str(a) for a in args])
    assert r.exit_code == 0, r.output
    return r.output


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("report_stages")
    sc = base / "tiny.toml"
    sc.write_text(TINY)
    out = {k: base / k for k in ("stages", "single", "mixed")}
    # the fleet study over the stages, the links swept too (2 triggers x 2 observers x 2
    # loss rates x 2 noise levels, 2 repetitions)
    _ok(["robustness", sc, "--noise-xy", "0,0.05", "--loss", "0,0.2", "--observer",
         "none,ekf", "--reps", "2", "--out", out["stages"], "-q"])
    # the single-robot study with a pair axis (disturbance) and two distances
    _ok(["robustness", "--noise-xy", "0,0.05", "--disturbance", "0", "--disturbance",
         "0.05,0.1", "--method", "efimov/event/ekf", "--method", "efimov/periodic/none",
         "--reps", "2", "--distance",
         "0.5,2", "--heading", "60", "--seed", "3", "--out", out["single"], "-q"])
    # both fleet studies in one folder (the links left to the scenario in the stages one)
    _ok(["robustness", sc, "--noise-xy", "0,0.05", "--observer", "ekf", "--reps", "2",
         "--out", out["mixed"], "-q"])
    _ok(["robustness", sc, "--loss", "0,0.3", "--net-delay", "0", "--out", out["mixed"], "-q"])
    for p in out.values():
        _ok(["report", p])
    return out


def _page(folder: Path) -> str:
    return (folder / "report.html").read_text()


def _swept(df: pd.DataFrame, axes: tuple[str, ...]) -> list[str]:
    def key(v: object) -> object:
        return tuple(v) if isinstance(v, np.ndarray) else v

    return [a for a in axes if df[a].map(key).nunique(dropna=False) > 1]


# --- kinds ---------------------------------------------------------------------------------


def test_kinds_of_each_folder_and_of_a_mixed_one(folders: dict[str, Path],
                                                 tmp_path: Path) -> None:
    assert detect_kinds(folders["stages"]) == ("robustness_stages",)
    assert detect_kinds(folders["single"]) == ("robustness_single",)
    assert detect_kinds(folders["mixed"]) == ("robustness", "robustness_stages")
    assert detect_kind(folders["mixed"]) == "robustness"
    # all three studies in one folder (they all default to --out robustness)
    three = tmp_path / "three"
    shutil.copytree(folders["mixed"], three)
    for name in ("single_robustness.parquet", "settings.toml"):
        shutil.copy(folders["single"] / name, three / name)
    assert detect_kinds(three) == ("robustness", "robustness_stages", "robustness_single")
    f = read_folder(three)
    assert [k for k, _ in f.studies] == list(detect_kinds(three))
    assert len(f.reruns) == 3 and "--single" in f.reruns[2][1]
    # a loss x delay study of a scenario named "single" has the single study's file name
    # but not its columns
    named = tmp_path / "named"
    named.mkdir()
    shutil.copy(folders["mixed"] / "tiny_robustness.parquet",
                named / "single_robustness.parquet")
    assert detect_kinds(named) == ("robustness",)
    assert read_folder(named).name == "single"


def test_not_a_folder_of_a_study_is_an_error_naming_every_file(tmp_path: Path) -> None:
    (tmp_path / "x.parquet").write_bytes(b"")
    (tmp_path / "single_robustness.jsonl").write_text("")  # not the table
    r = runner.invoke(app, ["report", str(tmp_path)])
    assert r.exit_code == 2
    msg = " ".join(r.output.split())
    assert msg.startswith("error: ") and "an output folder of etnav reproduce" in msg
    for name in ("compare.csv", "table1.csv", "<name>_robustness.parquet",
                 "<name>_robustness_stages.parquet", "single_robustness.parquet",
                 "<name>_summary.json"):
        assert name in msg, name
    r = runner.invoke(app, ["report", str(tmp_path / "missing")])
    assert r.exit_code == 2 and "an existing folder" in r.output
    # a table that is not a parquet file: named, not a traceback
    (tmp_path / "single_robustness.parquet").write_text("junk")
    r = runner.invoke(app, ["report", str(tmp_path)])
    assert r.exit_code == 2 and "single_robustness.parquet" in r.output
    assert "expected a parquet table" in " ".join(r.output.split())


# --- the page's numbers against the files -----------------------------------------------


def check_cells(folder: Path, cells: list[list[str]]) -> set[tuple[str, str]]:
    """Assert each cell's exact value and shown text equal its parquet file's (read by
    pandas here); return the ``(file, column)`` pairs seen."""
    frames: dict[str, pd.DataFrame] = {}
    seen = set()
    for src, row, col, value, text in cells:
        df = frames.setdefault(src, pd.read_parquet(folder / src))
        truth = df[col].iloc[int(row)]
        if isinstance(truth, np.ndarray):  # a (u1, u2) pair
            assert json.loads(value) == truth.tolist(), (src, row, col)
            assert text == "[" + ", ".join(f"{x:.4g}" for x in truth) + "]"
        elif truth is None or (isinstance(truth, float) and math.isnan(truth)):
            assert value == "NaN" and text == "–", (src, row, col)
        elif isinstance(truth, bool | np.bool_):
            assert value == str(bool(truth))
        elif isinstance(truth, int | float | np.integer | np.floating):
            assert float(value) == truth, (src, row, col)  # exact: repr round-trips
            assert abs(float(text) - truth) <= max(5.001e-5, 5.001e-4 * abs(truth)), text
        else:
            assert value == str(truth) and text == str(truth), (src, row, col)
        seen.add((src, col))
    return seen


def _same(a: object, b: object) -> bool:
    """A value of the embedded JSON (``a``) against the parquet's (``b``)."""
    if isinstance(b, np.ndarray):
        return isinstance(a, list) and len(a) == len(b) and all(
            _same(x, y) for x, y in zip(a, b.tolist(), strict=True))
    if b is None or (isinstance(b, float) and math.isnan(b)):
        return a is None
    if isinstance(b, np.generic):
        b = b.item()
    return a == b and isinstance(a, bool) == isinstance(b, bool)


def _eq(a: object, b: float) -> bool:
    """A drawn number (``a``; NaN may arrive as None) equals the table's (``b``)."""
    if math.isnan(b):
        return a is None or (isinstance(a, float) and math.isnan(a))
    return a == b


@pytest.mark.parametrize("kind", ["stages", "single", "mixed"])
def test_numbers_in_the_page_equal_the_parquet_files(folders: dict[str, Path],
                                                     kind: str) -> None:
    folder = folders[kind]
    text = _page(folder)
    p = _Cells()
    p.feed(text)
    assert p.links and all(u.startswith("#") for u in p.links)  # nothing fetched
    seen = check_cells(folder, p.cells)
    df = pd.read_parquet(folder / TABLE[kind])
    metrics = SINGLE_METRICS if kind == "single" else FLEET_METRICS
    for m in metrics:  # a mean and its interval for every metric
        for c in (m, f"{m}_lo", f"{m}_hi"):
            assert (TABLE[kind], c) in seen, c
    rows = {int(r) for s, r, *_ in p.cells if s == TABLE[kind]}
    assert rows == set(range(len(df)))  # every cell of the study
    for a in _swept(df, SINGLE_AXES if kind == "single" else FLEET_AXES):
        assert (TABLE[kind], a) in seen
    # the embedded data: every source, every value
    blob = json.loads(re.search(r'<script type="application/json" id="etnav-data">(.*?)'
                                r"</script>", text, re.S).group(1))
    names = {TABLE[kind]} | ({"tiny_robustness.parquet"} if kind == "mixed" else set())
    assert set(blob) == names
    for name in names:
        src = pd.read_parquet(folder / name)
        assert blob[name]["columns"] == list(src.columns)
        assert len(blob[name]["data"]) == len(src)
        for got, want in zip(blob[name]["data"], src.itertuples(index=False), strict=True):
            assert all(_same(a, b) for a, b in zip(got, want, strict=True)), (got, want)


def _pair_text(v: object) -> object:
    return ":".join(repr(float(x)) for x in v) if isinstance(v, np.ndarray) else v


def check_figure_traces(df: pd.DataFrame, traces: list[dict], axis: str,
                        metrics: tuple[str, ...]) -> tuple[int, int]:
    """Assert each line of a figure is the table's mean against ``axis`` (the row found
    from the hover data: method, every axis, distance) and each band its interval; return
    the numbers of lines and bands."""
    lines = bands = 0
    by_name = {}
    for t in traces:
        if t.get("fill") == "toself":
            bands += 1
            line = by_name[t["name"].rsplit(" (", 1)[0]]
            x, lo, hi = line
            ok = np.isfinite(lo) & np.isfinite(hi)
            np.testing.assert_array_equal(t["x"], np.concatenate([x[ok], x[ok][::-1]]))
            np.testing.assert_array_equal(t["y"], np.concatenate([hi[ok], lo[ok][::-1]]))
            continue
        lines += 1
        names = re.findall(r"(\w+) = %\{customdata\[(\d+)\]", t["hovertemplate"])
        cols = [n for n, _ in names]
        m = cols[-4]
        assert m in metrics and cols[-3:] == [f"{m}_lo", f"{m}_hi", f"{m}_n"]
        xs, los, his = [], [], []
        for i, cd in enumerate(t["customdata"]):
            got = dict(zip(cols, cd, strict=True))
            sel = df["method"] == got["method"]
            for c in cols[1:-4]:
                if c in df.columns and c in SINGLE_AXES + FLEET_AXES + ("distance",):
                    want = df[c].map(_pair_text)
                    sel &= (want.isna() & (got[c] == "scenario's")) | (want == got[c])
            (r,) = np.flatnonzero(sel.to_numpy())  # exactly one cell
            row = df.iloc[r]
            assert _eq(t["y"][i], row[m]), (t["name"], i, m)
            xv = row[axis]
            assert t["x"][i] == (xv[0] if isinstance(xv, np.ndarray) else xv)
            xs.append(t["x"][i])
            los.append(row[f"{m}_lo"])
            his.append(row[f"{m}_hi"])
        by_name[t["name"]] = (np.array(xs, float), np.array(los, float), np.array(his, float))
    return lines, bands


@pytest.mark.parametrize("kind", ["stages", "single", "mixed"])
def test_one_figure_per_swept_axis_with_the_tables_means_and_intervals(
        folders: dict[str, Path], kind: str) -> None:
    f = read_folder(folders[kind])
    figs = figures(f)
    df = pd.read_parquet(folders[kind] / TABLE[kind])
    axes = _swept(df, SINGLE_AXES if kind == "single" else FLEET_AXES)
    ours = [g for g in figs if "against" in g[0].lower()]
    assert [g[0].rsplit(" ", 1)[1] for g in ours] == axes
    metrics = SINGLE_METRICS if kind == "single" else FLEET_METRICS
    methods = df["method"].nunique()
    panels = 4 * df["distance"].nunique() if kind == "single" else 3
    for (_, caption, fig), axis in zip(ours, axes, strict=True):
        traces = [t.to_plotly_json() for t in fig.data]
        lines, bands = check_figure_traces(df, traces, axis, metrics)
        others = len(df) // (methods * df[axis].map(_pair_text).nunique()
                             * (df["distance"].nunique() if kind == "single" else 1))
        assert lines == methods * others * panels
        assert 0 < bands <= lines
        shown = [t for t in traces if t.get("visible", True) is True and "fill" not in t]
        assert len(shown) == methods * panels  # the other axes at their first values
        for t in traces:  # the hover names every axis of the cell
            if "hovertemplate" in t:
                assert all(f"{a} = " in t["hovertemplate"] for a in
                           (SINGLE_AXES if kind == "single" else FLEET_AXES))
        assert ("legend" in caption) == (others > 1)
    if kind == "mixed":  # the loss x delay study's figure is there too, titled by study
        assert figs[0][0] == "loss x delay study of tiny: Robustness"
        assert ours[0][0] == "study over the stages of tiny: Against noise_xy"


def test_mixed_page_shows_both_studies_and_says_so(folders: dict[str, Path]) -> None:
    text = _page(folders["mixed"])
    assert "This folder holds 2 studies (loss x delay study of tiny; study over the " \
           "stages of tiny)" in text
    assert "<h3>loss x delay study of tiny: Every cell of the sweep</h3>" in text
    assert "<h3>study over the stages of tiny: Every cell of the study over the stages" \
           "</h3>" in text
    f = read_folder(folders["mixed"])
    assert [r[2] for r in f.reruns] == ["manifest.json", "tiny_robustness_stages_run.json"]
    assert "records the same" in f.versions_from
    single = read_folder(folders["single"])
    assert "[axes]" in single.settings[0][1] and single.settings[0][0] == "settings.toml"
    assert single.versions_from.startswith("Not recorded in this folder")
    # the fleet study records no level: read back from the cells, it is the command's 95 %
    for kind, study in (("mixed", "robustness_stages"), ("single", "robustness_single")):
        g = read_folder(folders[kind])
        assert g.facts[study]["level"] == 0.95
        note = g.tables[-1].note
        assert "95 % interval (_lo, _hi)" in note and "Fixed: " in note
        assert "noise_theta = 0.0" in note.split("Fixed: ")[1]


def test_too_many_lines_draw_only_those_at_the_first_values(folders: dict[str, Path],
                                                            monkeypatch) -> None:
    from etnav.report import figures_stages

    monkeypatch.setattr(figures_stages, "MAX_LINES", 3)  # 2 methods x 2 disturbances
    figs = figures(read_folder(folders["single"]))
    df = pd.read_parquet(folders["single"] / TABLE["single"])
    for title, caption, fig in figs:
        assert "Only the lines at the other axes' first values are drawn (2 of 4" in caption
        names = {t.name for t in fig.data if t.fill != "toself"}
        assert len(names) == 2 and all(t.visible is True for t in fig.data)
        axis = title.rsplit(" ", 1)[1]
        lines, _ = check_figure_traces(df, [t.to_plotly_json() for t in fig.data], axis,
                                       SINGLE_METRICS)
        assert lines == 2 * 4 * 2  # methods x metrics x distances


# --- the rerun commands ---------------------------------------------------------------------


def _reruns(text: str) -> list[list[str]]:
    found = re.findall(r'<pre id="rerun-command[-0-9]*" class="rerun">(.*?)</pre>', text, re.S)
    return [shlex.split(html.unescape(c)) for c in found]


def _with_out(words: list[str], out: Path) -> list[str]:
    i = words.index("--out")
    return [*words[1:i + 1], str(out), *words[i + 2:]]  # without "etnav"


def _table_file(words: list[str]) -> str:
    if "--single" in words:
        return "single_robustness.parquet"
    stages = any(w in words for w in ("--noise-xy", "--observer", "--reps"))
    return "tiny_robustness_stages.parquet" if stages else "tiny_robustness.parquet"


@pytest.mark.parametrize("kind", ["stages", "single", "mixed"])
def test_the_rerun_commands_in_the_page_rerun_to_the_same_table(
        folders: dict[str, Path], kind: str, tmp_path: Path) -> None:
    cmds = _reruns(_page(folders[kind]))
    assert len(cmds) == (2 if kind == "mixed" else 1)
    for j, words in enumerate(cmds):
        assert words[:2] == ["etnav", "robustness"]
        assert Path(words[words.index("--out") + 1]) == folders[kind]
        table = _table_file(words)
        old = pd.read_parquet(folders[kind] / table)
        # in a copy of the folder: every cell is reused (nothing recomputed)
        copy = tmp_path / f"copy{j}"
        shutil.copytree(folders[kind], copy)
        jsonl = copy / table.replace(".parquet", ".jsonl")
        before = jsonl.read_text()
        _ok(_with_out(words, copy))
        assert jsonl.read_text() == before
        pd.testing.assert_frame_equal(pd.read_parquet(copy / table), old)
        # in an empty folder: computed again, the same numbers and keys
        fresh = tmp_path / f"fresh{j}"
        _ok(_with_out(words, fresh))
        pd.testing.assert_frame_equal(pd.read_parquet(fresh / table), old)


@pytest.mark.parametrize("kind", ["stages", "mixed"])
def test_a_fleet_folder_without_its_run_file_reruns_from_its_table(
        folders: dict[str, Path], kind: str, tmp_path: Path) -> None:
    old = tmp_path / "old"
    shutil.copytree(folders[kind], old)
    (old / "tiny_robustness_stages_run.json").unlink()
    f = read_folder(old)
    label, cmd, src = f.reruns[-1]
    assert label == "study over the stages of tiny"
    assert src == "rebuilt from the folder's files (no tiny_robustness_stages_run.json)"
    words = shlex.split(cmd)
    assert words[2] == str(old / "tiny_scenario.toml")  # the copy in the folder
    assert ("--loss" in words) == (kind == "stages")  # links left to the scenario: not given
    if kind == "stages":
        assert f.versions_from.startswith("Not recorded in this folder (it has no "
                                          "tiny_robustness_stages_run.json)")
    else:
        assert "the study over the stages of tiny recorded none" in f.versions_from
    fresh = tmp_path / "fresh"
    _ok(_with_out(words, fresh))
    pd.testing.assert_frame_equal(pd.read_parquet(fresh / "tiny_robustness_stages.parquet"),
                                  pd.read_parquet(folders[kind] /
                                                  "tiny_robustness_stages.parquet"))


# --- the pages in a real headless browser -------------------------------------------------

_JS_TRACES = """return Array.from(arguments[0]._fullData).map(t => ({name: t.name,
  x: Array.from(t.x), y: Array.from(t.y), fill: t.fill, visible: t.visible,
  customdata: t.customdata ? Array.from(t.customdata, r => Array.from(r)) : null,
  hovertemplate: t.hovertemplate}));"""


@pytest.mark.parametrize("kind", ["stages", "single", "mixed"])
def test_page_in_headless_chromium(browser, folders: dict[str, Path], kind: str) -> None:  # noqa: F811
    import io

    from PIL import Image

    folder = folders[kind]
    browser.get((folder / "report.html").resolve().as_uri())
    bad = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert bad == [], bad
    urls = browser.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)")
    assert [u for u in urls if not u.startswith(("file:", "data:", "blob:"))] == []
    df = pd.read_parquet(folder / TABLE[kind])
    axes = _swept(df, SINGLE_AXES if kind == "single" else FLEET_AXES)
    divs = browser.find_elements("css selector", "div.plotly-graph-div")
    assert len(divs) == len(axes) + (kind == "mixed")
    metrics = SINGLE_METRICS if kind == "single" else FLEET_METRICS
    for div in divs:
        browser.execute_script("arguments[0].scrollIntoView()", div)
        size = browser.execute_script(
            "const s = arguments[0].querySelector('svg.main-svg');"
            "if (!s) return null; const r = s.getBoundingClientRect();"
            "return [r.width, r.height, arguments[0].querySelectorAll('path.point, "
            "path.js-line').length, arguments[0].querySelectorAll('path.js-fill').length];",
            div)
        assert size is not None and size[0] > 200 and size[1] > 200 and size[2] > 0, size
        img = np.asarray(Image.open(io.BytesIO(div.screenshot_as_png)).convert("L"), float)
        assert img.std() > 5.0 and np.mean(img < 200) > 0.005  # not blank
        title = browser.execute_script("return arguments[0].layout.title.text", div)
        if "against" in title:  # ours: the browser's traces are the table's numbers
            assert size[3] > 0  # bands drawn
            axis = title.rsplit(" ", 1)[1]
            lines, bands = check_figure_traces(df, browser.execute_script(_JS_TRACES, div),
                                               axis, metrics)
            assert lines > 0 and bands > 0
    cells = browser.execute_script(_JS_CELLS)
    assert len(check_cells(folder, cells)) > 20
