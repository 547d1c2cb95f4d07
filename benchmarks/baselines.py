"""Reference implementations of etnav's sampled-data loop, for the engine benchmark.

Both baselines do the same work per robot-sample as the compiled engine
(:mod:`etnav.engine.kernel`): the control (5) and the Lyapunov derivatives (3) at the tick,
the event-trigger check (9), the move over the sample, the first entry into the
``eps`` circle (the run ends there) and the metric integrals ``s = int |u1| dt`` and
``int |e| dt``. ``tests/test_baselines.py`` checks that they reproduce
:func:`etnav.simulate`, so that the speedups of ``benchmarks/engine.py`` compare equal
work.

- :func:`run_numpy`: the engine's algorithm vectorised over robots with NumPy (same
  half-angle arc, same first-entry search and Illinois root, same heading quadrature:
  the quintic Hermite vectorised, the few hard samples near the waypoint through the
  kernel's scalar helper), advancing only the still-active robots (the active set is compacted every
  sample).
- :func:`run_solve_ivp`: SciPy ``solve_ivp`` (RK45) sample-and-hold: one call per robot
  per sample, integrating ``[x, y, theta, s, int |e| dt]`` under the held control with a
  terminal event at ``|p| = eps``. Default tolerances ``rtol = 1e-8``, ``atol = 1e-11``,
  which keep every output within about 1e-6 of a much tighter solve (``T``, ``s``,
  ``m_s``, ``m_d`` to ~1e-10, the kinked ``int |e| dt`` to ~1e-6, about as close as
  etnav's quadrature; rtol 1e-6 leaves 5e-4 there).

Only the built-in event trigger (``decide_event``: send when ``W_held >= alpha W_now``)
and ``stop="crossing"`` are implemented; that is what the benchmark measures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

import etnav

try:  # the layout of issue 9
    from etnav.engine import arcs as _arcs
    from etnav.engine import heading as _heading
    from etnav.engine import kernel as _kernel
    from etnav.engine import step as _step
    from etnav.laws.efimov_math import heading_error
except ImportError:  # a 0.1.1 source tree (benchmarks/ab.py runs both): one flat module
    from etnav import _kernel, heading_error

    _arcs = _heading = _step = _kernel

F = NDArray[np.float64]

PI = math.pi
TWO_PI = 2.0 * math.pi
_EPS = 2.220446049250313e-16

__all__ = ["Outcome", "Workload", "run_etnav", "run_numpy", "run_solve_ivp", "workload"]


# --- the workload ---------------------------------------------------------------------


@dataclass(frozen=True)
class Workload:
    """N independent runs, every parameter an (N,) float64 array (``X0`` is (N, 3))."""

    X0: F
    k1: F
    k2: F
    eta: F
    u1max: F
    u2max: F
    eps: F
    h: F
    t_max: F
    alpha: F
    gamma: F

    def __len__(self) -> int:
        return int(self.X0.shape[0])

    def subset(self, idx: Any) -> Workload:
        """The runs ``idx`` (a slice or an index array)."""
        return Workload(**{k: np.ascontiguousarray(v[idx]) for k, v in self.__dict__.items()})


def workload(n: int, seed: int = 0) -> Workload:
    """Paper-like runs: distance U(0.5, 5) m, heading error +-U(5, 175) deg, ``k1 = 6``,
    ``k2 = U(1, 3) k2_min``, ``eta = U(1, 2) eta_min`` (Section V's ratio ranges),
    default limits (0.5 m/s, 1.65 rad/s), ``eps = 0.1`` m, event trigger ``alpha = 1``,
    ``gamma = 1`` at 5 Hz, default time limit."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.5, 5.0, n)
    e = np.deg2rad(rng.uniform(5.0, 175.0, n)) * rng.choice([-1.0, 1.0], n)
    lim = etnav.Limits()
    g = etnav.Gains.from_ratios(6.0, rng.uniform(1.0, 3.0, n), rng.uniform(1.0, 2.0, n), lim)
    X0 = etnav.initial_pose(d, e)

    def full(v: Any) -> F:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(v, np.float64), (n,)))

    return Workload(
        X0=X0, k1=full(g.k1), k2=full(g.k2), eta=full(g.eta), u1max=full(lim.u1max),
        u2max=full(lim.u2max), eps=full(0.1), h=full(0.2),
        t_max=etnav.default_t_max(d, lim.u1max), alpha=full(1.0), gamma=full(1.0),
    )


