"""``etnav report`` of a robustness folder holding several studies of one kind: the
loss x delay study and the fleet study over the stages of two scenarios (``tiny`` and
``tiny2``, written into one ``--out`` folder, as two ``etnav robustness`` runs with the
default ``--out robustness`` do) and the single-robot study.

The folder is made by the commands themselves (2-robot scenarios, 2 values an axis, 2
repetitions). Checked: every study is found, in page order; each has its own tables
(every cell equal to its own parquet file), its own figures (the loss x delay lines and
the stages' lines and bands equal its own file's means and intervals), its own rerun
command naming its own scenario -- ``manifest.json`` is the last loss x delay run's, so
the other's command is rebuilt from its table and scenario copy --, and running each
shown command in a copy of the folder recomputes nothing; a study whose run file or
scenario copy is missing is rebuilt, the others not; the settings files are listed once
each; and, in a headless Chromium (skipped, naming the binary, where there is none),
that the page renders and the browser's numbers are the files'.
"""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import test_report_stages as stage_report
from scenarios import TINY
from test_report import _JS_CELLS, _Cells, browser  # noqa: F401  (browser: a fixture)
from test_report_stages import FLEET_METRICS, SINGLE_METRICS, check_cells
from typer.testing import CliRunner

from etnav.cli import app
from etnav.report.figures import figures
from etnav.report.read import detect_kind, detect_kinds, detect_studies, read_folder

runner = CliRunner()

#: A second scenario: another name, trigger and goal, so its numbers differ from tiny's.
TINY2 = TINY.replace('name = "tiny"', 'name = "tiny2"').replace(
    "alpha = 0.5", "alpha = 0.9").replace("waypoints = [[2.0, 3.0]]", "waypoints = [[3.0, 1.0]]")

LINKS = {"tiny": "tiny_robustness.parquet", "tiny2": "tiny2_robustness.parquet"}
STAGES = {"tiny": "tiny_robustness_stages.parquet", "tiny2": "tiny2_robustness_stages.parquet"}
SINGLE = "single_robustness.parquet"
#: Label, table file and scenario of each study, in page order.
STUDIES = [("loss x delay study of tiny", LINKS["tiny"], "tiny"),
           ("loss x delay study of tiny2", LINKS["tiny2"], "tiny2"),
           ("study over the stages of tiny", STAGES["tiny"], "tiny"),
           ("study over the stages of tiny2", STAGES["tiny2"], "tiny2"),
           ("single-robot study over the stages", SINGLE, None)]


def _ok(args: list[object]) -> str:
    r = runner.invoke(app, [str(a) for a in args])
    assert r.exit_code == 0, r.output
    return r.output


