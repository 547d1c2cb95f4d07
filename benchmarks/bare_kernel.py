"""The limit for the batch engine: a bare Numba kernel of the same sampled loop, without
metrics.

Per run and per tick at 5 Hz: the heading error from the pose (one ``atan2``), the
control (5), ``W`` (3) under the held and the fresh command, the event trigger (9)
(``W_held >= alpha W_fresh``, the first tick always sends), then the exact arc under the
held command over the sample, searched for the first entry into the ``eps`` circle
where it can reach it (the run ends there). That is the work of
:func:`etnav.simulate` on ``benchmarks/engine.py``'s workload less what makes it a
library: no metric integrals (``s``, ``int |e| dt``), no minimum inter-event time, no
stall detection, no observer or noise stages, no dispatch over laws and triggers, no
result arrays but ``T``, the final pose, the update count and the status. It uses the
engine's own compiled arc helpers (:mod:`etnav.engine.arcs`) and law (5)
(:func:`etnav.engine.step.control`), so the two differ only in the loop around them.

``prange`` over the runs in a fixed well-mixed order (Numba's static chunks then get
balanced work). The results agree with :func:`etnav.simulate` to round-off (the heading
error is recomputed from the pose here, carried there): :func:`agreement` measures it.

Usage (``benchmarks/scaling.py`` runs it at 1 and 2 threads beside the engine)::

    python benchmarks/bare_kernel.py --n 50000 --repeats 5
"""

from __future__ import annotations

import argparse
import json
import math
import time
from typing import Any

import numba as nb
import numpy as np

from etnav.engine.arcs import arc_point, first_entry, wrap
from etnav.engine.heading import sample_heading
from etnav.engine.kernel import mixed_order
from etnav.engine.step import control, lyap_W


@nb.njit(parallel=True, nogil=True, cache=True, error_model="numpy")
def _bare(order, X0, k1, k2, eta, u1max, u2max, eps, h, t_max, alpha, gamma,
          metrics, T, final, updates, converged, s_out, ih_out):
    for j in nb.prange(order.shape[0]):
        i = order[j]
        x = X0[i, 0]
        y = X0[i, 1]
        th = wrap(X0[i, 2])
        hi = h[i]
        kmax = math.ceil(t_max[i] / hi - 1e-9)
        u1h = 0.0
        u2h = 0.0
        nup = 0
        t = 0.0
        s_acc = 0.0
        ih = 0.0
        done = x * x + y * y <= eps[i] * eps[i]
        k = 0
        while not done and k < kmax:
            c = math.cos(th)
            s = math.sin(th)
            r2 = x * x + y * y
            e = wrap(th - math.atan2(-y, -x))
            p = x * c + y * s
            q = x * s - y * c
            u1n, u2n = control(p, q, e, r2, k1[i], k2[i], eta[i], u1max[i], u2max[i])
            if k == 0 or (lyap_W(u1h, u2h, p, q, e, r2, gamma[i])
                          >= alpha[i] * lyap_W(u1n, u2n, p, q, e, r2, gamma[i])):
                u1h = u1n
                u2h = u2n
                nup += 1
            tau = -1.0
            reach = eps[i] + abs(u1h) * hi
            if r2 <= reach * reach:
                tau = first_entry(x, y, c, s, u1h, u2h, hi, eps[i] * eps[i])
            L = hi if tau < 0.0 else tau
            if metrics:  # the engine's quadrature of |e| and its arc, as a cost probe
                dih, _, x, y, th, _, _ = sample_heading(x, y, th, c, s, q, r2, e, u1h, u2h, L)
                ih += dih
                s_acc += abs(u1h) * L
                th = wrap(th)
            else:
                x, y, _, _ = arc_point(x, y, c, s, u1h, u2h, L)
                th = wrap(th + u2h * L)
            k += 1
            t = k * hi
            if tau >= 0.0:
                t = (k - 1) * hi + tau
                done = True
        T[i] = t
        final[i, 0] = x
        final[i, 1] = y
        final[i, 2] = th
        updates[i] = nup
        converged[i] = done
        s_out[i] = s_acc
        ih_out[i] = ih


def run(w: Any, metrics: bool = False) -> dict[str, np.ndarray]:
    """The bare loop on a :class:`baselines.Workload`: ``T`` (s), ``final`` (N, 3),
    ``updates`` and ``converged`` (bool), each per run. ``metrics``: also integrate
    ``s`` and ``int |e| dt`` (outputs ``s`` and ``ih``) with the engine's quadrature, to
    measure what the metrics cost."""
    n = len(w)
    out = {"T": np.empty(n), "final": np.empty((n, 3)), "updates": np.empty(n, np.int64),
           "converged": np.empty(n, np.bool_), "s": np.zeros(n), "ih": np.zeros(n)}
    _bare(mixed_order(n), w.X0, w.k1, w.k2, w.eta, w.u1max, w.u2max, w.eps, w.h, w.t_max,
          w.alpha, w.gamma, metrics, out["T"], out["final"], out["updates"],
          out["converged"], out["s"], out["ih"])
    return out


def agreement(bare: dict[str, np.ndarray], T: np.ndarray, updates: np.ndarray) -> dict[str, float]:
    """How closely the bare loop follows the engine: the share of runs with the same
    update count, and the largest ``|T_bare - T_engine|`` (s) among those."""
    same = bare["updates"] == updates
    return {"same_updates": float(same.mean()),
            "max_dT_s": float(np.max(np.abs(bare["T"][same] - T[same]), initial=0.0))}


def main() -> None:
    import baselines as B

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50_000, help="runs (5e4)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs (5)")
    a = ap.parse_args()
    if a.n < 1 or a.repeats < 1:
        ap.error(f"--n and --repeats must be at least 1, got {a.n} and {a.repeats}")
    w = B.workload(a.n, 0)
    ref = B.run_etnav(w)
    res: dict[str, Any] = {"benchmark": "bare_kernel", "n": a.n,
                           "threads": nb.get_num_threads()}
    for metrics in (False, True):
        out = run(w, metrics)  # compile or load
        walls = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            out = run(w, metrics)
            walls.append(time.perf_counter() - t0)
        key = "with_metrics" if metrics else "bare"
        res[key] = {"wall_s": sorted(walls)[len(walls) // 2],
                    "converged": float(out["converged"].mean()),
                    **agreement(out, ref.T, ref.updates)}
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
