"""Issue 24, section 3: output files stay inside ``--out``, one writer per folder (the lock
names the command holding it), and a dead writer's temporaries are removed.

A live writer is another process holding the lock through :func:`etnav._folder.folder_lock`
(the code every command runs), so the tests do not race a real run.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from etnav._folder import FolderInUseError, folder_lock, out_path, remove_dead_temporaries
from etnav._manifest import write_manifest
from etnav.cli import app
from etnav.errors import ConfigError, ValidationError
from etnav.fleet.scenario import load_scenario

SRC = Path(__file__).resolve().parents[1] / "src"
runner = CliRunner()

ROBOT = """
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[1.0, 0.0]]
"""


def _one_error(res) -> str:  # type: ignore[no-untyped-def]
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.stderr.strip().splitlines()
             if not ln.startswith("etnav: compiling")]  # a cold cache's notice
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    return lines[0]


# --- names used in file names ------------------------------------------------------------


def test_a_path_in_the_scenario_name_is_refused_and_nothing_is_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text('name = "../../etc"\n' + ROBOT)
    for args in (["fleet", "s.toml", "--out", "trav/a/b/out", "--quiet", "--no-animation"],
                 ["robustness", "s.toml", "--loss", "0", "--net-delay", "0", "--out",
                  "trav/a/b/out", "--quiet"]):
        line = _one_error(runner.invoke(app, args))
        assert "name = '../../etc'" in line and "s.toml" in line
        assert "letters, digits" in line and "'..'" in line  # the allowed pattern
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["s.toml"]


@pytest.mark.parametrize("name", ["../x", "a/b", "..", ".hidden", "a..b", "", "x y", "/abs"])
def test_unsafe_scenario_names(tmp_path, name):
    (tmp_path / "s.toml").write_text(f"name = {json.dumps(name)}\n" + ROBOT)
    with pytest.raises(ConfigError, match="expected a name of letters"):
        load_scenario(tmp_path / "s.toml")


def test_safe_names_and_the_file_stem(tmp_path):
    (tmp_path / "s.toml").write_text('name = "Warehouse_20.v2-b"\n' + ROBOT)
    sc = load_scenario(tmp_path / "s.toml")
    assert sc.name == "Warehouse_20.v2-b"
    (tmp_path / "my run.toml").write_text(ROBOT)  # no name: the stem, checked the same
    with pytest.raises(ConfigError, match="set name ="):
        load_scenario(tmp_path / "my run.toml")
    import dataclasses

    with pytest.raises(ValidationError, match=re.escape("name = '../up'")):
        dataclasses.replace(sc, name="../up")  # a Scenario made in Python


def test_out_path_keeps_every_output_inside_the_folder(tmp_path):
    assert out_path(tmp_path, "a_summary.json") == tmp_path / "a_summary.json"
    for bad in ("../a.json", "x/../../a.json", "sub/a.json", "/etc/passwd", "", ".."):
        with pytest.raises(ValidationError, match="a file name inside"):
            out_path(tmp_path, bad)


# --- one writer per folder ---------------------------------------------------------------


class Holder:
    """Another process holding ``folder``'s lock as ``command`` until stopped."""

    def __init__(self, folder: Path, command: str) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        code = ("import sys, time; from etnav._folder import folder_lock\n"
                "with folder_lock(sys.argv[1], sys.argv[2]):\n"
                "    print('held', flush=True); time.sleep(120)\n")
        env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
        self.proc = subprocess.Popen([sys.executable, "-c", code, str(folder), command],
                                     stdout=subprocess.PIPE, text=True, env=env)
        assert self.proc.stdout is not None and self.proc.stdout.readline() == "held\n"

    def __enter__(self) -> Holder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.proc.kill()
        self.proc.wait(timeout=10)


def test_a_second_robustness_writer_is_refused_naming_robustness(tmp_path):
    out = tmp_path / "r"
    with Holder(out, "robustness") as h:
        for args in (["robustness", "--single", "--distance", "0.5", "--heading", "10",
                      "--reps", "2", "--out", str(out), "--quiet"],
                     ["robustness", "warehouse20", "--loss", "0", "--net-delay", "0", "--out",
                      str(out), "--quiet"]):
            line = _one_error(runner.invoke(app, args))
            assert f"in use by another etnav robustness (pid {h.proc.pid}" in line
            assert str(out) in line
        assert sorted(p.name for p in out.iterdir()) == [".lock"]  # nothing written


def test_robustness_holds_the_lock_as_robustness(tmp_path, monkeypatch):
    import etnav.study.stages_sweep as ss

    seen = {}

    def sweep(settings, out, progress, **executor):  # type: ignore[no-untyped-def]
        seen.update(json.loads((Path(out).parent / ".lock").read_text()))
        raise KeyboardInterrupt

    monkeypatch.setattr(ss, "stage_sweep", sweep)
    out = tmp_path / "r"
    runner.invoke(app, ["robustness", "--single", "--distance", "0.5", "--heading", "10",
                        "--reps", "2", "--out", str(out), "--quiet"])
    assert seen == {"pid": os.getpid(), "command": "robustness"}
    assert not (out / ".lock").exists()  # released on the way out