@pytest.fixture(scope="module")
def multi(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("report_multi")
    for name, text in (("tiny", TINY), ("tiny2", TINY2)):
        (base / f"{name}.toml").write_text(text)
    out = base / "robustness"
    # tiny2's loss x delay study last: manifest.json is its record
    for name in ("tiny", "tiny2"):
        _ok(["robustness", base / f"{name}.toml", "--loss", "0,0.3", "--net-delay", "0",
             "--out", out, "-q"])
    for name in ("tiny", "tiny2"):
        _ok(["robustness", base / f"{name}.toml", "--noise-xy", "0,0.05", "--observer", "ekf",
             "--reps", "2", "--out", out, "-q"])
    _ok(["robustness", "--single", "--noise-xy", "0,0.05", "--method", "efimov/periodic/none",
         "--reps", "2", "--distance", "1", "--heading", "60", "--seed", "3", "--out", out,
         "-q"])
    _ok(["report", out])
    return out


def _page(folder: Path) -> str:
    return (folder / "report.html").read_text()


def test_every_study_is_found_in_page_order(multi: Path) -> None:
    assert detect_studies(multi) == tuple(
        (k, multi / f) for k, f in (("robustness", LINKS["tiny"]), ("robustness", LINKS["tiny2"]),
                                    ("robustness_stages", STAGES["tiny"]),
                                    ("robustness_stages", STAGES["tiny2"]),
                                    ("robustness_single", SINGLE)))
    # the kinds keep their meaning: each once, in page order
    assert detect_kinds(multi) == ("robustness", "robustness_stages", "robustness_single")
    assert detect_kind(multi) == "robustness"
    f = read_folder(multi)
    assert [label for _, label in f.studies] == [s[0] for s in STUDIES]
    assert [s.id for s in f.parts] == [
        "robustness:tiny", "robustness:tiny2", "robustness_stages:tiny",
        "robustness_stages:tiny2", "robustness_single"]
    assert set(f.facts) == {"robustness_stages:tiny", "robustness_stages:tiny2",
                            "robustness_single"}
    # every study's frames are in the folder's data, each the one of its own file
    for s, (_, table, _) in zip(f.parts, STUDIES, strict=True):
        (key,) = s.data
        pd.testing.assert_frame_equal(s.data[key], pd.read_parquet(multi / table))
        want = key if s.id == s.kind else f"{s.id}/{key}"
        assert f.data[want] is s.data[key]
    # the two scenarios' studies differ (else the checks below could not tell them apart)
    for files in (LINKS, STAGES):
        a, b = (pd.read_parquet(multi / files[n])["time_s"].to_numpy() for n in files)
        assert a.shape == b.shape and not np.array_equal(a, b)


def _tables(text: str) -> dict[str, list[list[str]]]:
    """Title -> the cells of that table in the page."""
    out = {}
    for title, body in re.findall(r'<h3>([^<]*)</h3>(?:<p class="note">[^<]*</p>)?'
                                  r'<div class="wrap"><table id="table\d+">(.*?)</table>',
                                  text, re.S):
        p = _Cells()
        p.feed(body)
        out[title] = p.cells
    return out


def test_each_study_has_its_own_table_equal_to_its_file(multi: Path) -> None:
    text = _page(multi)
    assert "This folder holds 5 studies (" + "; ".join(s[0] for s in STUDIES) + ")" in text
    assert "<title>etnav robustness: " + " + ".join(s[0] for s in STUDIES) + "</title>" in text
    tables = _tables(text)
    heads = {"robustness": "Every cell of the sweep",
             "robustness_stages": "Every cell of the study over the stages",
             "robustness_single": "Every cell of the single-robot study"}
    kinds = [k for k, _ in detect_studies(multi)]
    assert list(tables) == [f"{label}: {heads[k]}" for (label, _, _), k in
                            zip(STUDIES, kinds, strict=True)]
    for (label, table, _), cells in zip(STUDIES, tables.values(), strict=True):
        assert {c[0] for c in cells} == {table}, label  # its own file, no other
        seen = check_cells(multi, cells)
        df = pd.read_parquet(multi / table)
        assert {int(c[1]) for c in cells} == set(range(len(df)))  # every row
        metrics = ("time_s", "messages_per_robot_s") if table in LINKS.values() else \
            SINGLE_METRICS if table == SINGLE else FLEET_METRICS
        assert all((table, m) in seen for m in metrics)


def _links_lines(df: pd.DataFrame, fig: object) -> int:
    """Assert each line of a loss x delay figure is its file's rows of that trigger and
    delay against the loss rate; return the number of lines."""
    panels = {"x": "time_s", "x2": "messages_per_robot_s", "x3": "completed_fraction"}
    df = df.assign(completed_fraction=df["completed"] / df["robots"])
    n = 0
    for t in fig.data:  # type: ignore[attr-defined]
        trig, delay = re.fullmatch(r"(\w+), delay ([0-9.]+) ms", t.name).groups()
        sel = df[(df["trigger"] == trig) & (df["delay"] * 1000 == float(delay))]
        sel = sel.sort_values("loss")
        np.testing.assert_array_equal(t.x, sel["loss"].to_numpy())
        np.testing.assert_array_equal(t.y, sel[panels[t.xaxis]].to_numpy())
        n += 1
    return n


def test_each_study_draws_its_own_figures(multi: Path) -> None:
    figs = figures(read_folder(multi))
    assert [g[0] for g in figs] == [
        "loss x delay study of tiny: Robustness", "loss x delay study of tiny2: Robustness",
        "study over the stages of tiny: Against noise_xy",
        "study over the stages of tiny2: Against noise_xy",
        "single-robot study over the stages: Against noise_xy"]
    for name, (_, _, fig) in zip(("tiny", "tiny2"), figs[:2], strict=True):
        df = pd.read_parquet(multi / LINKS[name])
        assert fig.layout.title.text == f"{name}: robustness to loss and delay"
        assert _links_lines(df, fig) == 3 * df["trigger"].nunique() * df["delay"].nunique()
    for name, (_, _, fig) in zip(("tiny", "tiny2"), figs[2:4], strict=True):
        df = pd.read_parquet(multi / STAGES[name])
        assert fig.layout.title.text == f"{name}: robustness against noise_xy"
        lines, bands = stage_report.check_figure_traces(df, [t.to_plotly_json() for t in fig.data],
                                           "noise_xy", FLEET_METRICS)
        assert lines == df["method"].nunique() * 3 and 0 < bands <= lines
    df = pd.read_parquet(multi / SINGLE)
    lines, _ = stage_report.check_figure_traces(df, [t.to_plotly_json() for t in figs[4][2].data],
                                   "noise_xy", SINGLE_METRICS)
    assert lines == df["method"].nunique() * 4 * df["distance"].nunique()


def _scenario_of(words: list[str]) -> str:
    return Path(words[2]).stem.removesuffix("_scenario")


def test_each_study_reruns_its_own_scenario_and_recomputes_nothing(
        multi: Path, tmp_path: Path) -> None:
    base = multi.parent
    f = read_folder(multi)
    cmds = stage_report._reruns(_page(multi))
    assert [shlex.join(c) for c in cmds] == [r[1] for r in f.reruns]
    assert [r[2] for r in f.reruns] == [
        "rebuilt from the folder's files (manifest.json records the loss x delay study of "
        "tiny2)", "manifest.json", "tiny_robustness_stages_run.json",
        "tiny2_robustness_stages_run.json",
        "rebuilt from settings.toml (the study's settings, written before it ran; the study "
        "records no command)"]
    # tiny's loss x delay study: rebuilt from its table, naming its scenario copy; the
    # others as their commands were given
    assert cmds[0][2] == str(multi / "tiny_scenario.toml")
    assert [c[2] for c in cmds[1:4]] == [str(base / f"{n}.toml")
                                         for n in ("tiny2", "tiny", "tiny2")]
    assert "--single" in cmds[4]
    assert "the loss x delay study of tiny recorded none (manifest.json records the loss " \
           "x delay study of tiny2)" in f.versions_from
    copy = tmp_path / "copy"
    shutil.copytree(multi, copy)
    for words, (label, table, scenario) in zip(cmds, STUDIES, strict=True):
        if scenario is not None:
            assert _scenario_of(words) == scenario, label
        assert Path(words[words.index("--out") + 1]) == multi
        jsonl = copy / table.replace(".parquet", ".jsonl")
        before = jsonl.read_text()
        _ok(stage_report._with_out(words, copy))
        assert jsonl.read_text() == before, label  # every cell reused
        pd.testing.assert_frame_equal(pd.read_parquet(copy / table),
                                      pd.read_parquet(multi / table))
    # the rebuilt command computes the same table in an empty folder
    fresh = tmp_path / "fresh"
    _ok(stage_report._with_out(cmds[0], fresh))
    pd.testing.assert_frame_equal(pd.read_parquet(fresh / LINKS["tiny"]),
                                  pd.read_parquet(multi / LINKS["tiny"]))


def test_a_missing_run_file_or_copy_rebuilds_that_study_only(multi: Path,
                                                             tmp_path: Path) -> None:
    old = tmp_path / "old"
    shutil.copytree(multi, old)
    (old / "tiny_robustness_stages_run.json").unlink()
    f = read_folder(old)
    assert [r[2] for r in f.reruns[1:4]] == [
        "manifest.json", "rebuilt from the folder's files (no tiny_robustness_stages_run.json)",
        "tiny2_robustness_stages_run.json"]
    words = shlex.split(f.reruns[2][1])
    assert words[2] == str(old / "tiny_scenario.toml")
    assert words[words.index("--noise-xy") + 1] == "0.0,0.05"
    # without the scenario copy, tiny's studies are rebuilt naming the scenario (as before)
    (old / "tiny_scenario.toml").unlink()
    f = read_folder(old)
    assert shlex.split(f.reruns[0][1])[2] == "tiny"
    assert shlex.split(f.reruns[2][1])[2] == "tiny"
    assert shlex.split(f.reruns[3][1])[2] == str(multi.parent / "tiny2.toml")
    assert [n for n, _ in f.settings] == ["tiny2_scenario.toml", "settings.toml"]


def test_settings_files_are_listed_once_each_with_their_studies(multi: Path) -> None:
    f = read_folder(multi)
    assert [n for n, _ in f.settings] == ["tiny_scenario.toml", "tiny2_scenario.toml",
                                          "settings.toml"]
    assert f.settings[0][1] == TINY and f.settings[1][1] == TINY2
    text = _page(multi)
    for name in ("tiny_scenario.toml", "tiny2_scenario.toml", "settings.toml"):
        assert text.count(f"<h3>{name}</h3>") == 1, name
    assert "<h3>tiny_scenario.toml</h3><p class=\"note\">The settings of: loss x delay study " \
           "of tiny; study over the stages of tiny.</p>" in text
    assert "<h3>settings.toml</h3><p class=\"note\">The settings of: single-robot study over " \
           "the stages.</p>" in text


def test_page_in_headless_chromium(browser, multi: Path) -> None:  # noqa: F811
    browser.get((multi / "report.html").resolve().as_uri())
    bad = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert bad == [], bad
    divs = browser.find_elements("css selector", "div.plotly-graph-div")
    assert len(divs) == len(STUDIES)
    js = ("return Array.from(arguments[0]._fullData).map(t => ({name: t.name, x: Array.from("
          "t.x), y: Array.from(t.y), fill: t.fill, customdata: t.customdata ? Array.from("
          "t.customdata, r => Array.from(r)) : null, hovertemplate: t.hovertemplate}));")
    for div, (label, table, _) in zip(divs, STUDIES, strict=True):
        browser.execute_script("arguments[0].scrollIntoView()", div)
        n = browser.execute_script(
            "return arguments[0].querySelectorAll('path.point, path.js-line').length", div)
        assert n > 0, label
        if table in LINKS.values():
            continue
        traces = browser.execute_script(js, div)
        metrics = SINGLE_METRICS if table == SINGLE else FLEET_METRICS
        lines, bands = stage_report.check_figure_traces(pd.read_parquet(multi / table), traces,
                                           "noise_xy", metrics)
        assert lines > 0 and bands > 0, label
    cells = browser.execute_script(_JS_CELLS)
    assert {c[0] for c in cells} == {s[1] for s in STUDIES}
    check_cells(multi, cells)
