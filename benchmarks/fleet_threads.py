"""The fleet's serial loop against its parallel loop on the first N robots of a shipped
scenario (``--scenario``, default ``scale1000``: its missions, trigger and lossy
network), in the same process, as JSON.

Per N: the median wall seconds of ``--repeats`` alternating runs of each loop (after one
warm-up run of each) and ``parallel_over_serial`` (above 1: the parallel loop is slower),
with a check that both give the same bits. ``etnav`` runs fleets of at most
``etnav.engine.fleet_kernel.SERIAL_MAX`` robots on the serial loop.

Usage::

    python benchmarks/fleet_threads.py --n 20 64 200 1000 --repeats 7
    python benchmarks/fleet_threads.py --scenario warehouse20 --n 20
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import numba
import numpy as np

from etnav.engine import fleet_kernel as K
from etnav.fleet.scenario import load_scenario
from etnav.fleet.simulate import simulate_fleet


def _run(sc: Any, n: int, serial: bool) -> tuple[float, Any]:
    saved = K.SERIAL_MAX
    K.SERIAL_MAX = n if serial else 0  # the loop kernel_for picks (restored below)
    try:
        t = time.perf_counter()
        r = simulate_fleet(np.asarray(sc.x0)[:n], list(sc.missions)[:n], limits=sc.limits,
                           gains=sc.gains, trigger=sc.trigger, network=sc.network,
                           eps=sc.eps, t_max=sc.t_max, seed=1)
        return time.perf_counter() - t, r
    finally:
        K.SERIAL_MAX = saved


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[20, 64, 200])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--scenario", default="scale1000")
    a = ap.parse_args()
    sc = load_scenario(a.scenario)
    out: dict[str, Any] = {"benchmark": "fleet_threads", "scenario": a.scenario,
                           "threads": numba.get_num_threads(),
                           "serial_max": K.SERIAL_MAX, "repeats": a.repeats, "by_n": {}}
    for n in a.n:
        if not 1 <= n <= len(sc.x0):
            ap.error(f"--n: each N must be in [1, {len(sc.x0)}], got {n}")
        _run(sc, n, True)
        _run(sc, n, False)  # warm-up: compile or load each loop
        ser, par = [], []
        for _ in range(a.repeats):
            ts, rs = _run(sc, n, True)
            tp, rp = _run(sc, n, False)
            ser.append(ts)
            par.append(tp)
        same = all(np.array_equal(getattr(rs, f), getattr(rp, f), equal_nan=True)
                   for f in ("T", "s", "updates", "keepalives", "final"))
        out["by_n"][str(n)] = {"serial_s": statistics.median(ser),
                               "parallel_s": statistics.median(par),
                               "parallel_over_serial": statistics.median(par) /
                               statistics.median(ser), "same_bits": same}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