def test_compare_takes_the_lock_as_compare_and_names_the_holder(tmp_path, monkeypatch):
    import etnav.study.compare as cmp

    seen = {}

    def plan(s):  # type: ignore[no-untyped-def]
        seen.update(json.loads((tmp_path / "c" / ".lock").read_text()))
        raise KeyboardInterrupt

    monkeypatch.setattr(cmp, "plan_compare", plan)
    with pytest.raises(KeyboardInterrupt):
        cmp.compare(tmp_path / "c")
    assert seen == {"pid": os.getpid(), "command": "compare"}
    with Holder(tmp_path / "c", "compare") as h:
        line = _one_error(runner.invoke(app, ["compare", "--out", str(tmp_path / "c"), "-q"]))
        assert f"in use by another etnav compare (pid {h.proc.pid}" in line
        assert "reproduce" not in line
        # and the other commands that write a folder meet the same lock
        line = _one_error(runner.invoke(app, ["reproduce", "--out", str(tmp_path / "c"),
                                              "-q"]))
        assert "in use by another etnav compare" in line
        line = _one_error(runner.invoke(app, ["tune", "-d", "0.5", "--heading", "10",
                                              "--store", str(tmp_path / "c"), "-q"]))
        assert "in use by another etnav compare" in line
        line = _one_error(runner.invoke(app, ["fleet", "warehouse20", "--out", str(tmp_path / "c"),
                                              "-q", "--no-animation"]))
        assert "in use by another etnav compare" in line


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait(timeout=30)  # reaped: its pid names no process now
    return p.pid


def test_a_dead_owners_lock_is_taken_over_and_an_old_pid_lock_read(tmp_path):
    folder = tmp_path / "f"
    folder.mkdir()
    dead = _dead_pid()
    (folder / ".lock").write_text(json.dumps({"pid": dead, "command": "fleet"}))
    with folder_lock(folder, "robustness") as lock:
        assert json.loads(lock.read_text()) == {"pid": os.getpid(), "command": "robustness"}
        with folder_lock(folder, "robustness"):  # nested in the same thread: held once
            pass
        assert lock.exists()
    assert not (folder / ".lock").exists()
    # an older etnav's lock: the pid alone (only reproduce and compare wrote one)
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (folder / ".lock").write_text(f"{sleeper.pid}\n")
        with pytest.raises(FolderInUseError, match=f"reproduce or compare \\(pid {sleeper.pid}"):
            with folder_lock(folder, "fleet"):
                pass
    finally:
        sleeper.kill()
        sleeper.wait(timeout=10)
    with folder_lock(folder, "fleet"):  # its owner is dead now
        pass
    assert not (folder / ".lock").exists()


def test_another_thread_is_refused(tmp_path):
    import threading

    got: list[BaseException] = []

    def other() -> None:
        try:
            with folder_lock(tmp_path, "report"):
                pass
        except FolderInUseError as exc:
            got.append(exc)

    with folder_lock(tmp_path, "fleet"):
        t = threading.Thread(target=other)
        t.start()
        t.join()
    assert len(got) == 1 and "another etnav fleet" in str(got[0])


# --- a dead writer's temporaries -----------------------------------------------------------


def test_dead_writers_temporaries_are_removed_when_the_folder_is_opened(tmp_path):
    dead = _dead_pid()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        names = {"dead": [f".pareto.png.tmp-{dead}", f".mini3.tmp-{dead}.gif"],
                 "live": [f".pareto.svg.tmp-{sleeper.pid}", f".a.csv.tmp-{os.getpid()}"],
                 "other": ["pareto.png", ".lock-not", f"x.tmp-{dead}", f".tmp-0001-{dead}"]}
        for n in (n for group in names.values() for n in group):
            (tmp_path / n).write_text("x")
        with folder_lock(tmp_path, "reproduce"):
            left = {p.name for p in tmp_path.iterdir()}
        assert not set(names["dead"]) & left
        assert set(names["live"]) | set(names["other"]) <= left
        assert remove_dead_temporaries(tmp_path) == []  # nothing more to remove
    finally:
        sleeper.kill()
        sleeper.wait(timeout=10)


def test_report_into_its_folder_takes_the_lock_and_cleans(tmp_path):
    # a synthetic compare folder (the shape `etnav compare` writes)
    (tmp_path / "compare.csv").write_text("law,trigger,priority,m_s\nefimov,event,speed,0.5\n")
    dead = _dead_pid()
    (tmp_path / f".report.html.tmp-{dead}").write_text("half a page")
    res = runner.invoke(app, ["report", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert not (tmp_path / f".report.html.tmp-{dead}").exists()
    with Holder(tmp_path, "reproduce"):
        line = _one_error(runner.invoke(app, ["report", str(tmp_path)]))
        assert "in use by another etnav reproduce" in line
        # a page written elsewhere reads the folder without its lock
        res = runner.invoke(app, ["report", str(tmp_path), "--out", str(tmp_path.parent /
                                                                         "elsewhere.html")])
        assert res.exit_code == 0, res.output


# --- the manifest's file records ---------------------------------------------------------


def test_manifest_records_and_keeps_the_other_outputs_records(tmp_path):
    (tmp_path / "a.csv").write_text("x,y\n1,2\n3,4\n")
    write_manifest(tmp_path, "robustness", ["robustness", "a"], files=["a.csv", "gone.png"])
    man = json.loads((tmp_path / "manifest.json").read_text())
    rec = man["files"]["a.csv"]
    assert rec["rows"] == 2 and rec["bytes"] == 12 and len(rec["sha256"]) == 64
    assert "gone.png" not in man["files"]
    time.sleep(0.01)
    (tmp_path / "b.parquet").write_bytes(b"")
    import pandas as pd

    pd.DataFrame({"v": range(5)}).to_parquet(tmp_path / "b.parquet")
    write_manifest(tmp_path, "fleet", ["fleet", "b"], files=["b.parquet", "manifest.json"])
    man = json.loads((tmp_path / "manifest.json").read_text())
    assert man["command"] == "fleet" and set(man["files"]) == {"a.csv", "b.parquet"}
    assert man["files"]["a.csv"] == rec and man["files"]["b.parquet"]["rows"] == 5
