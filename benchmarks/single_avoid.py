"""The onboard filter's cost in the single-robot engine, as JSON.

``--n`` runs of :func:`etnav.simulate` on a 24 m x 24 m floor with ``--discs`` round
obstacles (radius 0.2-0.6 m, seeded), each run from a free start to a free goal 4-8 m
away (drawn with seed 1, starts and goals at least 0.6 m from any disc), event trigger at
5 Hz; the same batch with the filter (``world=``, ``avoidance=SafetyFilter()``) and
without, ``--repeats`` rounds in turn after a warm-up of each (compile time left out),
median wall seconds on all cores (``NUMBA_NUM_THREADS`` as set).

``robot_samples_per_s`` with and without the filter (its runs are longer: they go
around the discs, and the runs whose goal lies behind a disc stall against it: a filter
is not a planner), ``on_over_off``: the cost per robot-sample with the filter over
without, ``filter_us_per_robot_sample``: the difference per robot-sample, in
microseconds of wall time; ``converged`` (within ``t_max`` = 120 s), the filter's active
share of the simulated time and the deadlocks.

Usage::

    python benchmarks/single_avoid.py
    python benchmarks/single_avoid.py --n 20000 --discs 60 --repeats 7
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numba
import numpy as np

import etnav
from etnav.world import SafetyFilter
from etnav.world.obstacles import empty_grid, obstacle, rasterize


def batch(n: int, discs: int) -> tuple[object, np.ndarray, np.ndarray]:
    """The map, the (n, 3) starts and the (n, 2) goals."""
    rng = np.random.default_rng(1)
    c = rng.uniform(1.0, 23.0, (discs, 2))
    r = rng.uniform(0.2, 0.6, discs)
    grid = rasterize(empty_grid((0.0, 0.0, 24.0, 24.0), 0.05), [
        obstacle({"kind": "circle", "center": c[i].tolist(), "radius": float(r[i])}, i)
        for i in range(discs)])

    def free(p: np.ndarray) -> np.ndarray:
        d = np.hypot(p[:, None, 0] - c[None, :, 0], p[:, None, 1] - c[None, :, 1]) - r
        return (d.min(axis=1) > 0.6) & (p >= 1.0).all(axis=1) & (p <= 23.0).all(axis=1)

    starts, goals = [], []
    while sum(len(s) for s in starts) < n:
        s = rng.uniform(1.0, 23.0, (4 * n, 2))
        ang = rng.uniform(-np.pi, np.pi, 4 * n)
        g = s + rng.uniform(4.0, 8.0, 4 * n)[:, None] * np.column_stack([np.cos(ang),
                                                                         np.sin(ang)])
        ok = free(s) & free(g)
        starts.append(np.column_stack([s[ok], rng.uniform(-np.pi, np.pi, ok.sum())]))
        goals.append(g[ok])
    return grid, np.vstack(starts)[:n], np.vstack(goals)[:n]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=10_000, help="runs (10,000)")
    ap.add_argument("--discs", type=int, default=40, help="round obstacles (40)")
    ap.add_argument("--repeats", type=int, default=5, help="timed rounds (5)")
    a = ap.parse_args(argv)
    if a.n < 1 or a.discs < 1 or a.repeats < 1:
        ap.error("--n, --discs and --repeats must be positive")
    grid, x0, goal = batch(a.n, a.discs)
    kw = {"on": dict(world=grid, avoidance=SafetyFilter()), "off": {}}
    runs = {k: etnav.simulate(x0, goal=goal, t_max=120.0, **v) for k, v in kw.items()}
    wall: dict[str, list[float]] = {"on": [], "off": []}
    for _ in range(a.repeats):
        for k, v in kw.items():
            t = time.perf_counter()
            etnav.simulate(x0, goal=goal, t_max=120.0, **v)
            wall[k].append(time.perf_counter() - t)
    samples = {k: int(r.n_ticks.sum()) for k, r in runs.items()}
    med = {k: statistics.median(v) for k, v in wall.items()}
    per = {k: med[k] / samples[k] for k in med}
    on = runs["on"]
    out = {
        "benchmark": "single_avoid", "n": a.n, "discs": a.discs, "repeats": a.repeats,
        "threads": numba.get_num_threads(), "wall_s": med, "robot_samples": samples,
        "robot_samples_per_s": {k: samples[k] / med[k] for k in med},
        "on_over_off": per["on"] / per["off"],
        "filter_us_per_robot_sample": (per["on"] - per["off"]) * 1e6,
        "converged": {k: int((r.status == 0).sum()) for k, r in runs.items()},
        "filter_active_share": float(on.avoidance.active_s.sum() / on.T.sum()),
        "deadlocks": int(on.avoidance.deadlocks.sum()),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
