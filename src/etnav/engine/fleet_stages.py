"""The sensor, actuator and observer stages of a fleet (Numba), compiled only when used.

:func:`etnav.engine.fleet_kernel.advance` takes ``stg``: ``None`` (no stages; Numba
compiles this module's calls away) or the tuple built by
:func:`etnav.fleet.simulate.simulate_fleet` (layout below). The stages are the
single-robot engine's (:mod:`etnav.engine.stages`: the same stage rows and counter-based
draws of ``(seed, stream, robot, tick, slot)``), placed on the fleet:

* **sensor**, in the supervisor: the pose a state report of tick ``m`` carries becomes
  the measurement :func:`~etnav.engine.stages.sense` of tick ``m`` (noise, bias, or a
  dropout: the report arrives and carries no new measurement);
* **observer**, in the supervisor, per robot (:func:`observe`): the estimate is kept at
  the tick of the newest measurement; a report of tick ``m`` first dead-reckons it to
  ``m`` over each sample's pieces with the commands the robot most plausibly held
  (``hist``: :mod:`etnav.engine.fleet_belief`), then fuses the measurement; the law sees
  it carried on to the current tick (the report's age) and over the input delay. With
  ``"none"`` it is the newest measurement (``Network(predict=True)`` extrapolates it);
* **actuator**, on the robot (the robot tick of :mod:`etnav.engine.fleet_robot`, with
  these arrays): what the robot receives (commands, keepalives, the watchdog's stop)
  goes through a delay line and takes effect
  ``tau`` later (with ``avd``, through the onboard safety filter), as ``slip * u + d``,
  ``d`` drawn per sample. Events are (sample, offset) pairs, so that a command received
  at a tick takes effect exactly ``b`` into the sample ``a`` ticks later (``tau = a h +
  b``), the single-robot engine's split; a sample is always split at ``b``, as there.

On a perfect network this is the single-robot staged loop, operation for operation:
``tests/test_fleet_stages.py`` checks the fleet against :func:`etnav.simulate` bit for bit.

``stg = (rows, hist, sf, si, P, dl, cfg)``: ``rows`` (N, C) the stage rows
(:data:`etnav.engine.stages.COLUMNS`), ``hist`` (N, NH, 2) the supervisor's command after
each tick (the belief), ``sf`` (N, :data:`NSTF`), ``si`` (N, :data:`NSTI`) the per-robot
state, ``P`` (N, 3, 3) the EKF covariance, ``dl`` (N, ND, 4) the delay line of ``(sample,
offset, u1, u2)`` events (a FIFO ring), ``cfg`` int64 ``[G]``: the filter is at most
``G`` ticks behind (older reports cannot arrive).
"""

from __future__ import annotations

import math

import numba as nb

from .arcs import arc_point, wrap
from .fleet_belief import (
    DU1,
    DU2,
    EC,
    EE,
    ES,
    ETH,
    EX,
    EY,
    OINIT,
    OLEG,
    OTICK,
    believe,
    command_noise,
    correct,
)
from .fleet_belief import NSTF as NSTF
from .fleet_belief import NSTI as NSTI
from .fleet_state import (
    SC,
    SE,
    SKLASTTX,
    SLEG,
    SS,
    STH,
    STICK,
    STREP,
    SU1R,
    SU2R,
    SX,
    SY,
)
from .jit import LEAF
from .stages import (
    BTH,
    BX,
    BY,
    NTH,
    NXY,
    OBS,
    OBS_EKF,
    OBS_NONE,
    R_FLOOR,
    TAU_A,
    TAU_B,
    arc_pose,
    ekf_predict,
    ekf_update,
    held_at,
    predict_delay,
    reframe,
    sense,
)


