"""The compiled sampled-data engine (Numba).

One robot per ``prange`` iteration; each robot runs its own loop over samples and
leaves it as soon as it stops, so finished robots cost nothing (see
``docs/performance.md``). The scalar formulas here are the same as the array
functions of :mod:`etnav.control` and :mod:`etnav.dynamics`; ``tests/test_kernel.py``
checks them against each other and against a pure-Python reference engine.

Per sample of length ``h`` the engine:

1. computes the control law's command (5 by default) from the state at the tick and,
   for the trigger, the law's ``W`` (3) under the held and the fresh command;
2. asks the trigger's ``decide`` function whether to send the fresh command (steps 1-2
   are :func:`etnav._step.decision`, inlined here and in the fleet engine);
3. moves the robot on the exact arc (half-angle form, no branch at ``u2 = 0``);
4. looks for the first entry into the ``eps`` circle along the arc (a root of
   ``|p(tau)|^2 - eps^2``; an arc may enter and leave the circle within one sample);
5. accumulates ``s`` and the heading integral ``int |e| dt``: the quintic Hermite
   interpolant of ``e`` from its values and rates at the start, middle and end of the
   arc, integrated exactly with its kinks where ``e`` crosses 0 or ``+-pi``
   (:func:`sample_heading`).

The heading's ``(cos, sin)`` is carried from sample to sample by the arc's rotation
instead of being recomputed, and the arc's quarter-turn and the turn of ``theta_d``
over a sample use short series (:func:`sincos_small`, :func:`atan_small`) where their
arguments are small, as they are away from the waypoint: the libm calls were most of a
sample's cost (``docs/performance.md``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .jit import CACHE
from .step import (  # noqa: F401 - control, lyap_W, sat: the scalar law (5), (3) here too
    EVENT,
    PERIODIC,
    book_send,
    builtin_decide,
    control,
    decide_event,
    decide_periodic,
    decision,
    lyap_W,
    sat,
)

PI = math.pi
TWO_PI = 2.0 * math.pi
INV_TWO_PI = 1.0 / TWO_PI  # a product, not a division, in the hot wrap_fast()

CONVERGED = 0
TIME_LIMIT = 1
INVALID_INPUT = 2
#: No progress towards the waypoint over the stall window (only with the default time
#: limit; see :func:`etnav.simulate`). New codes go after the existing ones: the fleet
#: engine imports these.
STALLED = 3

#: Beyond this magnitude :func:`wrap` first reduces its argument exactly by ``fmod``: the
#: product form's ``floor`` loses the period (and Numba's integer ``floor`` overflows
#: past 9.2e18), while below it the product form is within an ulp of ``|a|``.
WRAP_BIG = 1048576.0

#: Largest path length of one quintic piece of the heading integral, as a fraction of
#: the distance to the waypoint at its nodes (``theta_d`` turns fast close to it).
NEAR = 0.2
NEAR2 = NEAR * NEAR
#: Below this heading error (rad) a sample is integrated with the quadratic through its
#: three nodes (see :func:`sample_heading`).
E_SMALL = 1e-5
# antiderivative coefficients of the quintic rule are multiplied, not divided
THIRD = 1.0 / 3.0
SIXTH = 1.0 / 6.0


#: Largest argument (rad) of the small-angle series :func:`sincos_small` and
#: :func:`atan_small`; beyond it they call ``math``.
SMALL_ANGLE = 0.125


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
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


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def atan_small(z: float) -> float:
    """``atan z``; its series for ``|z| <= SMALL_ANGLE`` (first omitted term
    ``z^19 / 19``: below ``6e-18 |z|``), ``math.atan`` otherwise."""
    if abs(z) > SMALL_ANGLE:
        return math.atan(z)
    b = z * z
    return z * (1.0 - b * (1.0 / 3 - b * (1.0 / 5 - b * (1.0 / 7 - b * (1.0 / 9 - b * (
        1.0 / 11 - b * (1.0 / 13 - b * (1.0 / 15 - b * (1.0 / 17)))))))))


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def wrap_fast(a: float) -> float:
    """The product form of :func:`wrap` alone, for the engine's per-sample angles, which
    stay within a few pi (a wrapped heading plus one sample's turn, differences of
    wrapped angles). It is 0.1.1's ``wrap``, bit for bit; the checks of :func:`wrap`
    cost the engine about 2 % there (measured on one thread)."""
    return a - TWO_PI * math.floor((a + PI) * INV_TWO_PI)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def wrap(a: float) -> float:
    """Wrap into [-pi, pi) (same steps as :func:`etnav.dynamics.wrap_angle`, bit for bit).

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


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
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


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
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


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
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
    npieces = max(1, int(math.ceil(abs(u2) * h / (0.5 * PI))))  # noqa: RUF046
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


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def _poly_abs_int(e0, a, c, s0, s1):
    """Integral of ``|e0 + a s + c s^2|`` over ``[s0, s1]`` when it has no root inside."""
    F1 = s1 * (e0 + s1 * (0.5 * a + s1 * c / 3.0))
    F0 = s0 * (e0 + s0 * (0.5 * a + s0 * c / 3.0))
    return abs(F1 - F0)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def abs_quad_integral(e0, em, e1, tau):
    """``int_0^tau |q(t)| dt`` for the quadratic ``q`` through ``(0, e0)``,
    ``(tau/2, em)``, ``(tau, e1)``, exact including the kinks at the roots of ``q``.

    The nodes must be unwrapped (continuous); if they leave ``[-pi, pi)`` the integrand
    is ``|wrap(q)|``, integrated by composite Simpson on 64 panels instead.
    """
    c = 2.0 * (e1 - 2.0 * em + e0)
    a = (e1 - e0) - c
    lo = min(e0, em, e1)
    hi = max(e0, em, e1)
    if lo < -PI or hi >= PI:
        n = 64
        acc = 0.0
        for j in range(n + 1):
            sj = j / n
            w = 1.0 if (j == 0 or j == n) else (4.0 if j % 2 == 1 else 2.0)
            acc += w * abs(wrap_fast(e0 + sj * (a + sj * c)))
        return tau * acc / (3.0 * n)
    # roots of q(s) = e0 + a s + c s^2 in (0, 1)
    r1 = 2.0
    r2 = 2.0
    if c == 0.0:
        if a != 0.0:
            r1 = -e0 / a
    else:
        disc = a * a - 4.0 * c * e0
        if disc >= 0.0:
            sq = math.sqrt(disc)
            qq = -0.5 * (a + sq) if a >= 0.0 else -0.5 * (a - sq)
            if qq != 0.0:
                r1 = qq / c
                r2 = e0 / qq
            else:
                r1 = 0.0
    if r1 > r2:
        r1, r2 = r2, r1
    total = 0.0
    s_prev = 0.0
    if 0.0 < r1 < 1.0:
        total += _poly_abs_int(e0, a, c, s_prev, r1)
        s_prev = r1
    if 0.0 < r2 < 1.0 and r2 > s_prev:
        total += _poly_abs_int(e0, a, c, s_prev, r2)
        s_prev = r2
    total += _poly_abs_int(e0, a, c, s_prev, 1.0)
    return tau * total


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def _e_rate(x, y, th, c, s, u1, u2, t, e0):
    """Heading error (unwrapped to be continuous from ``e0``), its rate
    ``e' = u2 - u1 (x sin(theta) - y cos(theta)) / r^2`` and ``r^2`` at ``t`` on the arc."""
    px, py, ct, st = arc_point(x, y, c, s, u1, u2, t)
    e = e0 + wrap_fast(wrap_fast(th + u2 * t - math.atan2(-py, -px)) - e0)
    r2 = px * px + py * py
    rate = u2 - (u1 * (px * st - py * ct) / r2 if r2 > 0.0 else 0.0)
    return e, rate, r2


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def _quintic_root(c0, c1, c2, c3, c4, c5, lo, flo, hi, fhi):
    """Root of the quintic (coefficients ``c0..c5``, shifted by its level) in
    ``[lo, hi]`` where it changes sign: Newton from the secant guess, kept in the bracket.

    The integral's error is quadratic in the root's (``|p'| dr^2``, the antiderivative
    being stationary there), and after a Newton step of size ``d`` the root is within
    about ``|p''/(2 p')| d^2``: a step below ``1e-3`` leaves an integral error of order
    1e-12 ``|p'|``, round-off in practice (measured: at most 3e-14 relative against the
    converged root on 20,000 samples). Usually one step."""
    r = lo - flo * (hi - lo) / (fhi - flo)
    # Estrin's scheme: shorter dependency chains than Horner's
    b1 = 2.0 * c2
    b2 = 3.0 * c3
    b3 = 4.0 * c4
    b4 = 5.0 * c5
    for _ in range(50):
        r2 = r * r
        fr = (c0 + c1 * r) + r2 * ((c2 + c3 * r) + r2 * (c4 + c5 * r))
        dr = (c1 + b1 * r) + r2 * ((b2 + b3 * r) + r2 * b4)
        if (fr < 0.0) == (flo < 0.0):
            lo = r
            flo = fr
        else:
            hi = r
        rn = r - fr / dr if dr != 0.0 else 0.5 * (lo + hi)
        if not (lo <= rn <= hi):
            rn = 0.5 * (lo + hi)
        done = abs(rn - r) <= 1e-3
        r = rn
        if done:
            break
    return r


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def _quintic_abs_integral(f0, fm, f1, d0, dm, d1):
    """``int_0^1 |wrap(p(s))| ds`` for the quintic Hermite interpolant ``p`` with values
    ``f0, fm, f1`` and derivatives ``d0, dm, d1`` at ``s = 0, 1/2, 1``.

    ``|wrap(p)|`` has kinks where ``p`` crosses ``0`` or ``+-pi``. Those crossings are
    bracketed on a grid of 4 panels and located by :func:`_quintic_root`; between two of
    them the integrand is ``+-(p - 2 pi k)``, integrated exactly from the antiderivative.
    """
    half_d = 0.5 * max(abs(d0), abs(dm), abs(d1))
    if (
        ((f0 > 0.0 and fm > 0.0 and f1 > 0.0) or (f0 < 0.0 and fm < 0.0 and f1 < 0.0))
        and min(abs(f0), abs(fm), abs(f1)) > half_d
        and PI - max(abs(f0), abs(fm), abs(f1)) > half_d
    ):
        # p keeps one sign and stays inside (-pi, pi) (within a quarter of the interval
        # from a node it moves less than half its distance to 0 or +-pi): the exact
        # integral of the quintic
        return abs((7.0 * (f0 + f1) + 16.0 * fm) / 30.0 + (d0 - d1) / 60.0)
    c0 = f0
    c1 = d0
    c2 = -6.0 * d0 - d1 - 8.0 * dm - 23.0 * f0 + 7.0 * f1 + 16.0 * fm
    c3 = 13.0 * d0 + 5.0 * d1 + 32.0 * dm + 66.0 * f0 - 34.0 * f1 - 32.0 * fm
    c4 = -12.0 * d0 - 8.0 * d1 - 40.0 * dm - 68.0 * f0 + 52.0 * f1 + 16.0 * fm
    c5 = 4.0 * d0 + 4.0 * d1 + 16.0 * dm + 24.0 * f0 - 24.0 * f1
    # antiderivative P(s) = s (c0 + s (a1 + s (a2 + ...))), a_k = c_k / (k + 1)
    a1 = 0.5 * c1
    a2 = THIRD * c2
    a3 = 0.25 * c3
    a4 = 0.2 * c4
    a5 = SIXTH * c5
    P1 = c0 + a1 + a2 + a3 + a4 + a5
    if PI - max(abs(f0), abs(fm), abs(f1)) > half_d:
        v1 = c0 + 0.25 * (c1 + 0.25 * (c2 + 0.25 * (c3 + 0.25 * (c4 + 0.25 * c5))))
        v3 = c0 + 0.75 * (c1 + 0.75 * (c2 + 0.75 * (c3 + 0.75 * (c4 + 0.75 * c5))))
        n0 = f0 < 0.0
        n1 = v1 < 0.0
        n2 = fm < 0.0
        n3 = v3 < 0.0
        n4 = f1 < 0.0
        n_change = (n0 != n1) + (n1 != n2) + (n2 != n3) + (n3 != n4)
        if n_change == 0:
            # no sign change on the grid: the general loop below would find no kink
            return abs(P1)
        if n_change == 1:
            if n0 != n1:
                lo, flo, fhi = 0.0, f0, v1
            elif n1 != n2:
                lo, flo, fhi = 0.25, v1, fm
            elif n2 != n3:
                lo, flo, fhi = 0.5, fm, v3
            else:
                lo, flo, fhi = 0.75, v3, f1
            if flo != 0.0 and fhi != 0.0:
                r = _quintic_root(c0, c1, c2, c3, c4, c5, lo, flo, lo + 0.25, fhi)
                Pr = r * (c0 + r * (a1 + r * (a2 + r * (a3 + r * (a4 + r * a5)))))
                return abs(Pr) + abs(P1 - Pr)
    total = 0.0
    s_prev = 0.0
    P_prev = 0.0
    v_prev = c0
    for j in range(1, 5):
        sj = 0.25 * j
        vj = c0 + sj * (c1 + sj * (c2 + sj * (c3 + sj * (c4 + sj * c5))))
        # crossings of the levels -pi, 0, pi inside this panel, in increasing order
        r_a = 2.0
        r_b = 2.0
        r_c = 2.0
        lo = sj - 0.25
        for lev in (-PI, 0.0, PI):
            fa = v_prev - lev
            fb = vj - lev
            if fa < 0.0 < fb or fb < 0.0 < fa:
                r = _quintic_root(c0 - lev, c1, c2, c3, c4, c5, lo, fa, sj, fb)
                if r < r_a:
                    r_a, r_b, r_c = r, r_a, r_b
                elif r < r_b:
                    r_b, r_c = r, r_b
                else:
                    r_c = r
        for r in (r_a, r_b, r_c):
            if r > 1.0:
                break
            sm = 0.5 * (s_prev + r)
            vm = c0 + sm * (c1 + sm * (c2 + sm * (c3 + sm * (c4 + sm * c5))))
            k = math.floor((vm + PI) / TWO_PI)  # branch of wrap() on this piece
            Pr = r * (c0 + r * (a1 + r * (a2 + r * (a3 + r * (a4 + r * a5)))))
            total += abs(Pr - P_prev - TWO_PI * k * (r - s_prev))
            s_prev = r
            P_prev = Pr
        v_prev = vj
    sm = 0.5 * (s_prev + 1.0)
    vm = c0 + sm * (c1 + sm * (c2 + sm * (c3 + sm * (c4 + sm * c5))))
    k = math.floor((vm + PI) / TWO_PI)
    total += abs(P1 - P_prev - TWO_PI * k * (1.0 - s_prev))
    return total


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def near_heading(x, y, c, s, u1, u2, tau, e0, r0, re, r2min):
    """``int_0^tau |wrap(e)| dt`` for a sample close to the waypoint, where ``theta_d``
    turns fast: ``m`` equal pieces, each with path length at most :data:`NEAR` times
    the sample's closest approach ``sqrt(r2min)`` to the waypoint (so ``theta_d`` is
    smooth on each), each integrated by the quintic Hermite rule. ``r0, re`` are the
    rates ``e'`` at the ends. At most 256 pieces (an arc through the waypoint itself,
    possible only with ``stop="tick"``, keeps an error of at most ``pi tau / 256``).

    The ``2 m + 1`` nodes are equally spaced in time, so each follows from the last by
    one chord and one rotation of fixed length and angle (one sine and cosine for all),
    and ``e`` from the last node's by ``u2`` times the step less the turn of ``theta_d``
    between them (:func:`atan_small` of the directions' cross and dot products, as
    the node spacing keeps it small; ``atan2`` otherwise): ``e`` is continuous
    along the sample however far ``theta_d`` turns.
    """
    step = abs(u1) * tau
    m = 256
    if r2min > 0.0:
        m = min(256, max(2, int(math.ceil(step / (NEAR * math.sqrt(r2min))))))  # noqa: RUF046
    L = tau / m
    hn = 0.5 * L  # time between nodes
    de = u2 * hn  # the heading's turn between nodes
    beta = 0.5 * de
    sb, cb = sincos_small(beta)
    chord = u1 * hn * (sb / beta if beta != 0.0 else 1.0)
    s2 = 2.0 * sb * cb
    c2 = (cb - sb) * (cb + sb)
    px = x
    py = y
    ch = c
    sh = s
    total = 0.0
    ea = e0
    ra = r0
    en = e0
    em = e0
    rm = r0
    for j in range(m):
        for half in range(2):
            cd = ch * cb - sh * sb  # chord direction: the heading turned by beta
            sd = sh * cb + ch * sb
            nx = px + chord * cd
            ny = py + chord * sd
            ch, sh = ch * c2 - sh * s2, sh * c2 + ch * s2
            crs = px * ny - py * nx
            dot = px * nx + py * ny
            if dot > 0.0 and abs(crs) <= SMALL_ANGLE * dot:
                en = en + de - atan_small(crs / dot)
            else:
                en = en + de - math.atan2(crs, dot)
            px = nx
            py = ny
            if half == 0:
                em = en
                r2n = px * px + py * py
                rm = u2 - (u1 * (px * sh - py * ch) / r2n if r2n > 0.0 else 0.0)
        if j == m - 1:
            rb = re
        else:
            r2n = px * px + py * py
            rb = u2 - (u1 * (px * sh - py * ch) / r2n if r2n > 0.0 else 0.0)
        total += L * _quintic_abs_integral(ea, em, en, L * ra, L * rm, L * rb)
        ea = en
        ra = rb
    return total


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def sample_heading(x, y, th, c, s, q, r2, e0, u1, u2, tau):
    """Advance one (partial) sample of length ``tau`` on the arc and integrate ``|e|``.

    Returns ``(int_0^tau |wrap(e)| dt, e_end (wrapped), x_end, y_end, theta_end,
    cos(theta_end), sin(theta_end))``; ``(c, s)`` is the heading direction and
    ``q = x sin(theta) - y cos(theta)``, ``r2`` are at the start. ``e_end`` is ``e0``
    plus the sample's change of ``e`` (``u2 tau`` less the turn of ``theta_d``), which
    equals ``wrap(theta_end - atan2(-y_end, -x_end))`` to round-off.

    The heading error ``e`` and its rate ``e' = u2 - u1 (x sin(theta) - y cos(theta)) / r^2``
    at the start, middle and end define a quintic Hermite interpolant, integrated exactly
    with its kinks where ``e`` crosses ``0`` or ``+-pi``; no transcendental call beyond
    the nodes. Where the path is long against the distance to the waypoint the arc is
    cut into pieces first (:func:`near_heading`). Away from it ``theta_d`` turns by less
    than :data:`SMALL_ANGLE` per sample and that turn comes from :func:`atan_small` of
    the cross and dot products of the directions to the waypoint; else from ``atan2``.
    """
    # Middle and end of the arc from one sin/cos pair of the quarter turn (the end's
    # half-angle terms by the double-angle formulas): two transcendental calls fewer.
    hq = 0.25 * u2 * tau
    sq, cq = sincos_small(hq)
    sinc_q = sq / hq if hq != 0.0 else 1.0
    c1 = c * cq - s * sq  # cos(theta + hq)
    s1 = s * cq + c * sq
    Lm = u1 * (0.5 * tau) * sinc_q
    xm = x + Lm * c1
    ym = y + Lm * s1
    cm = c1 * cq - s1 * sq  # cos(theta + 2 hq): heading at the middle
    sm = s1 * cq + c1 * sq
    s2 = 2.0 * sq * cq  # sin(2 hq)
    c2 = (cq - sq) * (cq + sq)  # cos(2 hq)
    Le = u1 * tau * (sinc_q * cq)  # sinc(2 hq) = sinc(hq) cos(hq)
    xe = x + Le * cm
    ye = y + Le * sm
    ce = cm * c2 - sm * s2  # cos(theta + 4 hq): heading at the end
    se = sm * c2 + cm * s2
    # carried to the next sample: back onto the unit circle (one Newton step of
    # 1/sqrt), else the rotations' round-off makes the norm drift linearly
    g = 1.5 - 0.5 * (ce * ce + se * se)
    ce *= g
    se *= g
    # theta_d turns from the start to the middle by the angle between (-x, -y) and
    # (-xm, -ym): small unless the sample is close to the waypoint
    crs = x * ym - y * xm
    dot = x * xm + y * ym
    if dot > 0.0 and abs(crs) <= SMALL_ANGLE * dot:
        em = e0 + 0.5 * u2 * tau - atan_small(crs / dot)
    else:
        em = e0 + wrap_fast(wrap_fast(th + 0.5 * u2 * tau - math.atan2(-ym, -xm)) - e0)
    the = wrap_fast(th + u2 * tau)
    crs = x * ye - y * xe
    dot = x * xe + y * ye
    if dot > 0.0 and abs(crs) <= SMALL_ANGLE * dot:
        ee = e0 + u2 * tau - atan_small(crs / dot)
        ee_w = wrap_fast(ee)
    else:
        ee_w = wrap_fast(the - math.atan2(-ye, -xe))
        ee = em + wrap_fast(ee_w - em)
    if max(abs(e0), abs(em), abs(ee)) < E_SMALL:
        # |e| this small contributes at most E_SMALL * tau: the kink-exact quadratic
        # (relative error ~1e-4 of that) is ample and cheaper than locating roots
        return abs_quad_integral(e0, em, ee, tau), ee_w, xe, ye, the, ce, se
    r0 = u2 - (u1 * q / r2 if r2 > 0.0 else 0.0)
    r2m = xm * xm + ym * ym
    rm = u2 - (u1 * (xm * sm - ym * cm) / r2m if r2m > 0.0 else 0.0)
    r2e = xe * xe + ye * ye
    re = u2 - (u1 * (xe * se - ye * ce) / r2e if r2e > 0.0 else 0.0)
    step = u1 * tau
    # closest approach to the waypoint: the straight chord's (the arc turns by at most
    # u2 tau), and never more than at the three nodes
    along = -(x * c + y * s) if u1 > 0.0 else (x * c + y * s)
    sig = min(max(along, 0.0), abs(step))
    r2min = min(r2 - 2.0 * sig * along + sig * sig, r2m, r2e)
    if step * step <= NEAR2 * r2min:
        ih = tau * _quintic_abs_integral(e0, em, ee, tau * r0, tau * rm, tau * re)
    else:
        ih = near_heading(x, y, c, s, u1, u2, tau, e0, r0, re, r2min)
    return ih, ee_w, xe, ye, the, ce, se


