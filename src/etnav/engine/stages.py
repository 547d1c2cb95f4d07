"""Compiled stages between the robot and the supervisor (Numba): sensor, observer, actuator.

The single-robot engine (:mod:`etnav.engine.kernel`) runs them when it is given a stage
row ``sp`` per run (``None``: no stages; Numba then compiles them away and the engine is
the stage-free one, bit for bit). The row's columns are declared once here (:data:`COLUMNS`)
and filled by :func:`etnav.stages.stage_matrix` from the :class:`~etnav.stages.Sensor`,
:class:`~etnav.stages.Actuator` and :class:`~etnav.stages.Observer` objects.

Per tick ``t_k = k h``:

* **sensor**: ``z = X(t_k) + bias + noise`` (Gaussian, per axis), or no measurement (a
  dropout, probability ``p_drop``; never at ``k = 0``). Draws are counter-based
  (:mod:`etnav.engine.rng`, stream ``SENSOR``, slot 0 noise (three words, ziggurat
  normals), slot 1 dropout).
* **observer**: the estimate the law and the trigger see. ``none``: the latest
  measurement. ``predictor``: the latest measurement, dead-reckoned on the exact arc with
  the commands the robot applies (the supervisor knows them) to the current tick when
  the measurement dropped, then over the input delay to ``t_k + tau``, where the command
  decided now takes effect. ``ekf``: an extended Kalman filter (below), then the same
  prediction over the delay.
* **actuator**: the robot applies ``slip * u(t - tau) + d`` where ``u(t - tau)`` is the
  command held at ``t - tau`` (zero before the first one arrives) and ``d`` a uniform
  disturbance in ``[-d_max, d_max]`` per axis, drawn per tick and held over the sample
  (stream ``ACTUATOR``), so every piece of motion is an exact arc. With ``tau = a h + b``
  (``0 <= b < h``) a sample splits at ``t_k + b``: ``u`` of tick ``k - a - 1`` before,
  of tick ``k - a`` after.

**EKF.** State ``X = (x, y, theta)``; prediction over a piece of length ``L`` with the
applied command ``u`` (slip and disturbance unknown to it) on the exact arc, Jacobian
``F = I + [[0, 0, -dy], [0, 0, dx], [0, 0, 0]]`` (exact for the arc: ``(dx, dy)`` is the
piece's displacement), process noise from a velocity error held over the piece,
``Q = L^2 G diag(q_v^2, q_w^2) G^T`` with ``G = [[cos, 0], [sin, 0], [0, 1]]`` at the start;
measurement ``z = X + v``, ``R = diag(n_xy^2, n_xy^2, n_theta^2)`` (floored at 1e-12),
heading innovation wrapped; the update as three scalar ones in turn (``x``, ``y``,
``theta``: with ``H = I`` and a diagonal ``R`` the same posterior as the joint update),
each ``P <- P - P_i P_i^T / (P_ii + r_i)``; ``X_0 = z_0``, ``P_0 = R``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .arcs import atan_small, sincos_small, wrap, wrap_fast
from .heading import SMALL_ANGLE
from .jit import CACHE, LEAF
from .rng import ACTUATOR, SENSOR, block, normal, uniform

#: Columns of a run's stage row, in order (declared once; see :func:`etnav.stages.stage_matrix`).
COLUMNS = ("noise_xy", "noise_theta", "bias_x", "bias_y", "bias_theta", "p_drop",
           "dist_u1", "dist_u2", "slip_u1", "slip_u2", "delay_ticks", "delay_rest",
           "observer", "q_v", "q_w", "seed", "robot")
(NXY, NTH, BX, BY, BTH, PDROP, D1, D2, SL1, SL2, TAU_A, TAU_B, OBS, QV, QW, SEED,
 ROBOT) = range(len(COLUMNS))
#: Observer ids (the ``observer`` column).
OBS_NONE = 0
OBS_PREDICTOR = 1
OBS_EKF = 2

#: Floor of the measurement variances (a noise-free sensor still gives a finite gain).
R_FLOOR = 1e-12


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def sense(sp, k, x, y, th):
    """The measurement at tick ``k`` of the true pose: ``(zx, zy, zth, got)``; ``got`` is
    false for a dropout (no new measurement)."""
    seed = np.int64(sp[SEED])
    robot = np.int64(sp[ROBOT])
    zx = x + sp[BX]
    zy = y + sp[BY]
    zth = th + sp[BTH]
    if sp[NXY] > 0.0 or sp[NTH] > 0.0:
        w0, w1, w2, _ = block(seed, SENSOR, robot, k, 0)
        n0 = normal(w0, seed, SENSOR, robot, k, 0)
        n1 = normal(w1, seed, SENSOR, robot, k, 1)
        n2 = normal(w2, seed, SENSOR, robot, k, 2)
        zx += sp[NXY] * n0
        zy += sp[NXY] * n1
        zth += sp[NTH] * n2
    got = True
    if sp[PDROP] > 0.0 and k > 0:
        v0, _, _, _ = block(seed, SENSOR, robot, k, 1)
        got = uniform(v0) > sp[PDROP]
    return zx, zy, wrap(zth), got


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def disturbance(sp, k):
    """The additive velocity disturbance ``(d1, d2)`` held over sample ``k``."""
    if sp[D1] > 0.0 or sp[D2] > 0.0:
        w0, w1, _, _ = block(np.int64(sp[SEED]), ACTUATOR, np.int64(sp[ROBOT]), k, 0)
        return (sp[D1] * (2.0 * uniform(w0) - 1.0), sp[D2] * (2.0 * uniform(w1) - 1.0))
    return 0.0, 0.0


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def held_at(hist, j):
    """The command held after tick ``j``'s decision (zero before the first tick)."""
    if j < 0:
        return 0.0, 0.0
    m = j % hist.shape[0]
    return hist[m, 0], hist[m, 1]


