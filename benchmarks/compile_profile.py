"""What the first (cold-cache) run of ``etnav simulate`` or ``etnav fleet`` compiles, and
how long each compiled function takes, as JSON.

Runs the command in this process with a fresh ``NUMBA_CACHE_DIR`` (set before Numba is
imported) and records Numba's ``numba:compile`` events: per function, the number of
specialisations compiled and the inclusive seconds (a function's time includes the
functions it inlines or calls that compile with it, so the numbers overlap; ``total_s``
is the outermost time only).

Usage::

    python benchmarks/compile_profile.py simulate
    python benchmarks/compile_profile.py fleet
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from collections import defaultdict
from typing import Any


def main() -> None:
    which = sys.argv[1] if len(sys.argv) > 1 else "simulate"
    cache = tempfile.mkdtemp(prefix="etnav-numba-")
    os.environ["NUMBA_CACHE_DIR"] = cache
    from numba.core import event

    starts: dict[int, list[float]] = defaultdict(list)
    per: dict[str, list[float]] = defaultdict(list)
    depth = [0, 0.0]
    total = [0.0]

    class Rec(event.Listener):
        def on_start(self, ev: Any) -> None:
            starts[id(ev.data["dispatcher"])].append(time.perf_counter())
            if depth[0] == 0:
                depth[1] = time.perf_counter()
            depth[0] += 1

        def on_end(self, ev: Any) -> None:
            d = ev.data["dispatcher"]
            t0 = starts[id(d)].pop()
            name = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
            per[name].append(time.perf_counter() - t0)
            depth[0] -= 1
            if depth[0] == 0:
                total[0] += time.perf_counter() - depth[1]

    argv = (["simulate", "--json"] if which == "simulate" else
            ["fleet", "warehouse20", "--json", "--no-compare"])
    from etnav.cli import app

    t = time.perf_counter()
    with event.install_listener("numba:compile", Rec()):
        try:
            app(args=argv, standalone_mode=False)
        except SystemExit:
            pass
    wall = time.perf_counter() - t
    rows = sorted(({"function": k, "specialisations": len(v), "seconds": round(sum(v), 3)}
                   for k, v in per.items()), key=lambda r: -r["seconds"])
    print(json.dumps({"command": which, "wall_s": round(wall, 2),
                      "compile_total_s": round(total[0], 2), "top": rows[:15]}, indent=1))


if __name__ == "__main__":
    main()
