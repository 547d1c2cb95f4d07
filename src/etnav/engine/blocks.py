"""Blocks of runs on threads: the batch engine's parallel loop in plain Python threads.

The compiled loop (:data:`etnav.engine.kernel.run_range`) releases the GIL, so threads
run its calls in parallel; Numba's own ``prange`` over that body would cost more
first-use compile than the rest of it. Each thread, the calling one included, takes the
next block of runs until none is left (a block is a contiguous part of a well-mixed
order, so blocks carry similar work). Results do not depend on which thread runs a
block.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np


def run_blocks(kernel: Callable[..., Any], n: int, blocks: int, threads: int,
               *args: Any) -> None:
    """Call ``kernel(lo, hi, *args)`` once for each of ``blocks`` contiguous blocks
    ``[lo, hi)`` of ``range(n)``, on ``threads`` threads (the calling one and
    ``threads - 1`` others). An error in a block is raised here once the threads stop;
    after an error (or Ctrl-C) in the calling thread the others finish their block and
    take no other."""
    edges = np.linspace(0, n, blocks + 1).astype(np.int64)
    todo = [(int(lo), int(hi)) for lo, hi in itertools.pairwise(edges) if hi > lo][::-1]
    lock = threading.Lock()

    def work() -> None:
        while True:
            with lock:
                if not todo:
                    return
                lo, hi = todo.pop()
            kernel(lo, hi, *args)

    # the calling thread takes blocks too: with it only waiting, the pool's threads made
    # glibc hand the batch's freed arrays back to the OS on every call, and the next
    # call's page faults cost a tenth of a 50,000-run batch on 2 threads
    with ThreadPoolExecutor(threads - 1) as pool:
        done = [pool.submit(work) for _ in range(threads - 1)]
        try:
            work()
        except BaseException:
            with lock:
                todo.clear()
            raise
        for f in done:
            f.result()  # re-raise a worker's error here