@nb.njit(**LEAF)
def reckon(r, hist, Pi, j, h, with_p, x, y, th, c, s, e):
    """Carry the estimate from tick ``j - 1`` to ``j`` over the sample's pieces, as the
    single-robot engine does at tick ``j`` (``with_p``: the EKF's time update too)."""
    obs = int(r[OBS])
    ta = int(r[TAU_A])
    tb = r[TAU_B]
    for piece in range(2):
        if piece == 0:
            if tb <= 0.0:
                continue
            pu1, pu2 = held_at(hist, j - ta - 2)
            L = tb
        else:
            pu1, pu2 = held_at(hist, j - ta - 1)
            L = h - tb
        if obs == OBS_EKF:
            if with_p:
                x, y, th, c, s, e = ekf_predict(r, Pi, x, y, th, c, s, e, pu1, pu2, L)
            else:
                x, y, th, c, s, e = arc_pose(x, y, th, c, s, e, pu1, pu2, L)
        elif j - ta - 2 + piece >= 0:  # else: standing still
            x, y, th, c, s, e = arc_pose(x, y, th, c, s, e, pu1, pu2, L)
    return x, y, th, c, s, e


@nb.njit(**LEAF)
def keep_up(i, k, h, stg):
    """Move robot ``i``'s filter (prediction only) to ``k - G`` when it lags further: no
    report older than that can still arrive, and the command ring stays short."""
    rows = stg[0]
    hist = stg[1]
    sf = stg[2]
    si = stg[3]
    P = stg[4]
    cfg = stg[6]
    r = rows[i]
    if si[i, OINIT] == 0 or int(r[OBS]) == OBS_NONE:
        return
    target = k - cfg[0]
    if si[i, OTICK] >= target:
        return
    believe(hist[i], sf[i], si[i], target, -1)
    x, y, th, c, s, e = sf[i, EX], sf[i, EY], sf[i, ETH], sf[i, EC], sf[i, ES], sf[i, EE]
    for j in range(si[i, OTICK] + 1, target + 1):
        x, y, th, c, s, e = reckon(r, hist[i], P[i], j, h, True, x, y, th, c, s, e)
    si[i, OTICK] = target
    sf[i, EX], sf[i, EY], sf[i, ETH], sf[i, EC], sf[i, ES], sf[i, EE] = x, y, th, c, s, e


