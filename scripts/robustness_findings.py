"""The numbers and figures of ``docs/robustness.md`` (issue 11's findings).

    python scripts/robustness_findings.py [--cache DIR]

Three single-robot studies (:mod:`etnav.study.stages_sweep`), all at the paper's
distances 0.5, 2 and 5 m and the paper's gains (``etnav.Gains()``), event trigger
``alpha = gamma = 1`` at 5 Hz:

* ``noise``: ``noise_xy`` in 0, 0.01, 0.02, 0.05, 0.1 m for efimov/event/none,
  efimov/event/ekf (each with the trigger's default ``tie = "send"`` and with
  ``tie = "hold"``) and efimov/periodic/none, 5 headings x 20 repetitions per cell;
* ``delay``: input delay 0 .. 3 s without noise (deterministic: one repetition) for
  efimov with periodic and event triggers, each with the ``none`` and ``predictor``
  observers, at the paper's 18 headings 5, 15, ..., 175 deg;
* ``delay_noisy``: the same delays with ``noise_xy = 0.02`` m, 5 headings x 10
  repetitions.

Writes ``docs/img/robustness_noise.png``, ``docs/img/robustness_delay.png``,
``docs/img/robustness_delay_noisy.png`` and ``docs/robustness.json`` (every cell's row
and the derived findings), and prints the page's noise and delay tables
(:func:`noise_table`, :func:`delay_table`, built from the JSON alone;
``tests/test_robustness_docs.py`` checks that the page quotes them). With ``--cache
DIR`` the cells are kept in JSON-lines files there, and a rerun reuses them (the
study's keys). A few minutes on two cores, most of
it compiling the engine on a fresh checkout.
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
NOISE = (0.0, 0.01, 0.02, 0.05, 0.1)
DELAYS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.75, 0.8, 0.825, 0.85, 0.875, 0.9, 1.0,
          1.5, 2.0, 3.0)
DELAY_METHODS = ("efimov/periodic/none", "efimov/periodic/predictor", "efimov/event/none",
                 "efimov/event/predictor")
#: A method "stops converging" at the first delay of the grid where fewer than this
#: fraction of the runs (all headings and repetitions) reach the eps circle.
THRESHOLD = 0.95
#: The label suffix of a method with the event trigger's ``tie = "hold"``.
HOLD = " [tie=hold]"


#: Line styles: a colour per trigger/observer, dashed for tie = "hold" (drawn over the
#: solid tie = "send" line, with which it coincides wherever there is noise).
STYLES = {"efimov/event/none": {"color": "C0"}, "efimov/event/ekf": {"color": "C1"},
          "efimov/event/none" + HOLD: {"color": "C0", "ls": "--", "marker": "x"},
          "efimov/event/ekf" + HOLD: {"color": "C1", "ls": "--", "marker": "x"},
          "efimov/periodic/none": {"color": "C2"}, "efimov/periodic/predictor": {"color": "C3"},
          "efimov/event/predictor": {"color": "C1"}}


def _clean(v: Any) -> Any:
    if isinstance(v, float):
        return round(v, 6) if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    return v


def _rows(df: Any) -> list[dict[str, Any]]:
    keep = ["method", "noise_xy", "delay", "distance", "runs", "n_converged", "n_stalled",
            "n_time_limit"]
    for m in ("converged", "T", "m_s", "m_d", "m_h", "messages_per_s"):
        keep += [m, f"{m}_lo", f"{m}_hi"]
    return [_clean({k: r[k] for k in keep}) for r in df.to_dict("records")]


def noise_findings(df: Any) -> dict[str, Any]:
    """Per distance: messages/s and m_d of each method at each noise level, and the
    share of the extra (noise-caused) event messages that the EKF removes."""
    out: dict[str, Any] = {}
    for d in sorted(df["distance"].unique()):
        sub = df[df["distance"] == d]
        entry: dict[str, Any] = {}
        for meth in dict.fromkeys(sub["method"]):
            s = sub[sub["method"] == meth].sort_values("noise_xy")
            entry[meth] = {f"{nx:g}": {"messages_per_s": r.messages_per_s,
                                       "messages_per_s_ci": [r.messages_per_s_lo,
                                                             r.messages_per_s_hi],
                                       "m_d": r.m_d, "m_d_ci": [r.m_d_lo, r.m_d_hi],
                                       "T": r.T, "converged": r.converged}
                           for nx, r in zip(s["noise_xy"], s.itertuples(), strict=True)}
        for tie, sfx in (("send", ""), ("hold", HOLD)):
            ev, ekf = entry["efimov/event/none" + sfx], entry["efimov/event/ekf" + sfx]
            base = ev["0"]["messages_per_s"]
            removed = {}
            for nx in (f"{v:g}" for v in NOISE[1:]):
                extra = ev[nx]["messages_per_s"] - base
                left = ekf[nx]["messages_per_s"] - base
                removed[nx] = {"extra_messages_per_s_none": extra,
                               "extra_messages_per_s_ekf": left,
                               "share_removed": 1.0 - left / extra if extra > 0 else None}
            entry[f"ekf_removes_tie_{tie}"] = removed
        out[f"{d:g}"] = entry
    return _clean(out)


def delay_findings(df: Any) -> dict[str, Any]:
    """Per method (and per distance): the first delay of the grid with a converged
    fraction below :data:`THRESHOLD` (None: converged at every delay of the grid), and
    the largest delay up to which every cell converged; and the first delay at which
    the mean ``T`` of the converged runs is more than twice the undelayed one."""
    out: dict[str, Any] = {}
    for meth in dict.fromkeys(df["method"]):
        sub = df[df["method"] == meth]
        per_d = {}
        for d in sorted(sub["distance"].unique()):
            s = sub[sub["distance"] == d].sort_values("delay")
            bad = s[s["converged"] < THRESHOLD]
            first = float(bad["delay"].iloc[0]) if len(bad) else None
            ok = s[s["delay"] < first] if first is not None else s
            t0 = float(s["T"].iloc[0])
            slow = s[~(s["T"] <= 2.0 * t0)]  # T doubled, or no run converged (NaN)
            per_d[f"{d:g}"] = {"stops_at_s": first,
                               "T_doubles_at_s": float(slow["delay"].iloc[0]) if len(slow)
                               else None,
                               "last_converging_s": float(ok["delay"].max()) if len(ok) else None,
                               "stalled_runs": int(s["n_stalled"].sum()),
                               "converged_fraction": dict(zip(
                                   (f"{v:g}" for v in s["delay"]), s["converged"], strict=True))}
        firsts = [v["stops_at_s"] for v in per_d.values() if v["stops_at_s"] is not None]
        out[meth] = {"stops_at_s": min(firsts) if firsts else None, "per_distance": per_d}
    return _clean(out)


#: The delay table's rows, in the page's order (without the predictor first).
DELAY_ROWS = ("efimov/periodic/none", "efimov/event/none", "efimov/periodic/predictor",
              "efimov/event/predictor")


def _ci(cell: dict[str, Any], key: str, fmt: str) -> str:
    """``mean [lo, hi]``, or the mean alone where the interval has zero width (a
    noise-free cell: every repetition is the same run) or is undefined."""
    lo, hi = cell[f"{key}_ci"]
    text = format(cell[key], fmt)
    if lo is None or hi is None or lo == hi:
        return text
    return f"{text} [{format(lo, fmt)}, {format(hi, fmt)}]"


def noise_table(result: dict[str, Any]) -> list[str]:
    """The rows of the page's noise table from ``docs/robustness.json``: per distance
    and ``noise_xy``, messages/s (mean [95 % interval]) of efimov/event with the
    observers ``none`` and ``ekf``, the same with ``tie = "hold"`` and the periodic
    trigger (means), and ``m_d`` (mean [95 % interval]) of the event trigger with
    ``none`` and ``ekf``."""
    rows = ["| d (m) | noise_xy (m) | none | ekf | none, hold | ekf, hold | periodic "
            "| m_d, none | m_d, ekf |",
            "|---|---|---|---|---|---|---|---|---|"]
    for d, e in result["noise_findings"].items():
        ev, ekf = e["efimov/event/none"], e["efimov/event/ekf"]
        ev_h, ekf_h = e["efimov/event/none" + HOLD], e["efimov/event/ekf" + HOLD]
        per = e["efimov/periodic/none"]
        for nx in ev:
            rate = "messages_per_s"
            rows.append(
                f"| {d} | {nx} | {_ci(ev[nx], rate, '.2f')} | {_ci(ekf[nx], rate, '.2f')} | "
                f"{ev_h[nx][rate]:.2f} | {ekf_h[nx][rate]:.2f} | {per[nx][rate]:.2f} | "
                f"{_ci(ev[nx], 'm_d', '.4f')} | {_ci(ekf[nx], 'm_d', '.4f')} |")
    return rows


def delay_table(result: dict[str, Any]) -> list[str]:
    """The rows of the page's delay table from ``docs/robustness.json``: per method,
    study (no noise, ``noise_xy = 0.02`` m) and distance, the last delay with every
    cell up to it converged, the first delay below :data:`THRESHOLD` and the first at
    which the mean ``T`` more than doubles, in s (``-``: none on the grid)."""
    def g(v: float | None) -> str:
        return "-" if v is None else f"{v:g}"

    rows = ["| method | no noise: 0.5 m | 2 m | 5 m | noise_xy = 0.02 m: 0.5 m | 2 m | 5 m |",
            "|---|---|---|---|---|---|---|"]
    for meth in DELAY_ROWS:
        cells = []
        for study in ("delay_findings", "delay_noisy_findings"):
            for v in result[study][meth]["per_distance"].values():
                cells.append(f"{g(v['last_converging_s'])} / {g(v['stops_at_s'])} / "
                             f"{g(v['T_doubles_at_s'])}")
        rows.append(f"| {meth} | " + " | ".join(cells) + " |")
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cache", type=Path, default=None,
                    help="folder for the studies' JSON-lines files (resumable)")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT / "src"))
    import matplotlib.pyplot as plt

    from etnav.plots.robustness import plot_stage_sweep
    from etnav.study.settings import DEFAULT_HEADINGS
    from etnav.study.stages_sweep import Method, StageSweepSettings, stage_sweep

    meta = {"Software": None}  # no version or date: same results, same file
    studies = {
        "noise": StageSweepSettings(
            methods=("efimov/event/none", "efimov/event/ekf",
                     Method("efimov", "event", "none", trigger_params={"tie": "hold"}),
                     Method("efimov", "event", "ekf", trigger_params={"tie": "hold"}),
                     "efimov/periodic/none"),
            noise_xy=NOISE, reps=20, seed=0),
        "delay": StageSweepSettings(methods=DELAY_METHODS, delay=DELAYS,
                                    headings_deg=DEFAULT_HEADINGS, reps=1, seed=0),
        "delay_noisy": StageSweepSettings(methods=DELAY_METHODS, delay=DELAYS,
                                          noise_xy=(0.02,), reps=10, seed=0),
    }
    IMG.mkdir(parents=True, exist_ok=True)
    result: dict[str, Any] = {"threshold": THRESHOLD, "studies": {}}
    for name, st in studies.items():
        t0 = time.perf_counter()
        out = None if args.cache is None else args.cache / f"{name}.jsonl"
        df = stage_sweep(st, out=out)
        axis = "noise_xy" if name == "noise" else "delay"
        metrics = (("T", "m_d", "messages_per_s") if name == "noise"
                   else ("converged", "T", "m_d", "messages_per_s"))
        title = {"noise": "position noise: efimov, event (alpha = gamma = 1) and periodic, "
                          "5 Hz; 5 headings x 20 repetitions",
                 "delay": "input delay, no noise: 18 headings (5..175 deg), deterministic",
                 "delay_noisy": "input delay with noise_xy = 0.02 m: 5 headings x 10 "
                                "repetitions"}[name]
        extra = ({} if name == "noise" else
                 {"min_converged": THRESHOLD, "logy": ("T", "m_d")})
        fig = plot_stage_sweep(df, axis, metrics=metrics, title=title, styles=STYLES, **extra)
        fig.savefig(IMG / f"robustness_{name}.png", dpi=90, metadata=meta)
        plt.close(fig)
        # no timings in the file: the same results give the same bytes
        result["studies"][name] = {"settings": st.to_dict(), "cells": _rows(df)}
        if name == "noise":
            result["noise_findings"] = noise_findings(df)
        else:
            result[f"{name}_findings"] = delay_findings(df)
        print(f"{name}: {len(df)} cells in {time.perf_counter() - t0:.1f} s", flush=True)
    (ROOT / "docs" / "robustness.json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: v for k, v in result.items() if k.endswith("findings")}, indent=1))
    # the tables from the file just written, as the test builds them
    saved = json.loads((ROOT / "docs" / "robustness.json").read_text())
    print("\n".join(noise_table(saved)) + "\n\n" + "\n".join(delay_table(saved)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