# inlined by Numba: as a real call (nine results) it cost the engine 20 %
@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def advance_arc(x, y, th, c, s, q, r2, e, u1, u2, L, eps, search):
    """Move over ``L`` seconds (a sample or a piece of one) under the held ``(u1, u2)``,
    stopping at the first entry into the ``eps`` circle when ``search`` (only arcs that
    can reach it are searched). Returns ``(tau, tau_s, *sample_heading(...))``: the
    entry time or ``-1.0``, the time moved, then :func:`sample_heading`'s results.
    Shared by both engines, which must stay bit-equal on a perfect network."""
    tau = -1.0
    if search:
        reach = eps + abs(u1) * L
        if r2 <= reach * reach:
            tau = first_entry(x, y, c, s, u1, u2, L, eps * eps)
    tau_s = L if tau < 0.0 else tau
    dih, ee_w, xe, ye, the, ce, se = sample_heading(x, y, th, c, s, q, r2, e, u1, u2, tau_s)
    return tau, tau_s, dih, ee_w, xe, ye, the, ce, se


def _run_batch(
    law_u,
    law_w,
    law_id,
    lawp,
    decide,
    kind,
    order,
    X0,
    u1max,
    u2max,
    eps,
    h,
    t_max,
    stall_k,
    stall_shrink2,
    tparams,
    tstate,
    stop_at_tick,
    record,
    status,
    T,
    s_out,
    ih_out,
    e_init,
    final,
    updates,
    min_iet,
    first_send,
    last_send,
    n_ticks,
    rec_X,
    rec_U,
    rec_sent,
):
    """Advance every robot to the ``eps`` circle or its time limit (see module doc).

    ``order`` is a permutation of the runs: the threads take contiguous blocks of it,
    so a well-mixed order balances the load when the batch is sorted (a sweep's short
    runs first, long ones last). Results do not depend on it.

    ``law_u``/``law_w`` are a user law's compiled rules (or ``None`` for the built-in law
    ``law_id``), ``decide`` a user trigger's (or ``None`` for the built-in rule ``kind``),
    see :mod:`etnav._step`. A dispatcher argument makes the kernel's type differ in every
    process, so Numba's on-disk cache could never be reused: the built-ins go through
    ``None`` (cached kernel), user rules through :data:`run_batch_uncached` (compiled once
    per process).

    Inputs are 1-D float64 arrays of length N (``X0`` is (N, 3), ``lawp`` (N, PL) the
    law's parameters, ``tparams`` (N, P) the trigger's, ``tstate`` (N, S) the trigger's
    state, updated in place); outputs are written in place. ``rec_*`` are written only
    when ``record`` is true and must then have room for ``ceil(max(t_max) / h) + 1``
    ticks.

    Stall rule: a run whose squared distance has not fallen below ``stall_shrink2`` times
    its value at the last mark within ``stall_k[i]`` ticks stops with :data:`STALLED`
    (a mark is set at the start and whenever it does fall below). ``stall_k[i]`` above
    the run's tick count switches the rule off. Two comparisons a tick; the run's other
    results do not depend on it.
    """
    n = X0.shape[0]
    for j in nb.prange(n):
        i = order[j]
        x = X0[i, 0]
        y = X0[i, 1]
        th = wrap(X0[i, 2])
        hi_ = h[i]
        eps2 = eps[i] * eps[i]
        p_i = tparams[i]
        s_i = tstate[i]
        l_i = lawp[i]
        u1m = u1max[i]
        u2m = u2max[i]
        e = wrap(th - math.atan2(-y, -x))
        e_init[i] = abs(e)
        t = 0.0
        s_acc = 0.0
        ih = 0.0
        nup = 0
        t_first = np.nan
        t_last = np.nan
        miet = np.inf
        u1h = 0.0
        u2h = 0.0
        xl = np.nan  # observation at the last send
        yl = np.nan
        thl = np.nan
        st = TIME_LIMIT
        kmax = int(math.ceil(t_max[i] / hi_ - 1e-9))  # noqa: RUF046
        r2 = x * x + y * y
        k = 0
        r2_mark = r2 * stall_shrink2
        k_mark = 0
        win = stall_k[i]
        c = math.cos(th)
        s = math.sin(th)
        if r2 <= eps2:
            st = CONVERGED
        else:
            while k < kmax:
                q = x * s - y * c
                send, u1n, u2n, xo, yo, tho = decision(
                    law_u, law_w, law_id, l_i, decide, kind, p_i, s_i, k == 0, t, t_last,
                    x, y, th, c, s, e, r2, u1m, u2m, u1h, u2h, xl, yl, thl,
                )
                if send:
                    nup, t_first, t_last, miet = book_send(t, nup, t_first, t_last, miet)
                    u1h = u1n
                    u2h = u2n
                    xl = xo
                    yl = yo
                    thl = tho
                if record:
                    rec_X[i, k, 0] = x
                    rec_X[i, k, 1] = y
                    rec_X[i, k, 2] = th
                    rec_U[i, k, 0] = u1h
                    rec_U[i, k, 1] = u2h
                    rec_sent[i, k] = send
                tau, tau_s, dih, ee_w, xe, ye, the, c, s = advance_arc(
                    x, y, th, c, s, q, r2, e, u1h, u2h, hi_, eps[i], not stop_at_tick
                )
                ih += dih
                s_acc += abs(u1h) * tau_s
                k += 1
                x = xe
                y = ye
                th = the
                e = ee_w
                r2 = x * x + y * y
                if tau >= 0.0:
                    t = (k - 1) * hi_ + tau
                    st = CONVERGED
                    break
                t = k * hi_
                if stop_at_tick and r2 <= eps2:
                    st = CONVERGED
                    break
                if r2 < r2_mark:
                    r2_mark = r2 * stall_shrink2
                    k_mark = k
                elif k - k_mark >= win:
                    st = STALLED
                    break
        status[i] = st
        T[i] = t
        s_out[i] = s_acc
        ih_out[i] = ih
        final[i, 0] = x
        final[i, 1] = y
        final[i, 2] = th
        updates[i] = nup
        min_iet[i] = miet if nup > 1 else np.nan
        first_send[i] = t_first
        last_send[i] = t_last
        n_ticks[i] = k
        if record:
            rec_X[i, k, 0] = x
            rec_X[i, k, 1] = y
            rec_X[i, k, 2] = th


run_batch = nb.njit(parallel=True, cache=CACHE, nogil=True, error_model="numpy")(_run_batch)
run_batch_uncached = nb.njit(parallel=True, nogil=True, error_model="numpy")(_run_batch)


#: Built-in rules by identity, for callers that pick ``decide=None`` plus a ``kind``.
BUILTIN_KIND = {decide_periodic: PERIODIC, decide_event: EVENT}
