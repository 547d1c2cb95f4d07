"""Stages benchmark: the engine with a noisy sensor and the EKF against the
noise-free engine, on the engine benchmark's workload, in the same run.

Rates are robot-samples (ticks) per second of wall time; the ratio ``noisy / clean`` is
the median over ``--repeat`` rounds, each round timing the variants back to back.
Target: the ratio for ``noise_ekf`` at least 0.5.

``--levels L1 L2 ...`` adds the noisy sensor alone and with the EKF at each noise level
(``noise_xy = noise_theta = L``): whether the cost depends on the data (events, branches,
the heading integral's pieces) or only on the code that runs.

Usage::

    python benchmarks/stages.py --json
    python benchmarks/stages.py --json --levels 1e-9 1e-4 0.02
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import baselines as B

import etnav
from etnav.stages import Actuator, Observer, Sensor

#: ``staged_identity``: the staged kernel with every stage at the identity (the front
#: door would run the stage-free kernel; this shows what the staged loop itself costs).
STAGED_IDENTITY = "staged_identity"
VARIANTS: dict[str, dict[str, Any]] = {
    "clean": {},
    STAGED_IDENTITY: {},
    "noise": {"sensor": Sensor(noise_xy=0.02, noise_theta=0.02)},
    "noise_ekf": {"sensor": Sensor(noise_xy=0.02, noise_theta=0.02), "observer": Observer("ekf")},
    "noise_ekf_delay_predict": {"sensor": Sensor(noise_xy=0.02, noise_theta=0.02),
                                "observer": Observer("ekf"),
                                "actuator": Actuator(delay=0.3, disturbance=(0.02, 0.05))},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--levels", type=float, nargs="*", default=[],
                    help="also noise alone and noise + EKF at these noise levels (m, rad)")
    a = ap.parse_args()
    variants = dict(VARIANTS)
    for lvl in a.levels:
        if not lvl > 0.0:
            ap.error(f"--levels: each level must be > 0, got {lvl}")
        sensor = Sensor(noise_xy=lvl, noise_theta=lvl)
        variants[f"noise@{lvl:g}"] = {"sensor": sensor}
        variants[f"noise_ekf@{lvl:g}"] = {"sensor": sensor, "observer": Observer("ekf")}
    w = B.workload(a.n)
    gains = etnav.Gains(k1=w.k1, k2=w.k2, eta=w.eta)
    trig = etnav.EventTriggered(alpha=1.0, gamma=1.0)

    from etnav._sampled import simulate_sampled
    from etnav.laws.efimov import Efimov

    n = len(w.X0)
    identity_args = (trig, Efimov(gains=gains).with_v_weight(1.0), np.ascontiguousarray(w.X0),
                     w.u1max, w.u2max, w.eps, np.full(n, 0.2), w.t_max,
                     np.full(n, np.iinfo(np.int64).max), False, False,
                     (Sensor(), Actuator(), Observer(), 1))

    def run(name: str, kw: dict[str, Any]) -> tuple[float, int]:
        t0 = time.perf_counter()
        if name == STAGED_IDENTITY:  # the engine's own entry, past the front door
            ticks = int(simulate_sampled(*identity_args)[9].sum())
            return time.perf_counter() - t0, ticks
        r = etnav.simulate(w.X0, gains=gains, trigger=trig, seed=1, t_max=w.t_max, **kw)
        return time.perf_counter() - t0, int(r.n_ticks.sum())

    for name, kw in variants.items():  # compile (or load from cache) outside the timing
        run(name, kw)
    rates: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(a.repeat):
        for name, kw in variants.items():
            dt, ticks = run(name, kw)
            rates[name].append(ticks / dt)
    clean = rates["clean"]
    out = {
        "benchmark": "stages", "n": a.n, "repeat": a.repeat,
        "threads": numba.get_num_threads(),
        "robot_samples_per_s": {k: statistics.median(v) for k, v in rates.items()},
        "ratio_vs_clean": {k: statistics.median(x / c for x, c in zip(v, clean, strict=True))
                           for k, v in rates.items() if k != "clean"},
    }
    out["target_noise_ekf_ratio"] = 0.5
    out["meets_target"] = out["ratio_vs_clean"]["noise_ekf"] >= 0.5
    print(json.dumps(out) if a.json else json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
