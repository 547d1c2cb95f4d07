"""Counter-based random numbers for the compiled engines: Philox4x64-10.

A draw is a pure function of ``(seed, stream, robot, tick, slot)``: no generator state is
carried, so results do not depend on the number of threads, on how a batch is chunked or
on the order in which robots are advanced, and the single-robot engine can draw noise at
any tick without a pre-drawn array. The block function is Philox4x64 with 10 rounds
(Salmon, Moraes, Dror, Shaw, "Parallel random numbers: as easy as 1, 2, 3", SC 2011), the
same bit generator as :class:`numpy.random.Philox`: ``tests/test_rng.py`` checks the
compiled blocks against NumPy's bit for bit.

Layout: counter ``(tick, robot, slot, stream)``, key ``(seed, KEY1)``; one block gives
four 64-bit words. :data:`SENSOR`, :data:`ACTUATOR` and :data:`NETWORK` are the streams of
the stages (:mod:`etnav.stages`) and of the fleet's network.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .jit import CACHE

__all__ = ["ACTUATOR", "KEY1", "NETWORK", "SENSOR", "normal2", "philox", "uniform"]

_M0 = np.uint64(0xD2E7470EE14C6C93)
_M1 = np.uint64(0xCA5A826395121157)
_W0 = np.uint64(0x9E3779B97F4A7C15)
_W1 = np.uint64(0xBB67AE8584CAA73B)
_S11 = np.uint64(11)
#: Second key word (a fixed constant: the seed is the first).
KEY1 = 0x6A09E667F3BCC909
_K1 = np.uint64(KEY1)
_ONE = np.uint64(1)

#: Streams (the counter's last word).
SENSOR = 1
ACTUATOR = 2
NETWORK = 3


@intrinsic
def _mulhilo(typingctx, a, b):
    """High and low 64-bit words of the 128-bit product ``a * b`` (uint64): one 64 x 64 ->
    128-bit machine multiply (LLVM ``mul i128``), about 4x faster than four 32-bit
    partial products, which made the draws a fifth of a lossy fleet run."""
    if a != types.uint64 or b != types.uint64:
        return None
    sig = types.UniTuple(types.uint64, 2)(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        i128 = ir.IntType(128)
        p = builder.mul(builder.zext(args[0], i128), builder.zext(args[1], i128))
        hi = builder.trunc(builder.lshr(p, ir.Constant(i128, 64)), i64)
        lo = builder.trunc(p, i64)
        return context.make_tuple(builder, signature.return_type, (hi, lo))

    return sig, codegen


@nb.njit(cache=CACHE, nogil=True, inline="always")
def philox(c0, c1, c2, c3, k0, k1):
    """Philox4x64-10 block of the counter ``(c0..c3)`` under the key ``(k0, k1)``
    (all uint64); returns four uint64 words. Inlined: a real call costs half again the
    block's ~10 ns, and inlined blocks of consecutive robots overlap in the CPU."""
    for _ in range(10):
        hi0, lo0 = _mulhilo(_M0, c0)
        hi1, lo1 = _mulhilo(_M1, c2)
        c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
        k0 = k0 + _W0
        k1 = k1 + _W1
    return c0, c1, c2, c3


@nb.njit(cache=CACHE, nogil=True, inline="always")
def block(seed, stream, robot, tick, slot):
    """The four words for ``(seed, stream, robot, tick, slot)`` (non-negative ints)."""
    return philox(np.uint64(tick), np.uint64(robot), np.uint64(slot), np.uint64(stream),
                  np.uint64(seed), _K1)


@nb.njit(cache=CACHE, nogil=True, inline="always")
def uniform(w):
    """A float64 in (0, 1] from the top 53 bits of the uint64 ``w`` (never 0, so that
    ``log`` of it is finite)."""
    return float((w >> _S11) + _ONE) * (1.0 / 9007199254740992.0)


@nb.njit(cache=CACHE, nogil=True, inline="always")
def normal2(w0, w1):
    """Two independent standard normal deviates from two uint64 words (Box-Muller)."""
    r = math.sqrt(-2.0 * math.log(uniform(w0)))
    a = 2.0 * math.pi * uniform(w1)
    return r * math.cos(a), r * math.sin(a)
