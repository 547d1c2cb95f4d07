"""Tests of etnav.study.reproduce and etnav.study.store: the output folder, the chunk
store, resume after a real SIGKILL, Dask against in-process (bit for bit), a
reduced-resolution reproduce with Table I's trends, Table I's format, and the CLI."""

from __future__ import annotations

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

from etnav.cli import app
from etnav.study import table1 as t1
from etnav.study.chunk import run_chunk
from etnav.study.reproduce import reproduce
from etnav.study.settings import SweepSettings
from etnav.study.store import ChunkStore, compute_chunks
from etnav.study.sweep import sweep

TINY = SweepSettings(
    distances=(0.5, 2.0, 5.0),
    headings_deg=(5.0, 95.0, 175.0),
    k1=(2.0, 4.0, 6.0, 8.0),
    k2_ratio=(1.0, 2.0, 3.0),
    eta_ratio=(1.0, 1.5, 2.0),
    alpha=(0.5, 1.0),
    gamma=(1.0, 10.0),
)

PAPER_CSV = Path(__file__).resolve().parents[1] / ".." / "shared" / "paper" / "table1.csv"


def frames_identical(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True),
                                  check_exact=True)


@pytest.fixture(scope="module")
def tiny_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    return reproduce(out, TINY), out


# --- chunk store ---------------------------------------------------------------------------


def test_store_round_trip_and_invalid_chunks(tmp_path):
    s = TINY.replace(distances=(2.0,), headings_deg=(45.0,))
    store = ChunkStore(tmp_path, s)
    assert store.missing() == [0]
    tables = run_chunk(s, 0)
    store.write(0, tables)
    assert store.valid(0) and store.missing() == []
    for a, b in zip(store.read(0), tables, strict=True):
        frames_identical(a, b)
    # a truncated file is not a valid chunk: it is recomputed, the rest is reused
    f = store.path(0) / "event.parquet"
    f.write_bytes(f.read_bytes()[:100])
    assert not store.valid(0)
    _, stats = compute_chunks(s, store=tmp_path)
    assert stats["computed_ids"] == [0] and store.valid(0)
    # other settings live under another key
    other = ChunkStore(tmp_path, s.replace(eps=0.05))
    assert other.dir != store.dir and other.missing() == [0]
    # a temporary folder left by a dead writer is cleaned up
    stale = store.dir / ".tmp-0000-999999999-abcd"
    stale.mkdir()
    ChunkStore(tmp_path, s)
    assert not stale.exists()


RESUME = SweepSettings(
    distances=(20.0,),
    headings_deg=tuple(float(h) for h in range(5, 180, 15)),
    k2_ratio=tuple(np.round(np.linspace(1, 3, 11), 12)),
    eta_ratio=tuple(np.round(np.linspace(1, 2, 6), 12)),
    alpha=(0.5, 1.0),
    gamma=(1.0, 5.0),
)


def test_resume_after_sigkill_recomputes_only_missing_chunks(tmp_path):
    s = RESUME
    s.to_toml(tmp_path / "settings.toml")
    code = ("import sys; from etnav import SweepSettings, sweep; "
            "sweep(SweepSettings.from_toml(sys.argv[1]), store=sys.argv[2])")
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "settings.toml"),
                             str(tmp_path)])
    store = ChunkStore(tmp_path, s)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if len(list(store.dir.glob("chunk-*"))) >= 3:
                break
            time.sleep(0.01)
        assert proc.poll() is None, "the sweep finished before it could be interrupted"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    n = s.n_conditions
    before = {c: (store.path(c).stat().st_ino, store.path(c).stat().st_mtime_ns,
                  (store.path(c) / "gains.parquet").stat().st_mtime_ns)
              for c in range(n) if store.valid(c)}
    assert 3 <= len(before) < n
    res = sweep(s, store=tmp_path)
    assert res.stats["computed"] == n - len(before)
    assert res.stats["computed_ids"] == sorted(set(range(n)) - set(before))
    for c, st in before.items():  # finished work untouched
        assert (store.path(c).stat().st_ino, store.path(c).stat().st_mtime_ns,
                (store.path(c) / "gains.parquet").stat().st_mtime_ns) == st
    assert store.missing() == [] and not list(store.dir.glob(".tmp-*"))
    assert sorted(res.runs.condition.unique()) == list(range(n))
    assert len(res.runs) == n * s.n_gains
    # nothing lost or corrupted: a stored chunk from before the kill and one computed
    # after it equal fresh computations, bit for bit
    c_old, c_new = min(before), res.stats["computed_ids"][-1]
    for c in (c_old, c_new):
        g, e = run_chunk(s, c)
        frames_identical(res.runs[res.runs.condition == c], g)
        frames_identical(res.event_runs[res.event_runs.condition == c], e)
    again = sweep(s, store=tmp_path)
    assert again.stats["computed"] == 0 and again.stats["reused"] == n


