"""Gains scheduled per leg in the fleet engine (Numba): the compiled lookup of
:class:`etnav.laws.schedule.GainSchedule`.

At the supervisor's first report of a leg (``forced`` in
:func:`etnav.engine.fleet_kernel.advance`) :func:`schedule_leg` looks the leg's gains up
at the observed distance to the new waypoint and heading error, writes them into the
robot's law row (``k1, k2, eta`` and, when the trigger is scheduled too, the law's ``V``
weight ``gamma``) and trigger row (``alpha``), then the decision step runs with them.

The lookup is the formula of :meth:`GainSchedule.values <etnav.laws.schedule.GainSchedule.values>`
in the same operation order, so both give the same bits: the query clamped to the grid,
the cell ``i`` with ``g[i] <= v`` (the last such, at most ``n - 2``), the normalised
distance ``y = (v - g[i]) / (g[i + 1] - g[i])``, and ``v00 w00 + v01 w01 + v10 w10 + v11
w11`` summed left to right with ``w00 = (1 - y0)(1 - y1)``, ``w01 = (1 - y0) y1``, ``w10
= y0 (1 - y1)``, ``w11 = y0 y1`` (SciPy's ``RegularGridInterpolator`` ``"linear"``
order), then the projection guard onto (7)-(8) and ``alpha <= 1``.

``sch`` is the tuple ``(gd, gh, tab, opt, leg_g)``: the grid's distances (n_d,) m and
heading errors (n_h,) rad, the table (n_d, n_h, 5) of ``k1, k2, eta, alpha, gamma`` (NaN
``alpha``, ``gamma`` when untuned), ``opt`` (1,) int64 (``opt[0] = 1``: schedule the
trigger's ``alpha`` and the law's ``gamma``) and the (N, M, 7) record of each leg's
gains and of the distance and ``|e|`` they were looked up at (written here). The kernel
passes ``None`` without a schedule and Numba removes the branch: the schedule-free
engine is unchanged. Scalars only; the function is inlined (a real call would update the
arrays' reference counts, atomically) and runs once per leg, not per tick.

:meth:`GainSchedule.values <etnav.laws.schedule.GainSchedule.values>` and
:func:`etnav.laws.schedule.project` run this module's :func:`lookup_many` and
:func:`project_many`, and :func:`etnav.study.mission.run_missions` takes a leg's distance
and heading error from :func:`leg_starts`: one implementation for every caller, so that
a fleet and ``run_missions`` schedule the same bits on every CPU (NumPy's ``log`` and
``arctan2`` run SIMD kernels chosen by the CPU, whose last bit is not the C library's:
``docs/developer.md``, "Same bits across machines").
"""

from __future__ import annotations

import math

import numba as nb

from .arcs import wrap
from .jit import CACHE, LEAF

#: Relative margin inside the strict bounds (7)-(8) of a projected set (the same as
#: :data:`etnav.laws.schedule.MARGIN`, which is this constant).
MARGIN = 1e-9
#: Fields of the table's last axis.
K1, K2, ETA, ALPHA, GAMMA = 0, 1, 2, 3, 4
NFIELD = 5
#: Columns of the per-leg record: the fields, then the lookup's distance (m) and |e| (rad).
REC_D, REC_E, NREC = 5, 6, 7

