"""The batch engine's threads and output block: every block of runs is run exactly once
whoever takes it, and the outputs carved out of one allocation are independent arrays of
the types the compiled engine expects."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from etnav import EventTriggered, simulate
from etnav._sampled import _OUTPUTS, _outputs
from etnav.engine import kernel as K

FIELDS = ("status", "T", "s", "m_h", "updates", "final", "n_ticks", "min_iet", "mean_iet")


def _poses(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.3, 6.0, n)
    a = rng.uniform(-np.pi, np.pi, n)
    return np.column_stack([r * np.cos(a), r * np.sin(a), rng.uniform(-np.pi, np.pi, n)])


@pytest.mark.parametrize("blocks", [1, 3, 16])
def test_every_block_runs_once_whatever_the_split(monkeypatch: pytest.MonkeyPatch,
                                                  blocks: int) -> None:
    X = _poses(257, 4)  # not a multiple of any block count
    trig = EventTriggered(alpha=0.7)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        ref = simulate(X, trigger=trig, throw=False)
    finally:
        numba.set_num_threads(before)
    monkeypatch.setattr(K, "BLOCKS_PER_THREAD", blocks)
    got = simulate(X, trigger=trig, throw=False)
    for f in FIELDS:
        a, b = np.asarray(getattr(ref, f)), np.asarray(getattr(got, f))
        assert a.tobytes() == b.tobytes(), f  # a skipped block would leave garbage


def test_outputs_are_independent_c_contiguous_arrays() -> None:
    n = 1001
    out = _outputs(n)
    assert len(out) == len(_OUTPUTS)
    for arr, (dtype, cols) in zip(out, _OUTPUTS, strict=True):
        assert arr.dtype == np.dtype(dtype)
        assert arr.shape == ((n, cols) if cols else (n,))
        assert arr.flags.c_contiguous and arr.flags.aligned and arr.flags.writeable
        assert arr.ctypes.data % 64 == 0
    for j, arr in enumerate(out):
        arr[...] = j + 1  # each array gets its own value ...
    for j, arr in enumerate(out):
        assert np.all(arr == j + 1), j  # ... and no other array overwrote it
