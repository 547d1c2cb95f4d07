"""The compiled sampled-data engine (Numba).

One robot per ``prange`` iteration; each robot runs its own loop over samples and
leaves it as soon as it stops, so finished robots cost nothing (see
``docs/performance.md``). The scalar formulas here are the same as the array
functions of :mod:`etnav.control` and :mod:`etnav.dynamics`; ``tests/test_kernel.py``
checks them against each other and against a pure-Python reference engine.

Per sample of length ``h`` the engine:

1. computes the control (5) from the state at the tick and, for the trigger, ``W`` of
   (3) under the held and the fresh control;
2. asks the trigger's ``decide`` function whether to send the fresh control;
3. moves the robot on the exact arc (half-angle form, no branch at ``u2 = 0``);
4. looks for the first entry into the ``eps`` circle along the arc (a root of
   ``|p(tau)|^2 - eps^2``; an arc may enter and leave the circle within one sample);
5. accumulates ``s`` and the heading integral ``int |e| dt``: Simpson's rule on ``e`` at
   the start, middle and end of the arc, after splitting the arc at the instants where
   ``e`` changes sign or crosses ``+-pi`` (located on the exact arc), so no kink of
   ``|e|`` lies inside a panel.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

PI = math.pi
TWO_PI = 2.0 * math.pi

CONVERGED = 0
TIME_LIMIT = 1
INVALID_INPUT = 2

#: A sample whose path length exceeds this fraction of the distance to the waypoint is
#: "near": theta_d turns fast there, and m_h uses Boole's rule instead of Simpson's.
NEAR = 0.25
NEAR2 = NEAR * NEAR
#: Below this heading error (rad) a sample is integrated with the quadratic through its
#: three nodes (see :func:`sample_heading`).
E_SMALL = 1e-5
#: Absolute tolerance of the adaptive quadrature of ``|e|`` per second of arc (rad):
#: at most ``2e-11`` rad s per 0.2 s sample.
ADAPT_TOL = 1e-10



@nb.njit(cache=True, nogil=True, error_model="numpy")
def wrap(a: float) -> float:
    """Wrap into [-pi, pi) (same formula as :func:`etnav.dynamics.wrap_angle`)."""
    return a - TWO_PI * math.floor((a + PI) / TWO_PI)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def sat(s: float) -> float:
    if s > 1.0:
        return 1.0
    if s < -1.0:
        return -1.0
    return s


@nb.njit(cache=True, nogil=True, error_model="numpy")
def control(p, q, e, r2, k1, k2, eta, u1max, u2max):
    """Control (5) from ``p = x cos th + y sin th``, ``q = x sin th - y cos th``, ``e``."""
    u1 = -math.exp(-eta * e * e) * u1max * sat(k1 * p)
    thd_dot = u1 * q / r2 if r2 > 0.0 else 0.0
    u2 = -u2max * sat(k2 * e - thd_dot / u2max)
    return u1, u2


@nb.njit(cache=True, nogil=True, error_model="numpy")
def lyap_W(u1, u2, p, q, e, r2, gamma):
    """``W(X, U)`` of (3) for the control ``(u1, u2)``."""
    thd_dot = u1 * q / r2 if r2 > 0.0 else 0.0
    return 2.0 * u1 * p + 2.0 * gamma * e * (u2 - thd_dot)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def arc_point(x, y, c, s, u1, u2, tau):
    """Position and heading direction after ``tau`` on the arc from ``(x, y)``, heading
    ``(c, s) = (cos th, sin th)``. Returns ``(px, py, cos th(tau), sin th(tau))``."""
    hb = 0.5 * u2 * tau
    sb = math.sin(hb)
    cb = math.cos(hb)
    sinc = sb / hb if hb != 0.0 else 1.0
    cm = c * cb - s * sb
    sm = s * cb + c * sb
    L = u1 * tau * sinc
    return x + L * cm, y + L * sm, cm * cb - sm * sb, sm * cb + cm * sb


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _root_in(x, y, c, s, u1, u2, lo, hi, eps2):
    """First root of ``|p(tau)|^2 - eps^2`` in ``[lo, hi]``, with ``f(lo) > 0 >= f(hi)``.

    Illinois (modified regula falsi) with a bisection fallback; returns the end of the
    final bracket where ``f <= 0``, so the returned point is on or inside the circle.
    """
    px, py, _, _ = arc_point(x, y, c, s, u1, u2, lo)
    flo = px * px + py * py - eps2
    px, py, _, _ = arc_point(x, y, c, s, u1, u2, hi)
    fhi = px * px + py * py - eps2
    side = 0
    for it in range(200):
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
            if side == -1:
                flo *= 0.5
            side = -1
        else:
            lo, flo = m, fm
            if side == 1:
                fhi *= 0.5
            side = 1
    return hi


@nb.njit(cache=True, nogil=True, error_model="numpy")
def first_entry(x, y, c, s, u1, u2, h, eps2):
    """Earliest ``tau`` in ``(0, h]`` with ``|p(tau)| <= eps``, or ``-1.0`` if none.

    The arc is split into pieces turning at most pi/2, on each of which ``|p|^2`` has at
    most one critical point; a piece that ends outside but dips inside is found through
    its minimum (the root of ``d|p|^2/dtau = 2 u1 p . heading``).
    """
    npieces = max(1, int(math.ceil(abs(u2) * h / (0.5 * PI))))  # noqa: RUF046
    dt = h / npieces
    t0 = 0.0
    for _ in range(npieces):
        t1 = t0 + dt
        px, py, ce, se = arc_point(x, y, c, s, u1, u2, t1)
        if px * px + py * py <= eps2:
            return _root_in(x, y, c, s, u1, u2, t0, t1, eps2)
        qx, qy, c0, s0 = arc_point(x, y, c, s, u1, u2, t0)
        d0 = u1 * (qx * c0 + qy * s0)
        d1 = u1 * (px * ce + py * se)
        if d0 < 0.0 and d1 > 0.0:
            lo, hi = t0, t1
            for _it in range(100):
                m = 0.5 * (lo + hi)
                if m <= lo or m >= hi:
                    break
                mx, my, mc, ms = arc_point(x, y, c, s, u1, u2, m)
                if u1 * (mx * mc + my * ms) < 0.0:
                    lo = m
                else:
                    hi = m
            mx, my, _, _ = arc_point(x, y, c, s, u1, u2, hi)
            if mx * mx + my * my <= eps2:
                return _root_in(x, y, c, s, u1, u2, t0, hi, eps2)
        t0 = t1
    return -1.0


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _poly_abs_int(e0, a, c, s0, s1):
    """Integral of ``|e0 + a s + c s^2|`` over ``[s0, s1]`` when it has no root inside."""
    F1 = s1 * (e0 + s1 * (0.5 * a + s1 * c / 3.0))
    F0 = s0 * (e0 + s0 * (0.5 * a + s0 * c / 3.0))
    return abs(F1 - F0)


@nb.njit(cache=True, nogil=True, error_model="numpy")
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
            acc += w * abs(wrap(e0 + sj * (a + sj * c)))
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


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _e_at(x, y, th, c, s, u1, u2, tau, e0):
    """Heading error at ``tau`` on the arc, unwrapped to be continuous from ``e0``."""
    px, py, _, _ = arc_point(x, y, c, s, u1, u2, tau)
    return e0 + wrap(wrap(th + u2 * tau - math.atan2(-py, -px)) - e0)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _e_level_root(x, y, th, c, s, u1, u2, e0, lo, flo, hi, fhi, level):
    """Root of ``e(tau) - level`` in ``[lo, hi]`` given ``flo``, ``fhi`` of opposite signs
    (Illinois with a bisection step every 8 iterations)."""
    side = 0
    m = 0.5 * (lo + hi)
    for it in range(100):
        if hi - lo <= 4.0 * 2.220446049250313e-16 * max(hi, 1e-300):
            break
        if it % 8 == 7 or flo == fhi:
            m = 0.5 * (lo + hi)
        else:
            m = hi - fhi * (hi - lo) / (fhi - flo)
            if not (lo < m < hi):
                m = 0.5 * (lo + hi)
        fm = _e_at(x, y, th, c, s, u1, u2, m, e0) - level
        if fm == 0.0:
            return m
        if (fm < 0.0) == (flo < 0.0):
            lo, flo = m, fm
            if side == 1:
                fhi *= 0.5
            side = 1
        else:
            hi, fhi = m, fm
            if side == -1:
                flo *= 0.5
            side = -1
    return 0.5 * (lo + hi)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _abs_e(x, y, th, c, s, u1, u2, tau, e0):
    """``|wrap(e(tau))|`` on the arc."""
    return abs(wrap(_e_at(x, y, th, c, s, u1, u2, tau, e0)))


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _adaptive_simpson(x, y, th, c, s, u1, u2, e0, a, b, fa, fm, fb, tol):
    """Adaptive Simpson quadrature of the smooth ``|wrap(e)|`` over ``[a, b]``, with
    Richardson's correction (Boole's rule) on each accepted panel; explicit stack."""
    sa = np.empty(64)
    sb = np.empty(64)
    sfa = np.empty(64)
    sfm = np.empty(64)
    sfb = np.empty(64)
    stol = np.empty(64)
    sa[0] = a
    sb[0] = b
    sfa[0] = fa
    sfm[0] = fm
    sfb[0] = fb
    stol[0] = tol
    n = 1
    total = 0.0
    while n > 0:
        n -= 1
        a, b, fa, fm, fb, tol = sa[n], sb[n], sfa[n], sfm[n], sfb[n], stol[n]
        m = 0.5 * (a + b)
        flm = _abs_e(x, y, th, c, s, u1, u2, 0.5 * (a + m), e0)
        frm = _abs_e(x, y, th, c, s, u1, u2, 0.5 * (m + b), e0)
        whole = (b - a) * (fa + 4.0 * fm + fb) / 6.0
        left = (m - a) * (fa + 4.0 * flm + fm) / 6.0
        right = (b - m) * (fm + 4.0 * frm + fb) / 6.0
        diff = left + right - whole
        if abs(diff) <= 15.0 * tol or n >= 62 or (b - a) < 1e-12:
            total += left + right + diff / 15.0
        else:
            sa[n], sb[n], sfa[n], sfm[n], sfb[n], stol[n] = m, b, fm, frm, fb, 0.5 * tol
            n += 1
            sa[n], sb[n], sfa[n], sfm[n], sfb[n], stol[n] = a, m, fa, flm, fm, 0.5 * tol
            n += 1
    return total


@nb.njit(cache=True, nogil=True, error_model="numpy")
def heading_integral(x, y, th, c, s, u1, u2, tau, e0, em, ee):
    """``int_0^tau |wrap(e(t))| dt`` along the arc, for the hard samples: close to the
    waypoint (``theta_d`` turns fast; an arc may even pass the waypoint when
    ``stop="tick"``) or crossing ``e = +-pi``.

    ``e0``, ``em``, ``ee`` are the unwrapped heading errors at ``0``, ``tau/2``, ``tau``.
    The arc is split where ``e`` crosses ``0`` or ``+-pi`` between five nodes (roots on
    the exact arc), and ``|e|``, smooth on each piece, is integrated by adaptive Simpson
    quadrature to ``ADAPT_TOL * tau``.
    """
    ts = np.empty(20)
    es = np.empty(20)
    e1 = _e_at(x, y, th, c, s, u1, u2, 0.25 * tau, e0)
    e3 = _e_at(x, y, th, c, s, u1, u2, 0.75 * tau, e0)
    nodes_t = (0.0, 0.25 * tau, 0.5 * tau, 0.75 * tau, tau)
    nodes_e = (e0, e1, em, e3, ee)
    m = 0
    for j in range(5):
        ts[m] = nodes_t[j]
        es[m] = nodes_e[j]
        m += 1
        if j == 4:
            break
        for level in (-PI, 0.0, PI):
            fa = nodes_e[j] - level
            fb = nodes_e[j + 1] - level
            if fa < 0.0 < fb or fb < 0.0 < fa:
                ts[m] = _e_level_root(x, y, th, c, s, u1, u2, e0, nodes_t[j], fa,
                                      nodes_t[j + 1], fb, level)
                es[m] = level
                m += 1
    # at most 3 roots per node interval, in increasing level order: sort by time
    for j in range(1, m):
        tj = ts[j]
        ej = es[j]
        k = j - 1
        while k >= 0 and ts[k] > tj:
            ts[k + 1] = ts[k]
            es[k + 1] = es[k]
            k -= 1
        ts[k + 1] = tj
        es[k + 1] = ej
    if m == 5:
        # no breakpoint: one smooth piece whose first subdivision is the five nodes
        return _adaptive_simpson_seeded(x, y, th, c, s, u1, u2, e0, tau, e0, e1, em, e3, ee)
    total = 0.0
    for j in range(m - 1):
        a = ts[j]
        b = ts[j + 1]
        if b <= a:
            continue
        fa = _abs_branch(es[j])
        fb = _abs_branch(es[j + 1])
        fm = _abs_e(x, y, th, c, s, u1, u2, 0.5 * (a + b), e0)
        total += _adaptive_simpson(x, y, th, c, s, u1, u2, e0, a, b, fa, fm, fb,
                                   ADAPT_TOL * (b - a))
    return total


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _adaptive_simpson_seeded(x, y, th, c, s, u1, u2, e0, tau, f0, f1, f2, f3, f4):
    """:func:`_adaptive_simpson` on ``[0, tau]`` when ``e`` at the five nodes is known."""
    f0, f1, f2, f3, f4 = abs(f0), abs(f1), abs(f2), abs(f3), abs(f4)
    whole = tau * (f0 + 4.0 * f2 + f4) / 6.0
    half = 0.5 * tau
    left = half * (f0 + 4.0 * f1 + f2) / 6.0
    right = half * (f2 + 4.0 * f3 + f4) / 6.0
    diff = left + right - whole
    if abs(diff) <= 15.0 * ADAPT_TOL * tau:
        return left + right + diff / 15.0
    tol = ADAPT_TOL * half
    return _adaptive_simpson(x, y, th, c, s, u1, u2, e0, 0.0, half, f0, f1, f2, tol) + (
        _adaptive_simpson(x, y, th, c, s, u1, u2, e0, half, tau, f2, f3, f4, tol)
    )


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _abs_branch(e):
    """``|wrap(e)|`` with its limit ``pi`` at ``e = +-pi`` (a breakpoint)."""
    return PI if abs(e) == PI else abs(wrap(e))


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _quintic_abs_integral(f0, fm, f1, d0, dm, d1):
    """``int_0^1 |p(s)| ds`` for the quintic Hermite interpolant ``p`` with values
    ``f0, fm, f1`` and derivatives ``d0, dm, d1`` at ``s = 0, 1/2, 1``.

    Sign changes are bracketed on a grid of 4 panels and refined by Newton steps
    safeguarded by bisection; ``|p|`` is then integrated exactly piece by piece.
    """
    if min(abs(f0), abs(fm), abs(f1)) > 0.5 * max(abs(d0), abs(dm), abs(d1)) and (
        (f0 > 0.0 and fm > 0.0 and f1 > 0.0) or (f0 < 0.0 and fm < 0.0 and f1 < 0.0)
    ):
        # one sign throughout (p cannot reach 0 within a quarter panel of a node):
        # the exact integral of the quintic
        return abs((7.0 * (f0 + f1) + 16.0 * fm) / 30.0 + (d0 - d1) / 60.0)
    c0 = f0
    c1 = d0
    c2 = -6.0 * d0 - d1 - 8.0 * dm - 23.0 * f0 + 7.0 * f1 + 16.0 * fm
    c3 = 13.0 * d0 + 5.0 * d1 + 32.0 * dm + 66.0 * f0 - 34.0 * f1 - 32.0 * fm
    c4 = -12.0 * d0 - 8.0 * d1 - 40.0 * dm - 68.0 * f0 + 52.0 * f1 + 16.0 * fm
    c5 = 4.0 * d0 + 4.0 * d1 + 16.0 * dm + 24.0 * f0 - 24.0 * f1
    total = 0.0
    P_prev = 0.0
    v_prev = c0
    n = 4
    for j in range(1, n + 1):
        sj = j / n
        vj = c0 + sj * (c1 + sj * (c2 + sj * (c3 + sj * (c4 + sj * c5))))
        if (v_prev < 0.0 < vj) or (vj < 0.0 < v_prev):
            # Newton from the secant guess, kept inside the bracket. The integral's error
            # is quadratic in the root's (|p'| dr^2), so 1e-10 is far more than enough.
            lo = (j - 1) / n
            hi = sj
            flo = v_prev
            r = lo - v_prev * (hi - lo) / (vj - v_prev)
            for _ in range(50):
                fr = c0 + r * (c1 + r * (c2 + r * (c3 + r * (c4 + r * c5))))
                if (fr < 0.0) == (flo < 0.0):
                    lo = r
                    flo = fr
                else:
                    hi = r
                dr = c1 + r * (2.0 * c2 + r * (3.0 * c3 + r * (4.0 * c4 + r * 5.0 * c5)))
                rn = r - fr / dr if dr != 0.0 else 0.5 * (lo + hi)
                if not (lo <= rn <= hi):
                    rn = 0.5 * (lo + hi)
                done = abs(rn - r) <= 1e-10
                r = rn
                if done:
                    break
            Pr = r * (c0 + r * (c1 / 2 + r * (c2 / 3 + r * (c3 / 4 + r * (c4 / 5 + r * c5 / 6)))))
            total += abs(Pr - P_prev)
            P_prev = Pr
        v_prev = vj
    P1 = c0 + c1 / 2 + c2 / 3 + c3 / 4 + c4 / 5 + c5 / 6
    total += abs(P1 - P_prev)
    return total


@nb.njit(cache=True, nogil=True, error_model="numpy")
def sample_heading(x, y, th, c, s, q, r2, e0, u1, u2, tau, near):
    """Advance one (partial) sample of length ``tau`` on the arc and integrate ``|e|``.

    Returns ``(int_0^tau |wrap(e)| dt, e_end (wrapped), x_end, y_end, theta_end)``.
    ``q = x sin(theta) - y cos(theta)`` at the start. The heading error and its rate
    ``e' = u2 - u1 (x sin(theta) - y cos(theta)) / r^2`` at the start, middle and end
    define a quintic Hermite interpolant, integrated exactly with its kinks (no extra
    transcendental calls). Samples close to the waypoint (``near``), where ``theta_d``
    turns fast, and samples crossing ``e = +-pi`` use :func:`heading_integral` instead.
    """
    xm, ym, cm, sm = arc_point(x, y, c, s, u1, u2, 0.5 * tau)
    em = e0 + wrap(wrap(th + 0.5 * u2 * tau - math.atan2(-ym, -xm)) - e0)
    xe, ye, ce, se = arc_point(x, y, c, s, u1, u2, tau)
    the = wrap(th + u2 * tau)
    ee_w = wrap(the - math.atan2(-ye, -xe))
    ee = em + wrap(ee_w - em)
    emax = max(abs(e0), abs(em), abs(ee))
    if emax < E_SMALL:
        # |e| this small contributes at most E_SMALL * tau: the kink-exact quadratic
        # (relative error ~1e-4 of that) is ample and cheaper than locating roots
        return abs_quad_integral(e0, em, ee, tau), ee_w, xe, ye, the
    if near or emax > 3.0:
        ih = heading_integral(x, y, th, c, s, u1, u2, tau, e0, em, ee)
        return ih, ee_w, xe, ye, the
    d0 = tau * (u2 - (u1 * q / r2 if r2 > 0.0 else 0.0))
    r2m = xm * xm + ym * ym
    dm = tau * (u2 - (u1 * (xm * sm - ym * cm) / r2m if r2m > 0.0 else 0.0))
    r2e = xe * xe + ye * ye
    d1 = tau * (u2 - (u1 * (xe * se - ye * ce) / r2e if r2e > 0.0 else 0.0))
    ih = tau * _quintic_abs_integral(e0, em, ee, d0, dm, d1)
    return ih, ee_w, xe, ye, the


def _run_batch(
    decide,
    kind,
    X0,
    k1,
    k2,
    eta,
    u1max,
    u2max,
    eps,
    h,
    t_max,
    gamma,
    tparams,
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

    ``decide`` is a user trigger's compiled rule, or ``None`` for the built-in rule number
    ``kind`` (:data:`PERIODIC`, :data:`EVENT`). A dispatcher argument makes the kernel's
    type differ in every process, so Numba's on-disk cache could never be reused: the
    built-ins go through ``None`` (cached kernel), user rules through
    :data:`run_batch_uncached` (compiled once per process).

    Inputs are 1-D float64 arrays of length N (``X0`` is (N, 3), ``tparams`` (N, P));
    outputs are written in place. ``rec_*`` are written only when ``record`` is true and
    must then have room for ``ceil(max(t_max) / h) + 1`` ticks.
    """
    n = X0.shape[0]
    for i in nb.prange(n):
        x = X0[i, 0]
        y = X0[i, 1]
        th = wrap(X0[i, 2])
        hi_ = h[i]
        eps2 = eps[i] * eps[i]
        p_i = tparams[i]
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
        st = TIME_LIMIT
        kmax = int(math.ceil(t_max[i] / hi_ - 1e-9))  # noqa: RUF046
        r2 = x * x + y * y
        k = 0
        if r2 <= eps2:
            st = CONVERGED
        else:
            while k < kmax:
                c = math.cos(th)
                s = math.sin(th)
                p = x * c + y * s
                q = x * s - y * c
                u1n, u2n = control(p, q, e, r2, k1[i], k2[i], eta[i], u1max[i], u2max[i])
                if k == 0:
                    send = True
                else:
                    Wh = lyap_W(u1h, u2h, p, q, e, r2, gamma[i])
                    Wn = lyap_W(u1n, u2n, p, q, e, r2, gamma[i])
                    if decide is None:
                        send = builtin_decide(kind, p_i, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn)
                    else:
                        send = decide(p_i, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn)
                if send:
                    if nup > 0:
                        d = t - t_last
                        if d < miet:
                            miet = d
                    else:
                        t_first = t
                    t_last = t
                    nup += 1
                    u1h = u1n
                    u2h = u2n
                if record:
                    rec_X[i, k, 0] = x
                    rec_X[i, k, 1] = y
                    rec_X[i, k, 2] = th
                    rec_U[i, k, 0] = u1h
                    rec_U[i, k, 1] = u2h
                    rec_sent[i, k] = send
                # stop detection: only arcs that can reach the circle are searched
                tau = -1.0
                if not stop_at_tick:
                    reach = eps[i] + abs(u1h) * hi_
                    if r2 <= reach * reach:
                        tau = first_entry(x, y, c, s, u1h, u2h, hi_, eps2)
                if tau < 0.0:
                    tau_s = hi_
                else:
                    tau_s = tau
                step = u1h * tau_s
                near = step * step > NEAR2 * r2
                dih, ee_w, xe, ye, the = sample_heading(
                    x, y, th, c, s, q, r2, e, u1h, u2h, tau_s, near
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


run_batch = nb.njit(parallel=True, cache=True, nogil=True, error_model="numpy")(_run_batch)
run_batch_uncached = nb.njit(parallel=True, nogil=True, error_model="numpy")(_run_batch)


# --- built-in trigger rules (see etnav.triggers for the interface) --------------------

PERIODIC = 0
EVENT = 1


@nb.njit(cache=True, nogil=True, error_model="numpy")
def decide_periodic(p, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn):
    """Periodic sample-and-hold: send at every tick."""
    return True


@nb.njit(cache=True, nogil=True, error_model="numpy")
def decide_event(p, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn):
    """Event trigger (9): send when ``W(X, U(t_k)) >= alpha W(X, U(t))``; ``p = [alpha]``."""
    return Wh >= p[0] * Wn


@nb.njit(cache=True, nogil=True, error_model="numpy")
def builtin_decide(kind, p, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn):
    """The built-in rule number ``kind`` (:data:`PERIODIC` or :data:`EVENT`)."""
    if kind == PERIODIC:
        return decide_periodic(p, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn)
    return decide_event(p, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn)


#: Built-in rules by identity, for callers that pick ``decide=None`` plus a ``kind``.
BUILTIN_KIND = {decide_periodic: PERIODIC, decide_event: EVENT}
