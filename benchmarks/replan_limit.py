"""The floor of the supervisor's replanning on this machine: how long the libraries
underneath (scikit-image's minimum-cost-path search, SciPy's distance transform) take
for the replans of the 1,000-robot tiled warehouse of ``benchmarks/avoidance.py``,
against the time that a run at 500x real time leaves for replanning.

One process, after a warm-up run: the run without replanning (``replan_window = 0``),
then the run with it (the default), with every call of ``MCP_Geometric`` (building it,
``find_costs``, ``traceback``) and of ``distance_transform_edt`` timed. Prints one JSON
object: the two walls, the simulated time, ``budget_s`` (the simulated time / 500 less
the wall without replanning: what replanning may take at 500x), ``library_s`` (the
timed library calls alone) and ``library_over_budget``.

Usage::

    python benchmarks/replan_limit.py
    python benchmarks/replan_limit.py --tiles 2x5 --goal 500
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import scipy.ndimage
import skimage.graph

sys.path.insert(0, str(Path(__file__).resolve().parent))
from avoidance import parse_tiles, tiled_warehouse  # benchmarks/ is not a package

from etnav.fleet.simulate import simulate_fleet

SPENT = {"mcp_build_s": 0.0, "mcp_search_s": 0.0, "mcp_traceback_s": 0.0, "edt_s": 0.0,
         "mcp_calls": 0, "edt_calls": 0}
_MCP = skimage.graph.MCP_Geometric
_EDT = scipy.ndimage.distance_transform_edt


class TimedMCP(_MCP):  # type: ignore[misc, valid-type]
    """scikit-image's search with each of its calls timed into :data:`SPENT`."""

    def __init__(self, *args: Any, **kw: Any) -> None:
        t = time.perf_counter()
        super().__init__(*args, **kw)
        SPENT["mcp_build_s"] += time.perf_counter() - t
        SPENT["mcp_calls"] += 1

    def find_costs(self, *args: Any, **kw: Any) -> Any:
        t = time.perf_counter()
        out = super().find_costs(*args, **kw)
        SPENT["mcp_search_s"] += time.perf_counter() - t
        return out

    def traceback(self, *args: Any, **kw: Any) -> Any:
        t = time.perf_counter()
        out = super().traceback(*args, **kw)
        SPENT["mcp_traceback_s"] += time.perf_counter() - t
        return out


def timed_edt(*args: Any, **kw: Any) -> Any:
    t = time.perf_counter()
    out = _EDT(*args, **kw)
    SPENT["edt_s"] += time.perf_counter() - t
    SPENT["edt_calls"] += 1
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tiles", default="5x10", help="halls, ROWSxCOLS (5x10: 1,000 robots)")
    ap.add_argument("--goal", type=float, default=500.0, help="real-time factor (500)")
    a = ap.parse_args(argv)
    rows, cols = parse_tiles(a.tiles)
    if not a.goal > 0:
        ap.error("--goal must be positive")
    kw = tiled_warehouse(rows, cols)
    args = {k: v for k, v in kw.items() if k != "filt"}
    off = dataclasses.replace(kw["filt"], replan_window=0.0)
    simulate_fleet(**args, avoidance=kw["filt"])  # warm-up: compile, distance fields
    t = time.perf_counter()
    r_off = simulate_fleet(**args, avoidance=off)
    wall_off = time.perf_counter() - t
    skimage.graph.MCP_Geometric = TimedMCP  # plan_path imports it at each call
    scipy.ndimage.distance_transform_edt = timed_edt
    try:
        t = time.perf_counter()
        r_on = simulate_fleet(**args, avoidance=kw["filt"])
        wall_on = time.perf_counter() - t
    finally:
        skimage.graph.MCP_Geometric = _MCP
        scipy.ndimage.distance_transform_edt = _EDT
    sim = float(r_on.sim_time)
    library = (SPENT["mcp_build_s"] + SPENT["mcp_search_s"] + SPENT["mcp_traceback_s"]
               + SPENT["edt_s"])
    budget = sim / a.goal - wall_off
    print(json.dumps({
        "robots": len(r_on), "goal_x": a.goal, "sim_time_s": sim,
        "sim_time_off_s": float(r_off.sim_time), "wall_off_s": wall_off,
        "wall_on_s": wall_on, "realtime_off": float(r_off.sim_time) / wall_off,
        "realtime_on": sim / wall_on,
        "replans": int(r_on.avoidance.replans.sum()),
        "replans_failed": int(r_on.avoidance.replans_failed.sum()),
        "completed_off": int((r_off.status == 0).sum()),
        "completed_on": int((r_on.status == 0).sum()),
        **SPENT, "library_s": library, "replanning_s": wall_on - wall_off,
        "budget_s": budget,
        "library_over_budget": library / budget if budget > 0 else float("inf")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
