"""Benchmark: the fleet engine on the shipped 1,000-robot scenario (not a timed test).

Runs ``scale1000`` (1,000 robots, ~60 s loop missions at 5 Hz, lossy late network) with
its event trigger, after one warm-up run (compilation), ``--repeats`` times, and reports
the median wall time and ``realtime_factor = simulated time / wall time`` (simulated
time: the fleet's completion time). In the same run it measures the baseline of the same
scenario on a perfect network, and the scenario with a finite channel capacity (the
tick-synchronous path), so that ratios compare like with like.

    python benchmarks/fleet.py --json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

from etnav.fleet.network import Network
from etnav.fleet.scenario import load_scenario


def _measure(sc, network, repeats):
    sc.run(network=network)  # warm-up: compile / load the cache
    walls, res = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        res = sc.run(network=network)
        walls.append(time.perf_counter() - t)
    wall = statistics.median(walls)
    ticks = float(np.sum(np.ceil(res.T / res.h)))
    return {"wall_s": wall, "wall_min_s": min(walls), "sim_time_s": res.sim_time,
            "mean_mission_s": float(np.mean(res.T)), "completed": int(res.completed.sum()),
            "realtime_factor": res.sim_time / wall, "robot_ticks_per_s": ticks / wall,
            "messages": int(res.n_messages.sum())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", default="scale1000")
    a = ap.parse_args()
    sc = load_scenario(a.scenario)
    lossy = _measure(sc, sc.network, a.repeats)
    perfect = _measure(sc, Network(), a.repeats)
    cap = _measure(sc, sc.network.with_(capacity=sc.n_robots), a.repeats)
    out = {
        "benchmark": "fleet", "scenario": sc.name, "robots": sc.n_robots,
        "rate_hz": float(sc.trigger.rate_hz), "trigger": sc.trigger.name,
        "threads": int(os.environ.get("NUMBA_NUM_THREADS", os.cpu_count() or 1)),
        "realtime_factor": lossy["realtime_factor"], "wall_s": lossy["wall_s"],
        "sim_time_s": lossy["sim_time_s"], "robot_ticks_per_s": lossy["robot_ticks_per_s"],
        "network": lossy, "perfect_network": perfect, "capacity_fleet": cap,
        "ratio_network_vs_perfect": lossy["wall_s"] / perfect["wall_s"],
        "target_realtime_factor": 1000.0,
    }
    if a.json:
        print(json.dumps(out))
    else:
        for k in ("network", "perfect_network", "capacity_fleet"):
            v = out[k]
            print(f"{k:22s} wall {v['wall_s'] * 1e3:7.1f} ms  sim {v['sim_time_s']:6.1f} s  "
                  f"x{v['realtime_factor']:7.0f} real time  "
                  f"{v['robot_ticks_per_s']:.3g} robot-ticks/s")


if __name__ == "__main__":
    main()
