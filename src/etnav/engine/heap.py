"""Keep freed memory in the process between engine calls (glibc only).

glibc's ``malloc`` hands large freed blocks back to the kernel (``munmap``, or trimming
the top of the heap) and adjusts those thresholds as the program runs. A process that
alternates engines (a batch of 50,000 runs, then a fleet, then the batch again, as a
study or a notebook does) then gets fresh pages for every call's arrays, and the first
write to each page is a page fault: about 3,000 per 50,000-run batch on this machine,
7 % of the batch's wall time on two threads (``docs/performance.md``, "The second
core"). :func:`keep_heap` fixes the two thresholds at glibc's own upper values for
64-bit (32 MiB for ``mmap``, twice that for trimming), so that the freed arrays are
reused instead. At most that much freed memory stays with the process; results are the
same bits either way.

``ETNAV_KEEP_HEAP=0`` leaves ``malloc`` as it is (any value other than ``0`` or ``1`` is
an error). On other C libraries (macOS, Windows, musl) this does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import platform
from collections.abc import Callable
from functools import cache

from .._validate import check_choice

__all__ = ["MMAP_THRESHOLD", "TRIM_THRESHOLD", "keep_heap"]

#: glibc's ``M_TRIM_THRESHOLD`` and ``M_MMAP_THRESHOLD`` parameter numbers (malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
#: glibc's largest dynamic ``mmap`` threshold on 64-bit (``DEFAULT_MMAP_THRESHOLD_MAX``).
MMAP_THRESHOLD = 32 * 1024 * 1024
#: The trim threshold glibc pairs with it (twice the ``mmap`` threshold).
TRIM_THRESHOLD = 2 * MMAP_THRESHOLD


@cache
def _mallopt() -> Callable[[int, int], int] | None:
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return None
    name = ctypes.util.find_library("c")
    if name is None:  # pragma: no cover - glibc always has one
        return None
    fn = ctypes.CDLL(name).mallopt
    fn.argtypes = (ctypes.c_int, ctypes.c_int)
    fn.restype = ctypes.c_int
    return fn  # type: ignore[no-any-return]


def keep_heap() -> bool:
    """Fix glibc's ``mmap`` and trim thresholds (see the module doc); called by the
    engines' front doors before they allocate. Returns whether the thresholds are set
    (``False``: not glibc, or ``ETNAV_KEEP_HEAP=0``). Idempotent."""
    flag = os.environ.get("ETNAV_KEEP_HEAP", "1")
    check_choice("ETNAV_KEEP_HEAP", flag, ("0", "1"), where="environment")
    fn = _mallopt()
    if flag == "0" or fn is None:
        return False
    return bool(fn(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
        fn(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
