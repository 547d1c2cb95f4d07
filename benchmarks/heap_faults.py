"""Page faults of the batch engine in a process that also runs fleets, with glibc's
thresholds fixed by ``etnav.engine.heap.keep_heap`` and left to glibc, as JSON.

Each variant is a process of its own (``ETNAV_KEEP_HEAP=1`` / ``0``): after a warm-up, it
runs ``scale1000`` and then 50,000 runs of ``benchmarks/engine.py``'s workload, ``--rounds``
times, and counts the minor page faults (``ru_minflt``) and wall seconds of each engine
call. Prints the medians per variant and ``faults_ratio`` (left over fixed).

Usage::

    python benchmarks/heap_faults.py
    python benchmarks/heap_faults.py --rounds 20 --n 20000
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, resource, statistics, sys, time
sys.path.insert(0, sys.argv[1])
import baselines as B
from etnav.fleet.scenario import load_scenario
w = B.workload(int(sys.argv[2]), 0)
sc = load_scenario("scale1000")
B.run_etnav(w)
sc.run()
faults, walls = [], []
for _ in range(int(sys.argv[3])):
    sc.run()
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t = time.perf_counter()
    B.run_etnav(w)
    walls.append(time.perf_counter() - t)
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
print(json.dumps({"faults": statistics.median(faults), "wall_s": statistics.median(walls)}))
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=12, help="fleet + engine rounds (12)")
    ap.add_argument("--n", type=int, default=50_000, help="engine runs (5e4)")
    a = ap.parse_args(argv)
    if a.rounds < 1 or a.n < 1:
        ap.error("--rounds and --n must be at least 1")
    out: dict[str, object] = {"benchmark": "heap_faults", "n": a.n, "rounds": a.rounds}
    for name, flag in (("fixed", "1"), ("left", "0")):
        env = {**os.environ, "ETNAV_KEEP_HEAP": flag}
        r = subprocess.run([sys.executable, "-c", CHILD, str(HERE), str(a.n), str(a.rounds)],
                           env=env, capture_output=True, text=True, check=True)
        out[name] = json.loads(r.stdout.strip().splitlines()[-1])
    fixed, left = out["fixed"], out["left"]
    assert isinstance(fixed, dict) and isinstance(left, dict)
    out["faults_ratio"] = left["faults"] / max(fixed["faults"], 1)
    out["wall_ratio"] = left["wall_s"] / fixed["wall_s"]
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