# inlined (also into predict_delay and the self-triggered scheduler): a real call was
# slower per EKF tick (docs/performance.md, "Stages")
@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def arc_pose(x, y, th, c, s, e0, u1, u2, tau):
    """End of the exact arc: ``(x, y, theta, cos, sin, e)`` after ``tau`` under ``(u1,
    u2)``, by the same operations as :func:`etnav.engine.heading.sample_heading` (so a
    prediction with the true inputs lands on the robot's state bit for bit), without the
    heading integral."""
    hq = 0.25 * u2 * tau
    sq, cq = sincos_small(hq)
    sinc_q = sq / hq if hq != 0.0 else 1.0
    c1 = c * cq - s * sq
    s1 = s * cq + c * sq
    cm = c1 * cq - s1 * sq
    sm = s1 * cq + c1 * sq
    s2 = 2.0 * sq * cq
    c2 = (cq - sq) * (cq + sq)
    Le = u1 * tau * (sinc_q * cq)
    xe = x + Le * cm
    ye = y + Le * sm
    ce = cm * c2 - sm * s2
    se = sm * c2 + cm * s2
    g = 1.5 - 0.5 * (ce * ce + se * se)
    ce *= g
    se *= g
    the = wrap_fast(th + u2 * tau)
    crs = x * ye - y * xe
    dot = x * xe + y * ye
    if dot > 0.0 and abs(crs) <= SMALL_ANGLE * dot:
        ee_w = wrap_fast(e0 + u2 * tau - atan_small(crs / dot))
    else:
        ee_w = wrap_fast(the - math.atan2(-ye, -xe))
    return xe, ye, the, ce, se, ee_w


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def reframe(x0, y0, th0, c0, s0, e0, x, y, th):
    """``(cos theta, sin theta, e)`` of the pose ``(x, y, theta)`` from those of a nearby
    pose ``(x0, y0, theta0)`` (``c0, s0, e0``): rotated by the heading's change and the
    bearing's (short series, as :func:`arc_pose` does over an arc) when both are small,
    as a measurement or a filter's correction is, and by ``math`` otherwise. The libm
    ``cos``, ``sin`` and ``atan2`` were a fifth of a noisy sensor's cost per tick."""
    d = th - th0  # both wrapped: beyond SMALL_ANGLE (also across +-pi) libm takes over
    crs = x0 * y - y0 * x
    dot = x0 * x + y0 * y
    if abs(d) <= SMALL_ANGLE and dot > 0.0 and abs(crs) <= SMALL_ANGLE * dot:
        sd, cd = sincos_small(d)
        return (c0 * cd - s0 * sd, s0 * cd + c0 * sd,
                wrap_fast(e0 + d - atan_small(crs / dot)))
    return math.cos(th), math.sin(th), wrap(th - math.atan2(-y, -x))


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def applied(sp, u1, u2, d1, d2):
    """The velocities the robot applies for the command ``(u1, u2)``."""
    return sp[SL1] * u1 + d1, sp[SL2] * u2 + d2


