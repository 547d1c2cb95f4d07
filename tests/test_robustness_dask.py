"""Robustness studies on Dask (etnav.study.robustness.run_rows through the sweeps'
executor, etnav.study.store.execute): the same table bytes on one process, a 2-worker
LocalCluster and an external scheduler started here (``dask scheduler`` / ``dask
worker`` on 127.0.0.1); a study resumes across executors without recomputing a finished
cell; a worker that dies mid-cell loses nothing and the study completes."""

from __future__ import annotations

import functools
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from typer.testing import CliRunner

from etnav.cli import app
from etnav.study.robustness import run_rows

FLEET = ["robustness", "swap16", "--noise-xy", "0,0.02", "--reps", "2", "-q"]
SINGLE = ["robustness", "--noise-xy", "0,0.02", "--reps", "3", "--distance", "1",
          "--heading", "90", "--method", "efimov/event/none", "-q"]
TABLE = "swap16_robustness_stages.parquet"
JSONL = "swap16_robustness_stages.jsonl"


def _cli(args: list[str]) -> None:
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output


def _lines(path: Path) -> list[dict[str, object]]:
    return [json.loads(s) for s in path.read_text().splitlines() if s.strip()]


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """An external scheduler and one worker, as a user starts them."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    log = tmp_path_factory.mktemp("dask")
    procs = [subprocess.Popen(
        [sys.executable, "-m", mod, *args], stdout=(log / f"{mod}.log").open("w"),
        stderr=subprocess.STDOUT)
        for mod, args in (("distributed.cli.dask_scheduler",
                           ["--host", "127.0.0.1", "--port", str(port), "--no-dashboard"]),
                          ("distributed.cli.dask_worker",
                           [addr, "--nworkers", "1", "--nthreads", "1", "--no-dashboard"]))]
    try:
        from distributed import Client

        with Client(addr, timeout=60) as c:
            c.wait_for_workers(1, timeout=120)
        yield addr
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("local")
    _cli([*FLEET, "--out", str(out)])
    return out


def test_fleet_study_same_bytes_on_a_local_cluster_and_a_scheduler(
        local: Path, scheduler: str, tmp_path: Path) -> None:
    ref = (local / TABLE).read_bytes()
    for name, extra in (("cluster", ["--local-cluster", "2"]),
                        ("scheduler", ["--scheduler", scheduler])):
        out = tmp_path / name
        _cli([*FLEET, "--out", str(out), *extra])
        assert (out / TABLE).read_bytes() == ref, name
        rows = _lines(out / JSONL)
        assert sorted(r["key"] for r in rows) == sorted(r["key"] for r in _lines(local / JSONL))


def test_single_robot_study_same_bytes_on_a_local_cluster_and_a_scheduler(
        scheduler: str, tmp_path: Path) -> None:
    _cli([*SINGLE, "--out", str(tmp_path / "a")])
    _cli([*SINGLE, "--out", str(tmp_path / "b"), "--local-cluster", "2"])
    _cli([*SINGLE, "--out", str(tmp_path / "c"), "--scheduler", scheduler])
    name = "single_robustness.parquet"
    ref = (tmp_path / "a" / name).read_bytes()
    assert (tmp_path / "b" / name).read_bytes() == ref
    assert (tmp_path / "c" / name).read_bytes() == ref


@pytest.mark.parametrize("first, then", [("local", "cluster"), ("cluster", "local")])
def test_a_study_resumes_across_executors(local: Path, tmp_path: Path, first: str,
                                          then: str) -> None:
    ex = {"local": [], "cluster": ["--local-cluster", "2"]}
    out = tmp_path / "study"
    part = [a if a != "0,0.02" else "0" for a in FLEET]  # half the grid, then all of it
    _cli([*part, "--out", str(out), *ex[first]])
    half = _lines(out / JSONL)
    assert len(half) == 2  # periodic and event, noise 0
    _cli([*FLEET, "--out", str(out), *ex[then]])
    rows = _lines(out / JSONL)
    assert rows[:2] == half  # kept, not recomputed
    assert len(rows) == 4 and len({r["key"] for r in rows}) == 4
    assert (out / TABLE).read_bytes() == (local / TABLE).read_bytes()


def _die_once(marker: str, calls: str, j: int) -> dict[str, int]:
    """Cell ``j`` of a toy study: cell 1's first attempt kills its worker process."""
    with open(calls, "a") as fh:
        fh.write(f"{j}\n")
    if j == 1 and not os.path.exists(marker):
        Path(marker).write_text("died")
        os._exit(1)
    time.sleep(0.2)
    return {"value": j * j}


def test_a_worker_that_dies_mid_cell_loses_nothing(tmp_path: Path) -> None:
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers import nothing
    marker, calls = str(tmp_path / "died"), str(tmp_path / "calls")
    keys = [f"k{j}" for j in range(6)]
    rows = run_rows(keys, functools.partial(_die_once, marker, calls), tmp_path / "rows.jsonl",
                    None, local_cluster=2)
    assert [r["value"] for r in rows] == [j * j for j in range(6)]
    assert Path(marker).exists()  # a worker did die
    ran = [int(s) for s in Path(calls).read_text().split()]
    assert sorted(set(ran)) == list(range(6))
    assert all(ran.count(j) == 1 for j in range(6) if j != 1)  # finished cells: once
    assert ran.count(1) >= 2
    stored = _lines(tmp_path / "rows.jsonl")
    assert sorted(r["key"] for r in stored) == keys
    # and resumed on one process: nothing runs again
    again = run_rows(keys, functools.partial(_die_once, marker, calls), tmp_path / "rows.jsonl",
                     None)
    assert again == rows
    assert [int(s) for s in Path(calls).read_text().split()] == ran


def test_shared_keys_run_once(tmp_path: Path) -> None:
    calls = tmp_path / "calls"

    def work(j: int) -> dict[str, int]:
        with calls.open("a") as fh:
            fh.write(f"{j}\n")
        return {"j": j}

    seen: list[tuple[int, int]] = []
    rows = run_rows(["a", "b", "a", "c"], work, None, lambda d, t: seen.append((d, t)))
    assert [r["key"] for r in rows] == ["a", "b", "a", "c"]
    assert calls.read_text().split() == ["0", "1", "3"]
    assert seen[-1] == (4, 4)
