"""First-use (cold-cache) compile of several source trees, in turn, as JSON.

For each source folder given, one after the other (so that the trees share the machine's
load), a fresh process with an empty ``NUMBA_CACHE_DIR`` runs

- ``simulate``: ``import etnav; etnav.simulate((2.0, 1.0, 0.5))`` (the single-robot
  engine's default specialisation);
- ``fleet``: ``python -m etnav fleet warehouse20 --json --no-compare``;
- ``staged`` (only with ``--only staged``): a first noise + EKF ``etnav.simulate``, the
  staged engine;

and the wall seconds of the whole process are printed as one JSON object, with the ratio
of each tree to the first. ``--rounds R`` repeats the whole sequence (medians).

A source folder may carry environment settings for its processes after a colon,
``SRC:NAME=VALUE[,NAME=VALUE]``: ``src:ETNAV_PREWARM=0`` is this tree without the
helper process of the parallel first-use compile (:mod:`etnav.engine.warm`).

Usage::

    python benchmarks/cold_compile.py src ../etnav-before/src ../etnav-0.1.1/src
    python benchmarks/cold_compile.py src src:ETNAV_PREWARM=0 ../etnav-0.1.1/src --rounds 3
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

SIM = "import etnav; etnav.simulate((2.0, 1.0, 0.5))"
STAGED = ("import etnav; from etnav.stages import Observer, Sensor; etnav.simulate((2.0, 1.0, "
          "0.5), sensor=Sensor(noise_xy=0.02, noise_theta=0.02), observer=Observer('ekf'), "
          "seed=1)")


def _split(spec: str) -> tuple[str, dict[str, str]]:
    """``SRC[:NAME=VALUE,...]`` -> the folder and its environment settings."""
    src, _, extra = spec.partition(":")
    env = dict(kv.split("=", 1) for kv in extra.split(",") if kv)
    return src, env


def _cold(spec: str, argv: list[str]) -> float:
    src, extra = _split(spec)
    with tempfile.TemporaryDirectory(prefix="etnav-cold-") as cache:
        env = {**os.environ, **extra, "NUMBA_CACHE_DIR": cache,
               "PYTHONPATH": os.path.abspath(src)}
        t = time.perf_counter()
        subprocess.run([sys.executable, *argv], env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", nargs="+",
                    help="source folders (holding etnav/), each SRC[:NAME=VALUE,...]")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--only", choices=("simulate", "fleet", "staged", "both"), default="both")
    a = ap.parse_args()
    jobs = {"simulate": ["-c", SIM],
            "fleet": ["-m", "etnav", "fleet", "warehouse20", "--json", "--no-compare"]}
    if a.only == "staged":
        jobs = {"staged": ["-c", STAGED]}
    elif a.only != "both":
        jobs = {a.only: jobs[a.only]}
    times: dict[str, dict[str, list[float]]] = {s: {k: [] for k in jobs} for s in a.src}
    load0 = os.getloadavg()
    for _ in range(a.rounds):
        for key, argv in jobs.items():
            for src in a.src:
                times[src][key].append(_cold(src, argv))
    med = {s: {k: statistics.median(v) for k, v in d.items()} for s, d in times.items()}
    first = a.src[0]
    out = {"benchmark": "cold_compile", "rounds": a.rounds, "seconds": med,
           "times": times,
           "ratio_to_first": {s: {k: med[s][k] / med[first][k] for k in jobs} for s in a.src},
           "loadavg_before": load0, "loadavg_after": os.getloadavg()}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
