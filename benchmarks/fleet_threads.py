"""The fleet's scaling curve from 20 to 10,000 robots: the serial loop, the parallel
loop on 1 thread and the parallel loop on 2 threads, in one process, as JSON.

The fleet is the shipped ``scale1000`` scenario's missions, trigger and lossy network on
a 100 x 100 grid (``benchmarks/big_fleet.py``); each N runs its first N robots (or
``--scenario NAME`` for a shipped scenario). Per N, after one warm-up run of each
variant, ``--repeats`` rounds of the three in turn (``numba.set_num_threads`` switches
the thread count between runs) give the median wall seconds of each, and:

- ``scale_1_to_2``: parallel loop, wall on 1 thread over wall on 2 (the curve);
- ``parallel_over_serial``: parallel loop on 2 threads over the serial loop (above 1:
  the parallel loop is slower; ``etnav`` runs fleets of at most
  ``etnav.engine.fleet_kernel.SERIAL_MAX`` robots on the serial loop);
- ``same_bits``: the three gave identical results.

Usage::

    python benchmarks/fleet_threads.py                      # 20 64 200 1000 3000 10000
    python benchmarks/fleet_threads.py --n 64 1000 --repeats 9
    python benchmarks/fleet_threads.py --scenario warehouse20 --n 20
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np

from etnav.engine import fleet_kernel as K
from etnav.fleet.scenario import load_scenario
from etnav.fleet.simulate import simulate_fleet

sys.path.insert(0, str(Path(__file__).resolve().parent))
from big_fleet import grid_scenario  # benchmarks/ is not a package

FIELDS = ("T", "s", "updates", "keepalives", "final")


def _run(sc: Any, n: int, serial: bool, threads: int) -> tuple[float, Any]:
    saved = K.SERIAL_MAX
    K.SERIAL_MAX = n if serial else 0  # the loop kernel_for picks (restored below)
    numba.set_num_threads(threads)
    try:
        t = time.perf_counter()
        r = simulate_fleet(np.asarray(sc.x0)[:n], list(sc.missions)[:n], limits=sc.limits,
                           gains=sc.gains, trigger=sc.trigger, network=sc.network,
                           eps=sc.eps, t_max=sc.t_max, seed=1)
        return time.perf_counter() - t, r
    finally:
        K.SERIAL_MAX = saved
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[20, 64, 200, 1000, 3000, 10_000])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", default=None,
                    help="a shipped scenario (default: scale1000's missions, 100 x 100)")
    a = ap.parse_args()
    if a.repeats < 1:
        ap.error(f"--repeats must be at least 1, got {a.repeats}")
    threads = numba.config.NUMBA_NUM_THREADS
    if threads < 2:
        ap.error(f"needs NUMBA_NUM_THREADS >= 2 for the curve, got {threads}")
    sc = load_scenario(a.scenario or grid_scenario(100, 100))
    for n in a.n:
        if not 1 <= n <= len(sc.x0):
            ap.error(f"--n: each N must be in [1, {len(sc.x0)}], got {n}")
    variants = {"serial": (True, 2), "parallel_1": (False, 1), "parallel_2": (False, 2)}
    out: dict[str, Any] = {"benchmark": "fleet_threads",
                           "scenario": a.scenario or "scale1000 on 100 x 100",
                           "threads": threads, "serial_max": K.SERIAL_MAX,
                           "repeats": a.repeats, "by_n": {}}
    for n in a.n:
        for serial, thr in variants.values():
            _run(sc, n, serial, thr)  # warm-up: compile or load each loop
        walls: dict[str, list[float]] = {v: [] for v in variants}
        results: dict[str, Any] = {}
        for _ in range(a.repeats):
            for name, (serial, thr) in variants.items():
                t, results[name] = _run(sc, n, serial, thr)
                walls[name].append(t)
        med = {v: statistics.median(walls[v]) for v in variants}
        ref = results["serial"]
        same = all(np.array_equal(getattr(ref, f), getattr(results[v], f), equal_nan=True)
                   for v in ("parallel_1", "parallel_2") for f in FIELDS)
        out["by_n"][str(n)] = {
            **{f"{v}_s": med[v] for v in variants},
            "scale_1_to_2": statistics.median(
                [w1 / w2 for w1, w2 in zip(walls["parallel_1"], walls["parallel_2"], strict=True)]),
            "parallel_over_serial": med["parallel_2"] / med["serial"],
            "same_bits": same}
        print(f"N={n:>6}: serial {med['serial']:.4f} s, parallel 1 thread "
              f"{med['parallel_1']:.4f} s, 2 threads {med['parallel_2']:.4f} s, "
              f"1->2 {out['by_n'][str(n)]['scale_1_to_2']:.2f}x", file=sys.stderr)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
