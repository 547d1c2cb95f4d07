"""A fleet robustness study on one process against a 2-worker Dask ``LocalCluster``, as
JSON (wall seconds on all cores, the same machine, in turn).

The study: ``--scenario`` (default ``warehouse20``: avoidance on) over ``noise_xy`` x ``delay``
(``--grid`` values of each) with ``--reps`` repetitions, for the periodic controller
and the scenario's trigger
(:func:`etnav.study.fleet_stages_sweep.fleet_stage_sweep`, a fresh output each time, so
every cell is computed). ``speedup`` is one process's wall time over the cluster's
(the cluster started inside the timing, as ``--local-cluster 2`` does);
``startup_s`` the time to start a cluster and run one trivial task on each worker;
``overhead_per_cell_s`` what the cluster costs per cell beyond an even split of the
one-process time and its start: ``(cluster - startup - one_process / 2) / cells`` (each
worker's first cell also imports etnav and loads the compiled engine from the disk
cache). A fleet of 20 robots runs on one thread (the serial loop), so one process uses
one core.

Usage::

    python benchmarks/robustness_dask.py                 # 2 x 2 grid, 8 reps, 3 rounds
    python benchmarks/robustness_dask.py --scenario swap16 --grid 3 --reps 8 --repeats 1
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from etnav import load_scenario
from etnav.study.fleet_stages_sweep import FleetSweepSettings, fleet_stage_sweep


def _study(grid: int, reps: int) -> FleetSweepSettings:
    return FleetSweepSettings(noise_xy=tuple(0.02 * j for j in range(grid)),
                              tau=tuple(0.1 * j for j in range(grid)), reps=reps)


def _startup() -> float:
    from distributed import Client, LocalCluster

    t = time.perf_counter()
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        client.run(lambda: None)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="warehouse20", help="a fleet scenario")
    ap.add_argument("--grid", type=int, default=2, help="values per axis (>= 1)")
    ap.add_argument("--reps", type=int, default=8, help="repetitions per cell (>= 2)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds, median reported")
    a = ap.parse_args()
    for name, v, low in (("--grid", a.grid, 1), ("--reps", a.reps, 2), ("--repeats",
                                                                       a.repeats, 1)):
        if v < low:
            raise SystemExit(f"{name} must be at least {low}, got {v}")
    sc = load_scenario(a.scenario)
    st = _study(a.grid, a.reps)
    cells = len(st.cells(sc))
    with tempfile.TemporaryDirectory() as tmp:
        fleet_stage_sweep(sc, _study(1, 2), out=Path(tmp) / "warm.jsonl")  # compile once
        one, two = [], []
        for r in range(a.repeats):
            for label, kw, acc in (("one", {}, one), ("two", {"local_cluster": 2}, two)):
                t = time.perf_counter()
                fleet_stage_sweep(sc, st, out=Path(tmp) / f"{label}{r}.jsonl", **kw)
                acc.append(time.perf_counter() - t)
        start = statistics.median(_startup() for _ in range(a.repeats))
    w1, w2 = statistics.median(one), statistics.median(two)
    print(json.dumps({
        "study": f"{sc.name}, noise_xy x delay {a.grid} x {a.grid}, {a.reps} reps",
        "cells": cells, "runs": cells * a.reps, "repeats": a.repeats,
        "one_process_s": w1, "local_cluster_2_s": w2, "speedup": w1 / w2,
        "startup_s": start, "overhead_per_cell_s": (w2 - start - w1 / 2) / cells,
        "per_cell_one_process_s": w1 / cells,
    }, indent=1))


if __name__ == "__main__":
    main()
