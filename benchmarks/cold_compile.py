"""First-use (cold-cache) compile of several source trees, in turn, as JSON.

For each source folder given, one after the other (so that the trees share the machine's
load), a fresh process with an empty ``NUMBA_CACHE_DIR`` runs

- ``simulate``: ``import etnav; etnav.simulate((2.0, 1.0, 0.5))`` (the single-robot
  engine's default specialisation);
- ``fleet``: ``python -m etnav fleet warehouse20 --json --no-compare``;
- ``rules`` (only with ``--only rules``): ``etnav.simulate`` with another law
  (``Aicardi``): the engine's specialisation for the rules beside the paper's method;
- ``staged`` (only with ``--only staged``): a first noise + EKF ``etnav.simulate``, the
  staged engine;

and the wall seconds of the whole process are printed as one JSON object, with the ratio
of each tree to the first. ``--rounds R`` repeats the whole sequence (medians).

``--warm`` also runs each command a second time on the cache its cold run filled (a warm
start: the same work without the compile) and reports ``compile_seconds``, the median
over the rounds of cold minus warm, and ``compile_ratio_to_first``: what the first use
compiles, without the imports and the run that a warm start does too.

A source folder may carry environment settings for its processes after a colon,
``SRC:NAME=VALUE[,NAME=VALUE]``: ``src:ETNAV_PREWARM=0`` is this tree without the
helper process of the parallel first-use compile (:mod:`etnav.engine.warm`).

Usage::

    python benchmarks/cold_compile.py src ../etnav-before/src ../etnav-0.1.1/src
    python benchmarks/cold_compile.py src src:ETNAV_PREWARM=0 ../etnav-0.1.1/src --rounds 3
    python benchmarks/cold_compile.py src ../etnav-0.1.1/src --only simulate --warm --rounds 5
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

SIM = "import etnav; etnav.simulate((2.0, 1.0, 0.5))"
RULES = ("import etnav; from etnav.laws import Aicardi; etnav.simulate((2.0, 1.0, 0.5), "
         "controller=Aicardi())")
STAGED = ("import etnav; from etnav.stages import Observer, Sensor; etnav.simulate((2.0, 1.0, "
          "0.5), sensor=Sensor(noise_xy=0.02, noise_theta=0.02), observer=Observer('ekf'), "
          "seed=1)")


def _split(spec: str) -> tuple[str, dict[str, str]]:
    """``SRC[:NAME=VALUE,...]`` -> the folder and its environment settings."""
    src, _, extra = spec.partition(":")
    env = dict(kv.split("=", 1) for kv in extra.split(",") if kv)
    return src, env


def _cold(spec: str, argv: list[str], warm: bool = False) -> tuple[float, float]:
    """Wall seconds of ``argv`` on an empty Numba cache, and (``warm``) of the same again
    on the cache that run filled (else NaN)."""
    src, extra = _split(spec)
    with tempfile.TemporaryDirectory(prefix="etnav-cold-") as cache:
        env = {**os.environ, **extra, "NUMBA_CACHE_DIR": cache,
               "PYTHONPATH": os.path.abspath(src)}
        walls = []
        for _ in range(2 if warm else 1):
            t = time.perf_counter()
            subprocess.run([sys.executable, *argv], env=env, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            walls.append(time.perf_counter() - t)
        return walls[0], walls[1] if warm else math.nan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", nargs="+",
                    help="source folders (holding etnav/), each SRC[:NAME=VALUE,...]")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--only", choices=("simulate", "fleet", "rules", "staged", "both"),
                    default="both")
    ap.add_argument("--warm", action="store_true",
                    help="also time a warm start after each cold one (compile = cold - warm)")
    a = ap.parse_args()
    jobs = {"simulate": ["-c", SIM],
            "fleet": ["-m", "etnav", "fleet", "warehouse20", "--json", "--no-compare"]}
    if a.only in ("rules", "staged"):
        jobs = {a.only: ["-c", RULES if a.only == "rules" else STAGED]}
    elif a.only != "both":
        jobs = {a.only: jobs[a.only]}
    times: dict[str, dict[str, list[float]]] = {s: {k: [] for k in jobs} for s in a.src}
    warm: dict[str, dict[str, list[float]]] = {s: {k: [] for k in jobs} for s in a.src}
    load0 = os.getloadavg()
    for _ in range(a.rounds):
        for key, argv in jobs.items():
            for src in a.src:
                cold_s, warm_s = _cold(src, argv, a.warm)
                times[src][key].append(cold_s)
                warm[src][key].append(warm_s)
    med = {s: {k: statistics.median(v) for k, v in d.items()} for s, d in times.items()}
    first = a.src[0]
    out: dict[str, object] = {
        "benchmark": "cold_compile", "rounds": a.rounds, "seconds": med, "times": times,
        "ratio_to_first": {s: {k: med[s][k] / med[first][k] for k in jobs} for s in a.src}}
    if a.warm:
        comp = {s: {k: statistics.median(c - w for c, w in zip(times[s][k], warm[s][k],
                                                                strict=True))
                    for k in jobs} for s in a.src}
        out |= {"warm_times": warm, "compile_seconds": comp,
                "compile_ratio_to_first": {s: {k: comp[s][k] / comp[first][k] for k in jobs}
                                           for s in a.src}}
    out |= {"loadavg_before": load0, "loadavg_after": os.getloadavg()}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
