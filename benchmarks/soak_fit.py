"""The memory growth of a soak (``benchmarks/live.py --soak`` output) fitted from a later
instant: per process the least-squares slope of its resident memory from ``--from`` s of
wall time on (MB per hour, bytes per report received), and its largest step between
two samples (when, how much). Prints one JSON object.

Usage: ``python benchmarks/soak_fit.py docs/live_soak_bag.json --from 240``
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def fit(series: list[list[float]], start: float, reports_per_s: float) -> dict:
    a = np.array(series, float)
    b = a[a[:, 0] >= start]
    slope = float(np.polyfit(b[:, 0], b[:, 1], 1)[0])  # MB per wall s
    w = a[a[:, 0] >= 10.0]  # (past the process start)
    d = np.diff(w[:, 1])
    j = int(np.argmax(d))
    return {"from_s": start, "samples": len(b), "rss_first_mb": float(b[0, 1]),
            "rss_last_mb": float(b[-1, 1]), "growth_mb_per_h": slope * 3600.0,
            "growth_bytes_per_report": slope * 1e6 / reports_per_s,
            "largest_step_mb": float(d[j]), "largest_step_at_s": float(w[j + 1, 0])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("soak", type=Path)
    ap.add_argument("--from", dest="start", type=float, default=60.0)
    a = ap.parse_args()
    d = json.loads(a.soak.read_text())
    out = []
    for r in d["runs"]:
        out.append({"robots": r["robots"], "time_scale": r["time_scale"], "processes": {
            k: fit(v["series"], a.start, r["reports_per_s"])
            for k, v in r["soak"]["processes"].items()}})
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
