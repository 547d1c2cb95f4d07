"""The numbers and figures of ``docs/robustness.md``'s section "Heading noise, dropouts,
disturbance and slip".

    python scripts/robustness_stages.py [--cache DIR]

Four single-robot studies (:mod:`etnav.study.stages_sweep`), one stage axis each, at
the paper's distances 0.5, 2 and 5 m and the paper's gains (``etnav.Gains()``), event
trigger ``alpha = gamma = 1`` at 5 Hz, 5 headings x 10 repetitions per cell, for the
methods efimov/event/none, efimov/event/ekf and efimov/periodic/none:

* ``noise_theta``: heading noise 0, 0.01, 0.02, 0.05, 0.1, 0.2 rad;
* ``p_drop``: measurement dropouts 0, 0.1, 0.2, 0.3, 0.5, 0.7 per tick (the observer
  ``none`` keeps the last measurement; ``ekf`` dead-reckons over the gaps);
* ``disturbance``: a uniform additive velocity disturbance held over each sample,
  bounds ``(d, 3.3 d)`` (m/s, rad/s: the same fraction of ``u1max = 0.5`` and
  ``u2max = 1.65``) for ``d`` = 0, 0.025, 0.05, 0.1, 0.2, 0.3 m/s;
* ``slip``: the robot applies ``slip * u``, the same factor on both inputs, 0.5, 0.7,
  0.85, 1, 1.15, 1.3.

Writes ``docs/img/robustness_<study>.png`` and ``docs/robustness_stages.json`` (every
cell's row and, per study, distance and method, the first level where fewer than 95 %
of the runs converge and the messages/s and ``m_d`` at every level). With ``--cache
DIR`` the cells are kept in JSON-lines files there and a rerun reuses them.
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
METHODS = ("efimov/event/none", "efimov/event/ekf", "efimov/periodic/none")
THRESHOLD = 0.95
DIST = (0.0, 0.025, 0.05, 0.1, 0.2, 0.3)
LEVELS: dict[str, tuple[Any, ...]] = {
    "noise_theta": (0.0, 0.01, 0.02, 0.05, 0.1, 0.2),
    "p_drop": (0.0, 0.1, 0.2, 0.3, 0.5, 0.7),
    "disturbance": tuple((d, 3.3 * d) for d in DIST),
    "slip": tuple((f, f) for f in (0.5, 0.7, 0.85, 1.0, 1.15, 1.3)),
}
TITLES = {
    "noise_theta": "heading noise",
    "p_drop": "measurement dropouts (probability per tick)",
    "disturbance": "velocity disturbance, bounds (d, 3.3 d)",
    "slip": "wheel slip (applied = slip x commanded, both inputs)",
}
STYLES = {"efimov/event/none": {"color": "C0"}, "efimov/event/ekf": {"color": "C1"},
          "efimov/periodic/none": {"color": "C2"}}


def _clean(v: Any) -> Any:
    if isinstance(v, float):
        return round(v, 6) if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    return v


def _level(v: Any) -> str:
    """A level as a key: a pair by its u1 value (the figures' x-axis)."""
    return f"{v[0]:g}" if isinstance(v, list | tuple) else f"{v:g}"


def findings(df: Any, axis: str) -> dict[str, Any]:
    """Per distance and method: converged fraction, messages/s and ``m_d`` (means and
    95 % intervals) per level, and the first level converging below :data:`THRESHOLD`."""
    out: dict[str, Any] = {}
    for d in sorted(df["distance"].unique()):
        sub = df[df["distance"] == d]
        entry: dict[str, Any] = {}
        for meth in dict.fromkeys(sub["method"]):
            s = sub[sub["method"] == meth]
            s = s.iloc[sorted(range(len(s)), key=lambda j: float(
                s[axis].iloc[j][0] if isinstance(s[axis].iloc[j], list | tuple)
                else s[axis].iloc[j]))]
            levels = {}
            first = None
            for r in s.to_dict("records"):
                key = _level(r[axis])
                levels[key] = {"converged": r["converged"],
                               "messages_per_s": r["messages_per_s"],
                               "messages_per_s_ci": [r["messages_per_s_lo"],
                                                     r["messages_per_s_hi"]],
                               "m_d": r["m_d"], "m_d_ci": [r["m_d_lo"], r["m_d_hi"]],
                               "T": r["T"]}
                if first is None and r["converged"] < THRESHOLD:
                    first = key
            entry[meth] = {"stops_at": first, "levels": levels}
        out[f"{d:g}"] = entry
    return _clean(out)


def markdown_table(result: dict[str, Any]) -> list[str]:
    """The rows of the page's table: per study and distance, the event trigger's
    messages/s and ``m_d`` at no perturbation and at the largest level (observer
    ``none``, and ``ekf``), and the lowest converged fraction over every cell."""
    rows = ["| axis, largest level | d (m) | event msg/s: 0 -> max | with ekf at max "
            "| m_d event: 0 -> max | periodic m_d at max | lowest converged |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    for axis, st in result["studies"].items():
        find = st["findings"]
        for d, e in find.items():
            ev, ekf, per = (e[m]["levels"] for m in METHODS)
            keys = list(ev)
            base = "1" if axis == "slip" else "0"
            top = keys[-1]
            low = min(min(v["converged"] for v in e[m]["levels"].values()) for m in METHODS)
            rows.append(
                f"| {axis} = {top} | {d} | {ev[base]['messages_per_s']:.2f} -> "
                f"{ev[top]['messages_per_s']:.2f} | {ekf[top]['messages_per_s']:.2f} | "
                f"{ev[base]['m_d']:.3f} -> {ev[top]['m_d']:.3f} | {per[top]['m_d']:.3f} | "
                f"{low:.2f} |")
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cache", type=Path, default=None,
                    help="folder for the studies' JSON-lines files (resumable)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    import matplotlib.pyplot as plt

    from etnav.plots.robustness import plot_stage_sweep
    from etnav.study.stages_sweep import StageSweepSettings, stage_sweep

    meta = {"Software": None}  # no version or date: same results, same file
    IMG.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {"threshold": THRESHOLD, "studies": {}}
    for axis, levels in LEVELS.items():
        t0 = time.perf_counter()
        st = StageSweepSettings(methods=METHODS, reps=10, seed=0,
                                headings_deg=(15.0, 55.0, 95.0, 135.0, 175.0),
                                **{axis: levels})
        out = None if args.cache is None else args.cache / f"{axis}.jsonl"
        df = stage_sweep(st, out=out)
        fig = plot_stage_sweep(df, axis, metrics=("converged", "T", "m_d", "messages_per_s"),
                               title=f"{TITLES[axis]}\nefimov, event (alpha = gamma = 1) "
                                     "and periodic, 5 Hz; 5 headings x 10 repetitions",
                               styles=STYLES, min_converged=THRESHOLD)
        fig.savefig(IMG / f"robustness_{axis}.png", dpi=90, metadata=meta)
        plt.close(fig)
        keep = ["method", axis, "distance", "runs", "n_converged", "n_stalled",
                "n_time_limit"]
        for m in ("converged", "T", "m_d", "messages_per_s"):
            keep += [m, f"{m}_lo", f"{m}_hi"]
        result["studies"][axis] = {
            "settings": st.to_dict(),
            "cells": [_clean({k: r[k] for k in keep}) for r in df.to_dict("records")],
            "findings": findings(df, axis)}
        print(f"{axis}: {len(df)} cells in {time.perf_counter() - t0:.1f} s", flush=True)
    (ROOT / "docs" / "robustness_stages.json").write_text(json.dumps(result, indent=1) + "\n")
    print("\n".join(markdown_table(result)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
