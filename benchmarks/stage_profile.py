"""Where the staged engine's time goes: a ``perf`` profile of one variant of
``benchmarks/stages.py``, by compiled function, as JSON (see ``docs/performance.md``,
"Stages").

Numba's machine code has no symbols for ``perf``. The worker compiles the engine into an
empty cache folder, so that every compiled library is in the process, and then writes
``/tmp/perf-<pid>.map`` with the address of each function of etnav's dispatchers. The
size of each function is taken as the distance to the next address. The worker then
runs the variant in a loop while ``perf record`` samples it; the result is each
function's share of the samples (functions that Numba or LLVM inlined count as their
caller's).

Usage (needs Linux ``perf``; one core, as in the benchmark)::

    NUMBA_NUM_THREADS=1 python benchmarks/stage_profile.py --variant noise_ekf
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def worker(variant: str, seconds: float) -> None:
    """Compile, write the perf map, then run ``variant`` for ``seconds``."""
    sys.path.insert(0, str(HERE))
    import baselines as B
    import stages as S
    from numba.core.registry import CPUDispatcher

    import etnav

    w = B.workload(20_000)
    gains = etnav.Gains(k1=w.k1, k2=w.k2, eta=w.eta)
    trig = etnav.EventTriggered(alpha=1.0, gamma=1.0)
    kw = S.VARIANTS[variant]

    def run() -> None:
        etnav.simulate(w.X0, gains=gains, trigger=trig, seed=1, t_max=w.t_max, **kw)

    run()
    entries = set()
    for name, mod in list(sys.modules.items()):
        if not name.startswith("etnav"):
            continue
        for attr, obj in vars(mod).items():
            if not isinstance(obj, CPUDispatcher):
                continue
            for cres in obj.overloads.values():
                lib = cres.library
                module = getattr(lib, "_final_module", None)
                if module is None:
                    continue
                for fn in module.functions:
                    if fn.is_declaration:
                        continue
                    addr = lib.get_pointer_to_function(fn.name)
                    if addr:
                        entries.add((addr, f"{name}.{attr}:{fn.name[:80]}"))
    rows = sorted(entries)
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as fh:
        for (addr, label), nxt in zip(rows, [*rows[1:], (rows[-1][0] + 4096, "")],
                                      strict=True):
            fh.write(f"{addr:x} {min(nxt[0] - addr, 1 << 20):x} {label}\n")
    print("ready", flush=True)
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        run()


def _demangled(label: str) -> str:
    """``module.Class.function`` from a perf-map label's Itanium-mangled Numba name
    (``_ZN5etnav6engine6kernel10_run_rangeB2v1...``); the label itself otherwise."""
    i = label.find("_ZN")
    if i < 0:
        return label[:60]
    i += 3
    parts = []
    while i < len(label) and label[i].isdigit():
        j = i
        while label[j].isdigit():
            j += 1
        n = int(label[i:j])
        parts.append(label[j:j + n])
        i = j + n
    return ".".join(parts) or label[:60]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", default="noise_ekf", help="a variant of benchmarks/stages.py")
    ap.add_argument("--seconds", type=float, default=15.0, help="sampling time (15)")
    ap.add_argument("--top", type=int, default=12, help="functions to list (12)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(a.variant, a.seconds + 10.0)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": tmp}
        child = subprocess.Popen([sys.executable, __file__, "--worker", "--variant", a.variant,
                                  "--seconds", str(a.seconds)], env=env,
                                 stdout=subprocess.PIPE, text=True)
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready"
        data = Path(tmp) / "perf.data"
        subprocess.run(["perf", "record", "-q", "-F", "4000", "-e", "cpu-clock", "-p",
                        str(child.pid), "-o", str(data), "--", "sleep", str(a.seconds)],
                       check=True, capture_output=True)
        report = subprocess.run(["perf", "report", "-i", str(data), "--sort", "sym",
                                 "--stdio"], check=True, capture_output=True, text=True).stdout
        child.kill()
        child.wait()
        Path(f"/tmp/perf-{child.pid}.map").unlink(missing_ok=True)
    shares = []
    for line in report.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+\[\.\]\s+(\S+)", line)
        if m:
            label = m.group(2)
            # "<module>.<dispatcher>:<mangled>": keep the dispatcher and the function
            shares.append({"share_percent": float(m.group(1)), "symbol": label[:120],
                           "function": _demangled(label)})
    print(json.dumps({"benchmark": "stage_profile", "variant": a.variant,
                      "seconds": a.seconds, "top": shares[: a.top]}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
