"""A/B benchmark of two etnav source folders: engine and fleet, same workload, same bits.

Each side runs in its own long-lived worker process (``PYTHONPATH=<src>``). After a
warm-up (compilation or the disk cache) the parent asks the two workers for one timed
run each in turn, A B, B A, A B..., so that the two runs of a pair are seconds apart.
The ratio of each pair (``time B / time A``) cancels the drifts of a shared machine,
whose speed here changes by up to 50 % within seconds (``docs/performance.md``); the
median of the pair ratios is the figure to quote. Per process: the engine on the
workload of ``benchmarks/engine.py`` (``baselines.workload``, event trigger, metrics
on) and the fleet on the shipped ``scale1000`` scenario (lossy network), timed by
wall time (the figure users see, on ``--threads`` cores: 2 by default) and by process
CPU time (all threads). A digest of the results checks that both sides give the same
bits.

Usage::

    python benchmarks/ab.py src /path/to/etnav-0.1.1/src            # A = new, B = old
    python benchmarks/ab.py src ../v011/src --pairs 40 --threads 1 --n 50000

Prints one JSON object; per benchmark: ``speed_a_over_b_wall_paired`` (median over the
pairs of ``wall B / wall A``; above 1, A is faster: the figure to quote) with its
interquartile range, ``speed_a_over_b_paired`` (the same of CPU time) with its, the
per-side median and minimum CPU and wall seconds, the ratios of those
(``speed_a_over_b_cpu``: of the medians, ``..._best``: of the minima) and ``same_bits``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
#: The fleet_small job's scenario, read by both trees from this file.
OPEN20 = HERE.parent / "src" / "etnav" / "fleet" / "scenarios" / "warehouse20_open.toml"

WORKER = r"""
import hashlib, json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import baselines as B
try:
    from etnav.scenario import load_scenario
except ImportError:  # after the layout move
    from etnav.fleet.scenario import load_scenario

n = int(sys.argv[2])

def digest(*arrays):
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return h.hexdigest()[:16]

w = B.workload(n, 0)
sc = load_scenario("scale1000")
# warehouse20 as 0.1.1 shipped it (this tree's file: its warehouse20 has shelves now)
sc20 = load_scenario(sys.argv[3])
_big = []

def fleet10k():
    # 10,000 robots: scale1000's missions and network on a 100 x 100 grid
    if not _big:
        from big_fleet import grid_scenario
        _big.append(load_scenario(str(grid_scenario(100, 100))))
    r = _big[0].run()
    return digest(r.T, r.s, r.updates, r.n_messages, r.final)

def bare():
    # the limit: benchmarks/bare_kernel.py's loop without metrics (this tree's helpers)
    import bare_kernel
    o = bare_kernel.run(w)
    return digest(o["T"], o["final"], o["updates"])

def engine():
    o = B.run_etnav(w)
    return digest(o.T, o.s, o.ih, o.updates, o.final, o.status)

def fleet():
    r = sc.run()
    return digest(r.T, r.s, r.updates, r.n_messages, r.final)

def fleet_perfect():
    # scale1000 on a perfect network: the fleet's work without the lossy network's
    import etnav
    r = sc.run(network=etnav.Network())
    return digest(r.T, r.s, r.updates, r.n_messages, r.final)

def fleet_small():
    # a small fleet (20 robots, lossy shared network): per-tick work on few robots
    r = sc20.run()
    return digest(r.T, r.s, r.updates, r.n_messages, r.final)

def noise_ekf():
    # the stages benchmark's target variant (benchmarks/stages.py), on the same workload
    import etnav
    from stages import VARIANTS
    r = etnav.simulate(w.X0, gains=etnav.Gains(k1=w.k1, k2=w.k2, eta=w.eta),
                       trigger=etnav.EventTriggered(alpha=1.0, gamma=1.0), seed=1,
                       t_max=w.t_max, **VARIANTS["noise_ekf"])
    return digest(r.tf, r.s, r.m_h, r.updates, r.final, r.n_ticks)

_spin = []

def limit():
    # the machine's own 1 -> 2 thread scaling: a compute-only parallel loop of Numba
    # (no memory traffic, equal chunks), about 0.2 s on one core here
    if not _spin:
        import numba as nb

        @nb.njit(parallel=True, nogil=True)
        def spin(n):
            acc = np.zeros(n)
            for i in nb.prange(n):
                x = 0.0
                for k in range(20_000):
                    x = np.sin(x + k * 1e-4)
                acc[i] = x
            return acc
        _spin.append(spin)
    return digest(_spin[0](512))

jobs = {"engine": engine, "fleet": fleet, "fleet_perfect": fleet_perfect,
        "fleet_small": fleet_small, "noise_ekf": noise_ekf,
        "fleet10k": fleet10k, "bare": bare, "limit": limit}
for line in sys.stdin:
    what = line.strip()
    if what == "quit":
        break
    c0, t0 = time.process_time(), time.perf_counter()
    d = jobs[what]()
    wall = time.perf_counter() - t0
    print(json.dumps({"cpu_s": time.process_time() - c0, "wall_s": wall, "digest": d}),
          flush=True)