# --- results --------------------------------------------------------------------------


@dataclass(frozen=True)
class Outcome:
    """Per-run results of one implementation; metrics as :func:`etnav.simulate` defines
    them (``m_s = s / (T u1max)``, ``m_d = s / |p(T) - p(0)|``, ``m_h = int|e| / |e(0)|``).
    ``n_ticks`` counts the samples each run used (its robot-samples)."""

    status: NDArray[np.int8]
    T: F
    s: F
    ih: F
    e_init: F
    final: F
    updates: NDArray[np.int64]
    n_ticks: NDArray[np.int64]
    x0: F
    u1max: F
    hard_samples: int = 0  # run_numpy: samples integrated by the kernel's scalar helper

    @property
    def m_s(self) -> F:
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.s / (self.T * self.u1max)

    @property
    def m_d(self) -> F:
        d = np.hypot(self.final[:, 0] - self.x0[:, 0], self.final[:, 1] - self.x0[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.s / d

    @property
    def m_h(self) -> F:
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.ih / self.e_init

    @property
    def robot_samples(self) -> int:
        return int(self.n_ticks.sum())


def run_etnav(w: Workload) -> Outcome:
    """The engine under test: :func:`etnav.simulate` (event-triggered, metrics on)."""
    r = etnav.simulate(
        w.X0, gains=etnav.Gains(k1=w.k1, k2=w.k2, eta=w.eta),
        limits=etnav.Limits(u1max=w.u1max, u2max=w.u2max),
        trigger=etnav.EventTriggered(alpha=w.alpha, gamma=w.gamma, rate_hz=1.0 / w.h),
        eps=w.eps, t_max=w.t_max,
    )
    e0 = np.abs(heading_error(w.X0))
    return Outcome(
        status=r.status, T=r.T, s=r.s, ih=r.m_h * e0, e_init=e0, final=r.final,
        updates=r.updates, n_ticks=r.n_ticks, x0=w.X0, u1max=w.u1max,
    )


# --- NumPy: the engine's loop, vectorised over the active robots -----------------------


def _wrap(a: F) -> F:
    return a - TWO_PI * np.floor((a + PI) * (1.0 / TWO_PI))  # as the kernel


def _arc_point(x: F, y: F, c: F, s: F, u1: F, u2: F, tau: Any) -> tuple[F, F, F, F]:
    """Vectorised :func:`etnav.engine.arcs.arc_point` (half-angle form)."""
    hb = 0.5 * u2 * tau
    sb = np.sin(hb)
    cb = np.cos(hb)
    nz = hb != 0.0
    sinc = np.divide(sb, hb, out=np.ones_like(hb), where=nz)
    cm = c * cb - s * sb
    sm = s * cb + c * sb
    L = u1 * tau * sinc
    return x + L * cm, y + L * sm, cm * cb - sm * sb, sm * cb + cm * sb


def _root_in(x: F, y: F, c: F, s: F, u1: F, u2: F, lo: F, hi: F, eps2: F) -> F:
    """Vectorised :func:`etnav.engine.arcs._root_in` (Illinois with bisection every 8th)."""
    lo = lo.copy()
    hi = hi.copy()
    px, py, _, _ = _arc_point(x, y, c, s, u1, u2, lo)
    flo = px * px + py * py - eps2
    px, py, _, _ = _arc_point(x, y, c, s, u1, u2, hi)
    fhi = px * px + py * py - eps2
    side = np.zeros(lo.shape, np.int8)
    live = np.ones(lo.shape, bool)
    for it in range(200):
        live &= ~(hi - lo <= 4.0 * _EPS * np.maximum(hi, 1e-300))
        if not live.any():
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            m = hi - fhi * (hi - lo) / (fhi - flo)
        bis = (flo == fhi) | ~((lo < m) & (m < hi)) | (it % 8 == 7)
        m = np.where(bis, 0.5 * (lo + hi), m)
        px, py, _, _ = _arc_point(x, y, c, s, u1, u2, m)
        fm = px * px + py * py - eps2
        inside = live & (fm <= 0.0)
        outside = live & ~(fm <= 0.0)
        flo = np.where(inside & (side == -1), 0.5 * flo, flo)
        fhi = np.where(outside & (side == 1), 0.5 * fhi, fhi)
        hi = np.where(inside, m, hi)
        fhi = np.where(inside, fm, fhi)
        lo = np.where(outside, m, lo)
        flo = np.where(outside, fm, flo)
        side = np.where(inside, -1, np.where(outside, 1, side)).astype(np.int8)
    return hi


def _first_entry(x: F, y: F, c: F, s: F, u1: F, u2: F, h: F, eps2: F) -> F:
    """Vectorised :func:`etnav.engine.arcs.first_entry`: earliest ``tau`` in ``(0, h]`` with
    ``|p(tau)| <= eps``, ``-1`` where none."""
    npieces = np.maximum(1, np.ceil(np.abs(u2) * h / (0.5 * PI))).astype(np.int64)
    dt = h / npieces
    out = np.full(x.shape, -1.0)
    todo = np.ones(x.shape, bool)
    t0 = np.zeros(x.shape)
    for j in range(int(npieces.max(initial=0))):
        todo &= j < npieces
        if not todo.any():
            break
        t1 = t0 + dt
        px, py, ce, se = _arc_point(x, y, c, s, u1, u2, t1)
        hit = todo & (px * px + py * py <= eps2)
        qx, qy, c0, s0 = _arc_point(x, y, c, s, u1, u2, t0)
        dip = todo & ~hit & (u1 * (qx * c0 + qy * s0) < 0.0) & (u1 * (px * ce + py * se) > 0.0)
        hi = t1.copy()
        if dip.any():  # bisect d|p|^2/dtau = 0 for the closest point of the piece
            lo_d = t0.copy()
            hi_d = t1.copy()
            go = dip.copy()
            for _it in range(100):
                m = 0.5 * (lo_d + hi_d)
                go &= ~((m <= lo_d) | (m >= hi_d))
                if not go.any():
                    break
                mx, my, mc, ms = _arc_point(x, y, c, s, u1, u2, m)
                neg = u1 * (mx * mc + my * ms) < 0.0
                lo_d = np.where(go & neg, m, lo_d)
                hi_d = np.where(go & ~neg, m, hi_d)
            mx, my, _, _ = _arc_point(x, y, c, s, u1, u2, hi_d)
            dip &= mx * mx + my * my <= eps2
            hi = np.where(dip, hi_d, hi)
        found = hit | dip
        if found.any():
            f = np.flatnonzero(found)
            out[f] = _root_in(x[f], y[f], c[f], s[f], u1[f], u2[f], t0[f], hi[f], eps2[f])
            todo &= ~found
        t0 = t1
    return out


def _abs_quad_integral(e0: F, em: F, e1: F, tau: F) -> F:
    """Vectorised :func:`etnav.engine.heading.abs_quad_integral`."""
    c = 2.0 * (e1 - 2.0 * em + e0)
    a = (e1 - e0) - c
    r1 = np.full(e0.shape, 2.0)
    r2 = np.full(e0.shape, 2.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = (c == 0.0) & (a != 0.0)
        r1 = np.where(lin, -e0 / a, r1)
        disc = a * a - 4.0 * c * e0
        quad = (c != 0.0) & (disc >= 0.0)
        sq = np.sqrt(np.where(quad, disc, 0.0))
        qq = np.where(a >= 0.0, -0.5 * (a + sq), -0.5 * (a - sq))
        qnz = quad & (qq != 0.0)
        r1 = np.where(qnz, qq / c, np.where(quad, 0.0, r1))
        r2 = np.where(qnz, e0 / qq, r2)
    lo_r = np.minimum(r1, r2)
    hi_r = np.maximum(r1, r2)

    def prim(sv: F) -> F:
        return sv * (e0 + sv * (0.5 * a + sv * c / 3.0))

    total = np.zeros(e0.shape)
    s_prev = np.zeros(e0.shape)
    F_prev = np.zeros(e0.shape)
    use1 = (lo_r > 0.0) & (lo_r < 1.0)
    F1 = prim(lo_r)
    total = np.where(use1, np.abs(F1 - F_prev), total)
    s_prev = np.where(use1, lo_r, s_prev)
    F_prev = np.where(use1, F1, F_prev)
    use2 = (hi_r > 0.0) & (hi_r < 1.0) & (hi_r > s_prev)
    F2 = prim(hi_r)
    total = np.where(use2, total + np.abs(F2 - F_prev), total)
    F_prev = np.where(use2, F2, F_prev)
    total = total + np.abs(prim(np.ones(e0.shape)) - F_prev)
    out = tau * total
    lo = np.minimum(np.minimum(e0, em), e1)
    hi = np.maximum(np.maximum(e0, em), e1)
    bad = (lo < -PI) | (hi >= PI)
    if bad.any():  # nodes leave [-pi, pi): composite Simpson of |wrap(q)| on 64 panels
        b = np.flatnonzero(bad)
        n = 64
        sj = np.arange(n + 1) / n
        wj = np.where(np.arange(n + 1) % 2 == 1, 4.0, 2.0)
        wj[0] = wj[-1] = 1.0
        vals = np.abs(_wrap(e0[b, None] + sj * (a[b, None] + sj * c[b, None])))
        acc = np.zeros(b.size)
        for j in range(n + 1):  # same summation order as the kernel
            acc += wj[j] * vals[:, j]
        out[b] = tau[b] * acc / (3.0 * n)
    return out


def _quintic_abs_integral(f0: F, fm: F, f1: F, d0: F, dm: F, d1: F) -> F:
    """Vectorised :func:`etnav.engine.heading._quintic_abs_integral`: ``int_0^1 |p|`` for the
    quintic Hermite interpolant, sign changes bracketed on 4 panels and refined by
    safeguarded Newton, then integrated exactly piece by piece."""
    c0 = f0
    c1 = d0
    c2 = -6.0 * d0 - d1 - 8.0 * dm - 23.0 * f0 + 7.0 * f1 + 16.0 * fm
    c3 = 13.0 * d0 + 5.0 * d1 + 32.0 * dm + 66.0 * f0 - 34.0 * f1 - 32.0 * fm
    c4 = -12.0 * d0 - 8.0 * d1 - 40.0 * dm - 68.0 * f0 + 52.0 * f1 + 16.0 * fm
    c5 = 4.0 * d0 + 4.0 * d1 + 16.0 * dm + 24.0 * f0 - 24.0 * f1
    total = np.zeros(f0.shape)
    P_prev = np.zeros(f0.shape)
    v_prev = c0
    n = 4
    for j in range(1, n + 1):
        sj = j / n
        vj = c0 + sj * (c1 + sj * (c2 + sj * (c3 + sj * (c4 + sj * c5))))
        sc = np.flatnonzero(((v_prev < 0.0) & (0.0 < vj)) | ((vj < 0.0) & (0.0 < v_prev)))
        if sc.size:
            a0, a1, a2, a3, a4, a5 = c0[sc], c1[sc], c2[sc], c3[sc], c4[sc], c5[sc]
            lo = np.full(sc.size, (j - 1) / n)
            hi = np.full(sc.size, sj)
            flo = v_prev[sc]
            r = 0.5 * (lo + hi)
            live = np.ones(sc.size, bool)
            for _ in range(60):
                fr = a0 + r * (a1 + r * (a2 + r * (a3 + r * (a4 + r * a5))))
                live &= fr != 0.0
                if not live.any():
                    break
                same = (fr < 0.0) == (flo < 0.0)
                lo = np.where(live & same, r, lo)
                flo = np.where(live & same, fr, flo)
                hi = np.where(live & ~same, r, hi)
                dr = a1 + r * (2.0 * a2 + r * (3.0 * a3 + r * (4.0 * a4 + r * 5.0 * a5)))
                with np.errstate(divide="ignore", invalid="ignore"):
                    rn = np.where(dr != 0.0, r - fr / dr, 0.5 * (lo + hi))
                rn = np.where((lo < rn) & (rn < hi), rn, 0.5 * (lo + hi))
                conv = np.abs(rn - r) <= 4.0 * _EPS
                r = np.where(live, rn, r)
                live &= ~conv
            Pr = r * (a0 + r * (a1 / 2 + r * (a2 / 3 + r * (a3 / 4 + r * (a4 / 5 + r * a5 / 6)))))
            total[sc] += np.abs(Pr - P_prev[sc])
            P_prev[sc] = Pr
        v_prev = vj
    P1 = c0 + c1 / 2 + c2 / 3 + c3 / 4 + c4 / 5 + c5 / 6
    return total + np.abs(P1 - P_prev)


def _sample_heading(x: F, y: F, th: F, c: F, s: F, q: F, r2: F, e0: F, u1: F, u2: F,
                    tau: F) -> tuple[F, F, F, F, F, F, F, int]:
    """Vectorised :func:`etnav.engine.heading.sample_heading`: the arc's end and the sample's
    ``int |e| dt``: the quintic Hermite through ``e`` and ``e'`` at 0, tau/2, tau,
    integrated exactly with its kinks (the kink-exact quadratic where ``|e| < E_SMALL``).

    Two kinds of rare sample go run by run through the kernel's compiled scalar code,
    since they do not vectorise: those close to the waypoint (cut into pieces by
    :func:`etnav.engine.heading.near_heading`) and those where ``e`` may cross ``+-pi``
    (:func:`etnav.engine.heading._quintic_abs_integral` with its three levels). The last value
    returned is the number of such samples.
    """
    xm, ym, cm, sm = _arc_point(x, y, c, s, u1, u2, 0.5 * tau)
    xe, ye, ce, se = _arc_point(x, y, c, s, u1, u2, tau)
    the = _wrap(th + u2 * tau)
    # as the kernel: where theta_d turns by a small angle over the sample, e changes by
    # u2 tau less that angle (arctan of the cross over the dot product); else atan2
    with np.errstate(divide="ignore", invalid="ignore"):
        crs_m, dot_m = x * ym - y * xm, x * xm + y * ym
        crs_e, dot_e = x * ye - y * xe, x * xe + y * ye
        sm_m = (dot_m > 0.0) & (np.abs(crs_m) <= _arcs.SMALL_ANGLE * dot_m)
        sm_e = (dot_e > 0.0) & (np.abs(crs_e) <= _arcs.SMALL_ANGLE * dot_e)
        em = np.where(sm_m, e0 + 0.5 * u2 * tau - np.arctan(crs_m / dot_m),
                      e0 + _wrap(_wrap(th + 0.5 * u2 * tau - np.arctan2(-ym, -xm)) - e0))
        ee_s = e0 + u2 * tau - np.arctan(crs_e / dot_e)
    ee_w = np.where(sm_e, _wrap(ee_s), _wrap(the - np.arctan2(-ye, -xe)))
    ee = np.where(sm_e, ee_s, em + _wrap(ee_w - em))
    emax = np.maximum(np.maximum(np.abs(e0), np.abs(em)), np.abs(ee))
    small = emax < _heading.E_SMALL
    ih = np.empty(x.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        r2m = xm * xm + ym * ym
        r2e = xe * xe + ye * ye
        r0 = u2 - np.where(r2 > 0.0, u1 * q / r2, 0.0)
        rm = u2 - np.where(r2m > 0.0, u1 * (xm * sm - ym * cm) / r2m, 0.0)
        re = u2 - np.where(r2e > 0.0, u1 * (xe * se - ye * ce) / r2e, 0.0)
    step = u1 * tau
    p0 = x * c + y * s
    along = np.where(u1 > 0.0, -p0, p0)
    sig = np.minimum(np.maximum(along, 0.0), np.abs(step))
    r2min = np.minimum(np.minimum(r2 - 2.0 * sig * along + sig * sig, r2m), r2e)
    near = ~small & (step * step > _heading.NEAR2 * r2min)
    d0, dm, d1 = tau * r0, tau * rm, tau * re
    half_d = 0.5 * np.maximum(np.maximum(np.abs(d0), np.abs(dm)), np.abs(d1))
    wraps = ~small & ~near & (emax + half_d >= PI)
    R = np.flatnonzero(~small & ~near & ~wraps)
    ih[R] = tau[R] * _quintic_abs_integral(e0[R], em[R], ee[R], d0[R], dm[R], d1[R])
    if small.any():
        ih[small] = _abs_quad_integral(e0[small], em[small], ee[small], tau[small])
    for i in np.flatnonzero(near):
        ih[i] = _heading.near_heading(x[i], y[i], c[i], s[i], u1[i], u2[i], tau[i], e0[i],
                                     r0[i], re[i], r2min[i])
    for i in np.flatnonzero(wraps):
        ih[i] = tau[i] * _heading._quintic_abs_integral(e0[i], em[i], ee[i], d0[i], dm[i], d1[i])
    return ih, ee_w, xe, ye, the, ce, se, int(near.sum() + wraps.sum())


# rows of the compacted state matrix
_ROWS = ("x", "y", "th", "cos", "sin", "e", "u1h", "u2h", "t_last", "nup", "s", "ih", "k1",
         "k2", "eta", "u1max", "u2max", "eps", "h", "kmax", "alpha", "gamma", "idx")
_R = {name: i for i, name in enumerate(_ROWS)}


def _numpy_block(w: Workload) -> Outcome:
    n = len(w)
    X0 = w.X0
    status = np.full(n, _kernel.TIME_LIMIT, np.int8)
    T = np.zeros(n)
    s_out = np.zeros(n)
    ih_out = np.zeros(n)
    final = np.empty((n, 3))
    updates = np.zeros(n, np.int64)
    n_ticks = np.zeros(n, np.int64)
    th0 = _wrap(X0[:, 2])
    e0 = _wrap(th0 - np.arctan2(-X0[:, 1], -X0[:, 0]))
    S = np.zeros((len(_ROWS), n))
    S[_R["x"]], S[_R["y"]], S[_R["th"]], S[_R["e"]] = X0[:, 0], X0[:, 1], th0, e0
    S[_R["cos"]], S[_R["sin"]] = np.cos(th0), np.sin(th0)
    for name in ("k1", "k2", "eta", "u1max", "u2max", "eps", "h", "alpha", "gamma"):
        S[_R[name]] = getattr(w, name)
    S[_R["kmax"]] = np.ceil(w.t_max / w.h - 1e-9)
    S[_R["idx"]] = np.arange(n)
    S[_R["t_last"]] = np.nan
    r2 = X0[:, 0] ** 2 + X0[:, 1] ** 2

    def finish(sel: NDArray[np.bool_], t: F, k: int, st: int) -> None:
        i = S[_R["idx"], sel].astype(np.int64)
        status[i] = st
        T[i] = t[sel]
        s_out[i] = S[_R["s"], sel]
        ih_out[i] = S[_R["ih"], sel]
        final[i, 0] = S[_R["x"], sel]
        final[i, 1] = S[_R["y"], sel]
        final[i, 2] = S[_R["th"], sel]
        updates[i] = S[_R["nup"], sel].astype(np.int64)
        n_ticks[i] = k

    now = r2 <= w.eps**2
    finish(now, np.zeros(n), 0, _kernel.CONVERGED)
    k0 = S[_R["kmax"]] <= 0
    finish(k0 & ~now, np.zeros(n), 0, _kernel.TIME_LIMIT)
    keep = ~(now | k0)
    S = S[:, keep]
    r2 = r2[keep]
    k = 0
    n_hard = 0
    while S.shape[1]:
        x, y, th, e = S[_R["x"]], S[_R["y"]], S[_R["th"]], S[_R["e"]]
        h = S[_R["h"]]
        u1max, u2max = S[_R["u1max"]], S[_R["u2max"]]
        c, s = S[_R["cos"]], S[_R["sin"]]  # carried along the arcs, as in the kernel
        p = x * c + y * s
        q = x * s - y * c
        # control (5) at the tick
        u1n = -np.exp(-S[_R["eta"]] * e * e) * u1max * np.clip(S[_R["k1"]] * p, -1.0, 1.0)
        pos = r2 > 0.0
        one = np.where(pos, r2, 1.0)
        thd_n = np.where(pos, u1n * q / one, 0.0)
        u2n = -u2max * np.clip(S[_R["k2"]] * e - thd_n / u2max, -1.0, 1.0)
        t = k * h
        if k == 0:
            send = np.ones(x.shape, bool)
        else:  # event trigger (9): W(X, U(t_k)) >= alpha W(X, U(t))
            u1h, u2h = S[_R["u1h"]], S[_R["u2h"]]
            ge = 2.0 * S[_R["gamma"]] * e
            Wh = 2.0 * u1h * p + ge * (u2h - np.where(pos, u1h * q / one, 0.0))
            Wn = 2.0 * u1n * p + ge * (u2n - thd_n)
            send = Wh >= S[_R["alpha"]] * Wn
        S[_R["t_last"]] = np.where(send, t, S[_R["t_last"]])
        S[_R["nup"]] += send
        S[_R["u1h"]] = u1h = np.where(send, u1n, S[_R["u1h"]])
        S[_R["u2h"]] = u2h = np.where(send, u2n, S[_R["u2h"]])
        # stop detection: first entry into the eps circle, only where the arc can reach it
        eps = S[_R["eps"]]
        tau = np.full(x.shape, -1.0)
        reach = eps + np.abs(u1h) * h
        cand = np.flatnonzero(r2 <= reach * reach)
        if cand.size:
            tau[cand] = _first_entry(
                x[cand], y[cand], c[cand], s[cand], u1h[cand], u2h[cand], h[cand],
                eps[cand] ** 2,
            )
        hit = tau >= 0.0
        tau_s = np.where(hit, tau, h)
        # the arc's end and int |e| dt over the sample
        dih, ee_w, xe, ye, the, ce, se, nh = _sample_heading(x, y, th, c, s, q, r2, e, u1h,
                                                             u2h, tau_s)
        n_hard += nh
        S[_R["ih"]] += dih
        S[_R["s"]] += np.abs(u1h) * tau_s
        S[_R["x"]], S[_R["y"]], S[_R["th"]], S[_R["e"]] = xe, ye, the, ee_w
        S[_R["cos"]], S[_R["sin"]] = ce, se
        r2 = xe * xe + ye * ye
        k += 1
        finish(hit, t + tau, k, _kernel.CONVERGED)
        out = ~hit & (S[_R["kmax"]] <= k)
        finish(out, k * h, k, _kernel.TIME_LIMIT)
        keep = ~(hit | out)
        if not keep.all():
            S = S[:, keep]
            r2 = r2[keep]
    return Outcome(
        status=status, T=T, s=s_out, ih=ih_out, e_init=np.abs(e0), final=final,
        updates=updates, n_ticks=n_ticks, x0=X0, u1max=w.u1max, hard_samples=n_hard,
    )


def run_numpy(w: Workload) -> Outcome:
    """The engine's loop in plain NumPy, vectorised over robots.

    Every sample advances only the robots still running: finished ones are dropped from
    the state matrix (one fancy-index per sample), so like the engine they cost nothing
    once done. (Advancing the batch in cache-sized chunks of robots was measured and was
    not faster.)
    """
    return _numpy_block(w)


# --- SciPy solve_ivp sample-and-hold ----------------------------------------------------


def _rhs(t: float, z: F, u1: float, u2: float) -> list[float]:
    th = z[2]
    e = th - math.atan2(-z[1], -z[0])
    e = e - TWO_PI * math.floor((e + PI) / TWO_PI)
    return [u1 * math.cos(th), u1 * math.sin(th), u2, abs(u1), abs(e)]


def run_solve_ivp(w: Workload, rtol: float = 1e-8, atol: float = 1e-11) -> Outcome:
    """Sample-and-hold with SciPy ``solve_ivp`` (RK45): at every tick the control (5)
    and the trigger (9) in scalar Python, then one ``solve_ivp`` call over the sample
    for ``[x, y, theta, s, int |e| dt]`` with a terminal event at ``|p| = eps``."""
    n = len(w)
    status = np.full(n, _kernel.TIME_LIMIT, np.int8)
    T, s_out, ih_out, e_init = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    final = np.empty((n, 3))
    updates = np.zeros(n, np.int64)
    n_ticks = np.zeros(n, np.int64)
    for i in range(n):
        x, y, th = (float(v) for v in w.X0[i])
        th = th - TWO_PI * math.floor((th + PI) / TWO_PI)
        k1, k2, eta = float(w.k1[i]), float(w.k2[i]), float(w.eta[i])
        u1max, u2max, h = float(w.u1max[i]), float(w.u2max[i]), float(w.h[i])
        alpha, gamma = float(w.alpha[i]), float(w.gamma[i])
        eps2 = float(w.eps[i]) ** 2
        kmax = math.ceil(float(w.t_max[i]) / h - 1e-9)

        def circle(t: float, z: F, *_: Any, eps2: float = eps2) -> float:
            return float(z[0] * z[0] + z[1] * z[1] - eps2)

        circle.terminal = True  # type: ignore[attr-defined]
        circle.direction = -1  # type: ignore[attr-defined]
        e = _arcs.wrap(th - math.atan2(-y, -x))
        e_init[i] = abs(e)
        t = s_acc = ih = 0.0
        u1h = u2h = 0.0
        nup = 0
        k = 0
        st = _kernel.TIME_LIMIT
        if x * x + y * y <= eps2:
            st = _kernel.CONVERGED
        while st != _kernel.CONVERGED and k < kmax:
            c, s = math.cos(th), math.sin(th)
            p, q = x * c + y * s, x * s - y * c
            r2 = x * x + y * y
            u1n, u2n = _step.control(p, q, e, r2, k1, k2, eta, u1max, u2max)
            if k == 0 or _step.lyap_W(u1h, u2h, p, q, e, r2, gamma) >= alpha * _step.lyap_W(
                u1n, u2n, p, q, e, r2, gamma
            ):
                nup += 1
                u1h, u2h = u1n, u2n
            sol = solve_ivp(
                _rhs, (0.0, h), [x, y, th, 0.0, 0.0], method="RK45", args=(u1h, u2h),
                events=circle, rtol=rtol, atol=atol,
            )
            hit = sol.t_events[0].size > 0
            z = sol.y_events[0][0] if hit else sol.y[:, -1]
            x, y, th = float(z[0]), float(z[1]), _arcs.wrap(float(z[2]))
            s_acc += float(z[3])
            ih += float(z[4])
            e = _arcs.wrap(th - math.atan2(-y, -x))
            if hit:
                t = k * h + float(sol.t_events[0][0])
                st = _kernel.CONVERGED
            else:
                t = (k + 1) * h
            k += 1
        status[i], T[i], s_out[i], ih_out[i] = st, t, s_acc, ih
        final[i] = (x, y, th)
        updates[i] = nup
        n_ticks[i] = k
    return Outcome(
        status=status, T=T, s=s_out, ih=ih_out, e_init=e_init, final=final, updates=updates,
        n_ticks=n_ticks, x0=w.X0, u1max=w.u1max,
    )
