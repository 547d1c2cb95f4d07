"""Fixed against scheduled gains on random 5-waypoint missions.

    PYTHONPATH=src python scripts/schedule_study.py            # 1,000 missions, seed 2026

Missions (:func:`etnav.study.mission.random_missions`): start position and waypoints
uniform in a 10 m square, start heading uniform in [-pi, pi), every leg at least 1 m
long (a waypoint closer than 1 m to the point before it is drawn again). Every mission
is run, leg by leg, with :func:`etnav.study.mission.run_missions` (event trigger at
5 Hz, ``eps = 0.1`` m, default limits, ``stop = "crossing"``) under each method:

* ``fixed_default``: the default :class:`etnav.Gains` (2, 1.5, 0.25) and
  :class:`etnav.EventTriggered` (alpha = 1, gamma = 1) on every leg;
* ``fixed_tuned``: the Section V-VI tuned set of one condition, the middle of the
  paper's grid (d = 2 m, heading 95 deg, speed priority), on every leg;
* ``scheduled_speed``, ``scheduled_distance``: each leg's gains and alpha, gamma from
  the shipped table of that priority at the leg's start (distance, heading error);
* ``scheduled_speed_law``: the speed table's k1, k2, eta, with the default trigger
  (alpha = 1, gamma = 1): what the law's gains alone do;
* ``fixed_tuned_wc``, ``scheduled_speed_wc``, ``scheduled_distance_wc``: the same with
  tables tuned by ``etnav reproduce`` with a communication weight ``w_c = 0.1`` in both
  priorities (the event-trigger pair is chosen by (11) minus ``w_c tf / min(tf)``; the
  gains k1, k2, eta are those of the default tables). That reproduction is written to
  ``--reproduce-wc`` (about a minute and a half on 2 cores; reused when there).

Writes ``docs/img/schedule_study.json`` (means, 95 % t-intervals, paired differences
against ``fixed_default`` and ``fixed_tuned`` over the missions every method completed)
and ``docs/img/schedule_study.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"
METRICS = {"mission_time": "mission time (s)", "path_length": "path length (m)",
           "messages": "messages"}


def ci95(x: np.ndarray) -> dict[str, float]:
    """Mean and its 95 % Student-t interval."""
    from scipy import stats

    x = np.asarray(x, dtype=np.float64)
    m = float(x.mean())
    half = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    return {"mean": m, "lo": m - half, "hi": m + half}


def main() -> int:
    sys.path.insert(0, str(ROOT / "src"))
    from etnav import EventTriggered, Gains, Priority, SweepSettings, reproduce
    from etnav.laws.schedule import GainSchedule
    from etnav.study.mission import leg_start, random_missions, run_missions

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--legs", type=int, default=5)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--out", type=Path, default=IMG)
    ap.add_argument("--reproduce-wc", type=Path, default=ROOT / "etnav-out" / "schedule-wc",
                    help="folder of the w_c = 0.1 reproduction (made if missing)")
    args = ap.parse_args()

    x0, wps = random_missions(args.n, args.legs, seed=args.seed, side=10.0, min_spacing=1.0)
    wc = SweepSettings(priorities=(Priority("speed", 0.4, 0.3, 0.3, w_c=0.1),
                                   Priority("distance", 0.2, 0.65, 0.15, w_c=0.1)))
    reproduce(args.reproduce_wc, wc, figures=False)
    speed = GainSchedule.default("speed")
    speed_wc = GainSchedule.from_reproduce(args.reproduce_wc, "speed")

    def fixed(s: GainSchedule) -> tuple[dict[str, float], dict[str, Any]]:
        v = {k: float(a[0]) for k, a in s.values(2.0, np.deg2rad(95.0)).items()}
        return v, {"gains": Gains(v["k1"], v["k2"], v["eta"]),
                   "trigger": EventTriggered(alpha=v["alpha"], gamma=v["gamma"])}

    node, fixed_tuned = fixed(speed)
    node_wc, fixed_tuned_wc = fixed(speed_wc)
    methods: dict[str, dict[str, Any]] = {
        "fixed_default": {"gains": Gains(), "trigger": EventTriggered()},
        "fixed_tuned": fixed_tuned,
        "scheduled_speed": {"schedule": speed},
        "scheduled_distance": {"schedule": GainSchedule.default("distance")},
        "scheduled_speed_law": {"schedule": speed, "schedule_trigger": False},
        "fixed_tuned_wc": fixed_tuned_wc,
        "scheduled_speed_wc": {"schedule": speed_wc},
        "scheduled_distance_wc": {"schedule": GainSchedule.from_reproduce(args.reproduce_wc,
                                                                          "distance")},
    }
    res = {}
    for name, kw in methods.items():
        res[name] = run_missions(x0, wps, **kw)
        print(f"{name}: {res[name].completed.sum()} / {args.n} completed", flush=True)
    both = np.logical_and.reduce([r.completed for r in res.values()])
    out: dict[str, Any] = {
        "settings": {"n_missions": args.n, "legs": args.legs, "seed": args.seed,
                     "square_m": 10.0, "min_spacing_m": 1.0, "eps": 0.1, "rate_hz": 5.0,
                     "trigger": "event", "limits": [0.5, 1.65],
                     "fixed_tuned": {"d": 2.0, "heading_deg": 95.0, **node},
                     "fixed_tuned_wc": {"d": 2.0, "heading_deg": 95.0, **node_wc},
                     "w_c": 0.1},
        "completed": {k: int(r.completed.sum()) for k, r in res.items()},
        "n_compared": int(both.sum()),
        "methods": {}, "paired": {},
    }
    first = res["fixed_default"]
    d0 = np.hypot(*(first.start[:, :, :2] - wps).transpose(2, 0, 1))
    rel = np.concatenate([first.start[:, :, :2] - wps, first.start[:, :, 2:]], axis=-1)
    # the legs' heading errors as run_missions takes them (compiled: the same bits on
    # every CPU, unlike np.arctan2's SIMD kernel)
    e0 = np.abs(leg_start(rel)[1])
    out["legs"] = {"distance_m": {q: float(np.quantile(d0, p)) for q, p in
                                  (("p10", 0.1), ("median", 0.5), ("p90", 0.9))},
                   "share_beyond_5m": float((d0 > 5.0).mean()),
                   "heading_error_deg": {q: float(np.rad2deg(np.quantile(e0, p))) for q, p in
                                         (("p10", 0.1), ("median", 0.5), ("p90", 0.9))}}
    for name, r in res.items():
        out["methods"][name] = {m: ci95(getattr(r, m)[both]) for m in METRICS}
        out["methods"][name]["k1_mean"] = float(np.nanmean(r.leg_gains["k1"]))
    for base in ("fixed_default", "fixed_tuned", "fixed_tuned_wc"):
        for name, r in res.items():
            if name == base:
                continue
            row = {}
            for m in METRICS:
                a = getattr(res[base], m)[both]
                b = getattr(r, m)[both]
                diff = ci95(b - a)
                row[m] = {**diff, "relative": diff["mean"] / float(a.mean()),
                          "share_better": float((b < a).mean())}
            out["paired"][f"{name} - {base}"] = row
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "schedule_study.json").write_text(json.dumps(out, indent=1) + "\n")
    fig = figure(out, res, both)
    fig.savefig(args.out / "schedule_study.png", dpi=120, metadata={"Software": None})
    print(json.dumps({"completed": out["completed"], "paired": {
        k: {m: round(v[m]["relative"], 4) for m in METRICS}
        for k, v in out["paired"].items()}}, indent=1))
    return 0


def figure(out: dict[str, Any], res: dict[str, Any], both: np.ndarray) -> Any:
    """Top: mean and 95 % interval per method; bottom: per-mission paired differences
    against the default fixed gains."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(out["methods"])
    labels = [n.replace("_", " ").replace(" wc", " (w_c = 0.1)") for n in names]
    colors = ["0.35", "0.65", "tab:blue", "tab:orange", "tab:green", "tab:purple",
              "tab:cyan", "tab:red"]
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), layout="constrained")
    for k, (m, title) in enumerate(METRICS.items()):
        ax = axes[0, k]
        for i, n in enumerate(names):
            c = out["methods"][n][m]
            ax.errorbar(i, c["mean"], yerr=[[c["mean"] - c["lo"]], [c["hi"] - c["mean"]]],
                        fmt="o", color=colors[i], capsize=4, ms=6)
        ax.set_xticks(range(len(names)), labels, fontsize=8, rotation=35, ha="right")
        ax.set_title(f"{title}: mean, 95 % CI")
        ax.grid(alpha=0.3)
        ax = axes[1, k]
        base = getattr(res["fixed_default"], m)[both]
        data = [getattr(res[n], m)[both] - base for n in names[1:]]
        ax.boxplot(data, showfliers=False, widths=0.5)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(range(1, len(names)), labels[1:], fontsize=8, rotation=35, ha="right")
        ax.set_title(f"{title}: method - fixed default, per mission\n(boxes: quartiles; "
                     "whiskers: 1.5 IQR)", fontsize=9)
        ax.grid(alpha=0.3)
    s = out["settings"]
    fig.suptitle(f"Fixed against scheduled gains: {out['n_compared']} of {s['n_missions']} "
                 f"random {s['legs']}-waypoint missions (10 m square, legs >= 1 m, "
                 f"event trigger {s['rate_hz']:g} Hz, seed {s['seed']})", fontsize=11)
    return fig


if __name__ == "__main__":
    raise SystemExit(main())