"""


class Worker:
    """One side's worker process: ``run(what)`` times one run of a job of ``WORKER``
    (``engine``, ``fleet``, ``fleet10k``, ``bare``...)."""

    def __init__(self, src: Path, n: int, threads: int | None) -> None:
        env = dict(os.environ, PYTHONPATH=str(src))
        if threads:
            env["NUMBA_NUM_THREADS"] = str(threads)
        self.src = src
        self.proc = subprocess.Popen(
            [sys.executable, "-c", WORKER, str(HERE), str(n), str(OPEN20)], env=env, text=True,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)

    def run(self, what: str) -> dict[str, Any]:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(what + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            err = self.proc.stderr.read() if self.proc.stderr is not None else ""
            raise SystemExit(f"benchmark of {self.src} failed:\n{err[-3000:]}")
        return json.loads(line)  # type: ignore[no-any-return]

    def close(self) -> None:
        if self.proc.poll() is None:
            assert self.proc.stdin is not None
            self.proc.stdin.write("quit\n")
            self.proc.stdin.close()
            self.proc.wait(timeout=60)


def _quartiles(v: list[float]) -> tuple[float, float]:
    q = statistics.quantiles(v, n=4) if len(v) > 1 else [v[0]] * 3
    return q[0], q[2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", type=Path, help="source folder A (holding etnav/)")
    ap.add_argument("b", type=Path, help="source folder B (holding etnav/)")
    ap.add_argument("--pairs", type=int, default=30, help="timed A/B pairs (30)")
    ap.add_argument("--n", type=int, default=50_000, help="engine runs (5e4)")
    ap.add_argument("--threads", type=int, default=2,
                    help="NUMBA_NUM_THREADS of both sides (2: this machine's cores)")
    ap.add_argument("--only", choices=("engine", "fleet", "fleet_perfect", "fleet_small",
                                       "fleet10k", "noise_ekf", "both"),
                    default="both", help="both: engine and fleet; fleet_perfect: scale1000 on "
                    "a perfect network; fleet_small: warehouse20; "
                    "fleet10k: scale1000 on a 100 x 100 grid; "
                    "noise_ekf: benchmarks/stages.py's variant")
    # the options of the earlier, process-per-round version (docs/performance.md quotes
    # them): R rounds of K runs per side are R * K pairs now
    ap.add_argument("--rounds", type=int, default=None, help="with --repeat: R*K pairs")
    ap.add_argument("--repeat", type=int, default=None, help="with --rounds: R*K pairs")
    a = ap.parse_args(argv)
    if a.rounds is not None or a.repeat is not None:
        a.pairs = (a.rounds or 3) * (a.repeat or 5)
    if a.pairs < 1:
        ap.error(f"--pairs must be at least 1, got {a.pairs}")
    if a.threads < 1:
        ap.error(f"--threads must be at least 1, got {a.threads}")
    benches = ["engine", "fleet"] if a.only == "both" else [a.only]
    workers = {"a": Worker(a.a.resolve(), a.n, a.threads),
               "b": Worker(a.b.resolve(), a.n, a.threads)}
    times: dict[str, dict[str, list[dict[str, Any]]]] = {
        b: {"a": [], "b": []} for b in benches}
    try:
        for bench in benches:
            for w in workers.values():
                w.run(bench)  # warm-up: compile or load the disk cache
            for r in range(a.pairs):
                for side in (("a", "b") if r % 2 == 0 else ("b", "a")):
                    times[bench][side].append(workers[side].run(bench))
    finally:
        for w in workers.values():
            w.close()
    out: dict[str, Any] = {"a": str(a.a), "b": str(a.b), "pairs": a.pairs,
                           "threads": a.threads, "n": a.n}
    for bench in benches:
        t = times[bench]
        cpu = {s: [run["cpu_s"] for run in t[s]] for s in ("a", "b")}
        wall = {s: [run["wall_s"] for run in t[s]] for s in ("a", "b")}
        ratios = [tb / ta for ta, tb in zip(cpu["a"], cpu["b"], strict=True)]
        lo, hi = _quartiles(ratios)
        wratios = [tb / ta for ta, tb in zip(wall["a"], wall["b"], strict=True)]
        wlo, whi = _quartiles(wratios)
        med = {s: statistics.median(cpu[s]) for s in ("a", "b")}
        best = {s: min(cpu[s]) for s in ("a", "b")}
        out[bench] = {
            "speed_a_over_b_wall_paired": statistics.median(wratios),
            "wall_paired_iqr": [wlo, whi],
            "speed_a_over_b_paired": statistics.median(ratios),
            "paired_iqr": [lo, hi],
            **{f"{s}_cpu_s": med[s] for s in ("a", "b")},
            **{f"{s}_cpu_min_s": best[s] for s in ("a", "b")},
            **{f"{s}_wall_s": statistics.median(wall[s]) for s in ("a", "b")},
            "speed_a_over_b_cpu": med["b"] / med["a"],
            "speed_a_over_b_cpu_best": best["b"] / best["a"],
            "same_bits": len({run["digest"] for s in ("a", "b") for run in t[s]}) == 1,
        }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