# a real call (only with a delay)
@nb.njit(**LEAF)
def predict_delay(sp, hist, k, h, x, y, th, c, s, e):
    """Dead-reckon the estimate at ``t_k`` over the input delay to ``t_k + tau`` with the
    commands the robot will apply (the supervisor's own, nominal: no slip, no
    disturbance), on the same pieces as the robot's motion."""
    a = np.int64(sp[TAU_A])
    b = sp[TAU_B]
    # pieces: [t_k, t_k + b) under tick k-a-1's command, then per tick j = k-a .. k-1:
    # [.., + (h - b)) under j's and [.., + b) under j's (the next sample's first piece)
    # (a tick before the first one: no command yet, the robot stands still exactly)
    if b > 0.0 and k - a - 1 >= 0:
        u1, u2 = held_at(hist, k - a - 1)
        x, y, th, c, s, e = arc_pose(x, y, th, c, s, e, u1, u2, b)
    for j in range(max(k - a, 0), k):
        u1, u2 = held_at(hist, j)
        if b > 0.0:
            x, y, th, c, s, e = arc_pose(x, y, th, c, s, e, u1, u2, h - b)
            x, y, th, c, s, e = arc_pose(x, y, th, c, s, e, u1, u2, b)
        else:
            x, y, th, c, s, e = arc_pose(x, y, th, c, s, e, u1, u2, h)
    return x, y, th, c, s, e


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def ekf_predict(sp, P, x, y, th, c, s, e, u1, u2, L):
    """EKF time update over a piece of length ``L`` under ``(u1, u2)``; ``P`` (3, 3) in place."""
    xe, ye, the, ce, se, ee = arc_pose(x, y, th, c, s, e, u1, u2, L)
    dx = xe - x
    dy = ye - y
    # P <- F P F^T with F = I + [[0,0,-dy],[0,0,dx],[0,0,0]]
    p00 = P[0, 0] - 2.0 * dy * P[0, 2] + dy * dy * P[2, 2]
    p01 = P[0, 1] + dx * P[0, 2] - dy * P[1, 2] - dx * dy * P[2, 2]
    p11 = P[1, 1] + 2.0 * dx * P[1, 2] + dx * dx * P[2, 2]
    p02 = P[0, 2] - dy * P[2, 2]
    p12 = P[1, 2] + dx * P[2, 2]
    qv = sp[QV] * L
    qw = sp[QW] * L
    qv2 = qv * qv
    P[0, 0] = p00 + qv2 * c * c
    P[0, 1] = P[1, 0] = p01 + qv2 * c * s
    P[1, 1] = p11 + qv2 * s * s
    P[0, 2] = P[2, 0] = p02
    P[1, 2] = P[2, 1] = p12
    P[2, 2] = P[2, 2] + qw * qw
    return xe, ye, the, ce, se, ee


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _scalar_update(P, i, v, r):
    """One scalar measurement ``z_i = X_i + noise`` (variance ``r``, innovation ``v``):
    returns the state correction ``K v`` and updates ``P <- P - P_i P_i^T / (P_ii + r)``
    on its upper triangle, mirrored (so it stays symmetric)."""
    g = 1.0 / (P[i, i] + r)
    p0 = P[0, i]
    p1 = P[1, i]
    p2 = P[2, i]
    k0 = p0 * g
    k1 = p1 * g
    k2 = p2 * g
    P[0, 0] -= k0 * p0
    P[0, 1] = P[1, 0] = P[0, 1] - k0 * p1
    P[0, 2] = P[2, 0] = P[0, 2] - k0 * p2
    P[1, 1] -= k1 * p1
    P[1, 2] = P[2, 1] = P[1, 2] - k1 * p2
    P[2, 2] -= k2 * p2
    return k0 * v, k1 * v, k2 * v


# inlined: as a real call (an array and seven scalars in, three out) it was slower per
# EKF tick (docs/performance.md, "Stages")
@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def ekf_update(sp, P, x, y, th, zx, zy, zth):
    """EKF measurement update with ``z`` (``H = I``); ``P`` (3, 3) in place. Returns the
    corrected ``(x, y, theta)``. With ``H = I`` and a diagonal ``R`` the joint update
    equals three scalar ones in turn (``x``, ``y``, then ``theta``, whose innovation is
    wrapped), each with one division and no matrix inverse: a third of the joint
    update's arithmetic, which was a tenth of a tick."""
    r0 = max(sp[NXY] * sp[NXY], R_FLOOR)
    r2 = max(sp[NTH] * sp[NTH], R_FLOOR)
    d0, d1, d2 = _scalar_update(P, 0, zx - x, r0)
    x += d0
    y += d1
    th += d2
    d0, d1, d2 = _scalar_update(P, 1, zy - y, r0)
    x += d0
    y += d1
    th += d2
    d0, d1, d2 = _scalar_update(P, 2, wrap(zth - th), r2)
    return x + d0, y + d1, wrap(th + d2)
