"""Benchmark ``etnav compare`` on the default grids (or ``--settings FILE``).

Each measurement is a fresh subprocess running ``etnav compare --quiet``:

- ``cold_s``: empty ``NUMBA_CACHE_DIR`` and an empty output folder (compilation included);
- ``warm_s``: the same, now-filled Numba cache, a new empty output folder (the budget of
  comparison: at most 60 s on the project's 2-core machine);
- ``cached_s``: the warm folder again: every pair's chunk is served from the store;
- ``reproduce_warm_s``: baseline measured in the same run, ``etnav reproduce --quiet``
  warm into a new folder (the paper's sweep, whose timings ``docs/performance.md``
  records); ``warm_over_reproduce`` is the ratio.

``peak_rss_mb`` is the largest maximum resident set size of the compare subprocesses;
``pairs`` and ``skipped`` come from the warm run's ``report.json``. A user law or
trigger (one that is not built into the compiled engine) is compiled once per process
and pair kind, which ``warm_s`` includes. Prints one JSON object.
Usage: ``python benchmarks/compare.py [--settings FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _run(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _, err = proc.communicate()
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{err.decode()}")
    # the children's peak RSS so far (the largest of the processes waited for)
    import resource

    return wall, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", help="compare settings TOML (default: the default grids)")
    args = ap.parse_args()
    extra = ["--settings", args.settings] if args.settings else []
    with tempfile.TemporaryDirectory(prefix="etnav-bench-") as tmp:
        root = Path(tmp)
        env = {**os.environ, "NUMBA_CACHE_DIR": str(root / "numba-cache")}
        cli = [sys.executable, "-c", "from etnav.cli import main; main()"]
        cmp = [*cli, "compare", "--quiet", *extra]
        cold, _ = _run([*cmp, "--out", str(root / "cold")], env)
        warm, _ = _run([*cmp, "--out", str(root / "warm")], env)
        cached, rss = _run([*cmp, "--out", str(root / "warm")], env)
        rep_warm, _ = _run([*cli, "reproduce", "--quiet", "--out", str(root / "rep")], env)
        report = json.loads((root / "warm" / "report.json").read_text())
    print(json.dumps({
        "cold_s": round(cold, 3),
        "warm_s": round(warm, 3),
        "cached_s": round(cached, 3),
        "peak_rss_mb": round(rss, 1),
        "reproduce_warm_s": round(rep_warm, 3),
        "warm_over_reproduce": round(warm / rep_warm, 2),
        "pairs": len(report["stats"]["pairs"]),
        "skipped": len(report["stats"]["notes"]),
        "cpus": os.cpu_count(),
    }))


if __name__ == "__main__":
    main()
