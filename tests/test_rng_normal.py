"""The engines' normal deviates (``etnav.engine.rng.normal``): the ziggurat's tables
against their defining equations, the compiled draws against a slow pure-Python ziggurat
bit for bit (fast path, wedges and tail), and the draws' distribution."""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import scipy.special as sp
import scipy.stats as ss

from etnav.engine import rng

#: False-alarm rate of each statistical test (fixed seeds: the outcome is fixed; this is
#: the chance that a correct generator would have failed it)
ALPHA = 1e-3
M52 = 2.0**52
#: The tables, computed once (the slow reference below reads them per deviate)
KI, WI, FI = rng.ziggurat_tables()


def _f(x: float) -> float:
    return math.exp(-0.5 * x * x)


def test_tables_satisfy_the_ziggurat_equations() -> None:
    ki, wi, fi = rng.ziggurat_tables()
    x = wi * M52  # layer i's right edge, x_255 = r
    v, r = rng.ZIG_V, rng.ZIG_R
    assert x[255] == r and fi[0] == 1.0
    # every layer above the base has the area v: x_{i+1} (f(x_i) - f(x_{i+1})) = v
    areas = x[2:] * (fi[1:255] - fi[2:])
    np.testing.assert_allclose(areas, v, rtol=1e-12)
    np.testing.assert_allclose(fi[1:], [_f(t) for t in x[1:]], rtol=1e-15)
    # the base strip: r f(r) plus the tail's mass beyond r (an independent integral)
    base = r * _f(r) + math.sqrt(math.pi / 2) * sp.erfc(r / math.sqrt(2))
    assert abs(base - v) < 1e-12 * v
    # the top layer closes the ziggurat at the mode: x_1 (1 - f(x_1)) = v
    assert abs(x[1] * (1.0 - fi[1]) - v) < 1e-9 * v
    # fast-path bounds: the inner layer's edge over the outer's, and the base's share
    np.testing.assert_array_equal(ki[2:], np.floor(x[1:255] / x[2:] * M52).astype(np.uint64))
    assert ki[1] == 0
    assert abs(int(ki[0]) - r * _f(r) / v * M52) <= 1.0


def _reference_normal(w: int, seed: int, stream: int, robot: int, tick: int, j: int) -> float:
    """A slow transcription of Marsaglia and Tsang's ziggurat in NumPy's 64-bit form,
    with the further words drawn as documented in ``etnav.engine.rng``."""
    ki, wi, fi = KI, WI, FI
    n = 0

    def word() -> int:
        nonlocal n
        b = rng.block(np.int64(seed), stream, np.int64(robot), np.int64(tick),
                      np.int64((j + 1) * rng.FALLBACK + n // 4))
        out = int(b[n % 4])
        n += 1
        return out

    def unit(u: int) -> float:
        return (u >> 11) / 2.0**53

    while True:
        idx = w & 0xFF
        sign = (w >> 8) & 1
        rabs = (w >> 9) & ((1 << 52) - 1)
        x = rabs * float(wi[idx])
        if sign:
            x = -x
        if rabs < int(ki[idx]):
            return x
        if idx == 0:
            while True:
                xx = -math.log1p(-unit(word())) / rng.ZIG_R
                yy = -math.log1p(-unit(word()))
                if yy + yy > xx * xx:
                    return -(rng.ZIG_R + xx) if (rabs >> 8) & 1 else rng.ZIG_R + xx
        if (float(fi[idx - 1]) - float(fi[idx])) * unit(word()) + float(fi[idx]) < \
                math.exp(-0.5 * x * x):
            return x
        w = word()


@nb.njit
def _draws(seed: int, robot: int, n: int) -> np.ndarray:
    out = np.empty(3 * n)
    for k in range(n):
        w0, w1, w2, _ = rng.block(seed, rng.SENSOR, robot, k, 0)
        out[3 * k] = rng.normal(w0, seed, rng.SENSOR, robot, k, 0)
        out[3 * k + 1] = rng.normal(w1, seed, rng.SENSOR, robot, k, 1)
        out[3 * k + 2] = rng.normal(w2, seed, rng.SENSOR, robot, k, 2)
    return out


def test_compiled_normals_equal_a_slow_reference_bit_for_bit() -> None:
    ki = KI
    seed, robot, n = 5, 2, 30_000
    got = _draws(seed, robot, n)
    slow, wedges, tails = [], 0, 0
    for k in range(n):
        words = rng.block(np.int64(seed), rng.SENSOR, np.int64(robot), np.int64(k), np.int64(0))
        for j in range(3):
            w = int(words[j])
            if (w >> 9) & ((1 << 52) - 1) >= int(ki[w & 0xFF]):
                tails += (w & 0xFF) == 0
                wedges += (w & 0xFF) != 0
            slow.append(_reference_normal(w, seed, rng.SENSOR, robot, k, j))
    assert np.asarray(slow).tobytes() == got.tobytes()
    # the rare paths were exercised (about 1 % of words, 1 in 4,000 to the tail)
    assert wedges > 300 and tails > 5


def test_normals_have_the_standard_normal_distribution() -> None:
    z = np.concatenate([_draws(11, r, 200_000) for r in range(3)])  # 1.8e6 deviates
    assert ss.kstest(z, "norm").pvalue > ALPHA
    # the tail beyond the ziggurat's base: a binomial count against 2 P(Z > r)
    p = 2 * ss.norm.sf(rng.ZIG_R)
    assert ss.binomtest(int((np.abs(z) > rng.ZIG_R).sum()), z.size, p).pvalue > ALPHA
    assert ss.binomtest(int((np.abs(z) > 4.5).sum()), z.size, 2 * ss.norm.sf(4.5)).pvalue > ALPHA
    # mean, variance and kurtosis (their sampling laws at n = 1.8e6)
    n = z.size
    assert abs(z.mean()) < ss.norm.isf(ALPHA / 2) / math.sqrt(n)
    assert abs(z.var() - 1.0) < ss.norm.isf(ALPHA / 2) * math.sqrt(2.0 / n)
    assert abs(ss.kurtosis(z)) < ss.norm.isf(ALPHA / 2) * math.sqrt(24.0 / n)
    # the three normals of a tick are independent of each other
    t = z[: 3 * 200_000].reshape(-1, 3)
    c = np.corrcoef(t.T)
    assert np.abs(c[np.triu_indices(3, 1)]).max() < ss.norm.isf(ALPHA / 6) / math.sqrt(len(t))
