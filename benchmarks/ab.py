"""A/B benchmark of two etnav source folders: engine and fleet, same workload, same bits.

Each side runs in its own process (``PYTHONPATH=<src>``), the sides alternating A B, B A,
A B... so that drifts of a shared machine hit both alike. Per process: the engine on the
workload of ``benchmarks/engine.py`` (``baselines.workload``, event trigger, metrics on)
and the fleet on the shipped ``scale1000`` scenario (lossy network), each after a warm-up
(compilation or the disk cache), timed ``--repeat`` times by process CPU time (all
threads; use ``--threads 1`` on a noisy machine, see ``docs/developer.md``) and by wall
time. A digest of the results checks that both sides give the same bits.

Usage::

    python benchmarks/ab.py src /path/to/etnav-0.1.1/src            # A = new, B = old
    python benchmarks/ab.py src ../v011/src --rounds 3 --threads 1 --n 50000

Prints one JSON object: per side the median CPU and wall seconds, and
``speed_a_over_b`` (``median time B / median time A``: above 1, A is faster) for the
engine and the fleet, plus ``same_bits``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent

CHILD = r"""
import hashlib, json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import baselines as B
try:
    from etnav.scenario import load_scenario
except ImportError:  # after the layout move
    from etnav.fleet.scenario import load_scenario

n, repeat, what = int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]

def digest(*arrays):
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return h.hexdigest()[:16]

def timed(fn):
    fn()  # warm-up: compile or load the cache
    cpu, wall, out = [], [], None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return cpu, wall, out

res = {}
if "engine" in what:
    w = B.workload(n, 0)
    cpu, wall, o = timed(lambda: B.run_etnav(w))
    res["engine"] = {"cpu_s": cpu, "wall_s": wall, "robot_samples": int(o.robot_samples),
                     "digest": digest(o.T, o.s, o.ih, o.updates, o.final, o.status)}
if "fleet" in what:
    sc = load_scenario("scale1000")
    cpu, wall, r = timed(lambda: sc.run())
    res["fleet"] = {"cpu_s": cpu, "wall_s": wall,
                    "digest": digest(r.T, r.s, r.updates, r.n_messages, r.final)}
print(json.dumps(res))
"""


def _child(src: Path, n: int, repeat: int, what: str, threads: int | None) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(src))
    if threads:
        env["NUMBA_NUM_THREADS"] = str(threads)
    out = subprocess.run([sys.executable, "-c", CHILD, str(HERE), str(n), str(repeat), what],
                         env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"benchmark of {src} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", type=Path, help="source folder A (holding etnav/)")
    ap.add_argument("b", type=Path, help="source folder B (holding etnav/)")
    ap.add_argument("--rounds", type=int, default=3, help="A/B process pairs (3)")
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per process (5)")
    ap.add_argument("--n", type=int, default=50_000, help="engine runs (5e4)")
    ap.add_argument("--threads", type=int, default=None, help="NUMBA_NUM_THREADS")
    ap.add_argument("--only", choices=("engine", "fleet", "both"), default="both")
    a = ap.parse_args(argv)
    what = "engine,fleet" if a.only == "both" else a.only
    sides: dict[str, list[dict[str, Any]]] = {"a": [], "b": []}
    for r in range(a.rounds):
        order = ("a", "b") if r % 2 == 0 else ("b", "a")
        for side in order:
            sides[side].append(_child(getattr(a, side).resolve(), a.n, a.repeat, what,
                                      a.threads))
    out: dict[str, Any] = {"a": str(a.a), "b": str(a.b), "rounds": a.rounds,
                           "repeat": a.repeat, "threads": a.threads, "n": a.n}
    for bench in what.split(","):
        med = {}
        for side in ("a", "b"):
            cpu = [t for run in sides[side] for t in run[bench]["cpu_s"]]
            wall = [t for run in sides[side] for t in run[bench]["wall_s"]]
            med[side] = {"cpu_s": statistics.median(cpu), "wall_s": statistics.median(wall),
                         "cpu_min_s": min(cpu), "wall_min_s": min(wall)}
        digests = {run[bench]["digest"] for s in ("a", "b") for run in sides[s]}
        out[bench] = {
            **{f"{side}_{k}": v for side in ("a", "b") for k, v in med[side].items()},
            "speed_a_over_b_cpu": med["b"]["cpu_s"] / med["a"]["cpu_s"],
            "speed_a_over_b_wall": med["b"]["wall_s"] / med["a"]["wall_s"],
            "speed_a_over_b_cpu_best": med["b"]["cpu_min_s"] / med["a"]["cpu_min_s"],
            "same_bits": len(digests) == 1,
        }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
