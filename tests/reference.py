"""A slow, obviously correct pure-Python sampled-data engine, for checking the kernel.

Everything is plain :mod:`math` on Python floats, one robot at a time, one loop over
ticks, written from the paper rather than from :mod:`etnav.engine.kernel`:

* the control (5) and ``W`` of (3) straight from the formulas;
* the exact arc from the complex form ``z' = u1 exp(i theta(t))``,
  ``z(tau) = z0 + u1 exp(i theta0) (exp(i u2 tau) - 1) / (i u2)``;
* the first entry into the ``eps`` circle by dense scanning of ``|p(tau)|^2 - eps^2``
  (plus the local minima of the scan, refined by SciPy, to catch an arc that dips in and
  out between scan points), then plain bisection to the last bit;
* ``int |wrap(theta - theta_d)| dt`` by :func:`scipy.integrate.quad` along the exact arc,
  with breakpoints at the kinks of the integrand (the roots of ``sin(e) = -q / r``,
  i.e. ``e = 0`` or ``e = -pi``) found by scanning and :func:`scipy.optimize.brentq`;
* the trigger rule as a Python callable.

It is orders of magnitude slower than the kernel; use it on a few dozen short runs.
"""

from __future__ import annotations

import cmath
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from scipy.integrate import quad
from scipy.optimize import brentq, minimize_scalar

TWO_PI = 2.0 * math.pi

Decide = Callable[[float, float, float, float, float, float, float, float], bool]


def wrap(a: float) -> float:
    """Angle in [-pi, pi) (pi itself maps to -pi, the paper's convention)."""
    w = math.fmod(a + math.pi, TWO_PI)
    if w < 0.0:
        w += TWO_PI
    return w - math.pi


def clip1(s: float) -> float:
    return max(-1.0, min(1.0, s))


def heading_error(x: float, y: float, th: float) -> float:
    return wrap(th - math.atan2(-y, -x))


def control(x, y, th, k1, k2, eta, u1max, u2max) -> tuple[float, float]:
    """Control law (5) at the state ``(x, y, th)``."""
    e = heading_error(x, y, th)
    u1 = -math.exp(-eta * e * e) * u1max * clip1(k1 * (x * math.cos(th) + y * math.sin(th)))
    r2 = x * x + y * y
    thd_dot = u1 * (x * math.sin(th) - y * math.cos(th)) / r2 if r2 > 0 else 0.0  # (4)
    u2 = -u2max * clip1(k2 * e - thd_dot / u2max)
    return u1, u2


def lyap_W(x, y, th, u1, u2, gamma) -> float:
    """``W(X, U)`` of (3)."""
    e = heading_error(x, y, th)
    r2 = x * x + y * y
    thd_dot = u1 * (x * math.sin(th) - y * math.cos(th)) / r2 if r2 > 0 else 0.0
    return 2.0 * u1 * (x * math.cos(th) + y * math.sin(th)) + 2.0 * gamma * e * (u2 - thd_dot)


def arc(x, y, th, u1, u2, tau) -> tuple[float, float, float]:
    """Exact state after ``tau`` under the held ``(u1, u2)``; heading NOT wrapped.

    ``(exp(i w) - 1) / (i w) = exp(i w / 2) sin(w / 2) / (w / 2)`` with ``w = u2 tau``
    (the quotient form, which is exact for ``w -> 0``).
    """
    w = u2 * tau
    b = 0.5 * w
    sinc = math.sin(b) / b if b != 0.0 else 1.0
    dz = u1 * tau * sinc * cmath.exp(1j * (th + b))
    return x + dz.real, y + dz.imag, th + w


def _dist2(x, y, th, u1, u2, tau, eps2) -> float:
    px, py, _ = arc(x, y, th, u1, u2, tau)
    return px * px + py * py - eps2


def first_entry(x, y, th, u1, u2, h, eps, nscan: int = 256) -> float | None:
    """Earliest ``tau`` in ``(0, h]`` with ``|p(tau)| <= eps``, or None."""
    if math.hypot(x, y) > eps + abs(u1) * h:  # cannot reach: the path is |u1| h long
        return None
    eps2 = eps * eps
    f = lambda t: _dist2(x, y, th, u1, u2, t, eps2)  # noqa: E731
    ts = [h * j / nscan for j in range(nscan + 1)]
    fs = [f(t) for t in ts]
    bracket = None
    for j in range(nscan + 1):
        if j > 0 and fs[j] <= 0.0:
            bracket = (ts[j - 1], ts[j])
            break
        left = fs[j - 1] if j > 0 else math.inf
        right = fs[j + 1] if j < nscan else math.inf
        if fs[j] <= left and fs[j] < right:
            # a local minimum of the scan: does the arc dip inside between samples?
            a, b = ts[max(j - 1, 0)], ts[min(j + 1, nscan)]
            m = minimize_scalar(f, bounds=(a, b), method="bounded",
                                options={"xatol": 1e-15 * h})
            if m.fun <= 0.0:
                bracket = (a if m.x <= ts[j] else ts[j], m.x)
                break
    if bracket is None:
        return None
    lo, hi = bracket  # f(lo) > 0 >= f(hi): bisect to the last bit
    while True:
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            return hi
        if f(mid) <= 0.0:
            hi = mid
        else:
            lo = mid


