"""The live supervisor's Python work per tick, without Zenoh: decoding N reports and
deciding for N robots, vectorised (:mod:`etnav.ros.ticks`, what ``run_supervisor`` runs)
against the report-by-report and robot-by-robot code it replaced (written out below as
it was: :func:`etnav.ros.messages.odometry_fields` per report, a Python loop over the
robots for waypoints, time limits and keepalives; the law and trigger were vectorised
already). Same reports, same decisions (``tests/test_ros_ticks.py`` checks them equal).

Prints JSON: milliseconds per tick of each (best of ``--repeat`` runs of ``--ticks``
ticks), their ratio, and the machine's load. The Zenoh calls (a put per command, a
receive per report) are not included: ``benchmarks/live.py`` measures the whole link.

Usage: ``python benchmarks/live_tick.py [--n 1000] [--ticks 50] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np

from etnav.fleet import Mission
from etnav.fleet.missions import pack_missions
from etnav.laws import Efimov
from etnav.ros import messages as M
from etnav.ros.ticks import Decisions, ReportBook, decode_reports


def setup(n: int, seed: int = 1) -> tuple:
    rng = np.random.default_rng(seed)
    x0 = np.column_stack([rng.uniform(-50, 50, (n, 2)), rng.uniform(-3, 3, n)])
    ms = [Mission(x0[i, :2] + [1000.0, 300.0]) for i in range(n)]
    wp, rad, _, nwp = pack_missions(ms, x0, np.full(n, 0.1))
    return rng, x0, wp, rad, nwp, np.full(n, 0.5), np.full(n, 1.65), np.full(n, 1e9)


def reports(rng: np.random.Generator, x0: np.ndarray, k: int) -> list[bytes]:
    X = x0 + rng.normal(0, 0.01 * k, x0.shape)
    return [M.odometry_bytes(0.2 * k, f"robot_{i}", *X[i], 0.3, 0.1) for i in range(len(X))]


def vectorised(n: int, ticks: int, seed: int) -> float:
    rng, x0, wp, rad, nwp, u1, u2, tmax = setup(n, seed)
    law = Efimov()
    dec = Decisions(law, wp, rad, nwp, u1, u2, tmax, True, 0.9, False, 3, 30.0)
    book = ReportBook(n)
    raws = [reports(rng, x0, k) for k in range(ticks)]
    t0 = time.perf_counter()
    for k in range(ticks):
        book.add(*decode_reports(raws[k], n))
        ridx = np.flatnonzero(book.fresh & ~dec.done)
        book.fresh[ridx] = False
        dec.reach(ridx, book.X[ridx], book.t[ridx])
        _, upd = dec.decide(ridx, book.X[ridx], k)
        sent = np.zeros(n, bool)
        sent[upd] = True
        dec.upkeep(k, 0.2 * k, np.where(np.isfinite(book.t), book.t, 0.0), sent, None)
    return (time.perf_counter() - t0) / ticks


def per_robot(n: int, ticks: int, seed: int) -> float:
    rng, x0, wp, rad, nwp, u1max, u2max, tmax = setup(n, seed)
    law = Efimov()
    raws = [reports(rng, x0, k) for k in range(ticks)]
    latest: list = [None] * n
    fresh = np.zeros(n, bool)
    logs: list[list] = [[] for _ in range(n)]
    leg = np.zeros(n, np.int64)
    leg_eval = np.full(n, -1, np.int64)
    Uh = np.zeros((n, 2))
    k_tx = np.zeros(n, np.int64)
    done = np.zeros(n, bool)
    updates = np.zeros(n, np.int64)
    keepalives = np.zeros(n, np.int64)
    t0 = time.perf_counter()
    for k in range(ticks):
        tk = 0.2 * k
        for raw in raws[k]:  # on_odom, report by report
            t, x, y, th, v1, v2, child = M.odometry_fields(raw)
            i = int(child.split("/")[0][6:])
            X = np.array([x, y, th])
            V = np.array([v1, v2])
            logs[i].append((t, X, V))
            if latest[i] is None or t > latest[i][0]:
                latest[i] = (t, X, V)
                fresh[i] = True
        reps = [(i, latest[i]) for i in range(n) if fresh[i] and not done[i]]
        for i, _ in reps:
            fresh[i] = False
        due = []
        for i, r in reps:
            X = r[1]
            j = int(leg[i])
            while not done[i] and math.hypot(X[0] - wp[i, j, 0], X[1] - wp[i, j, 1]) \
                    <= rad[i, j]:
                if j + 1 >= nwp[i]:
                    done[i] = True
                else:
                    j += 1
            leg[i] = j
            if not done[i]:
                due.append((i, X))
        sent_now = set()
        if due:
            idx = np.array([d[0] for d in due])
            Xr = np.array([d[1] for d in due])
            Xr[:, 0] -= wp[idx, leg[idx], 0]
            Xr[:, 1] -= wp[idx, leg[idx], 1]
            Un = np.asarray(law.mirror(Xr, u1max[idx], u2max[idx]), float)
            forced = (leg_eval[idx] != leg[idx]) | (updates[idx] == 0)
            Wh = np.asarray(law.W(Xr, Uh[idx]), float)
            Wn = np.asarray(law.W(Xr, Un), float)
            fire = Wh >= 0.9 * Wn
            for a, i in enumerate(idx):
                if forced[a]:
                    leg_eval[i] = leg[i]
                if forced[a] or fire[a]:
                    Uh[i] = Un[a]
                    updates[i] += 1
                    k_tx[i] = k
                    sent_now.add(int(i))
        for i in range(n):
            if done[i]:
                continue
            seen = latest[i][0] if latest[i] is not None else 0.0
            if tk - seen > 30.0 or tk >= tmax[i]:
                done[i] = True
            elif i not in sent_now and updates[i] > 0 and k - k_tx[i] >= 3:
                keepalives[i] += 1
                k_tx[i] = k
    return (time.perf_counter() - t0) / ticks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--ticks", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    old, new = [], []
    for r in range(args.repeat):  # alternated, best of each
        old.append(per_robot(args.n, args.ticks, r))
        new.append(vectorised(args.n, args.ticks, r))
    print(json.dumps({"benchmark": "live supervisor tick, Python work", "robots": args.n,
                      "ticks": args.ticks, "per_robot_ms_per_tick": 1e3 * min(old),
                      "vectorised_ms_per_tick": 1e3 * min(new),
                      "speedup": min(old) / min(new), "cpus": os.cpu_count(),
                      "load_avg_1m_at_start": load0,
                      "load_avg_1m_at_end": os.getloadavg()[0]}, indent=1))


if __name__ == "__main__":
    main()
