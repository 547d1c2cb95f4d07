"""Benchmark ``etnav reproduce`` at the default (paper) resolution.

Each measurement is a fresh subprocess running ``etnav reproduce --quiet``:

- ``cold_s``: empty ``NUMBA_CACHE_DIR`` and an empty output folder (compilation included);
- ``warm_s``: the same, now-filled Numba cache, a new empty output folder;
- ``cached_s``: the warm folder again: every chunk is served from the store;
- ``engine_s``: baseline measured in the same run, a subprocess timing only the compute of
  all chunks in-process (:func:`etnav.study.chunk.run_chunk`, warm cache, no I/O, no figures);
  ``warm_over_engine`` is the pipeline's overhead factor over it.

``peak_rss_mb`` is the largest maximum resident set size of the reproduce subprocesses.
Prints one JSON object. Usage: ``python benchmarks/reproduce.py [--settings FILE]``.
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

ENGINE = """
import sys, time
from etnav.study.chunk import run_chunk
from etnav.study.settings import SweepSettings
s = SweepSettings.from_toml(sys.argv[1]) if len(sys.argv) > 1 else SweepSettings()
run_chunk(s.replace(distances=(0.5,), headings_deg=(45.0,), k1=(2.0,)), 0)  # compile/load
t = time.perf_counter()
for c in range(s.n_conditions):
    run_chunk(s, c)
print(time.perf_counter() - t)
"""


def _run(cmd: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    t = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t
    out = proc.stdout.read().decode() if proc.stdout else ""
    err = proc.stderr.read().decode() if proc.stderr else ""
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({code}):\n{err}")
    return wall, usage.ru_maxrss / 1024.0, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", help="sweep settings TOML (default: the paper's grid)")
    args = ap.parse_args()
    extra = ["--settings", args.settings] if args.settings else []
    with tempfile.TemporaryDirectory(prefix="etnav-bench-") as tmp:
        root = Path(tmp)
        env = {**os.environ, "NUMBA_CACHE_DIR": str(root / "numba-cache")}
        cli = [sys.executable, "-c", "from etnav.cli import main; main()", "reproduce",
               "--quiet", *extra]
        cold, rss_cold, _ = _run([*cli, "--out", str(root / "cold")], env)
        warm, rss_warm, _ = _run([*cli, "--out", str(root / "warm")], env)
        cached, rss_cached, text = _run([*cli, "--out", str(root / "warm")], env)
        eng_args = [args.settings] if args.settings else []
        _, _, eng = _run([sys.executable, "-c", ENGINE, *eng_args], env)
        report = json.loads((root / "warm" / "report.json").read_text())
    engine = float(eng.strip().splitlines()[-1])
    print(json.dumps({
        "cold_s": round(cold, 3),
        "warm_s": round(warm, 3),
        "cached_s": round(cached, 3),
        "peak_rss_mb": round(max(rss_cold, rss_warm, rss_cached), 1),
        "engine_s": round(engine, 3),
        "warm_over_engine": round(warm / engine, 2),
        "cached_summary": text.strip().splitlines()[-1],
        "chunks": report["stats"]["chunks"],
        "cpus": os.cpu_count(),
    }))


if __name__ == "__main__":
    main()
