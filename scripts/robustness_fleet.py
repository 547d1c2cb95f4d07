"""The numbers and figures of ``docs/robustness.md``'s section "Fleets under noise, loss
and input delay".

    python scripts/robustness_fleet.py [--cache DIR]

Three fleet studies (:mod:`etnav.study.fleet_stages_sweep`) on the built-in scenario
``warehouse20_open`` (``warehouse20`` without its shelves, as the figures were made;
20 robots, 4 waypoints each, event trigger ``alpha = 0.9``, ``gamma = 100`` at 5 Hz,
its lossy network, watchdog and keepalives), each cell :data:`REPS` repetitions
(seeds 2024, 2025, ...), the periodic controller and the scenario's event trigger:

* ``noise``: position noise ``noise_xy`` 0, 0.02, 0.05, 0.1 m, observers ``none`` and
  ``ekf``, the scenario's own network;
* ``loss``: loss rate 0, 0.05, 0.1, 0.2 (bursty, mean burst 4 ticks, both links, 20 ms
  each way) x ``noise_xy`` 0 and 0.05 m, observers ``none`` and ``ekf``;
* ``tau``: input delay 0, 0.2, 0.4, 0.6, 0.8 s, observers ``none`` and ``predictor``,
  the scenario's own network.

Writes ``docs/img/robustness_fleet_<study>.png`` and ``docs/robustness_fleet.json``
(every cell's means and 95 % intervals, and the page's table), and prints the table.
With ``--cache DIR`` the cells are kept in JSON-lines files there and a rerun reuses
them.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"
SCENARIO = "warehouse20_open"  # the figures of docs/robustness.md: no shelves
REPS = 8
#: Each study: its settings (FleetSweepSettings keywords), the axis of its figure, the
#: noise level its figure is drawn at (None: the study has one) and those of the table.
STUDIES: dict[str, dict[str, Any]] = {
    "noise": {"settings": {"noise_xy": (0.0, 0.02, 0.05, 0.1), "observers": ("none", "ekf")},
              "axis": "noise_xy", "at_noise": None},
    "loss": {"settings": {"losses": (0.0, 0.05, 0.1, 0.2), "delays": (0.02,),
                          "noise_xy": (0.0, 0.05), "observers": ("none", "ekf")},
             "axis": "loss", "at_noise": 0.05, "table_noise": (0.0, 0.05)},
    "tau": {"settings": {"tau": (0.0, 0.2, 0.4, 0.6, 0.8), "observers": ("none", "predictor")},
            "axis": "tau", "at_noise": None},
}
TITLES = {
    "noise": "position noise, the scenario's network",
    "loss": "loss rate (bursty, both links, 20 ms each way), noise_xy = 0.05 m",
    "tau": "input delay tau, the scenario's network",
}
KEEP = ("completed_fraction", "time_s", "messages", "updates", "messages_per_robot_s",
        "watchdog_stops")


def _clean(v: Any) -> Any:
    if isinstance(v, float):
        return round(v, 6) if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    return v


def cells(df: Any, axis: str) -> list[dict[str, Any]]:
    """The rows kept in the JSON: method, the swept values, means and intervals."""
    axes = list(dict.fromkeys(("noise_xy", axis)))
    out = []
    for r in df.to_dict("records"):
        row: dict[str, Any] = {"method": r["method"], **{a: r[a] for a in axes}}
        for m in KEEP:
            row[m] = r[m]
            row[f"{m}_ci"] = [r[f"{m}_lo"], r[f"{m}_hi"]]
        out.append(_clean(row))
    return out


def _time(c: dict[str, Any]) -> str:
    v, (lo, hi) = c["time_s"], c["time_s_ci"]
    ci = "" if lo is None or lo == hi else f" [{lo:.0f}, {hi:.0f}]"
    return f"{v:.0f}{ci} s, {100 * c['completed_fraction']:.0f} %"


def markdown_table(result: dict[str, Any]) -> list[str]:
    """The page's table: per study and level, each method's fleet completion time (mean
    [95 % interval], s) and completed fraction of the missions, and the event trigger's
    updates (commands the trigger sent, mean) without and with the observer."""
    rows = ["| study | level | periodic/none | periodic/OBS | event/none | event/OBS "
            "| event updates: none -> OBS |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    for name in result["studies"]:
        spec = STUDIES[name]
        axis, obs = spec["axis"], spec["settings"]["observers"][1]
        levels = spec["settings"]["losses" if axis == "loss" else axis]
        for noise in spec.get("table_noise", (None,)):
            extra = {} if noise is None else {"noise_xy": noise}
            label = f"{name} (OBS = {obs})" + ("" if noise is None else
                                                 f", noise_xy = {noise:g}")
            for lvl in levels:
                c = {m: cell(result, name, m, **{axis: lvl}, **extra) for m in (
                    "periodic/none", f"periodic/{obs}", "event/none", f"event/{obs}")}
                cols = " | ".join(_time(x) for x in c.values())
                rows.append(f"| {label} | {axis} = {lvl:g} | {cols} | "
                            f"{c['event/none']['updates']:.0f} -> "
                            f"{c[f'event/{obs}']['updates']:.0f} |")
    return rows


def cell(result: dict[str, Any], study: str, method: str, **at: float) -> dict[str, Any]:
    """The one cell of ``study`` with ``method`` and the axis values ``at``."""
    found = [c for c in result["studies"][study]["cells"] if c["method"] == method
             and all(c[k] == v for k, v in at.items())]
    if len(found) != 1:
        raise KeyError((study, method, at))
    return found[0]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cache", type=Path, default=None,
                    help="folder for the studies' JSON-lines files (resumable)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    import matplotlib.pyplot as plt

    from etnav.fleet.scenario import load_scenario
    from etnav.plots.robustness import plot_fleet_stage_sweep
    from etnav.study.fleet_stages_sweep import FleetSweepSettings, fleet_stage_sweep

    meta = {"Software": None}  # no version or date: same results, same file
    IMG.mkdir(parents=True, exist_ok=True)
    sc = load_scenario(SCENARIO)
    result: dict[str, Any] = {"scenario": SCENARIO, "reps": REPS, "seed": sc.seed,
                              "studies": {}}
    t_all = time.perf_counter()
    for name, spec in STUDIES.items():
        t0 = time.perf_counter()
        st = FleetSweepSettings(reps=REPS, **spec["settings"])
        out = None if args.cache is None else args.cache / f"fleet_{name}.jsonl"
        df = fleet_stage_sweep(sc, st, out=out)
        at = spec["at_noise"]
        drawn = df if at is None else df[df["noise_xy"] == at]
        fig = plot_fleet_stage_sweep(
            drawn, spec["axis"], metrics=("time_s", "messages_per_robot_s", "watchdog_stops"),
            title=f"{SCENARIO}: {TITLES[name]}\n{REPS} repetitions per cell (seeds "
                  f"{sc.seed}..{sc.seed + REPS - 1})")
        fig.savefig(IMG / f"robustness_fleet_{name}.png", dpi=90, metadata=meta)
        plt.close(fig)
        result["studies"][name] = {
            "settings": {k: list(v) if isinstance(v, tuple) else v
                         for k, v in spec["settings"].items()},
            "cells": cells(df, spec["axis"])}
        print(f"{name}: {len(df)} cells x {REPS} runs in {time.perf_counter() - t0:.1f} s",
              flush=True)
    result["table"] = markdown_table(result)
    (ROOT / "docs" / "robustness_fleet.json").write_text(json.dumps(result, indent=1) + "\n")
    print("\n".join(result["table"]))
    print(f"total {time.perf_counter() - t_all:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
