"""The heading integral ``int |e| dt`` over one sample, compiled (Numba): the quintic
Hermite interpolant of ``e`` from its values and rates at the start, middle and end of
the arc, integrated exactly with its kinks where ``e`` crosses 0 or ``+-pi`` (the
``m_h`` rule, :func:`sample_heading`), with equal sub-pieces close to the waypoint
(:func:`near_heading`). Error bounds: ``docs/performance.md``, ``tests/test_kernel.py``.
"""

from __future__ import annotations

import math

import numba as nb

from .arcs import PI, SMALL_ANGLE, TWO_PI, arc_point, atan_small, sincos_small, wrap_fast
from .jit import LEAF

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


@nb.njit(**LEAF)
def _poly_abs_int(e0, a, c, s0, s1):
    """Integral of ``|e0 + a s + c s^2|`` over ``[s0, s1]`` when it has no root inside."""
    F1 = s1 * (e0 + s1 * (0.5 * a + s1 * c / 3.0))
    F0 = s0 * (e0 + s0 * (0.5 * a + s0 * c / 3.0))
    return abs(F1 - F0)


@nb.njit(**LEAF)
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


@nb.njit(**LEAF)
def _e_rate(x, y, th, c, s, u1, u2, t, e0):
    """Heading error (unwrapped to be continuous from ``e0``), its rate
    ``e' = u2 - u1 (x sin(theta) - y cos(theta)) / r^2`` and ``r^2`` at ``t`` on the arc."""
    px, py, ct, st = arc_point(x, y, c, s, u1, u2, t)
    e = e0 + wrap_fast(wrap_fast(th + u2 * t - math.atan2(-py, -px)) - e0)
    r2 = px * px + py * py
    rate = u2 - (u1 * (px * st - py * ct) / r2 if r2 > 0.0 else 0.0)
    return e, rate, r2


@nb.njit(**LEAF)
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


@nb.njit(**LEAF)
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


@nb.njit(**LEAF)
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
        m = min(256, max(2, math.ceil(step / (NEAR * math.sqrt(r2min)))))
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


@nb.njit(**LEAF)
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
