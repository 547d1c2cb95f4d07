"""What a noisy sensor costs per tick, in pieces, as JSON (see ``docs/performance.md``,
"Stages").

- ``philox_block_ns``, ``three_normals_ns``: one Philox4x64-10 block of the stages'
  stream, and the sensor's three normal deviates (one block, three ziggurat deviates), as
  :func:`etnav.engine.stages.sense` draws them;
- ``observation_trig_ns``: the ``cos``, ``sin`` and wrapped ``atan2`` of a noisy
  observation (the stage-free engine carries these from sample to sample);
- ``sign_changes_per_sample``: how often the heading error changes sign within a sample
  on 300 workload runs, without and with ``noise_xy = 0.02`` (each change costs the
  ``m_h`` rule a root).

Usage::

    python benchmarks/stage_costs.py
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import baselines as B

import etnav
from etnav.engine.arcs import wrap
from etnav.engine.rng import SENSOR, block, normal, uniform
from etnav.stages import Sensor


@nb.njit
def _blocks(n: int) -> float:
    acc = 0.0
    for k in range(n):
        w0, _, _, _ = block(np.int64(7), SENSOR, np.int64(3), k, 0)
        acc += uniform(w0)
    return acc


@nb.njit
def _normals(n: int) -> float:
    acc = 0.0
    for k in range(n):
        w0, w1, w2, _ = block(np.int64(7), SENSOR, np.int64(3), k, 0)
        acc += (normal(w0, np.int64(7), SENSOR, np.int64(3), k, 0)
                + normal(w1, np.int64(7), SENSOR, np.int64(3), k, 1)
                + normal(w2, np.int64(7), SENSOR, np.int64(3), k, 2))
    return acc


@nb.njit
def _trig(n: int) -> float:
    acc = 0.0
    for k in range(n):
        t = k * 1e-6
        acc += math.cos(t) + math.sin(t) + wrap(t - math.atan2(-0.3 - t, -0.7))
    return acc


def _ns(fn: object, n: int = 2_000_000) -> float:
    fn(10)  # type: ignore[operator]
    best = math.inf
    for _ in range(5):
        t = time.perf_counter()
        fn(n)  # type: ignore[operator]
        best = min(best, (time.perf_counter() - t) / n * 1e9)
    return best


def _sign_changes(**kw: object) -> float:
    w = B.workload(300)
    r = etnav.simulate(w.X0, gains=etnav.Gains(k1=w.k1, k2=w.k2, eta=w.eta),
                       trigger=etnav.EventTriggered(alpha=1.0, gamma=1.0), record=True, **kw)
    flips = ticks = 0
    for i in range(len(w.X0)):
        X = np.asarray(r.trajectory(i).X)
        e = np.angle(np.exp(1j * (X[:, 2] - np.arctan2(-X[:, 1], -X[:, 0]))))
        flips += int(np.sum(np.diff(np.sign(e)) != 0))
        ticks += len(e) - 1
    return flips / ticks


def main() -> None:
    out = {"benchmark": "stage_costs", "philox_block_ns": _ns(_blocks),
           "three_normals_ns": _ns(_normals), "observation_trig_ns": _ns(_trig),
           "sign_changes_per_sample": {
               "clean": _sign_changes(),
               "noise_xy_0.02": _sign_changes(sensor=Sensor(noise_xy=0.02), seed=1)}}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