def heading_integral(x, y, th, u1, u2, tau, nscan: int = 32) -> float:
    """``int_0^tau |wrap(theta(t) - theta_d(t))| dt`` along the exact arc (quad)."""
    if tau <= 0.0:
        return 0.0

    def q(t: float) -> float:  # r sin(-e) along the arc: its roots are the kinks
        px, py, pth = arc(x, y, th, u1, u2, t)
        return px * math.sin(pth) - py * math.cos(pth)

    def abs_e(t: float) -> float:
        px, py, pth = arc(x, y, th, u1, u2, t)
        return abs(heading_error(px, py, pth))

    ts = [tau * j / nscan for j in range(nscan + 1)]
    qs = [q(t) for t in ts]
    points = []
    for j in range(nscan):
        if qs[j] == 0.0 and 0 < j:
            points.append(ts[j])
        elif qs[j] * qs[j + 1] < 0.0:
            points.append(brentq(q, ts[j], ts[j + 1], xtol=1e-16, rtol=1e-15))
    edges = [0.0, *points, tau]
    total = 0.0
    for a, b in itertools.pairwise(edges):
        if b > a:
            val, _ = quad(abs_e, a, b, epsabs=1e-15, epsrel=1e-13, limit=200)
            total += val
    return total


@dataclass
class RefResult:
    converged: bool
    T: float
    s: float
    heading_int: float
    e0: float
    x0: tuple[float, float, float]
    final: tuple[float, float, float]
    updates: int
    sent: list[bool] = field(default_factory=list)
    send_times: list[float] = field(default_factory=list)
    u1max: float = 0.5

    @property
    def m_s(self) -> float:
        return self.s / (self.T * self.u1max) if self.T > 0 else math.nan

    @property
    def m_d(self) -> float:
        d = math.hypot(self.final[0] - self.x0[0], self.final[1] - self.x0[1])
        return self.s / d if d > 0 else math.nan

    @property
    def m_h(self) -> float:
        return self.heading_int / self.e0 if self.e0 > 0 else math.nan


def decide_periodic(t, t_last, u1h, u2h, u1n, u2n, Wh, Wn) -> bool:
    return True


def event_rule(alpha: float) -> Decide:
    """(9) at the ticks: send when ``W(X, U(t_k)) >= alpha W(X, U(t))``."""

    def decide(t, t_last, u1h, u2h, u1n, u2n, Wh, Wn) -> bool:
        return Wh >= alpha * Wn

    return decide


def simulate_reference(
    x0: float, y0: float, th0: float, *, k1: float = 2.0, k2: float = 1.5, eta: float = 0.25,
    u1max: float = 0.5, u2max: float = 1.65, eps: float = 0.1, h: float = 0.2,
    t_max: float = 60.0, gamma: float = 1.0, decide: Decide = decide_periodic,
    stop: str = "crossing",
) -> RefResult:
    """One sampled-data run of (1), (5) with sample time ``h`` (see the module doc).

    Sample ``k`` covers ``[k h, (k + 1) h]`` and is run while ``k h < t_max - 1e-9 h``.
    The first tick always sends; a run ends at the first entry into the ``eps`` circle
    (``stop="crossing"``) or at the first tick inside it (``stop="tick"``).
    """
    x, y, th = float(x0), float(y0), float(th0)
    e0 = abs(heading_error(x, y, th))
    res = RefResult(False, 0.0, 0.0, 0.0, e0, (x, y, wrap(th)), (x, y, wrap(th)), 0,
                    u1max=u1max)
    if x * x + y * y <= eps * eps:
        res.converged = True
        return res
    u1h = u2h = 0.0
    t_last = math.nan
    k = 0
    while k * h < t_max - 1e-9 * h:
        t = k * h
        u1n, u2n = control(x, y, th, k1, k2, eta, u1max, u2max)
        if k == 0:
            send = True
        else:
            Wh = lyap_W(x, y, th, u1h, u2h, gamma)
            Wn = lyap_W(x, y, th, u1n, u2n, gamma)
            send = bool(decide(t, t_last, u1h, u2h, u1n, u2n, Wh, Wn))
        res.sent.append(send)
        if send:
            u1h, u2h = u1n, u2n
            t_last = t
            res.updates += 1
            res.send_times.append(t)
        tau = first_entry(x, y, th, u1h, u2h, h, eps) if stop == "crossing" else None
        span = h if tau is None else tau
        res.heading_int += heading_integral(x, y, th, u1h, u2h, span)
        res.s += abs(u1h) * span
        x, y, th = arc(x, y, th, u1h, u2h, span)
        k += 1
        if tau is not None:
            res.converged, res.T = True, t + tau
            break
        res.T = k * h
        if stop == "tick" and x * x + y * y <= eps * eps:
            res.converged = True
            break
    res.final = (x, y, wrap(th))
    return res
