"""Counter-based random numbers for the compiled engines: Philox4x64-10.

A draw is a pure function of ``(seed, stream, robot, tick, slot)``: no generator state is
carried, so results do not depend on the number of threads, on how a batch is chunked or
on the order in which robots are advanced, and the single-robot engine can draw noise at
any tick without a pre-drawn array. The block function is Philox4x64 with 10 rounds
(Salmon, Moraes, Dror, Shaw, "Parallel random numbers: as easy as 1, 2, 3", SC 2011), the
same bit generator as :class:`numpy.random.Philox`: ``tests/test_stages.py`` checks the
compiled blocks against NumPy's bit for bit.

Normal deviates come from one 64-bit word each by the 256-layer ziggurat of Marsaglia
and Tsang ("The ziggurat method for generating random variables", J. Stat. Softw. 5(8),
2000) in the form of NumPy's ``standard_normal`` (52-bit magnitude, 8-bit layer, one
sign bit); its tables are those of :func:`ziggurat_tables`. About 99 % of words give
their deviate with a multiply and a compare; the rest (the wedges and the tail) draw
further words from blocks of their own (:func:`normal`; checked in
``tests/test_rng_normal.py``). It replaced Box-Muller, whose
``log``, ``sqrt``, ``cos`` and ``sin`` were most of a noisy sensor's cost per tick.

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
from numpy.typing import NDArray

from .jit import CACHE

__all__ = ["ACTUATOR", "KEY1", "NETWORK", "SENSOR", "normal", "philox", "uniform",
           "ziggurat_tables"]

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
#: A robot's sensing of its neighbours (the onboard filter, etnav.engine.fleet_avoid).
NEIGHBOUR = 4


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


def ziggurat_tables() -> tuple[NDArray[np.uint64], NDArray[np.float64], NDArray[np.float64]]:
    """The 256-layer ziggurat of the standard normal, ``(ki, wi, fi)``, by Marsaglia and
    Tsang's recurrence with the 52-bit scaling of NumPy's tables: layer ``i`` accepts a
    52-bit magnitude ``m`` outright when ``m < ki[i]``, its deviate is ``m wi[i]``, and
    ``fi[i]`` is the density ``exp(-x^2 / 2)`` at its edge. Layer 0 is the base strip
    with the tail beyond :data:`ZIG_R`."""
    m1 = 2.0**52
    dn = tn = ZIG_R
    q = ZIG_V / math.exp(-0.5 * dn * dn)
    ki = np.zeros(256, np.uint64)
    wi = np.zeros(256)
    fi = np.zeros(256)
    ki[0] = np.uint64((dn / q) * m1)
    wi[0] = q / m1
    wi[255] = dn / m1
    fi[0] = 1.0
    fi[255] = math.exp(-0.5 * dn * dn)
    for i in range(254, 0, -1):
        dn = math.sqrt(-2.0 * math.log(ZIG_V / dn + math.exp(-0.5 * dn * dn)))
        ki[i + 1] = np.uint64((dn / tn) * m1)
        tn = dn
        fi[i] = math.exp(-0.5 * dn * dn)
        wi[i] = dn / m1
    return ki, wi, fi


#: Start of the ziggurat's tail and the area of each of its 256 layers.
ZIG_R = 3.6541528853610088
ZIG_V = 0.004928673233974655
_KI, _WI, _FI = ziggurat_tables()
_MASK52 = np.uint64(0x000FFFFFFFFFFFFF)
_FF = np.uint64(0xFF)
_S8 = np.uint64(8)
_S9 = np.uint64(9)
#: ``+1`` and ``-1``: a deviate's sign, from its sign bit.
_SIGN = np.array([1.0, -1.0])
#: First fallback slot: normal ``j``'s further words come from blocks at slot
#: ``(j + 1) * FALLBACK + b``, ``b = 0, 1, ...`` (the stages use slots 0 and 1).
FALLBACK = 1 << 32


@nb.njit(cache=CACHE, nogil=True, inline="always")
def _layer(w):
    """The ziggurat's reading of the word ``w``: its layer, its 52-bit magnitude, the
    signed deviate ``magnitude * wi[layer]`` and whether the fast path accepts it."""
    idx = w & _FF
    rabs = (w >> _S9) & _MASK52
    # the sign by a multiply (exact), not a branch: a coin flip that no predictor learns
    x = float(rabs) * _WI[idx] * _SIGN[(w >> _S8) & _ONE]
    return idx, rabs, x, rabs < _KI[idx]


@nb.njit(cache=CACHE, nogil=True, inline="always")
def normal(w, seed, stream, robot, tick, j):
    """The standard normal deviate of the word ``w`` (uint64), the ``j``-th of block
    ``(seed, stream, robot, tick)``: the ziggurat's fast path inlined, the rest
    (:func:`_normal_rest`, about 1 % of words) a call."""
    idx, rabs, x, fast = _layer(w)
    if fast:
        return x
    return _normal_rest(idx, rabs, x, seed, stream, robot, tick, j)


@nb.njit(cache=CACHE, nogil=True)
def _normal_rest(idx, rabs, x, seed, stream, robot, tick, j):
    """The ziggurat past its fast path (a word's layer ``idx``, magnitude ``rabs`` and
    deviate ``x``), as NumPy's ``random_standard_normal`` goes on; its further words are
    normal ``j``'s own (:func:`_word`)."""
    n = 0
    while True:
        if idx == 0:  # the tail beyond ZIG_R: Marsaglia's exponential rejection
            while True:
                xx = -math.log1p(-_unit(_word(seed, stream, robot, tick, j, n))) / ZIG_R
                yy = -math.log1p(-_unit(_word(seed, stream, robot, tick, j, n + 1)))
                n += 2
                if yy + yy > xx * xx:
                    return -(ZIG_R + xx) if (rabs >> _S8) & _ONE else ZIG_R + xx
        u = _unit(_word(seed, stream, robot, tick, j, n))
        n += 1
        if (_FI[idx - 1] - _FI[idx]) * u + _FI[idx] < math.exp(-0.5 * x * x):
            return x
        # rejected: a whole new try with the next word
        idx, rabs, x, fast = _layer(_word(seed, stream, robot, tick, j, n))
        n += 1
        if fast:
            return x


@nb.njit(cache=CACHE, nogil=True)
def _word(seed, stream, robot, tick, j, n):
    """Word ``n`` of normal ``j``'s further words: word ``n % 4`` of the block at slot
    ``(j + 1) FALLBACK + n // 4`` (recomputed per word: this path is rare)."""
    b = block(seed, stream, robot, tick, (j + 1) * FALLBACK + n // 4)
    return b[n % 4]


@nb.njit(cache=CACHE, nogil=True, inline="always")
def _unit(w):
    """A float64 in [0, 1) from the top 53 bits of ``w`` (NumPy's ``next_double``)."""
    return float(w >> _S11) * (1.0 / 9007199254740992.0)
