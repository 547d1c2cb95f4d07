"""Tests of ``etnav report`` (etnav.report): the kinds of folder, the page's numbers
against the files, and -- in a real headless Chromium driven by Selenium -- that the page
loads offline with no console error, every figure renders, and the numbers the browser
shows are the files' numbers.

The folders are made by the commands themselves (small settings: a 3-robot scenario,
a 3 x 3 sweep), and a synthetic ``compare`` folder of the shape ``etnav compare --out``
writes (``compare.csv``, ``summary.md``).
"""

from __future__ import annotations

import json
import math
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from etnav.cli import app
from etnav.report import make_report
from etnav.report.read import PAPER_TABLE1, detect_kind, read_folder
from etnav.study import table1 as t1
from etnav.study.settings import SweepSettings

MINI = """name = "mini3"
description = "3 robots, 2 waypoints each (a test scenario)"
seed = 7
eps = 0.1

[trigger]
kind = "event"
alpha = 0.9
gamma = 100.0
rate_hz = 5.0

[network]
watchdog = 0.5

[network.downlink]
delay = 0.02
loss = 0.05

[network.uplink]
delay = 0.02
loss = 0.05

[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 0.0], [2.0, 2.0]]

[[robots]]
pose = [0.0, 1.0, 1.0]
waypoints = [[1.0, 2.0], [3.0, 3.0]]

[[robots]]
pose = [3.0, 0.0, 3.0]
waypoints = [[1.0, -1.0], [0.0, 1.0]]
"""

SMALL = SweepSettings(distances=(0.5, 2.0, 5.0), headings_deg=(5.0, 95.0, 175.0),
                      k1=(2.0, 6.0), k2_ratio=(1.0, 2.0), eta_ratio=(1.0, 2.0),
                      alpha=(0.5, 1.0), gamma=(1.0, 10.0))

runner = CliRunner()


def _ok(args: list[str]) -> str:
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    return r.output


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("report")
    (base / "mini3.toml").write_text(MINI)
    SMALL.to_toml(base / "small.toml")
    out = {k: base / k for k in ("reproduce", "fleet", "robustness", "compare")}
    _ok(["reproduce", "--out", str(out["reproduce"]), "--settings", str(base / "small.toml"),
         "-q"])
    _ok(["fleet", str(base / "mini3.toml"), "--out", str(out["fleet"]), "--quiet",
         "--no-animation"])
    _ok(["robustness", str(base / "mini3.toml"), "--loss", "0,0.3", "--net-delay", "0,0.1",
         "--out", str(out["robustness"]), "--quiet"])
    # the shape of `etnav compare --out` (issue 10): one row per law x trigger x priority x
    # condition, and summary.md
    rng = np.random.default_rng(3)
    rows = [{"law": law, "trigger": trig, "priority": pr, "d": d, "heading_deg": h,
             "T": float(rng.uniform(2, 20)), "s": float(rng.uniform(0.5, 6)),
             "m_s": float(rng.uniform(0.3, 1)), "m_d": float(rng.uniform(1, 1.2)),
             "m_h": float(rng.uniform(0.1, 1)), "commands_per_s": float(rng.uniform(1, 5)),
             "reports_per_s": float(rng.uniform(1, 5))}
            for law in ("efimov", "aicardi") for trig in ("periodic", "event")
            for pr in ("speed", "distance") for d in (0.5, 2.0) for h in (5.0, 95.0)]
    out["compare"].mkdir()
    pd.DataFrame(rows).to_csv(out["compare"] / "compare.csv", index=False)
    (out["compare"] / "summary.md").write_text("| law | trigger |\n| --- | --- |\n"
                                                "| efimov | event |\n")
    for k, p in out.items():
        _ok(["report", str(p)])
        assert (p / "report.html").is_file(), k
    return out


# --- the page's numbers, read from the HTML (no browser needed) ---------------------------


