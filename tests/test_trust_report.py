"""Issue 24, sections 4-5: ``etnav report`` on damaged folders says what is wrong in one
line (``error: ...``, exit 2, no traceback), and checks the files it reads against the
size and SHA-256 each command records in its manifest.

The folders are made by the commands themselves on small settings; each case damages a
copy.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from etnav.cli import app
from etnav.study.compare_settings import CompareSettings, Method
from etnav.study.settings import SweepSettings

runner = CliRunner()

MINI = """name = "mini3"
seed = 7

[trigger]
kind = "event"
rate_hz = 5.0

[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 0.0], [2.0, 2.0]]

[[robots]]
pose = [0.0, 1.0, 1.0]
waypoints = [[1.0, 2.0]]
"""

SWEEP = SweepSettings(distances=(0.5, 2.0, 5.0), headings_deg=(5.0, 175.0), k1=(2.0, 6.0),
                      k2_ratio=(1.0,), eta_ratio=(1.0,), alpha=(0.5, 1.0), gamma=(1.0,))
COMPARE = CompareSettings(
    laws=(Method("efimov", "efimov", {"k1": [2.0, 5.0], "k2_ratio": [1.5],
                                      "eta_ratio": [1.0]}),),
    triggers=(Method("periodic", "periodic", {"rate_hz": [5.0]}),
              Method("event", "event", {"alpha": [0.5], "gamma": [1.0]})),
    distances=(0.5, 2.0, 5.0), headings_deg=(45.0, 135.0), n_heldout=2, seed=1)


def _ok(args: list[str]) -> None:
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("made")
    (base / "mini3.toml").write_text(MINI)
    SWEEP.to_toml(base / "sweep.toml")
    COMPARE.to_toml(base / "compare.toml")
    out = {k: base / k for k in ("reproduce", "compare", "fleet")}
    _ok(["reproduce", "--out", str(out["reproduce"]), "--settings", str(base / "sweep.toml"),
         "-q"])
    _ok(["compare", "--out", str(out["compare"]), "--settings", str(base / "compare.toml"),
         "--no-figures", "-q"])
    _ok(["fleet", str(base / "mini3.toml"), "--out", str(out["fleet"]), "-q",
         "--no-animation"])
    return out


def _copy(made: dict[str, Path], kind: str, to: Path, *, records: bool = True) -> Path:
    d = to / kind
    shutil.copytree(made[kind], d, ignore=shutil.ignore_patterns("report.html"))
    if not records:  # a folder of an older etnav: its manifest has no file records
        man = json.loads((d / "manifest.json").read_text())
        del man["files"]
        (d / "manifest.json").write_text(json.dumps(man))
    return d


def _refused(folder: Path, *names: str) -> str:
    r = runner.invoke(app, ["report", str(folder)])
    assert r.exit_code == 2, r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    assert "Traceback" not in r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    for n in names:
        assert n in lines[0], lines[0]
    assert not (folder / "report.html").exists()
    return lines[0]


def _cut(path: Path, keep: int) -> tuple[int, int]:
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:keep]))
    return keep, len(lines)


# --- the records --------------------------------------------------------------------------


def test_every_command_records_its_outputs(made: dict[str, Path]) -> None:
    for kind, tables in (("reproduce", ["table1.csv", "best.csv", "runs.parquet"]),
                         ("compare", ["compare.csv", "heldout.csv"]),
                         ("fleet", ["mini3_event_robots.parquet", "mini3_summary.json"])):
        man = json.loads((made[kind] / "manifest.json").read_text())
        assert man["command"] == kind
        for name in tables:
            rec = man["files"][name]
            assert rec["bytes"] == (made[kind] / name).stat().st_size
            if name.endswith(".csv"):
                assert rec["rows"] == len(pd.read_csv(made[kind] / name))
            elif name.endswith(".parquet"):
                assert rec["rows"] == len(pd.read_parquet(made[kind] / name))
        assert "manifest.json" not in man["files"]
    fleet = json.loads((made["fleet"] / "manifest.json").read_text())["files"]
    assert "mini3_scenario.toml" in fleet  # the copy is written before the manifest
    r = runner.invoke(app, ["report", str(made["compare"])])
    assert r.exit_code == 0 and "note:" not in r.stderr, r.output
    assert "Every file read matches" in (made["compare"] / "report.html").read_text()


def test_a_compare_csv_cut_to_half_its_lines_is_refused(made, tmp_path) -> None:
    d = _copy(made, "compare", tmp_path)
    keep, total = _cut(d / "compare.csv", len((d / "compare.csv").read_text().splitlines()) // 2)
    _refused(d, "compare.csv", "manifest.json", f"{keep - 1} rows", f"{total - 1} rows",
             "cut")


def test_a_table1_cut_to_4_of_13_lines_is_refused(made, tmp_path) -> None:
    d = _copy(made, "reproduce", tmp_path)
    _, total = _cut(d / "table1.csv", 4)
    assert total == 13
    _refused(d, "table1.csv", "3 rows", "12 rows", "manifest.json")


@pytest.mark.parametrize("kind,name", [("compare", "compare.csv"), ("reproduce", "table1.csv"),
                                       ("reproduce", "best.csv")])
def test_a_file_with_other_columns_is_refused(made, tmp_path, kind, name) -> None:
    # the same rows under other column names: the records refuse it, and without
    # records (an older folder) the column check does
    for records in (True, False):
        d = _copy(made, kind, tmp_path / str(records), records=records)
        df = pd.read_csv(d / name)
        df.rename(columns={c: f"x{i}" for i, c in enumerate(df.columns)}).to_csv(
            d / name, index=False)
        line = _refused(d, name)
        assert ("manifest.json records" in line) == records
        if not records:
            assert "missing: " in line


def test_an_older_folder_is_read_with_a_note(made, tmp_path) -> None:
    d = _copy(made, "reproduce", tmp_path, records=False)
    _cut(d / "table1.csv", 4)  # not detectable without records: read as it is
    r = runner.invoke(app, ["report", str(d)])
    assert r.exit_code == 0, r.output
    assert "note: " in r.stderr and "no file records" in r.stderr
    assert "no file records" in (d / "report.html").read_text()


def test_a_recorded_file_missing_is_a_note(made, tmp_path) -> None:
    d = _copy(made, "reproduce", tmp_path)
    (d / "tradeoff.csv").unlink()
    r = runner.invoke(app, ["report", str(d)])
    assert r.exit_code == 0, r.output
    assert "records tradeoff.csv, which is missing" in r.stderr


# --- damaged files, each named in one line ------------------------------------------------


def _empty(p: Path) -> None:
    p.write_bytes(b"")


def _garbage(p: Path) -> None:
    p.write_text("this is not,what etnav\nwrote,at all\n")


def _half(p: Path) -> None:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _latin1(p: Path) -> None:
    p.write_bytes("# résumé\n".encode("latin-1"))


CASES = [
    ("compare", "compare.csv", _empty, "an empty file"),
    ("reproduce", "table1.csv", _empty, "an empty file"),
    ("reproduce", "table1.csv", _garbage, "missing: d_m"),
    ("reproduce", "best.csv", _garbage, "missing: d"),
    ("fleet", "mini3_event_robots.parquet", _half, "Parquet"),
    ("fleet", "mini3_event_robots.parquet", _empty, "an empty file"),
    ("fleet", "mini3_event_ticks.parquet", _half, "Parquet"),
    ("fleet", "mini3_summary.json", _half, "JSONDecodeError"),
    ("fleet", "mini3_summary.json", _empty, "an empty file"),
    ("fleet", "mini3_summary.json", lambda p: p.write_text("[1, 2]"), "a JSON list"),
    ("fleet", "manifest.json", lambda p: p.write_text("[1, 2]"), "a JSON list"),
    ("fleet", "manifest.json", _half, "JSONDecodeError"),
    ("compare", "summary.md", _latin1, "UnicodeDecodeError"),
    ("reproduce", "settings.toml", _latin1, "UTF-8"),
]


@pytest.mark.parametrize("records", [False, True], ids=["older folder", "recorded"])
@pytest.mark.parametrize("kind,name,damage,says", CASES,
                         ids=[f"{c[1]}-{c[2].__name__}" for c in CASES])
def test_a_damaged_file_is_one_error_line_naming_it(made, tmp_path, kind, name, damage, says,
                                                     records) -> None:
    d = _copy(made, kind, tmp_path, records=records)
    damage(d / name)
    line = _refused(d, name)
    if records and name != "manifest.json":
        assert "manifest.json records" in line  # the records catch it first
    else:
        assert says in line


def test_the_single_robot_study_records_its_files(tmp_path) -> None:
    out = tmp_path / "r"
    _ok(["robustness", "--single", "--distance", "0.5", "--heading", "10,90", "--reps", "2",
         "--noise-xy", "0,0.01", "--out", str(out), "--quiet"])
    recs = json.loads((out / "single_robustness_files.json").read_text())["files"]
    assert {"settings.toml", "single_robustness.parquet",
            "single_robustness_noise_xy.png"} <= set(recs)
    _ok(["report", str(out)])
    p = out / "single_robustness.parquet"
    p.write_bytes(p.read_bytes()[:-100])
    (out / "report.html").unlink()
    _refused(out, "single_robustness.parquet", "single_robustness_files.json records")
