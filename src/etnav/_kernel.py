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
5. accumulates ``s`` and the heading integral ``int |e| dt`` with a quadratic through
   ``e`` at the start, middle and end of the arc, integrated exactly including the
   kink where ``e`` changes sign.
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
def _heading_nodes(x, y, th, c, s, u1, u2, tau, e0):
    """Unwrapped heading error at ``tau/2`` and ``tau`` on the arc, plus end values."""
    xm, ym, _, _ = arc_point(x, y, c, s, u1, u2, 0.5 * tau)
    em = e0 + wrap(wrap(th + 0.5 * u2 * tau - math.atan2(-ym, -xm)) - e0)
    xe, ye, _, _ = arc_point(x, y, c, s, u1, u2, tau)
    the = wrap(th + u2 * tau)
    ee_w = wrap(the - math.atan2(-ye, -xe))
    ee = em + wrap(ee_w - em)
    return em, ee, ee_w, xe, ye, the


@nb.njit(parallel=True, cache=True, nogil=True, error_model="numpy")
def run_batch(
    decide,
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
                em, ee, ee_w, xe, ye, the = _heading_nodes(x, y, th, c, s, u1h, u2h, tau_s, e)
                ih += abs_quad_integral(e, em, ee, tau_s)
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


# --- built-in trigger rules (see etnav.triggers for the interface) --------------------


@nb.njit(cache=True, nogil=True, error_model="numpy")
def decide_periodic(p, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn):
    """Periodic sample-and-hold: send at every tick."""
    return True


@nb.njit(cache=True, nogil=True, error_model="numpy")
def decide_event(p, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn):
    """Event trigger (9): send when ``W(X, U(t_k)) >= alpha W(X, U(t))``; ``p = [alpha]``."""
    return Wh >= p[0] * Wn