class _Cells(HTMLParser):
    """Every ``<td data-src=...>`` of a page: ``(src, row, col, value, text)``."""

    def __init__(self) -> None:
        super().__init__()
        self.cells: list[list[str]] = []
        self.links: list[str] = []  # every src= and href= of the page's elements
        self._open: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        self.links += [v or "" for k, v in attrs if k in ("src", "href")]
        if tag == "td" and "data-src" in a:
            self._open = [a["data-src"] or "", a["data-row"] or "", a["data-col"] or "",
                          a["data-value"] or "", ""]

    def handle_data(self, data: str) -> None:
        if self._open is not None:
            self._open[4] += data

    def handle_endtag(self, tag: str) -> None:
        if tag == "td" and self._open is not None:
            self.cells.append(self._open)
            self._open = None


def _source(folder: Path, src: str) -> pd.DataFrame | dict:
    """The file a cell names, read independently of etnav.report."""
    if src == PAPER_TABLE1:
        return t1.paper_table1()
    p = folder / src
    if src.endswith(".csv"):
        return pd.read_csv(p)
    if src.endswith(".parquet"):
        return pd.read_parquet(p)
    return json.loads(p.read_text())


def check_cells(folder: Path, cells: list[list[str]]) -> int:
    """Assert each cell's exact value and shown text equal its file's; return the count.

    A cell of ``<name>_summary.json`` is the row's ``value`` of that quantity (the row's
    ``quantity`` cell names it).
    """
    sources: dict[str, object] = {}
    quantity: dict[tuple[str, str], str] = {}
    for src, row, col, value, _ in cells:
        if src.endswith(".json") and col == "quantity":
            quantity[(src, row)] = value
    n = 0
    for src, row, col, value, text in cells:
        if int(row) < 0:  # a row the paper lacks: shown empty
            assert value == "" and text == ""
            continue
        if src not in sources:
            sources[src] = _source(folder, src)
        s = sources[src]
        if isinstance(s, dict):
            if col == "quantity":
                continue
            truth = s[quantity[(src, row)]]
        else:
            truth = s[col].iloc[int(row)]
            truth = truth.item() if hasattr(truth, "item") else truth
        if isinstance(truth, bool):
            assert value == str(truth)
        elif isinstance(truth, float) and math.isnan(truth):
            assert value == "NaN" and text == "–"
        elif isinstance(truth, int | float):
            assert float(value) == truth, (src, row, col)  # exact: repr round-trips
            shown = float(text)  # 4 decimals, or 4 significant digits
            assert abs(shown - truth) <= max(5.001e-5, 5.001e-4 * abs(truth)), (src, col, text)
        else:
            assert value == str(truth) and text == str(truth)
        n += 1
    return n


@pytest.mark.parametrize("kind", ["reproduce", "fleet", "robustness", "compare"])
def test_kind_is_found_and_numbers_equal_the_files(folders: dict[str, Path], kind: str) -> None:
    folder = folders[kind]
    assert detect_kind(folder) == kind
    text = (folder / "report.html").read_text()
    p = _Cells()
    p.feed(text)
    # self-contained: plotly.js embedded, nothing fetched (links only within the page)
    assert p.links and all(u.startswith("#") for u in p.links), p.links
    assert len(text) > 3_000_000  # plotly.js (about 3.5 MB) is in the page
    n = check_cells(folder, p.cells)
    assert n > 20


def test_table1_has_the_papers_value_beside_ours(folders: dict[str, Path]) -> None:
    f = read_folder(folders["reproduce"])
    tbl = f.tables[0].frame
    paper = t1.paper_table1()
    ours = pd.read_csv(folders["reproduce"] / "table1.csv")
    assert len(tbl) == len(ours) == 12
    for i in range(len(tbl)):
        key = (paper.d_m == tbl.d_m[i]) & (paper.priority == tbl.priority[i]) & (
            paper.controller == tbl.controller[i])
        assert tbl["m_s_175 paper"][i] == paper.m_s_175[key].item()
        assert tbl["m_s_175 ours"][i] == ours.m_s_175[i]
    # the sweep's settings and the rerun command are in the page
    page = (folders["reproduce"] / "report.html").read_text()
    assert "[conditions]" in page and "etnav reproduce --out" in page


