"""Startup times of etnav, in fresh processes, as JSON.

Measures (each the median of ``--runs`` subprocess runs, wall seconds):

- ``import_etnav``: ``python -c "import etnav"``;
- ``help``: ``python -m etnav --help``;
- ``simulate_cold`` / ``simulate_warm``: ``etnav simulate --json`` with an empty
  ``NUMBA_CACHE_DIR`` (a fresh folder per run: the first run after install) and with the
  cache filled by a previous run;
- ``fleet_cold`` / ``fleet_warm``: the same for ``etnav fleet warehouse20 --json
  --no-compare``; ``fleet_realtime_warm``: simulated time over the warm run's
  wall time of the engine alone (``sim_time / wall_time`` of the summary: no import or
  compile time).

Usage::

    python benchmarks/startup.py --src src --runs 3
    python benchmarks/startup.py --quick --runs 9     # import and --help only

With ``--baseline OTHER_SRC`` the same is measured for another source folder in the
same run (``ratio_<key>``: baseline time / this time; above 1, this is faster).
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
from pathlib import Path
from typing import Any

SIM = ["-m", "etnav", "simulate", "--json"]
FLEET = ["-m", "etnav", "fleet", "warehouse20", "--json", "--no-compare"]


def _run(src: str, args: list[str], cache: str | None) -> tuple[float, str]:
    env = dict(os.environ, PYTHONPATH=src)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    t = time.perf_counter()
    p = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise SystemExit(f"{args}: exit {p.returncode}: {p.stderr[-2000:]}")
    return wall, p.stdout


def measure(src: str, runs: int, quick: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, args in (("import_etnav", ["-c", "import etnav"]), ("help", ["-m", "etnav",
                                                                           "--help"])):
        out[key] = statistics.median(_run(src, args, None)[0] for _ in range(runs))
    for key, args in () if quick else (("simulate", SIM), ("fleet", FLEET)):
        cold, warm, rt = [], [], []
        for _ in range(runs):
            with tempfile.TemporaryDirectory(prefix="etnav-numba-") as cache:
                cold.append(_run(src, args, cache)[0])
                w, text = _run(src, args, cache)
                warm.append(w)
                if key == "fleet":
                    s = json.loads(text)
                    if s.get("wall_time_s"):
                        rt.append(s["sim_time_s"] / s["wall_time_s"])
        out[f"{key}_cold"] = statistics.median(cold)
        out[f"{key}_warm"] = statistics.median(warm)
        if rt:
            out["fleet_realtime_warm"] = statistics.median(rt)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--src", default=str(Path(__file__).resolve().parents[1] / "src"))
    ap.add_argument("--baseline", default=None, help="another source folder to compare")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--quick", action="store_true",
                    help="only import etnav and --help (no compile runs)")
    a = ap.parse_args()
    res: dict[str, Any] = {"runs": a.runs, "cpus": os.cpu_count(),
                           "this": measure(a.src, a.runs, a.quick)}
    if a.baseline:
        res["baseline"] = measure(a.baseline, a.runs, a.quick)
        res["ratio"] = {k: res["baseline"][k] / v for k, v in res["this"].items()
                        if k in res["baseline"] and not k.startswith("fleet_realtime") and v}
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
