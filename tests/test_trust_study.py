"""Issue 8, item 3 (and the SIGINT / ``--out ''`` bullets of item 4) for the studies:
``etnav robustness`` keys every cell by a hash of all its settings and resumes safely;
``etnav reproduce`` locks its folder, follows or refuses the folder's settings, writes
its outputs atomically (``report.json`` last) and says how to resume after Ctrl-C."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import etnav
from etnav._atomic import atomic_path, atomic_write_bytes, atomic_write_text
from etnav.cli import app
from etnav.errors import ConfigError, ValidationError
from etnav.fleet.network import Network
from etnav.fleet.scenario import Scenario, parse_scenario
from etnav.study import robustness as rb
from etnav.study.reproduce import FolderInUseError, reproduce
from etnav.study.settings import SweepSettings
from etnav.study.store import ChunkStore
from etnav.triggers import EventTriggered

runner = CliRunner()
SRC = Path(__file__).resolve().parents[1] / "src"

SCENARIO = """
name = "tiny"
[trigger]
kind = "event"
alpha = 0.5
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 0.0], [2.0, 2.0]]
radius = [0.5, 0.1]
pass_through = [true, false]
[[robots]]
pose = [0.0, 2.0, 1.0]
waypoints = [[2.0, 3.0]]
"""


def tiny(**network: object) -> Scenario:
    import tomllib

    data = tomllib.loads(SCENARIO)
    if network:
        data["network"] = network
    return parse_scenario(data, where="tiny.toml")


def direct(sc: Scenario, trigger: EventTriggered | None, loss: float, delay: float,
           mean_burst: float = 4.0) -> dict:
    """The summary of one cell computed without the sweep."""
    lossy = Network.lossy(loss, delay, mean_burst=mean_burst)
    net = sc.network.with_(downlink=lossy.downlink, uplink=lossy.uplink)
    return sc.run(trigger=trigger if trigger is not None else sc.trigger, network=net).summary()


# --- _atomic ----------------------------------------------------------------------------


def test_atomic_writers_replace_or_leave_the_old_file(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write_text(p, "one")
    atomic_write_bytes(p, b"two")
    assert p.read_bytes() == b"two"
    with pytest.raises(KeyboardInterrupt), atomic_path(p) as tmp:
        assert tmp.parent == p.parent and tmp.name == f".a.txt.tmp-{os.getpid()}"
        tmp.write_text("half")
        raise KeyboardInterrupt
    assert p.read_bytes() == b"two" and sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]


# --- robustness: cell keys -------------------------------------------------------------


def test_robustness_triggers_differing_only_in_alpha_do_not_collide():
    sc = tiny()
    trigs = [EventTriggered(alpha=0.5), EventTriggered(alpha=1.0)]
    df = rb.robustness_sweep(sc, losses=(0.0,), delays=(0.0,), triggers=trigs)
    assert len(df) == 2
    for row, t in zip(df.itertuples(), trigs, strict=True):
        assert row.messages == direct(sc, t, 0.0, 0.0)["messages"]
    assert df.messages[0] != df.messages[1]  # 0.1.1 reported the first cell twice
    assert df.key.nunique() == 2
    assert df.params[0].startswith("alpha=0.5") and df.params[1].startswith("alpha=1")


def test_robustness_resume_reuses_only_rows_of_the_same_settings(tmp_path):
    sc = tiny()
    out = tmp_path / "tiny.jsonl"
    kw = {"losses": (0.3,), "delays": (0.0,), "triggers": [sc.trigger]}
    first = rb.robustness_sweep(sc, mean_burst=4.0, out=out, **kw)
    n_lines = len(out.read_text().splitlines())
    # the same settings: served from the file
    again = rb.robustness_sweep(sc, mean_burst=4.0, out=out, **kw)
    assert len(out.read_text().splitlines()) == n_lines
    pd.testing.assert_frame_equal(first, again)
    # another mean burst: recomputed, not the stored numbers
    other = rb.robustness_sweep(sc, mean_burst=1.0, out=out, **kw)
    assert other.lost_commands[0] == direct(sc, None, 0.3, 0.0, 1.0)["lost_commands"]
    assert other.lost_commands[0] != first.lost_commands[0]
    # a changed scenario under the same name: recomputed
    sc2 = dataclasses.replace(sc, trigger=EventTriggered(alpha=1.0))
    assert sc2.name == sc.name
    changed = rb.robustness_sweep(sc2, mean_burst=4.0, out=out, losses=(0.3,),
                                  delays=(0.0,), triggers=[sc2.trigger])
    assert changed.messages[0] == direct(sc2, None, 0.3, 0.0)["messages"]
    assert changed.messages[0] != first.messages[0]
    rows = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(rows) == 3 and all(isinstance(r["key"], str) for r in rows)


def test_robustness_key_covers_robots_seed_and_t_max():
    sc = tiny()
    net = sc.network
    k = rb.cell_key(sc, sc.trigger, net, loss=0.1, delay=0.0, mean_burst=4.0)
    x0 = sc.x0.copy()
    x0[1, 2] = np.nextafter(x0[1, 2], 2.0)  # one ulp of one heading
    law = etnav.Efimov(gains=etnav.Gains(k1=3.0, k2=6.0, eta=3.0))
    other_law = etnav.Efimov(gains=etnav.Gains(k1=3.0, k2=6.0, eta=np.nextafter(3.0, 4.0)))
    for changed in (dataclasses.replace(sc, seed=1), dataclasses.replace(sc, t_max=99.0),
                    dataclasses.replace(sc, x0=x0), dataclasses.replace(sc, eps=0.2),
                    dataclasses.replace(sc, controller=law)):
        assert rb.cell_key(changed, changed.trigger, net, loss=0.1, delay=0.0,
                           mean_burst=4.0) != k
    # a control law's parameters enter the key, to the last bit
    assert (rb.cell_key(dataclasses.replace(sc, controller=law), sc.trigger, net, loss=0.1,
                        delay=0.0, mean_burst=4.0)
            != rb.cell_key(dataclasses.replace(sc, controller=other_law), sc.trigger, net,
                           loss=0.1, delay=0.0, mean_burst=4.0))
    renamed = dataclasses.replace(sc, name="other", source="elsewhere.toml")
    assert rb.cell_key(renamed, sc.trigger, net, loss=0.1, delay=0.0, mean_burst=4.0) == k


def test_robustness_keeps_the_scenarios_outages():
    sc = tiny(outages=[[-1, 0.5, 3.0]])
    df = rb.robustness_sweep(sc, losses=(0.0,), delays=(0.0,), triggers=[sc.trigger])
    ref = direct(sc, None, 0.0, 0.0)
    assert ref["lost_commands"] > 0  # the outage is what loses messages on this network
    for k in ("lost_commands", "lost_reports", "watchdog_stops", "time_s", "messages"):
        assert df[k][0] == ref[k], k


# --- robustness: the JSON-lines file -----------------------------------------------------


def test_robustness_torn_last_line_is_dropped_and_recomputed(tmp_path):
    sc = tiny()
    out = tmp_path / "tiny.jsonl"
    kw = {"losses": (0.0, 0.2), "delays": (0.0,), "triggers": [sc.trigger], "out": out}
    full = rb.robustness_sweep(sc, **kw)
    text = out.read_text()
    out.write_text(text[: len(text) - 40])  # a write killed in the middle of the last row
    with pytest.warns(UserWarning, match="line 2 is incomplete"):
        again = rb.robustness_sweep(sc, **kw)
    pd.testing.assert_frame_equal(full, again)
    assert out.read_text() == text  # the fragment is gone, the row is written again
    # the CLI warns on one line and resumes
    p = tmp_path / "tiny.toml"
    p.write_text(SCENARIO)
    args = ["robustness", str(p), "--loss", "0", "--net-delay", "0", "--out", str(tmp_path / "r"),
            "--quiet", "--json"]
    assert runner.invoke(app, args).exit_code == 0
    f = tmp_path / "r" / "tiny_robustness.jsonl"
    rows = f.read_text()
    f.write_text(rows[:-10])
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert res.stderr.startswith("warning: ") and "incomplete" in res.stderr
    assert f.read_text() == rows


def test_robustness_corrupt_middle_line_is_an_error_naming_file_and_line(tmp_path):
    sc = tiny()
    out = tmp_path / "tiny.jsonl"
    kw = {"losses": (0.0, 0.2), "delays": (0.0,), "triggers": [sc.trigger], "out": out}
    rb.robustness_sweep(sc, **kw)
    lines = out.read_text().splitlines()
    out.write_text("\n".join([lines[0][:30], lines[1]]) + "\n")
    with pytest.raises(ConfigError, match="line 1") as err:
        rb.robustness_sweep(sc, **kw)
    assert str(out) in str(err.value) and "\n" not in str(err.value)
    p = tmp_path / "tiny.toml"
    p.write_text(SCENARIO)
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "tiny_robustness.jsonl").write_text("{not json\n{}\n")
    res = runner.invoke(app, ["robustness", str(p), "--out", str(tmp_path / "r"), "--quiet"])
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert len(res.stderr.strip().splitlines()) == 1 and "line 1" in res.stderr


def test_robustness_bad_mean_burst_rejected_before_any_cell(tmp_path, monkeypatch):
    calls = []

    def run(self, **kw):
        calls.append(kw)
        raise AssertionError("a cell ran before the whole grid was validated")

    monkeypatch.setattr(Scenario, "run", run)
    out = tmp_path / "x" / "tiny.jsonl"
    with pytest.raises(ValidationError, match="mean_burst"):
        rb.robustness_sweep(tiny(), losses=(0.0, 0.1), delays=(0.0,), mean_burst=-1.0,
                            out=out)
    assert calls == [] and not out.parent.exists()
    p = tmp_path / "tiny.toml"
    p.write_text(SCENARIO)
    res = runner.invoke(app, ["robustness", str(p), "--loss", "0,0.1", "--net-delay", "0",
                              "--mean-burst", "-1", "--out", str(tmp_path / "r"), "--quiet"])
    assert res.exit_code == 2 and "mean_burst = -1.0" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert calls == [] and not (tmp_path / "r").exists()


# --- reproduce: the folder ---------------------------------------------------------------

S1 = SweepSettings(distances=(2.0,), headings_deg=(5.0, 175.0), k1=(2.0, 6.0),
                   k2_ratio=(1.0, 2.0), eta_ratio=(1.0, 2.0), alpha=(0.5, 1.0), gamma=(1.0,))
S2 = S1.replace(headings_deg=(5.0, 95.0))  # not comparable with the paper: no comparison file


def test_reproduce_refuses_other_settings_and_force_replaces_them(tmp_path):
    out = tmp_path / "o"
    reproduce(out, S1, figures=False)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert "table1_comparison.csv" in before
    with pytest.raises(ValidationError) as err:
        reproduce(out, S2, figures=False)
    msg = str(err.value)
    assert str(out / "settings.toml") in msg and "--force" in msg and "headings_deg" in msg
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    rep = reproduce(out, S2, figures=False, force=True)
    assert SweepSettings.from_toml(out / "settings.toml") == S2
    assert json.loads((out / "report.json").read_text())["stats"]["key"] == S2.key
    assert not (out / "table1_comparison.csv").exists()  # no output of S1 survives
    fresh = tmp_path / "fresh"
    reproduce(fresh, S2, figures=False)
    for name in ("table1.csv", "best.csv", "pareto.csv", "tradeoff.csv"):
        assert (out / name).read_bytes() == (fresh / name).read_bytes(), name
    assert rep.stats["computed"] == S2.n_conditions  # chunks live under the settings' key
    # the CLI: one line, exit 2, names the folder and the way out
    S1.to_toml(tmp_path / "s1.toml")
    res = runner.invoke(app, ["reproduce", "--out", str(out), "--settings",
                              str(tmp_path / "s1.toml"), "--quiet"])
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1
    assert str(out) in res.stderr and "--force" in res.stderr


def test_reproduce_without_settings_follows_the_folder(tmp_path):
    out = tmp_path / "o"
    reproduce(out, S1, figures=False)
    notes: list[str] = []
    rep = reproduce(out, figures=False, notify=notes.append)
    assert rep.result.settings == S1
    assert rep.stats["computed"] == 0 and rep.stats["reused"] == S1.n_conditions
    assert len(notes) == 1 and str(out / "settings.toml") in notes[0]
    res = runner.invoke(app, ["reproduce", "--out", str(out), "--quiet"])
    assert res.exit_code == 0, res.output
    assert "using the settings saved in" in res.stderr
    assert f"{S1.n_conditions} chunks (0 computed, {S1.n_conditions} reused)" in res.stdout


def test_reproduce_lock_refuses_a_live_writer_and_takes_over_a_dead_ones(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (out / ".lock").write_text(f"{sleeper.pid}\n")
        with pytest.raises(FolderInUseError, match=f"pid {sleeper.pid}") as err:
            reproduce(out, S1, figures=False)
        assert str(out) in str(err.value)
        assert not (out / "settings.toml").exists()  # refused before touching anything
        res = runner.invoke(app, ["reproduce", "--out", str(out), "--quiet"])
        assert res.exit_code == 2 and "in use by another etnav reproduce" in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
    finally:
        sleeper.kill()
        sleeper.wait(timeout=10)
    # the owner is dead: its lock is stale and taken over; released at the end
    rep = reproduce(out, S1, figures=False)
    assert rep.stats["computed"] == S1.n_conditions and not (out / ".lock").exists()
    # a torn (empty) lock older than a few seconds is stale too
    (out / ".lock").write_text("")
    old = time.time() - 60
    os.utime(out / ".lock", (old, old))
    assert reproduce(out, S1, figures=False).stats["computed"] == 0


def test_reproduce_outputs_are_atomic_and_report_is_last(tmp_path, monkeypatch):
    out = tmp_path / "o"
    reproduce(out, S1, figures=False)
    runs = (out / "runs.parquet").read_bytes()
    real = pd.DataFrame.to_parquet

    def killed(self, path, *a, **kw):  # a write that dies half-way through
        Path(path).write_bytes(runs[: len(runs) // 3])
        raise KeyboardInterrupt

    monkeypatch.setattr(pd.DataFrame, "to_parquet", killed)
    with pytest.raises(KeyboardInterrupt):
        reproduce(out, S1, figures=False)
    assert (out / "runs.parquet").read_bytes() == runs  # the old output, untouched
    assert not (out / "report.json").exists()  # no report claims success
    assert not [p.name for p in out.iterdir() if ".tmp-" in p.name]
    assert not (out / ".lock").exists()
    monkeypatch.setattr(pd.DataFrame, "to_parquet", real)
    rep = reproduce(out, S1, figures=False)
    assert (out / "runs.parquet").read_bytes() == runs and (out / "report.json").exists()
    assert rep.stats["computed"] == 0


def test_reproduce_empty_out_is_rejected_before_computing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    S1.to_toml(tmp_path / "s.toml")
    res = runner.invoke(app, ["reproduce", "--out", "", "--settings", "s.toml", "--quiet"])
    assert res.exit_code == 2 and "--out = ''" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
    with pytest.raises(ValidationError, match="out = ''"):
        reproduce("", S1)


SIGINT_SETTINGS = SweepSettings(
    distances=(20.0,),
    headings_deg=tuple(float(h) for h in range(5, 180, 10)),
    k2_ratio=(1.0, 1.5, 2.0, 2.5, 3.0),
    eta_ratio=(1.0, 1.5, 2.0),
    alpha=(0.5, 1.0),
    gamma=(1.0, 5.0),
)


def test_reproduce_sigint_says_how_to_resume_and_the_rerun_resumes(tmp_path):
    s = SIGINT_SETTINGS
    s.to_toml(tmp_path / "s.toml")
    out = tmp_path / "o"
    env = {**os.environ, "PYTHONPATH": f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.Popen([sys.executable, "-m", "etnav", "reproduce", "--out", str(out),
                             "--settings", str(tmp_path / "s.toml"), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    store = ChunkStore(out, s)  # the folder the subprocess writes chunks into
    deadline = time.monotonic() + 180
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list(store.dir.glob("chunk-*"))) >= 2:
                break
            time.sleep(0.01)
        assert proc.poll() is None, "the run finished before it could be interrupted"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "interrupted" in lines[0] and str(out) in lines[0]
    assert f"etnav reproduce --out {out}" in lines[0]
    assert not (out / "report.json").exists() and not (out / ".lock").exists()
    n = s.n_conditions
    before = {c: store.path(c).stat().st_ino for c in range(n) if store.valid(c)}
    assert 2 <= len(before) < n
    # the command it printed resumes with the folder's settings: finished chunks are kept
    notes: list[str] = []
    rep = reproduce(out, figures=False, notify=notes.append)
    assert rep.result.settings == s and notes
    assert rep.stats["computed_ids"] == sorted(set(range(n)) - set(before))
    assert {c: store.path(c).stat().st_ino for c in before} == before