def test_fleet_folder_records_ticks_manifest_and_scenario(folders: dict[str, Path]) -> None:
    d = folders["fleet"]
    ticks = pd.read_parquet(d / "mini3_event_ticks.parquet")
    robots = pd.read_parquet(d / "mini3_event_robots.parquet")
    start = ticks[ticks.t == 0].sort_values("robot")
    np.testing.assert_array_equal(start[["x", "y", "theta"]].to_numpy(),
                                  robots[["x0", "y0", "theta0"]].to_numpy())
    h = 1.0 / 5.0  # the scenario's rate
    t = np.sort(ticks.t.unique())
    np.testing.assert_allclose(np.diff(t), h, rtol=1e-12)
    man = json.loads((d / "manifest.json").read_text())
    assert man["command"] == "fleet" and man["versions"]["etnav"]
    assert man["rerun"][:2] == ["etnav", "fleet"] and "--out" in man["rerun"]
    assert (d / "mini3_scenario.toml").read_text() == MINI
    f = read_folder(d)
    assert f.rerun_from == "manifest.json" and "mini3_scenario.toml" in f.rerun


def test_not_an_output_folder_is_an_error(tmp_path: Path) -> None:
    r = runner.invoke(app, ["report", str(tmp_path)])
    assert r.exit_code == 2
    assert "an output folder of etnav reproduce" in r.output
    r = runner.invoke(app, ["report", str(tmp_path / "missing")])
    assert r.exit_code == 2 and "an existing folder" in r.output


def test_bad_out_is_an_error(folders: dict[str, Path], tmp_path: Path) -> None:
    r = runner.invoke(app, ["report", str(folders["compare"]), "--out", str(tmp_path / "a.txt")])
    assert r.exit_code == 2 and ".html" in r.output
    r = runner.invoke(app, ["report", str(folders["compare"]), "--out",
                            str(tmp_path / "no" / "a.html")])
    assert r.exit_code == 2 and "does not exist" in r.output


def test_make_report_to_another_file(folders: dict[str, Path], tmp_path: Path) -> None:
    p = make_report(folders["compare"], tmp_path / "c.html")
    assert p == tmp_path / "c.html"
    text = p.read_text()
    assert "Methods compared" in text and "summary.md" in text


# --- the page in a real headless browser ----------------------------------------------------


def _browser_binaries() -> tuple[str, str]:
    """Chromium and its driver, or a skip naming the one that is missing."""
    chrome = next((p for p in map(shutil.which, ("chromium", "chromium-browser",
                                                 "google-chrome")) if p), None)
    driver = shutil.which("chromedriver") or (
        "/usr/bin/chromedriver" if Path("/usr/bin/chromedriver").exists() else None)
    if chrome is None:
        pytest.skip("browser test needs chromium (apt-get install chromium chromium-driver): "
                    "no chromium, chromium-browser or google-chrome on PATH")
    if driver is None:
        pytest.skip("browser test needs chromedriver (apt-get install chromium-driver): "
                    "not found on PATH or at /usr/bin/chromedriver")
    return chrome, driver


@pytest.fixture(scope="module")
def browser():  # type: ignore[no-untyped-def]
    chrome, driver = _browser_binaries()
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    o = Options()
    o.binary_location = chrome
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1300,1000",
              # offline: every host name fails to resolve and any proxy use fails, so a
              # page that fetched anything would log a network error
              "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9",
              "--disable-background-networking", "--no-first-run"):
        o.add_argument(a)
    o.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    d = webdriver.Chrome(service=Service(driver), options=o)
    d.set_page_load_timeout(120)
    yield d
    d.quit()


_JS_CELLS = """return Array.from(document.querySelectorAll('td[data-src]')).map(
  td => [td.dataset.src, td.dataset.row, td.dataset.col, td.dataset.value, td.textContent]);"""