def test_dask_local_cluster_gives_identical_tables(tmp_path):
    s = TINY.replace(distances=(0.5, 5.0), headings_deg=(35.0, 115.0))
    local = sweep(s)
    dist = sweep(s, local_cluster=2, store=tmp_path)
    assert dist.stats["executor"] == "local-cluster[2]" and dist.stats["computed"] == 4
    frames_identical(local.runs, dist.runs)
    frames_identical(local.event_runs, dist.event_runs)
    frames_identical(local.best, dist.best)


@pytest.mark.slow
def test_dask_real_local_cluster_object(tmp_path):
    """A user-started distributed.LocalCluster (2 worker processes), by address."""
    from distributed import LocalCluster

    s = TINY.replace(distances=(2.0,), headings_deg=(55.0, 155.0))
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster:
        dist = sweep(s, scheduler=cluster.scheduler_address)
    assert dist.stats["executor"] == cluster.scheduler_address
    frames_identical(sweep(s).runs, dist.runs)


# --- the reproduce folder ------------------------------------------------------------------


def test_reduced_reproduce_writes_everything(tiny_out):
    _, out = tiny_out
    names = {"settings.toml", "runs.parquet", "event_runs.parquet", "best.parquet", "best.csv",
             "table1.csv", "table1.md", "table1_comparison.csv", "pareto.csv", "tradeoff.csv",
             "figure1.png", "figure1.svg", "pareto.png", "pareto.svg", "report.json"}
    assert names <= {p.name for p in out.iterdir()}
    assert (out / "figure1.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (out / "pareto.svg").read_bytes()[:2000]
    runs = pd.read_parquet(out / "runs.parquet")
    assert len(runs) == TINY.n_conditions * TINY.n_gains
    assert {"d", "heading_deg", "k1", "k2_ratio", "eta_ratio", "status", "m_s", "m_d",
            "m_h", "score_speed", "score_distance"} <= set(runs.columns)


def test_table1_trends_and_format(tiny_out):
    _, out = tiny_out
    ours = pd.read_csv(out / "table1.csv")
    # the paper's columns, then the TF under tie="hold" (issue 10)
    assert list(ours.columns) == [*t1.paper_table1().columns, "avg_tf_hold_hz"]
    assert len(ours) == 3 * 2 * 2
    assert (ours.m_s_175 < ours.m_s_5).all()  # speed indicator falls from 5 to 175 deg
    assert (ours.m_d_175 > ours.m_d_5).all()  # distance and heading indicators rise
    assert (ours.m_h_175 > ours.m_h_5).all()
    et = ours[ours.controller == "et"]
    assert (et.avg_tf_hz > 0).all() and (et.avg_tf_hz < 5.0).all()
    assert ours[ours.controller == "periodic"].avg_tf_hz.isna().all()
    cmp = pd.read_csv(out / "table1_comparison.csv")
    row = cmp[(cmp.d_m == 2) & (cmp.priority == "speed") & (cmp.controller == "periodic")
              & (cmp.column == "m_s_5")].iloc[0]
    assert row.ours == pytest.approx(ours.m_s_5[(ours.d_m == 2) & (ours.priority == "speed")
                                                & (ours.controller == "periodic")].item())
    assert row.paper == 0.9979
    assert row.rel_diff == pytest.approx(row.ours / 0.9979 - 1)
    md = (out / "table1.md").read_text()
    assert "↘" in md and "↗" in md and "(0.9979," in md


# Typed from the paper's Table I (Efimov, Khalili, Liu), independently of any CSV file:
# (d, priority, controller) -> m_s 5, m_s 175, m_d 5, m_d 175, m_h 5, m_h 175, avg TF
PAPER_TYPED = {
    (0.5, "speed", "periodic"): (0.9884, 0.4027, 1.0003, 1.1523, 0.1040, 0.9611, None),
    (2.0, "distance", "et"): (0.9993, 0.7219, 1.0001, 1.0130, 0.1009, 0.9242, 3.49),
    (5.0, "distance", "periodic"): (0.9990, 0.9245, 1.0000, 1.0055, 0.1003, 0.8701, None),
}
PAPER_TYPED_TF = {(0.5, "speed"): 3.07, (0.5, "distance"): 3.70, (2.0, "speed"): 3.41,
                  (2.0, "distance"): 3.49, (5.0, "speed"): 2.88, (5.0, "distance"): 2.50}


def test_paper_table_matches_shared_copy():
    """The packaged copy (etnav/data/paper_table1.csv) is the paper's Table I: equal to
    the project's shared copy where one exists beside the repository, and to values
    typed from the paper's text everywhere (so the test can fail in a clone too)."""
    ours = t1.paper_table1()
    assert ours.shape == (12, 10)
    assert list(ours.columns) == ["d_m", "priority", "controller", "m_s_5", "m_s_175",
                                  "m_d_5", "m_d_175", "m_h_5", "m_h_175", "avg_tf_hz"]
    if PAPER_CSV.exists():
        frames_identical(ours, pd.read_csv(PAPER_CSV, comment="#"))
    for (d, pr, ctl), vals in PAPER_TYPED.items():
        row = ours[(ours.d_m == d) & (ours.priority == pr) & (ours.controller == ctl)]
        assert len(row) == 1, (d, pr, ctl)
        got = row.iloc[0, 3:].tolist()
        assert got[:6] == list(vals[:6]), (d, pr, ctl)
        assert (np.isnan(got[6]) if vals[6] is None else got[6] == vals[6]), (d, pr, ctl)
    et = ours[ours.controller == "et"]
    assert {(r.d_m, r.priority): r.avg_tf_hz for r in et.itertuples()} == PAPER_TYPED_TF
    assert ours[ours.controller == "periodic"].avg_tf_hz.isna().all()


def test_rerun_from_settings_file_is_served_and_same_bits(tiny_out, tmp_path):
    _, out = tiny_out
    again = reproduce(out, SweepSettings.from_toml(out / "settings.toml"), figures=False)
    assert again.stats["computed"] == 0 and again.stats["reused"] == TINY.n_conditions
    # a fresh folder from the saved settings gives the same bits
    fresh = reproduce(tmp_path, SweepSettings.from_toml(out / "settings.toml"), figures=False)
    assert fresh.stats["computed"] == TINY.n_conditions
    for name in ("table1.csv", "best.csv", "tradeoff.csv", "pareto.csv"):
        assert (tmp_path / name).read_bytes() == (out / name).read_bytes(), name
    frames_identical(pd.read_parquet(tmp_path / "runs.parquet"),
                     pd.read_parquet(out / "runs.parquet"))


def test_best_table_messages_saved_against_periodic(tiny_out):
    rep, _ = tiny_out
    b = rep.result.best
    per = b[b.controller == "periodic"].set_index(["condition", "priority"])
    for r in b[b.controller == "et"].itertuples():
        p = per.loc[(r.condition, r.priority)]
        assert r.messages_saved == pytest.approx(1 - r.updates / p.updates)
        assert r.tf == pytest.approx(r.updates / r.T)


# --- CLI -----------------------------------------------------------------------------------


def test_cli_reproduce_and_tune(tmp_path):
    s = TINY.replace(distances=(2.0,), headings_deg=(5.0, 175.0))
    s.to_toml(tmp_path / "s.toml")
    runner = CliRunner()
    r = runner.invoke(app, ["reproduce", "--out", str(tmp_path / "o"), "--settings",
                            str(tmp_path / "s.toml"), "--quiet"])
    assert r.exit_code == 0, r.output
    assert "2 chunks (2 computed, 0 reused)" in r.output
    assert SweepSettings.from_toml(tmp_path / "o" / "settings.toml") == s
    r = runner.invoke(app, ["tune", "--settings", str(tmp_path / "s.toml"), "-d", "0.5",
                            "--heading", "45", "--json", "--out", str(tmp_path / "r.csv")])
    assert r.exit_code == 0, r.output
    assert '"controller": "et"' in r.output
    assert len(pd.read_csv(tmp_path / "r.csv")) == s.n_gains


@pytest.mark.parametrize(
    ("args", "text"),
    [
        (["tune", "-d", "-1"], "distances[0] = -1.0"),
        (["tune", "--heading", "190"], "headings_deg[0] = 190.0"),
        (["tune", "--out", "x.txt"], "--out"),
        (["reproduce", "--settings", "/no/such/file.toml"], "existing TOML file"),
        (["reproduce", "--local-cluster", "0"], "local_cluster = 0"),
        (["reproduce", "--scheduler", "nonsense"], "scheduler = 'nonsense'"),
    ],
)
def test_cli_bad_input_one_line_exit_2(args, text, tmp_path):
    r = CliRunner().invoke(app, [*args] + (["--out", str(tmp_path / "o")]
                                           if args[0] == "reproduce" else []))
    assert r.exit_code == 2
    assert text in r.output
    assert "Traceback" not in r.output and len(r.output.strip().splitlines()) == 1


# --- the full-resolution reproduction (slow) --------------------------------------------


@pytest.mark.slow
def test_full_reproduce_meets_table1_targets(tmp_path):
    rep = reproduce(tmp_path, figures=False)
    cmp = pd.read_csv(tmp_path / "table1_comparison.csv")
    metrics = cmp[cmp.column != "avg_tf_hz"]
    per = metrics[metrics.controller == "periodic"]
    assert per[per.priority == "speed"].rel_diff.abs().max() <= 0.02
    assert per[per.priority == "distance"].rel_diff.abs().max() <= 0.10
    ours = pd.read_csv(tmp_path / "table1.csv")
    assert (ours[ours.controller == "et"].avg_tf_hz < 5.0).all()
    assert rep.stats["computed"] == 54
    assert os.path.exists(tmp_path / "settings.toml")
