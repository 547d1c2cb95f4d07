"""Where the supervisor's replanning spends its time: one run of the 1,000-robot tiled
warehouse of ``benchmarks/avoidance.py`` (replanning on, after a warm-up run) under
``cProfile``; prints the run's figures as JSON, then the ``--top`` functions by
cumulative time.

Usage::

    python benchmarks/replan_profile.py
    python benchmarks/replan_profile.py --tiles 2x5 --top 40
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from avoidance import parse_tiles, tiled_warehouse  # benchmarks/ is not a package

from etnav.fleet.simulate import simulate_fleet


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tiles", default="5x10", help="halls, ROWSxCOLS (5x10: 1,000 robots)")
    ap.add_argument("--top", type=int, default=25, help="functions listed (25)")
    a = ap.parse_args(argv)
    rows, cols = parse_tiles(a.tiles)
    if a.top < 1:
        ap.error("--top must be positive")
    kw = tiled_warehouse(rows, cols)
    args = {k: v for k, v in kw.items() if k != "filt"}
    simulate_fleet(**args, avoidance=kw["filt"])  # warm-up: compile, distance fields
    prof = cProfile.Profile()
    t = time.perf_counter()
    prof.enable()
    r = simulate_fleet(**args, avoidance=kw["filt"])
    prof.disable()
    wall = time.perf_counter() - t
    st = pstats.Stats(prof)
    stats = st.stats  # type: ignore[attr-defined]
    check = next((v[3] for k, v in stats.items() if k[2] == "check"
                  and k[0].endswith("replan.py")), 0.0)
    plans = next((v[1] for k, v in stats.items() if k[2] == "plan_path"), 0)
    print(json.dumps({"robots": len(r), "wall_s": wall, "replanning_s": check,
                      "plan_path_calls": plans, "replans": int(r.avoidance.replans.sum()),
                      "replans_failed": int(r.avoidance.replans_failed.sum()),
                      "completed": int((r.status == 0).sum())}))
    st.sort_stats("cumulative").print_stats(a.top)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
