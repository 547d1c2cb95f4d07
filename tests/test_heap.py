"""etnav.engine.heap: glibc's thresholds fixed so that freed arrays are reused."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import etnav
from etnav.engine import heap
from etnav.errors import ValidationError

GLIBC = platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"
SRC = str(Path(etnav.__file__).resolve().parents[1])

# Minor page faults of a loop that frees four 3 MB arrays at a time (under NumPy's 4 MB
# huge-page advice). glibc's dynamic thresholds follow the largest freed block (3 MB):
# the 12 MB freed at the top of the heap is over its trim threshold (6 MB) and goes back
# to the kernel every time, to be faulted in again; with the fixed thresholds it stays.
PATTERN = r"""
import resource
import numpy as np
from etnav.engine.heap import keep_heap
print(keep_heap())
n = 375_000
np.ones(n)
f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(20):
    alive = [np.ones(n) for _ in range(4)]
    del alive
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
"""


def _faults(flag: str) -> tuple[bool, int]:
    env = {**os.environ, "ETNAV_KEEP_HEAP": flag, "PYTHONPATH": SRC}
    out = subprocess.run([sys.executable, "-c", PATTERN], env=env, capture_output=True,
                         text=True, check=True, timeout=120).stdout.split()
    return out[0] == "True", int(out[1])


@pytest.mark.skipif(not GLIBC, reason="mallopt thresholds exist in glibc only")
def test_fixed_thresholds_cut_page_faults() -> None:
    kept, with_keep = _faults("1")
    left, without = _faults("0")
    assert kept and not left
    # 20 loops of 12 MB in 4 KiB pages: 58,594 faults if every loop faults its pages
    assert without > 0.5 * 20 * 12e6 / 4096
    # kept: the first loop's pages only
    assert with_keep < 0.1 * without, (with_keep, without)


def test_switch_off_and_bad_value(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ETNAV_KEEP_HEAP", "0")
    assert heap.keep_heap() is False
    monkeypatch.setenv("ETNAV_KEEP_HEAP", "yes")
    with pytest.raises(ValidationError, match=r"ETNAV_KEEP_HEAP.*'yes'.*'0', '1'"):
        heap.keep_heap()
    # the front doors check it before they run anything
    with pytest.raises(ValidationError, match="ETNAV_KEEP_HEAP"):
        etnav.simulate(np.array([[1.0, 0.0, 0.0]]))
    monkeypatch.setenv("ETNAV_KEEP_HEAP", "1")
    assert heap.keep_heap() is GLIBC


def test_same_bits_either_way() -> None:
    # malloc's thresholds change where arrays live, never what the engine computes
    code = ("import numpy as np, etnav, hashlib;"
            "r = etnav.simulate(np.array([[1.0, 2.0, 0.5], [-3.0, 1.0, 2.0]]));"
            "print(hashlib.sha256(r.T.tobytes() + r.final.tobytes()).hexdigest())")
    outs = {subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                           text=True, timeout=600,
                           env={**os.environ, "ETNAV_KEEP_HEAP": f, "PYTHONPATH": SRC,
                                "ETNAV_PREWARM": "0"}).stdout for f in ("0", "1")}
    assert len(outs) == 1
