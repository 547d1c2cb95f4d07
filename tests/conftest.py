"""Test configuration: a deterministic Hypothesis profile and the slow-test sample.

Slow-test policy
----------------
Tests marked ``@pytest.mark.slow`` are exhaustive. By default only a deterministic
quarter of them runs: an item is kept when the SHA-256 of its node id is divisible by 4
(stable across runs, machines and Python hash seeds); the others are reported as
deselected. ``ETNAV_SLOW=1`` runs all of them. Slow tests are parametrized into many
small items so that the sample is a fair cross-section.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import math
import os
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "etnav",
    derandomize=True,
    max_examples=150,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "etnav-thorough",
    derandomize=True,
    max_examples=2000,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("ETNAV_HYPOTHESIS_PROFILE", "etnav"))

SLOW_SAMPLE_EVERY = 4


def slow_item_kept(nodeid: str) -> bool:
    """Whether a slow test item belongs to the default deterministic sample."""
    digest = hashlib.sha256(nodeid.encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "big") % SLOW_SAMPLE_EVERY == 0


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("ETNAV_SLOW", "") == "1":
        return
    kept: list[pytest.Item] = []
    dropped: list[pytest.Item] = []
    for item in items:
        if item.get_closest_marker("slow") is None or slow_item_kept(item.nodeid):
            kept.append(item)
        else:
            dropped.append(item)
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = kept


# --- other SIMD kernels, emulated -----------------------------------------------------------

#: NumPy's float64 ufuncs whose loops have SIMD kernels chosen by the CPU at import
#: (``numpy.lib.introspect.opt_func_info``; X86_V4, i.e. AVX-512, runs SVML's) and are
#: not correctly rounded: their last bit can differ from the C library's (``math``, the
#: compiled engines) and between CPUs. NumPy's accuracy tests hold them to 1 ulp of the
#: exact value (2 for ``cbrt``, ``tanh``: ``numpy/_core/tests/data/umath-validation-set-
#: *.csv``), the C library is within 1 ulp too: two implementations differ by up to 2 ulp
#: (``arctan2``, ``power`` have no table there; SVML documents 1 ulp for its
#: high-accuracy variants, 4 for its low-accuracy ones: the tests allow 4 ulp, rtol
#: ``NUMPY_KERNEL_RTOL``). ``tests/test_dispatch.py`` checks the list against NumPy.
SIMD_TRANSCENDENTALS = (
    "sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh",
    "arcsinh", "arccosh", "arctanh", "exp", "exp2", "expm1", "log", "log2", "log10",
    "log1p", "cbrt", "power",
)
#: Relative tolerance between one of them and another implementation of the same
#: function (NumPy's other kernel, ``math``, the compiled engines): 4 ulp of the result.
NUMPY_KERNEL_RTOL = 4 * 2.0**-52


#: Results every kernel gives exactly (the special cases of C99 Annex F: ``exp(0) = cos(0)
#: = 1``, ``log(1) = sin(0) = 0``, ``atan2(+-0, -x) = +-pi``, ``atan2(y, 0) = +-pi/2``):
#: left as they are.
_EXACT = np.array([0.0, 1.0, math.pi, math.pi / 2])


class _OneUlpDown:
    """``uf`` with its float results one ulp toward zero (finite ones but
    :data:`_EXACT`): inside every function's range still (``|sin| <= 1``, ``|arctan2| <=
    pi``, ``exp >= 0``), as another kernel's results are. Its methods (``outer``,
    ``reduce``...) are the ufunc's."""

    def __init__(self, uf: np.ufunc) -> None:
        self._uf = uf

    def __getattr__(self, name: str) -> Any:
        return getattr(self._uf, name)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        r = self._uf(*args, **kwargs)
        a = np.asarray(r)
        if a.dtype.kind != "f":
            return r
        moved = np.where(np.isfinite(a) & ~np.isin(np.abs(a), _EXACT), np.nextafter(a, 0.0), a)
        if isinstance(r, np.ndarray) and r.ndim:
            r[...] = moved  # in place: ``out=`` keeps working
            return r
        return a.dtype.type(moved)


@functools.cache
def _numba_knows_the_ufuncs() -> None:
    # Numba registers its ufunc kernels from the np.<name> objects at its first compile:
    # done here first, so that a compile inside the shift finds them (not the wrappers)
    import numba

    numba.njit(lambda a: np.sin(a))(np.zeros(1))


@contextlib.contextmanager
def _ulp_shift() -> Iterator[None]:
    _numba_knows_the_ufuncs()
    saved = {name: getattr(np, name) for name in SIMD_TRANSCENDENTALS}
    try:
        for name, uf in saved.items():
            setattr(np, name, _OneUlpDown(uf))
        yield
    finally:
        for name, uf in saved.items():
            setattr(np, name, uf)


@pytest.fixture
def numpy_ulp_shift() -> Callable[[], contextlib.AbstractContextManager[None]]:
    """A context manager in which every ``np.<name>`` of :data:`SIMD_TRANSCENDENTALS`
    returns its result one ulp toward zero (finite non-zero floats): the worst case of a
    CPU on which NumPy runs other kernels than here (AVX-512 against AVX2, say). A result
    pinned through one of them then changes, as it would on such a machine, on any
    machine. It reaches calls through the ``np.`` attribute (etnav's and SciPy's
    Python code), not operators (``a ** 2``) or compiled code; enter it after the
    engines compiled (Numba must not see the wrappers)."""
    return _ulp_shift


@pytest.fixture
def numpy_kernel_rtol() -> float:
    """:data:`NUMPY_KERNEL_RTOL`: the relative distance allowed between one of NumPy's
    SIMD transcendentals and another implementation of the same function."""
    return NUMPY_KERNEL_RTOL