_SQRT2 = math.sqrt(2.0)  # np.sqrt(2.0): both correctly rounded
_EXP_M1 = math.exp(-1.0)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def cell(g, v):
    """Clamp ``v`` to the axis ``g`` and return ``(i, y)``: the cell and the normalised
    distance in it (``np.searchsorted(g, v, "right") - 1`` clipped to ``[0, n - 2]``)."""
    n = g.shape[0]
    if v < g[0]:
        v = g[0]
    if v > g[n - 1]:
        v = g[n - 1]
    i = 0
    while i < n - 2 and g[i + 1] <= v:
        i += 1
    return i, (v - g[i]) / (g[i + 1] - g[i])


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def bilinear(tab, f, i, j, y0, y1):
    """Field ``f`` of the table at normalised ``(y0, y1)`` in cell ``(i, j)``."""
    w00 = (1.0 - y0) * (1.0 - y1)
    w01 = (1.0 - y0) * y1
    w10 = y0 * (1.0 - y1)
    w11 = y0 * y1
    return (tab[i, j, f] * w00 + tab[i, j + 1, f] * w01 + tab[i + 1, j, f] * w10
            + tab[i + 1, j + 1, f] * w11)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def project(k1, k2, eta, u1max, u2max):
    """``k2 <- max(k2, (1 + MARGIN) k2_min)``, then ``eta <- max(eta, (1 + MARGIN)
    eta_min)`` (:func:`etnav.laws.schedule.project`, same operations)."""
    km = _SQRT2 * k1 * u1max
    k2 = max(k2, (1.0 + MARGIN) * (km / u2max))
    kb = k2 + km / u2max
    r = k1 * u1max / u2max
    first = _EXP_M1 * (r * r)
    second = -(kb * kb) * math.log(u2max * kb / km)
    eta = max(eta, (1.0 + MARGIN) * max(first, second))
    return k1, k2, eta


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def lookup(gd, gh, tab, d, a, u1max, u2max):
    """The scheduled ``(k1, k2, eta, alpha, gamma)`` at distance ``d`` (m) and heading
    error ``a`` (rad, sign dropped), projected for ``(u1max, u2max)``."""
    i, y0 = cell(gd, d)
    j, y1 = cell(gh, abs(a))
    k1 = bilinear(tab, K1, i, j, y0, y1)
    k2 = bilinear(tab, K2, i, j, y0, y1)
    eta = bilinear(tab, ETA, i, j, y0, y1)
    alpha = min(bilinear(tab, ALPHA, i, j, y0, y1), 1.0)
    gamma = bilinear(tab, GAMMA, i, j, y0, y1)
    k1, k2, eta = project(k1, k2, eta, u1max, u2max)
    return k1, k2, eta, alpha, gamma


@nb.njit(**LEAF)
def lookup_many(gd, gh, tab, d, a, u1max, u2max, out):
    """:func:`lookup` for arrays ``d``, ``a``, ``u1max``, ``u2max`` (N,) into ``out``
    (N, 5): the kernel's formula, callable from Python (``GainSchedule.values``)."""
    for q in range(d.shape[0]):
        k1, k2, eta, alpha, gamma = lookup(gd, gh, tab, d[q], a[q], u1max[q], u2max[q])
        out[q, K1] = k1
        out[q, K2] = k2
        out[q, ETA] = eta
        out[q, ALPHA] = alpha
        out[q, GAMMA] = gamma


@nb.njit(**LEAF)
def project_many(k1, k2, eta, u1max, u2max, out):
    """:func:`project` for arrays (N,) into ``out`` (N, 3) (``schedule.project``)."""
    for q in range(k1.shape[0]):
        out[q, K1], out[q, K2], out[q, ETA] = project(k1[q], k2[q], eta[q], u1max[q],
                                                      u2max[q])


@nb.njit(**LEAF)
def leg_starts(X, d, e):
    """The distance ``d`` (m) and heading error ``e`` (rad, in ``[-pi, pi)``) of poses
    ``X`` (N, 3) relative to their waypoints, into ``d``, ``e`` (N,): the engines'
    ``hypot(x, y)`` and ``wrap(theta - atan2(-y, -x))``, the values a fleet looks a
    leg's gains up at (:func:`schedule_leg`)."""
    for q in range(X.shape[0]):
        x = X[q, 0]
        y = X[q, 1]
        d[q] = math.hypot(x, y)
        e[q] = wrap(X[q, 2] - math.atan2(-y, -x))


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def schedule_leg(i, leg, x, y, e, u1max, u2max, lp, tp, sch):
    """Robot ``i``'s gains for leg ``leg`` from the observed ``(x, y, e)`` relative to
    its waypoint: written into its law row ``lp`` (``[k1, k2, eta, gamma]``) and, when
    scheduled, trigger row ``tp`` (``alpha`` first), and recorded in ``sch[4]``."""
    d = math.hypot(x, y)
    k1, k2, eta, alpha, gamma = lookup(sch[0], sch[1], sch[2], d, e, u1max, u2max)
    lp[0] = k1
    lp[1] = k2
    lp[2] = eta
    rec = sch[4]
    rec[i, leg, K1] = k1
    rec[i, leg, K2] = k2
    rec[i, leg, ETA] = eta
    rec[i, leg, REC_D] = d
    rec[i, leg, REC_E] = abs(e)
    if sch[3][0] == 1:
        lp[3] = gamma
        tp[0] = alpha
        rec[i, leg, ALPHA] = alpha
        rec[i, leg, GAMMA] = gamma
