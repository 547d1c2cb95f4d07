"""Thread scaling in one run: this tree on 1 and 2 threads, 0.1.1 (or any other source
folder) on 2 threads, and the bare kernel that is the engine's limit, as JSON.

Three long-lived workers of ``benchmarks/ab.py`` (``new@1``, ``new@2`` and, with
``--old SRC``, ``old@2``; ``NUMBA_NUM_THREADS`` set per worker) take turns, one timed
run at a time, so that the runs compared are seconds apart on this noisy machine. The
order of the workers goes through every permutation (six rounds for three workers):
each worker follows each other one equally often, which matters here, because with a
plain rotation the worker that always ran after the 1-thread one came out 9 % slower
than an identical copy of itself. Per round and job the wall-time ratios are formed
inside the round and their medians (with interquartile ranges) are the figures:

- ``scale_1_to_2``: wall ``new@1 / new@2`` (the gain of the second core);
- ``new_over_old``: wall ``old@2 / new@2`` (above 1: this tree is faster on 2 threads);
- ``engine_over_bare``: wall ``bare@2 / engine@2`` (the engine's speed as a share of
  the bare loop of ``benchmarks/bare_kernel.py``, which has no metrics).

Jobs: ``engine`` (50,000 runs of ``benchmarks/engine.py``'s workload, event trigger,
metrics on), ``bare`` (the same runs through the bare kernel, this tree only),
``fleet`` (``scale1000``, 1,000 robots, lossy network) and ``fleet10k`` (the same
missions on a 100 x 100 grid: 10,000 robots), and ``limit``: a compute-only parallel
loop of Numba with equal chunks and no memory traffic, whose ``scale_1_to_2`` is what
the second core of this machine gives at best in the same window. ``same_bits``: the
workers gave the same digest for a job (``new@1`` and ``new@2``, every round;
``same_bits_as_old``: and ``old@2`` too, which need not hold where a fix changed
results). ``targets`` states each goal and whether the medians meet it.

Usage::

    python benchmarks/scaling.py --old /path/to/etnav-0.1.1/src --rounds 12
    python benchmarks/scaling.py --rounds 6 --jobs engine bare
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from ab import Worker  # noqa: E402  (benchmarks/ is not a package)

JOBS = ("limit", "engine", "bare", "fleet", "fleet10k")
# (job, ratio, goal, how the issue states it)
TARGETS = (
    ("fleet", "scale_1_to_2", 1.6, "at least"),
    ("fleet10k", "scale_1_to_2", 1.6, "at least"),
    ("fleet", "new_over_old", 1.0, "at least"),
    ("fleet10k", "new_over_old", 1.0, "at least"),
    ("engine", "scale_1_to_2", 1.7, "at least"),
    ("engine", "new_over_old", 1.0, "at least"),
    ("engine", "engine_over_bare", 0.8, "towards"),
)


def _summary(v: list[float]) -> dict[str, Any]:
    q = statistics.quantiles(v, n=4) if len(v) > 1 else [v[0]] * 3
    return {"median": statistics.median(v), "iqr": [q[0], q[2]], "n": len(v)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", type=Path, default=None,
                    help="source folder of the version to compare with (holding etnav/)")
    ap.add_argument("--rounds", type=int, default=12,
                    help="timed rounds (12; a multiple of 6 balances the orders)")
    ap.add_argument("--n", type=int, default=50_000, help="engine runs (5e4)")
    ap.add_argument("--jobs", nargs="+", choices=JOBS, default=list(JOBS))
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error(f"--rounds must be at least 1, got {a.rounds}")
    if a.n < 1:
        ap.error(f"--n must be at least 1, got {a.n}")
    if a.old is not None and not (a.old / "etnav").is_dir():
        ap.error(f"--old: {a.old} holds no etnav/ folder")
    src = HERE.parent / "src"
    workers = {"new@1": Worker(src, a.n, 1), "new@2": Worker(src, a.n, 2)}
    if a.old is not None:
        workers["old@2"] = Worker(a.old.resolve(), a.n, 2)
    names = list(workers)
    orders = list(itertools.permutations(names))
    wall: dict[str, dict[str, list[float]]] = {j: {w: [] for w in names} for j in a.jobs}
    digests: dict[str, dict[str, set[str]]] = {j: {w: set() for w in names} for j in a.jobs}
    try:
        for job in a.jobs:
            for name in names:
                if job == "bare" and name.startswith("old"):
                    continue
                workers[name].run(job)  # warm-up: compile or load the disk cache
        for r in range(a.rounds):
            order = orders[r % len(orders)]
            for job in a.jobs:
                for name in order:
                    if job == "bare" and name.startswith("old"):
                        continue
                    res = workers[name].run(job)
                    wall[job][name].append(res["wall_s"])
                    digests[job][name].add(res["digest"])
    finally:
        for w in workers.values():
            w.close()
    out: dict[str, Any] = {"benchmark": "scaling", "rounds": a.rounds, "n": a.n,
                           "old": str(a.old) if a.old else None, "jobs": {}}
    for job in a.jobs:
        t = {k: v for k, v in wall[job].items() if v}
        rec: dict[str, Any] = {f"{k}_wall_s": statistics.median(v) for k, v in t.items()}
        rec["scale_1_to_2"] = _summary([x / y for x, y in zip(t["new@1"], t["new@2"], strict=True)])
        if "old@2" in t:
            rec["new_over_old"] = _summary(
                [o / n for o, n in zip(t["old@2"], t["new@2"], strict=True)])
        new = digests[job]["new@1"] | digests[job]["new@2"]
        rec["same_bits"] = len(new) == 1  # 1 and 2 threads, every round
        if digests[job].get("old@2"):
            rec["same_bits_as_old"] = digests[job]["old@2"] == new
        out["jobs"][job] = rec
    if "engine" in out["jobs"] and "bare" in out["jobs"]:
        out["jobs"]["engine"]["engine_over_bare"] = _summary(
            [b / e for b, e in zip(wall["bare"]["new@2"], wall["engine"]["new@2"], strict=True)])
    out["targets"] = []
    for job, ratio, goal, how in TARGETS:
        got = out["jobs"].get(job, {}).get(ratio)
        if got is not None:
            out["targets"].append({"job": job, "ratio": ratio, "goal": f"{how} {goal}",
                                   "median": round(got["median"], 3),
                                   "met": got["median"] >= goal})
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
