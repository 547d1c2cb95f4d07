"""What the first (cold-cache) run of ``etnav simulate`` or ``etnav fleet`` compiles, and
how long each compiled function takes, as JSON.

Runs the command in this process with a fresh ``NUMBA_CACHE_DIR`` (set before Numba is
imported) and records Numba's ``numba:compile`` events: per function, the number of
specialisations compiled, the inclusive seconds (a function's time includes the
functions it inlines or calls that compile with it, so the numbers overlap;
``compile_total_s`` is the outermost time only) and the self seconds (without the
functions that compile inside it; they add up to ``compile_total_s``).

It also times Numba's IR-level inlining (``inline="always"``): per inlined function, the
inclusive seconds of ``InlineWorker.inline_function`` (which runs the callee's untyped
passes, its own inlining included, and deep-copies its IR into the caller), their total
over the outermost inlines, and the part of it spent in ``copy.deepcopy``; and the
seconds of each pass of the outermost compiled function's pipeline (inclusive: its type
inference compiles the callees that are not inlined).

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
    own: dict[str, float] = defaultdict(float)
    child: list[float] = []  # per open compile: the seconds of those nested in it
    depth = [0, 0.0]
    total = [0.0]

    class Rec(event.Listener):
        def on_start(self, ev: Any) -> None:
            starts[id(ev.data["dispatcher"])].append(time.perf_counter())
            child.append(0.0)
            if depth[0] == 0:
                depth[1] = time.perf_counter()
            depth[0] += 1

        def on_end(self, ev: Any) -> None:
            d = ev.data["dispatcher"]
            t0 = starts[id(d)].pop()
            name = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
            dt = time.perf_counter() - t0
            per[name].append(dt)
            own[name] += dt - child.pop()
            if child:
                child[-1] += dt
            depth[0] -= 1
            if depth[0] == 0:
                total[0] += time.perf_counter() - depth[1]

    import copy

    import numba.core.inline_closurecall as ic

    inl: dict[str, list[float]] = defaultdict(list)
    inl_depth = [0]
    inl_total = [0.0]
    deep = [0.0]
    deep_depth = [0]
    real_inline = ic.InlineWorker.inline_function
    real_deepcopy = copy.deepcopy

    def inline_function(self: Any, caller_ir: Any, block: Any, i: int, function: Any,
                        arg_typs: Any = None) -> Any:
        t0 = time.perf_counter()
        inl_depth[0] += 1
        try:
            return real_inline(self, caller_ir, block, i, function, arg_typs)
        finally:
            inl_depth[0] -= 1
            dt = time.perf_counter() - t0
            inl[f"{function.__module__}.{function.__qualname__}"].append(dt)
            if inl_depth[0] == 0:
                inl_total[0] += dt

    def timed_deepcopy(x: Any, memo: Any = None, _nil: Any = None) -> Any:
        if deep_depth[0]:  # a nested call of the same copy
            return real_deepcopy(x, memo)
        t0 = time.perf_counter()
        deep_depth[0] += 1
        try:
            return real_deepcopy(x, memo)
        finally:
            deep_depth[0] -= 1
            deep[0] += time.perf_counter() - t0

    ic.InlineWorker.inline_function = inline_function  # type: ignore[method-assign]
    ic.copy.deepcopy = timed_deepcopy  # type: ignore[assignment]  # (the copy module's)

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
    rows = sorted(({"function": k, "specialisations": len(v), "seconds": round(sum(v), 3),
                    "self_s": round(own[k], 3)} for k, v in per.items()),
                  key=lambda r: -r["seconds"])
    inlined = sorted(({"function": k, "inlined": len(v), "seconds": round(sum(v), 3)}
                      for k, v in inl.items()), key=lambda r: -r["seconds"])
    passes: dict[str, float] = {}
    if rows:
        import importlib

        mod, _, fn = rows[0]["function"].rpartition(".")
        module = importlib.import_module(mod)
        disp = next((d for d in vars(module).values()
                     if getattr(getattr(d, "py_func", None), "__qualname__", None) == fn
                     and getattr(d, "overloads", None)), None)
        if disp is not None:
            for cres in disp.overloads.values():
                for pipe in cres.metadata["pipeline_times"].values():
                    for name, tm in pipe.items():
                        passes[name] = round(passes.get(name, 0.0) + tm.run, 3)
    print(json.dumps({"command": which, "wall_s": round(wall, 2),
                      "compile_total_s": round(total[0], 2), "top": rows[:15],
                      "inlining": {"total_s": round(inl_total[0], 2),
                                   "deepcopy_s": round(deep[0], 2), "top": inlined[:10]},
                      "outermost_passes_s": {k: v for k, v in passes.items() if v >= 0.05}},
                     indent=1))


if __name__ == "__main__":
    main()
