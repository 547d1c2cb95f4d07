"""Exact arcs of the unicycle, compiled (Numba): the point after ``tau`` on an arc, the
first entry into the ``eps`` circle along it (a crossing root), angle wrapping and the
short sine/cosine/arctangent series that replace libm's calls for small arguments.

Shared by both engines (:mod:`etnav.engine.kernel`, :mod:`etnav.engine.fleet_kernel`)
through :func:`etnav.engine.kernel.advance_arc`; the NumPy counterparts are in
:mod:`etnav.model.unicycle`. Why the series and their error bounds: see
:mod:`etnav.engine.kernel` and ``docs/performance.md``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .jit import LEAF

PI = math.pi
TWO_PI = 2.0 * math.pi
INV_TWO_PI = 1.0 / TWO_PI  # a product, not a division, in the hot wrap_fast()

#: Beyond this magnitude :func:`wrap` first reduces its argument exactly by ``fmod``: the
#: product form's ``floor`` loses the period (and Numba's integer ``floor`` overflows
#: past 9.2e18), while below it the product form is within an ulp of ``|a|``.
WRAP_BIG = 1048576.0

#: Largest argument (rad) of the small-angle series :func:`sincos_small` and
#: :func:`atan_small`; beyond it they call ``math``.
SMALL_ANGLE = 0.125


@nb.njit(**LEAF)
def sincos_small(a: float) -> tuple[float, float]:
    """``(sin a, cos a)``; Taylor series for ``|a| <= SMALL_ANGLE``.

    The arc's quarter turn ``u2 h / 4`` is at most 0.083 rad at the default limits, and
    libm's calls were a third of a sample's work. The first omitted terms,
    ``a^11 / 11!`` and ``a^12 / 12!``, are below ``2.3e-17 |a|`` and ``3e-20``: under
    half an ulp (``tests/test_kernel.py`` compares the results with libm's on 2e5
    angles: within an ulp).
    """
    if abs(a) > SMALL_ANGLE:
        return math.sin(a), math.cos(a)
    b = a * a
    sa = a * (1.0 - b * (1.0 / 6 - b * (1.0 / 120 - b * (1.0 / 5040 - b * (1.0 / 362880)))))
    ca = 1.0 - b * (
        0.5 - b * (1.0 / 24 - b * (1.0 / 720 - b * (1.0 / 40320 - b * (1.0 / 3628800))))
    )
    return sa, ca


@nb.njit(**LEAF)
def atan_small(z: float) -> float:
    """``atan z``; its series for ``|z| <= SMALL_ANGLE`` (first omitted term
    ``z^19 / 19``: below ``6e-18 |z|``), ``math.atan`` otherwise."""
    if abs(z) > SMALL_ANGLE:
        return math.atan(z)
    b = z * z
    return z * (1.0 - b * (1.0 / 3 - b * (1.0 / 5 - b * (1.0 / 7 - b * (1.0 / 9 - b * (
        1.0 / 11 - b * (1.0 / 13 - b * (1.0 / 15 - b * (1.0 / 17)))))))))


@nb.njit(**LEAF)
def wrap_fast(a: float) -> float:
    """The product form of :func:`wrap` alone, for the engine's per-sample angles, which
    stay within a few pi (a wrapped heading plus one sample's turn, differences of
    wrapped angles). It is 0.1.1's ``wrap``, bit for bit; the checks of :func:`wrap`
    cost the engine about 2 % there (measured on one thread)."""
    return a - TWO_PI * math.floor((a + PI) * INV_TWO_PI)


@nb.njit(**LEAF)
def wrap(a: float) -> float:
    """Wrap into [-pi, pi) (same steps as :func:`etnav.model.unicycle.wrap_angle`, bit for bit).

    Any finite ``a`` gives a value in ``[-pi, pi)``: beyond :data:`WRAP_BIG` the
    argument is first reduced exactly by ``fmod`` (the product form loses the period
    there, and Numba's integer ``floor`` overflows past 9.2e18), then the product form
    (:func:`wrap_fast`), and a result that round-off left just outside the interval is
    moved by one period (exact there). Used on inputs (the initial heading) and where
    the argument is not bounded by construction.
    """
    if abs(a) > WRAP_BIG:
        a = np.fmod(a, TWO_PI)  # exact (math.fmod is not in Numba)
    w = a - TWO_PI * math.floor((a + PI) * INV_TWO_PI)
    if w >= PI:
        w -= TWO_PI
    elif w < -PI:
        w += TWO_PI
    return w


@nb.njit(**LEAF)
def arc_point(x, y, c, s, u1, u2, tau):
    """Position and heading direction after ``tau`` on the arc from ``(x, y)``, heading
    ``(c, s) = (cos th, sin th)``. Returns ``(px, py, cos th(tau), sin th(tau))``."""
    hb = 0.5 * u2 * tau
    sb, cb = sincos_small(hb)
    sinc = sb / hb if hb != 0.0 else 1.0
    cm = c * cb - s * sb
    sm = s * cb + c * sb
    L = u1 * tau * sinc
    return x + L * cm, y + L * sm, cm * cb - sm * sb, sm * cb + cm * sb


@nb.njit(**LEAF)
def _root_in(x, y, c, s, u1, u2, lo, hi, eps2):
    """First root of ``|p(tau)|^2 - eps^2`` in ``[lo, hi]``, with ``f(lo) > 0 >= f(hi)``.

    Illinois (modified regula falsi) with a bisection fallback; returns the end of the
    final bracket where ``f <= 0``, so the returned point is on or inside the circle. It
    stops as soon as such a point has ``f`` within round-off of 0 (``|p|^2`` cannot be
    resolved better), else when the bracket is 4 ulp wide.
    """
    ftol = 16.0 * 2.220446049250313e-16 * eps2
    px, py, _, _ = arc_point(x, y, c, s, u1, u2, lo)
    flo = px * px + py * py - eps2
    px, py, _, _ = arc_point(x, y, c, s, u1, u2, hi)
    fhi = px * px + py * py - eps2
    f_at_hi = fhi  # fhi itself is halved by Illinois; the stop test needs the true value
    side = 0
    for it in range(200):
        if f_at_hi >= -ftol:
            break
        if hi - lo <= 4.0 * 2.220446049250313e-16 * max(hi, 1e-300):
            break
        if it % 8 == 7 or flo == fhi:
            m = 0.5 * (lo + hi)
        else:
            m = hi - fhi * (hi - lo) / (fhi - flo)
            if not (lo < m < hi):
                m = 0.5 * (lo + hi)
        px, py, _, _ = arc_point(x, y, c, s, u1, u2, m)
        fm = px * px + py * py - eps2
        if fm <= 0.0:
            hi, fhi = m, fm
            f_at_hi = fm
            if side == -1:
                flo *= 0.5
            side = -1
        else:
            lo, flo = m, fm
            if side == 1:
                fhi *= 0.5
            side = 1
    return hi


@nb.njit(**LEAF)
def first_entry(x, y, c, s, u1, u2, h, eps2):
    """Earliest ``tau`` in ``(0, h]`` with ``|p(tau)| <= eps``, or ``-1.0`` if none.

    The arc is split into pieces turning at most pi/2, on each of which ``|p|^2`` has at
    most one critical point. A piece that ends outside but comes closer in between is
    searched by bisection on the sign of ``d|p|^2/dtau = 2 u1 p . heading``, which keeps
    the closest point in the bracket, until a point inside is found (then the crossing
    before it) or the bracket provably stays outside: a path of length ``L`` between
    points at distances ``r_a`` and ``r_b`` from the waypoint comes no closer than
    ``(r_a + r_b - L) / 2``.
    """
    two_eps = 2.0 * math.sqrt(eps2)
    speed = abs(u1)
    npieces = max(1, math.ceil(abs(u2) * h / (0.5 * PI)))
    dt = h / npieces
    t0 = 0.0
    qx, qy, c0, s0 = x, y, c, s  # the piece's start (arc_point at 0 is the start itself)
    for _ in range(npieces):
        t1 = t0 + dt
        px, py, ce, se = arc_point(x, y, c, s, u1, u2, t1)
        r2b = px * px + py * py
        if r2b <= eps2:
            return _root_in(x, y, c, s, u1, u2, t0, t1, eps2)
        d0 = u1 * (qx * c0 + qy * s0)
        d1 = u1 * (px * ce + py * se)
        if d0 < 0.0 and d1 > 0.0:
            lo, hi = t0, t1
            ra = math.sqrt(qx * qx + qy * qy)
            rb = math.sqrt(r2b)
            for _it in range(200):
                if ra + rb - speed * (hi - lo) > two_eps:
                    break
                m = 0.5 * (lo + hi)
                if m <= lo or m >= hi:
                    break
                mx, my, mc, ms = arc_point(x, y, c, s, u1, u2, m)
                r2m = mx * mx + my * my
                if r2m <= eps2:
                    return _root_in(x, y, c, s, u1, u2, t0, m, eps2)
                if u1 * (mx * mc + my * ms) < 0.0:
                    lo = m
                    ra = math.sqrt(r2m)
                else:
                    hi = m
                    rb = math.sqrt(r2m)
        t0 = t1
        qx, qy, c0, s0 = px, py, ce, se
    return -1.0