@nb.njit(**LEAF)
def observe(i, k, t, h, wp, predict, stg, sp_f, sp_i):
    """The supervisor's estimate of robot ``i`` at tick ``k`` from its newest report
    (module doc): ``(ok, x, y, theta, cos, sin, e)``; ``ok`` false while no measurement
    has arrived yet."""
    rows = stg[0]
    hist = stg[1]
    sf = stg[2]
    si = stg[3]
    P = stg[4]
    r = rows[i]
    hi = hist[i]
    Pi = P[i]
    obs = int(r[OBS])
    m = sp_i[i, STICK]
    leg = sp_i[i, SLEG]
    exact = (r[NXY] == 0.0 and r[NTH] == 0.0 and r[BX] == 0.0 and r[BY] == 0.0
             and r[BTH] == 0.0)
    zx, zy, zth, got = sense(r, m, sp_f[i, SX], sp_f[i, SY], sp_f[i, STH])
    if obs != OBS_NONE:
        believe(hi, sf[i], si[i], k, sp_i[i, SKLASTTX])
        correct(hi, sf[i], si[i], m, k, sp_f[i, SU1R], sp_f[i, SU2R])
    x, y, th, c, s, e = sf[i, EX], sf[i, EY], sf[i, ETH], sf[i, EC], sf[i, ES], sf[i, EE]
    if si[i, OINIT] == 0:
        if not got:
            return False, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0
        Pi[:, :] = 0.0
        Pi[0, 0] = Pi[1, 1] = max(r[NXY] * r[NXY], R_FLOOR)
        Pi[2, 2] = max(r[NTH] * r[NTH], R_FLOOR)
        si[i, OINIT] = 1
        si[i, OTICK] = m
        si[i, OLEG] = leg
        ekf_now = False
    else:
        if leg != si[i, OLEG]:
            # the robot passed waypoints: the estimate into the new waypoint's frame
            for lg in range(si[i, OLEG], leg):
                x = x + (wp[i, lg, 0] - wp[i, lg + 1, 0])
                y = y + (wp[i, lg, 1] - wp[i, lg + 1, 1])
            e = wrap(th - math.atan2(-y, -x))
            si[i, OLEG] = leg
        if obs != OBS_NONE:
            du1, du2 = sf[i, DU1], sf[i, DU2]
            for j in range(si[i, OTICK] + 1, m + 1):
                c0, s0 = c, s
                x, y, th, c, s, e = reckon(r, hi, Pi, j, h, True, x, y, th, c, s, e)
                if obs == OBS_EKF and (du1 != 0.0 or du2 != 0.0):
                    # the report contradicts the belief: the command's change is unknown
                    command_noise(Pi, c0, s0, du1, du2, h)
        if m > si[i, OTICK]:
            si[i, OTICK] = m
        ekf_now = obs == OBS_EKF
    if got:
        if ekf_now:
            nx, ny, nth = ekf_update(r, Pi, x, y, th, zx, zy, zth)
            c, s, e = reframe(x, y, th, c, s, e, nx, ny, nth)
            x, y, th = nx, ny, nth
        elif exact:  # the true state, with the robot's carried values
            x, y, th, c, s, e = (sp_f[i, SX], sp_f[i, SY], sp_f[i, STH], sp_f[i, SC],
                                 sp_f[i, SS], sp_f[i, SE])
        else:
            c, s, e = reframe(sp_f[i, SX], sp_f[i, SY], sp_f[i, STH], sp_f[i, SC],
                              sp_f[i, SS], sp_f[i, SE], zx, zy, zth)
            x, y, th = zx, zy, zth
    sf[i, EX], sf[i, EY], sf[i, ETH], sf[i, EC], sf[i, ES], sf[i, EE] = x, y, th, c, s, e
    if obs != OBS_NONE:
        # the report's age on the uplink, then the input delay (nominal commands)
        for j in range(si[i, OTICK] + 1, k + 1):
            x, y, th, c, s, e = reckon(r, hi, Pi, j, h, False, x, y, th, c, s, e)
        if r[TAU_A] > 0.0 or r[TAU_B] > 0.0:
            x, y, th, c, s, e = predict_delay(r, hi, k, h, x, y, th, c, s, e)
    elif predict == 1 and t > sp_f[i, STREP]:
        tau = t - sp_f[i, STREP]
        x, y, _, _ = arc_point(x, y, c, s, sp_f[i, SU1R], sp_f[i, SU2R], tau)
        th = wrap(th + sp_f[i, SU2R] * tau)
        c = math.cos(th)
        s = math.sin(th)
        e = wrap(th - math.atan2(-y, -x))
    return True, x, y, th, c, s, e


#: Record columns of the supervisor's estimate (world frame: x, y, theta) and of its
#: covariance (3 x 3, row-major), with stages (``fleet.simulate``: a 20-column record).
REC_EST, REC_COV, REC_STAGED = 8, 11, 20


@nb.njit(**LEAF)
def record_estimate(i, k, x, y, th, wp, stg, sp_i, rec_X):
    """Record the estimate ``(x, y, th)`` that :func:`observe` returned for robot ``i``
    at tick ``k`` (in its leg's waypoint frame) in the world frame, and its covariance:
    the EKF's (after its last correction), else the sensor's noise on the diagonal
    (``noise_xy^2``, ``noise_xy^2``, ``noise_theta^2``; zero for an exact sensor)."""
    if rec_X.shape[2] < REC_STAGED:
        return
    leg = sp_i[i, SLEG]
    rec_X[i, k, REC_EST] = x + wp[i, leg, 0]
    rec_X[i, k, REC_EST + 1] = y + wp[i, leg, 1]
    rec_X[i, k, REC_EST + 2] = th
    r = stg[0][i]
    P = stg[4][i]
    ekf = int(r[OBS]) == OBS_EKF
    for a in range(3):
        for b in range(3):
            rec_X[i, k, REC_COV + 3 * a + b] = P[a, b] if ekf else 0.0
    if not ekf:
        rec_X[i, k, REC_COV] = r[NXY] * r[NXY]
        rec_X[i, k, REC_COV + 4] = r[NXY] * r[NXY]
        rec_X[i, k, REC_COV + 8] = r[NTH] * r[NTH]
