"""Onboard collision avoidance at fleet scale, as JSON.

Two fleets, each run with the safety filter on and off in one process (after a warm-up
run of each, so compile time is left out), ``--repeats`` rounds in turn, median wall
seconds on all cores (``NUMBA_NUM_THREADS`` as set):

- ``warehouse``: the shipped ``warehouse20`` scenario tiled ``--tiles R x C`` times
  (default 5 x 10: 1,000 robots on a 345 m x 112.5 m map of 50 warehouse halls 2.5 m
  apart, :data:`GAP_M`), each hall's 20 robots on their own pre-planned missions, the
  scenario's Wi-Fi network with its shared downlink of 25 commands per tick per hall,
  and its trigger, with the supervisor's replanning (``--replan-window``; 0: none).
  ``realtime_on`` is simulated time over wall time with avoidance (the goal: at least
  500x on a 2-core machine; the map's distance fields, computed once per map, are left
  out with the warm-up), ``on_over_off`` the wall-time ratio
  with and without it, ``filter_us_per_robot_sample`` the difference per robot and
  5 Hz sample.
- ``grid``: ``--grid-n`` robots (default 1,024 and 10,000) of the shipped ``scale1000``
  missions on a square grid 4 m apart (``benchmarks/big_fleet.py``), no map: the 6 m x
  8 m loops of neighbours overlap, so robots meet now and then. The cost per robot and
  sample at both sizes shows whether the neighbour search (a spatial hash in compiled
  code) keeps the cost linear: ``per_sample_ratio`` is the 10,000-robot cost per
  robot-sample over the 1,024-robot one (1.0: linear).

Each entry also gives completed missions, messages, the filter's active share, the
smallest separation, deadlocks and unresolved ones.

Usage::

    python benchmarks/avoidance.py                       # both, default sizes
    python benchmarks/avoidance.py --tiles 2x5 --grid-n 400 --repeats 1
    python benchmarks/avoidance.py --tiles 5x10 --grid-n --repeats 3   # the warehouse only
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from etnav.fleet.missions import Mission
from etnav.fleet.scenario import load_scenario
from etnav.fleet.simulate import simulate_fleet
from etnav.world import OccupancyGrid, SafetyFilter

sys.path.insert(0, str(Path(__file__).resolve().parent))
from big_fleet import grid_scenario  # benchmarks/ is not a package

#: Unknown (blocked) cells between two halls, m: more than the sensing radius, since the
#: filter senses robots through walls (a lidar would not), so that the halls do not
#: interact and each runs as ``warehouse20`` does.
GAP_M = 2.5


def parse_tiles(text: str) -> tuple[int, int]:
    """``"ROWSxCOLS"`` (``--tiles``) as two positive counts; SystemExit naming it."""
    try:
        rows, cols = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SystemExit(f"--tiles: expected ROWSxCOLS such as 5x10, got {text!r}") from None
    if rows < 1 or cols < 1:
        raise SystemExit(f"--tiles: expected positive counts, got {text!r}")
    return rows, cols


def tiled_warehouse(rows: int, cols: int) -> dict[str, Any]:
    """``simulate_fleet`` arguments of ``warehouse20`` tiled ``rows x cols`` times."""
    sc = load_scenario("warehouse20")
    assert sc.world is not None and sc.avoidance is not None
    g = sc.world.grid
    pad = round(GAP_M / g.resolution)
    hall = np.pad(g.state, ((0, pad), (0, pad)), constant_values=-1)
    w, h = hall.shape[1] * g.resolution, hall.shape[0] * g.resolution
    big = OccupancyGrid(state=np.tile(hall, (rows, cols)), resolution=g.resolution,
                        origin=g.origin, source=f"warehouse x {rows}x{cols}")
    x0, missions, fp = [], [], []
    for a in range(rows):
        for b in range(cols):
            off = np.array([b * w, a * h])
            for p, m, r in zip(np.asarray(sc.x0), sc.missions, sc.world.footprint,
                               strict=True):
                x0.append([p[0] + off[0], p[1] + off[1], p[2]])
                missions.append(Mission(np.asarray(m.waypoints) + off, radius=m.radius,
                                        pass_through=m.pass_through))
                fp.append(r)
    cap = sc.network.capacity  # one access point per hall
    net = sc.network if cap is None else sc.network.with_(capacity=cap * rows * cols)
    return dict(x0=np.array(x0), missions=missions, limits=sc.limits, gains=sc.gains,
                trigger=sc.trigger, network=net, eps=sc.eps, seed=sc.seed,
                grid=big, footprint=np.array(fp), filt=sc.avoidance)


def grid_fleet(n: int) -> dict[str, Any]:
    """``simulate_fleet`` arguments of ``n`` robots of the ``scale1000`` missions."""
    side = math.isqrt(n)
    if side * side != n:
        raise SystemExit(f"--grid-n: {n} is not a square number of robots")
    sc = load_scenario(grid_scenario(side, side))
    return dict(x0=np.asarray(sc.x0), missions=list(sc.missions), limits=sc.limits,
                gains=sc.gains, trigger=sc.trigger, network=sc.network, eps=sc.eps,
                seed=sc.seed, grid=None, footprint=0.25, filt=SafetyFilter())


def _run(kw: dict[str, Any], on: bool) -> tuple[float, Any]:
    args = {k: v for k, v in kw.items() if k != "filt"}
    t = time.perf_counter()
    r = simulate_fleet(**args, avoidance=kw["filt"] if on else None)
    return time.perf_counter() - t, r


def measure(name: str, kw: dict[str, Any], repeats: int) -> dict[str, Any]:
    """Median wall seconds with and without the filter, and what the runs gave."""
    res: dict[bool, Any] = {}
    for on in (True, False):  # warm-up: compile both kernels
        _, res[on] = _run(kw, on)
    walls: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(repeats):
        for on in (True, False):
            w, res[on] = _run(kw, on)
            walls[on].append(w)
    on_s, off_s = (statistics.median(walls[v]) for v in (True, False))
    r_on, r_off = res[True], res[False]
    n = len(r_on)
    rate = float(getattr(kw["trigger"], "rate_hz", 5.0))
    samples = float(np.sum(r_on.T)) * rate  # robot-samples of the filtered run
    samples_off = float(np.sum(r_off.T)) * rate
    av = r_on.avoidance
    out: dict[str, Any] = {
        "fleet": name, "robots": n, "repeats": repeats,
        "sim_time_on_s": float(r_on.sim_time), "sim_time_off_s": float(r_off.sim_time),
        "wall_on_s": on_s, "wall_off_s": off_s,
        "realtime_on": float(r_on.sim_time) / on_s,
        "realtime_off": float(r_off.sim_time) / off_s,
        "on_over_off": on_s / off_s,
        "robot_samples_on": samples,
        "us_per_robot_sample_on": 1e6 * on_s / samples,
        "us_per_robot_sample_off": 1e6 * off_s / samples_off,
        # the filter's cost: per robot-sample with it less per robot-sample without it
        "filter_us_per_robot_sample": 1e6 * (on_s / samples - off_s / samples_off),
        "completed_on": int(np.sum(r_on.status == 0)),
        "completed_off": int(np.sum(r_off.status == 0)),
        "messages_on": int(np.sum(r_on.n_messages)),
        "messages_off": int(np.sum(r_off.n_messages)),
        "filter_active_share": float(np.sum(av.active_s) / max(np.sum(r_on.T), 1e-9)),
        "min_separation_m": float(np.nanmin(av.min_separation)),
        "deadlocks": int(np.sum(av.deadlocks)),
        "unresolved": int(np.sum(av.unresolved)),
        "replans": int(np.sum(av.replans)),
    }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tiles", default="5x10", help="warehouse tiles ROWSxCOLS ('' to skip)")
    ap.add_argument("--grid-n", type=int, nargs="*", default=[1024, 10000],
                    help="robot counts of the grid fleet (square numbers)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--replan-window", type=float, default=None,
                    help="the warehouse's SafetyFilter.replan_window, s (0: no replanning; "
                         "default: the scenario's, 10 s)")
    a = ap.parse_args()
    if a.repeats < 1:
        raise SystemExit(f"--repeats must be at least 1, got {a.repeats}")
    import numba

    rows: list[dict[str, Any]] = []
    if a.tiles:
        tr, tc = parse_tiles(a.tiles)
        kw = tiled_warehouse(tr, tc)
        if a.replan_window is not None:
            kw["filt"] = dataclasses.replace(kw["filt"], replan_window=a.replan_window)
        entry = measure(f"warehouse{tr}x{tc}", kw, a.repeats)
        entry["replan_window_s"] = kw["filt"].replan_window
        rows.append(entry)
        print(json.dumps(rows[-1]), flush=True)
    for n in a.grid_n:
        rows.append(measure(f"grid{n}", grid_fleet(n), a.repeats))
        print(json.dumps(rows[-1]), flush=True)
    grid = [r for r in rows if r["fleet"].startswith("grid")]
    summary: dict[str, Any] = {"threads": numba.get_num_threads()}
    if len(grid) >= 2:
        small, large = grid[0], grid[-1]
        summary["per_sample_ratio"] = (large["us_per_robot_sample_on"]
                                       / small["us_per_robot_sample_on"])
        summary["robots_ratio"] = large["robots"] / small["robots"]
    print(json.dumps({"summary": summary}))


if __name__ == "__main__":
    main()