@pytest.mark.parametrize("kind", ["reproduce", "fleet", "robustness", "compare"])
def test_page_in_headless_chromium(browser, folders: dict[str, Path], kind: str) -> None:  # type: ignore[no-untyped-def]
    import io

    from PIL import Image

    folder = folders[kind]
    browser.get((folder / "report.html").resolve().as_uri())
    browser.execute_script("return document.readyState")
    log = browser.get_log("browser")
    bad = [e for e in log if e["level"] in ("SEVERE", "WARNING")]
    assert bad == [], bad
    # nothing but the page itself was loaded
    urls = browser.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)")
    assert [u for u in urls if not u.startswith(("file:", "data:", "blob:"))] == []
    divs = browser.find_elements("css selector", "div.plotly-graph-div")
    assert len(divs) >= 1
    for div in divs:
        browser.execute_script("arguments[0].scrollIntoView()", div)
        size = browser.execute_script(
            "const s = arguments[0].querySelector('svg.main-svg');"
            "if (!s) return null; const r = s.getBoundingClientRect();"
            "return [r.width, r.height, arguments[0].querySelectorAll('path.point, "
            "path.js-line').length];", div)
        assert size is not None, div.get_attribute("id")
        assert size[0] > 200 and size[1] > 200 and size[2] > 0, size
        img = np.asarray(Image.open(io.BytesIO(div.screenshot_as_png)).convert("L"), float)
        assert img.std() > 5.0  # not blank: axes, lines, markers on white
        assert np.mean(img < 200) > 0.005  # some ink
    n = check_cells(folder, browser.execute_script(_JS_CELLS))
    assert n > 20
    if kind == "fleet":  # the animation has its frames, and a frame moves the robots
        frames = browser.execute_script("return document.getElementById('fig0')"
                                        "._transitionData._frames.length")
        ticks = pd.read_parquet(folder / "mini3_event_ticks.parquet")
        k = ticks.t.nunique()
        assert frames == len(range(0, k, math.ceil(k / 120)))  # evenly spaced ticks
        before = browser.execute_script("return Array.from(document.getElementById('fig0')"
                                        "._fullData[2].x)")
        browser.execute_script("const d = document.getElementById('fig0');"
                               "Plotly.animate(d, [d._transitionData._frames[40].name], "
                               "{frame: {duration: 0, redraw: true}, mode: 'immediate'});")
        after = browser.execute_script("return Array.from(document.getElementById('fig0')"
                                       "._fullData[2].x)")
        assert len(before) == len(after) == 3 and before != after
        assert browser.get_log("browser") == []


def test_an_older_fleet_folder_without_ticks_or_manifest(folders: dict[str, Path],
                                                          tmp_path: Path) -> None:
    # a folder of etnav 0.1.1's fleet --out: no tick poses, no manifest, no scenario copy
    old = tmp_path / "old"
    shutil.copytree(folders["fleet"], old)
    for name in ("mini3_event_ticks.parquet", "manifest.json", "mini3_scenario.toml",
                 "report.html"):
        (old / name).unlink()
    text = make_report(old).read_text()
    assert "<h3>Animation</h3>" not in text and "<h3>Robots</h3>" in text
    assert "Not recorded in this folder" in text
    assert "etnav fleet mini3 --out" in text  # rebuilt from the summary
    p = _Cells()
    p.feed(text)
    assert check_cells(old, p.cells) > 20


def test_fleet_paths_draw_the_scenarios_map(tmp_path: Path) -> None:
    """A fleet folder of a world scenario: the paths figure has the map's occupied cells
    under the paths (from the scenario copy), a plain scenario's has none."""
    from etnav.fleet.scenario import load_scenario
    from etnav.report.figures import figures

    out = tmp_path / "corridor"
    res = CliRunner().invoke(app, ["fleet", "corridor", "--out", str(out), "--no-compare",
                                   "--no-animation", "--quiet"])
    assert res.exit_code == 0, res.output
    paths = next(f for f in figures(read_folder(out)) if f[0] == "Paths")
    maps = [t for t in paths[2].data if t.type == "heatmap"]
    assert len(maps) == 1 and "map" in paths[1]
    z = np.asarray(maps[0].z)
    grid = load_scenario("corridor").world.grid
    # the door walls, block by block: a block is dark where any of its cells is occupied
    assert z.sum() > 0 and z.max() == 1
    k = round(maps[0].dx / grid.resolution)
    blocks = (grid.state == 100)[: z.shape[0] * k, : z.shape[1] * k].reshape(
        z.shape[0], k, z.shape[1], k).any(axis=(1, 3))
    assert np.array_equal(z.astype(bool), blocks)
    (out / "corridor_scenario.toml").unlink()  # no copy: drawn without the map
    paths = next(f for f in figures(read_folder(out)) if f[0] == "Paths")
    assert not [t for t in paths[2].data if t.type == "heatmap"]
