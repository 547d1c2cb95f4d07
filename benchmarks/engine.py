"""Engine benchmark: robot-samples per second of etnav's compiled engine against a
SciPy ``solve_ivp`` sample-and-hold loop and a NumPy vectorised version of the same loop,
all measured in the same run.

One *robot-sample* is the work for one robot over one 0.2 s sample: the control (5),
the event-trigger check (9), the exact arc, the stop detection (first entry into the
``eps`` circle, with the crossing root) and the metric accumulation (``s`` and the
``m_h`` heading integral). Rates are robot-samples per second of wall time, so runs of
different sizes compare; ratios are medians over ``--repeat`` rounds, each round timing
the three approaches back to back.

Usage::

    python benchmarks/engine.py --json            # one JSON object on stdout
    python benchmarks/engine.py --n 20000 --repeat 5

The workload (see :func:`baselines.workload`): paper-like poses (distance 0.5-5 m,
heading error 5-175 deg either side), ``k1 = 6``, ``k2 = U(1, 3) k2_min``,
``eta = U(1, 2) eta_min``, event trigger ``alpha = gamma = 1`` at 5 Hz, ``eps = 0.1`` m.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numba
import numpy as np
import scipy

sys.path.insert(0, str(Path(__file__).resolve().parent))

import baselines as B

TARGETS = {"robot_samples_per_s": 1e7, "speedup_vs_solve_ivp": 1e3, "speedup_vs_numpy": 3.0}


def _timed(fn: Any, *args: Any, cpu: list[float] | None = None) -> tuple[float, B.Outcome]:
    """Wall time of ``fn(*args)``; the process CPU time (all threads) goes to ``cpu``."""
    c0 = time.process_time()
    t0 = time.perf_counter()
    out = fn(*args)
    dt = time.perf_counter() - t0
    if cpu is not None:
        cpu.append(time.process_time() - c0)
    return dt, out


def _max_rel(a: B.Outcome, b: B.Outcome) -> dict[str, float]:
    """Largest relative difference per metric between two outcomes of the same runs."""
    res = {}
    for f in ("T", "s", "m_s", "m_d", "m_h"):
        x, y = getattr(a, f), getattr(b, f)
        res[f] = float(np.max(np.abs(x - y) / np.maximum(np.abs(x), 1e-300), initial=0.0))
    res["updates_differ"] = int(np.sum(a.updates != b.updates))
    return res


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _load() -> list[float] | None:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def run(n: int, repeat: int, ivp_n: int, numpy_n: int, seed: int) -> dict[str, Any]:
    """Measure the three approaches; returns the JSON-ready result."""
    load_before = _load()
    w = B.workload(n, seed)
    w_np = w.subset(slice(0, numpy_n))
    w_ivp = w.subset(slice(0, ivp_n))

    # JIT warm-up on a few runs with the same argument types, timed apart
    compile_s, _ = _timed(B.run_etnav, w.subset(slice(0, 64)))
    warm_s, _ = _timed(B.run_etnav, w.subset(slice(0, 64)))
    B.run_solve_ivp(w.subset(slice(0, 1)))  # loads the scalar njit helpers it calls

    t_et: list[float] = []
    t_np: list[float] = []
    t_ivp: list[float] = []
    cpu: dict[str, list[float]] = {"etnav": [], "numpy": [], "solve_ivp": []}
    for _ in range(repeat):
        dt, o_et = _timed(B.run_etnav, w, cpu=cpu["etnav"])
        t_et.append(dt)
        dt, o_np = _timed(B.run_numpy, w_np, cpu=cpu["numpy"])
        t_np.append(dt)
        dt, o_ivp = _timed(B.run_solve_ivp, w_ivp, cpu=cpu["solve_ivp"])
        t_ivp.append(dt)

    rs_et = o_et.robot_samples
    rs_np = o_np.robot_samples
    rs_ivp = o_ivp.robot_samples
    med_et = statistics.median(t_et)
    rate_et = rs_et / med_et
    rate_np = rs_np / statistics.median(t_np)
    rate_ivp = rs_ivp / statistics.median(t_ivp)
    o_et_np = o_et if numpy_n == n else B.run_etnav(w_np)
    o_et_ivp = B.run_etnav(w_ivp)
    result: dict[str, Any] = {
        "benchmark": "engine",
        "robot_samples_per_s": rate_et,
        "speedup_vs_solve_ivp": rate_et / rate_ivp,
        "speedup_vs_numpy": rate_et / rate_np,
        "runs": n,
        "runs_per_s": n / med_et,
        "robot_samples": rs_et,
        "samples_per_run": rs_et / n,
        "converged": int(np.sum(o_et.status == 0)),
        "repeat": repeat,
        "statistic": "median of repeats (best_*: fastest repeat)",
        "compile_s": compile_s,
        "warm_call_s": warm_s,
        "etnav": {"runs": n, "robot_samples": rs_et, "times_s": t_et,
                  "robot_samples_per_s": rate_et, "best_robot_samples_per_s": rs_et / min(t_et)},
        "numpy": {"runs": numpy_n, "robot_samples": rs_np, "times_s": t_np,
                  "robot_samples_per_s": rate_np, "best_robot_samples_per_s": rs_np / min(t_np),
                  "variant": "compacted active set",
                  "hard_samples_via_scalar_helper": o_np.hard_samples / rs_np},
        "solve_ivp": {"runs": ivp_n, "robot_samples": rs_ivp, "times_s": t_ivp,
                      "robot_samples_per_s": rate_ivp,
                      "best_robot_samples_per_s": rs_ivp / min(t_ivp), "method": "RK45",
                      "rtol": 1e-8, "atol": 1e-11,
                      "calls": "one solve_ivp call per robot per sample"},
        "cpu_s": cpu,
        "agreement_max_rel_diff": {"numpy": _max_rel(o_et_np, o_np),
                                   "solve_ivp": _max_rel(o_et_ivp, o_ivp)},
        "targets": TARGETS,
        "meets_targets": {
            "robot_samples_per_s": rate_et >= TARGETS["robot_samples_per_s"],
            "speedup_vs_solve_ivp": rate_et / rate_ivp >= TARGETS["speedup_vs_solve_ivp"],
            "speedup_vs_numpy": rate_et / rate_np >= TARGETS["speedup_vs_numpy"],
        },
        "workload": {
            "seed": seed, "distance_m": [0.5, 5.0], "heading_error_deg": [5.0, 175.0],
            "k1": 6.0, "k2_ratio": [1.0, 3.0], "eta_ratio": [1.0, 2.0],
            "trigger": "event alpha=1 gamma=1 5 Hz", "eps_m": 0.1, "stop": "crossing",
            "metrics": True,
        },
        "machine": {
            "cpu_count": os.cpu_count(),
            "numba_threads": numba.get_num_threads(),
            "numba_threading_layer": _threading_layer(),
            "cpu_model": _cpu_model(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "numpy": np.__version__, "numba": numba.__version__, "scipy": scipy.__version__,
        },
        "loadavg_before": load_before,
        "loadavg_after": _load(),
    }
    return result


def _threading_layer() -> str:
    try:
        return str(numba.threading_layer())
    except ValueError:
        return "not started"


def _positive(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer (>= 1), got {v}")
    return v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=_positive, default=100_000, help="robots for etnav (1e5)")
    ap.add_argument("--repeat", type=_positive, default=3, help="timed rounds (3)")
    ap.add_argument("--ivp-n", type=_positive, default=200,
                    help="robots for the solve_ivp baseline (200)")
    ap.add_argument("--numpy-n", type=_positive, default=None,
                    help="robots for the NumPy baseline (default: --n)")
    ap.add_argument("--seed", type=int, default=0, help="workload seed (0)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    numpy_n = a.n if a.numpy_n is None else min(a.numpy_n, a.n)
    res = run(a.n, a.repeat, min(a.ivp_n, a.n), numpy_n, a.seed)
    if a.json:
        print(json.dumps(res))
        return 0
    m = res["machine"]
    print(f"etnav engine benchmark: {a.n} runs, {res['robot_samples']} robot-samples, "
          f"median of {a.repeat}; {m['cpu_count']} cores, {m['numba_threads']} numba threads, "
          f"load {res['loadavg_before']} -> {res['loadavg_after']}")
    print(f"JIT compile {res['compile_s']:.2f} s (not timed below)")
    rows = [("etnav (Numba, prange over robots)", res["etnav"]),
            ("NumPy, compacted active set", res["numpy"]),
            ("SciPy solve_ivp RK45 per sample", res["solve_ivp"])]
    print(f"{'approach':36s} {'runs':>7s} {'robot-samples/s':>16s} {'etnav is':>10s}")
    for name, r in rows:
        ratio = res["etnav"]["robot_samples_per_s"] / r["robot_samples_per_s"]
        print(f"{name:36s} {r['runs']:7d} {r['robot_samples_per_s']:16.3g} {ratio:9.3g}x")
    print("targets met:", res["meets_targets"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
