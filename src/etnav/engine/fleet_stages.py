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
* **actuator**, on the robot (:func:`advance_robot_staged`): what the robot receives
  (commands, keepalives, the watchdog's stop) goes through a delay line and takes effect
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
from .fleet_avoid import A_ACT, filter_piece
from .fleet_belief import (
    A1MAX,
    A2MAX,
    AANY,
    AU1,
    AU2,
    DHEAD,
    DLEN,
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
from .fleet_network import _earliest
from .fleet_state import (
    COMPLETED,
    IARR,
    ILEG,
    ISEQ,
    IU1,
    IU2,
    LEINIT,
    LIH,
    LS,
    LT0,
    LT1,
    LX0,
    LX1,
    LY0,
    LY1,
    NET_WATCHDOG,
    NIF,
    NII,
    RARMED,
    RCOS,
    RE,
    RIH,
    RLEG,
    RNDELIV,
    RNIGN,
    RNTICKS,
    RS,
    RSEQ,
    RSIN,
    RSTATUS,
    RT,
    RTACC,
    RTH,
    RU1,
    RU1MAX,
    RU2,
    RU2MAX,
    RWDCOUNT,
    RWDSINCE,
    RWDSTOP,
    RWDTIME,
    RX,
    RY,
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
from .jit import CACHE, LEAF
from .kernel import advance_arc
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
    applied,
    arc_pose,
    disturbance,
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


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _push(dl, si, i, m, o, a, b, h, u1, u2):
    """Put a command received at offset ``o`` of sample ``m`` into the delay line: it
    takes effect at ``o + b`` into sample ``m + a`` (or the next one)."""
    cap = dl.shape[1]
    ln = si[i, DLEN]
    if ln == cap:  # never with the sizes simulate_fleet gives; keep the newest
        si[i, DHEAD] = (si[i, DHEAD] + 1) % cap
        ln -= 1
    slot = (si[i, DHEAD] + ln) % cap
    off = o + b
    tk = m + a
    if off >= h:
        off -= h
        tk += 1
    dl[i, slot, 0], dl[i, slot, 1], dl[i, slot, 2], dl[i, slot, 3] = tk, off, u1, u2
    si[i, DLEN] = ln + 1


@nb.njit(**LEAF)
def advance_robot_staged(i, m, t0, h, wp, rad, pthru, nwp, netf, discard, rs_f, rs_i,
                         inbox_f, inbox_i, inbox_n, leg_f, stg, u1max_i, u2max_i, avd):
    """Move robot ``i`` over sample ``m`` = ``[t0, t0 + h)`` through its actuator: the
    staged :func:`etnav.engine.fleet_robot._advance_robot` (see the module doc)."""
    rows = stg[0]
    sf = stg[2]
    si = stg[3]
    dl = stg[5]
    r = rows[i]
    x = rs_f[i, RX]
    y = rs_f[i, RY]
    th = rs_f[i, RTH]
    e = rs_f[i, RE]
    u1h = rs_f[i, RU1]  # the command the robot holds (what it reports)
    u2h = rs_f[i, RU2]
    au1 = sf[i, AU1]  # the command taking effect now (delayed)
    au2 = sf[i, AU2]
    a1max = sf[i, A1MAX]
    a2max = sf[i, A2MAX]
    s_leg = rs_f[i, RS]
    ih = rs_f[i, RIH]
    leg = rs_i[i, RLEG]
    rr = rad[i, leg]
    wd = netf[NET_WATCHDOG]
    ta = int(r[TAU_A])
    tb = r[TAU_B]
    d1, d2 = disturbance(r, m)
    cap = dl.shape[1]
    tau0 = 0.0
    c = rs_f[i, RCOS]
    s = rs_f[i, RSIN]
    first = True
    while True:
        nxt = _earliest(inbox_f, inbox_i, inbox_n, i, t0, h)
        while nxt >= 0 and inbox_f[i, nxt, IARR] - t0 <= tau0:
            arr = inbox_f[i, nxt, IARR]
            seq = inbox_i[i, nxt, ISEQ]
            if inbox_i[i, nxt, ILEG] == leg and (discard == 0 or seq >= rs_i[i, RSEQ]):
                u1h = inbox_f[i, nxt, IU1]
                u2h = inbox_f[i, nxt, IU2]
                rs_i[i, RSEQ] = seq
                rs_f[i, RTACC] = arr
                rs_i[i, RARMED] = 1
                rs_i[i, RNDELIV] += 1
                if rs_i[i, RWDSTOP] == 1:
                    rs_f[i, RWDTIME] += arr - rs_f[i, RWDSINCE]
                    rs_i[i, RWDSTOP] = 0
                if abs(u1h) > rs_f[i, RU1MAX]:
                    rs_f[i, RU1MAX] = abs(u1h)
                if abs(u2h) > rs_f[i, RU2MAX]:
                    rs_f[i, RU2MAX] = abs(u2h)
                _push(dl, si, i, m, tau0, ta, tb, h, u1h, u2h)
            else:
                rs_i[i, RNIGN] += 1
            last = inbox_n[i] - 1
            for f in range(NIF):
                inbox_f[i, nxt, f] = inbox_f[i, last, f]
            for f in range(NII):
                inbox_i[i, nxt, f] = inbox_i[i, last, f]
            inbox_n[i] = last
            nxt = _earliest(inbox_f, inbox_i, inbox_n, i, t0, h)
        if rs_i[i, RARMED] == 1 and rs_f[i, RTACC] + wd - t0 <= tau0:
            u1h = 0.0
            u2h = 0.0
            rs_i[i, RARMED] = 0
            rs_i[i, RWDSTOP] = 1
            rs_i[i, RWDCOUNT] += 1
            rs_f[i, RWDSINCE] = rs_f[i, RTACC] + wd
            _push(dl, si, i, m, tau0, ta, tb, h, 0.0, 0.0)
        # the actuator: commands whose delay has run out take effect
        while si[i, DLEN] > 0:
            hd = si[i, DHEAD]
            if dl[i, hd, 0] < m or (dl[i, hd, 0] == m and dl[i, hd, 1] <= tau0):
                au1 = dl[i, hd, 2]
                au2 = dl[i, hd, 3]
                si[i, AANY] = 1
                si[i, DHEAD] = (hd + 1) % cap
                si[i, DLEN] -= 1
            else:
                break
        nxt_off = h
        if nxt >= 0:
            a = inbox_f[i, nxt, IARR] - t0
            if a < nxt_off:
                nxt_off = a
        if rs_i[i, RARMED] == 1:
            fo = rs_f[i, RTACC] + wd - t0
            if fo < nxt_off:
                nxt_off = fo
        if si[i, DLEN] > 0:
            hd = si[i, DHEAD]
            if dl[i, hd, 0] == m and dl[i, hd, 1] < nxt_off:
                nxt_off = dl[i, hd, 1]
        if tau0 < tb < nxt_off:  # the single-robot engine's split, always
            nxt_off = tb
        L = nxt_off - tau0
        if L <= 0.0:
            tau0 = nxt_off
            if tau0 >= h:
                break
            continue
        f1, f2, act = au1, au2, False
        if avd is not None:  # the onboard safety filter, before the wheels
            f1, f2, act = filter_piece(i, m, first, x, y, c, s, au1, au2, u1max_i, u2max_i,
                                       wp, leg, avd)
            first = False
        a1, a2 = applied(r, f1, f2, d1, d2)
        a1max = max(a1max, abs(a1))
        a2max = max(a2max, abs(a2))
        if si[i, AANY] == 0 and a1 == 0.0 and a2 == 0.0:
            # no command has taken effect yet: the robot stands still, exactly
            ih += abs(e) * L
            tau0 = nxt_off
            if tau0 >= h:
                break
            continue
        tau, tau_s, dih, ee_w, xe, ye, the, c, s = advance_arc(
            x, y, th, c, s, x * s - y * c, x * x + y * y, e, a1, a2, L, rr, True
        )
        if act:
            avd[10][i, A_ACT] += tau_s
        ih += dih
        s_leg += abs(a1) * tau_s
        x = xe
        y = ye
        th = the
        e = ee_w
        if tau < 0.0:
            tau0 = nxt_off
            if tau0 >= h:
                break
            continue
        # entered the radius of waypoint `leg` (the time as the single-robot engine sums it)
        tc = t0 + tau0 + tau
        tau0 = tau0 + tau
        done = False
        while True:
            leg_f[i, leg, LT1] = tc
            leg_f[i, leg, LS] = s_leg
            leg_f[i, leg, LIH] = ih
            leg_f[i, leg, LX1] = x
            leg_f[i, leg, LY1] = y
            if leg == nwp[i] - 1:
                done = True
                break
            x = x + (wp[i, leg, 0] - wp[i, leg + 1, 0])
            y = y + (wp[i, leg, 1] - wp[i, leg + 1, 1])
            e = wrap(th - math.atan2(-y, -x))
            if pthru[i, leg] == 0:
                # a stop waypoint stops the robot at once (the delay line is emptied)
                u1h = 0.0
                u2h = 0.0
                au1 = 0.0
                au2 = 0.0
                si[i, DLEN] = 0
                rs_i[i, RARMED] = 0
            leg += 1
            rr = rad[i, leg]
            s_leg = 0.0
            ih = 0.0
            leg_f[i, leg, LT0] = tc
            leg_f[i, leg, LX0] = x
            leg_f[i, leg, LY0] = y
            leg_f[i, leg, LEINIT] = abs(e)
            if x * x + y * y > rr * rr:
                break
        if done:
            rs_i[i, RSTATUS] = COMPLETED
            rs_f[i, RT] = tc
            u1h = 0.0
            u2h = 0.0
            au1 = 0.0
            au2 = 0.0
            si[i, DLEN] = 0
            rs_i[i, RARMED] = 0
            if rs_i[i, RWDSTOP] == 1:
                rs_f[i, RWDTIME] += tc - rs_f[i, RWDSINCE]
                rs_i[i, RWDSTOP] = 0
            break
        if tau0 >= h:
            break
    rs_f[i, RX] = x
    rs_f[i, RY] = y
    rs_f[i, RTH] = th
    rs_f[i, RE] = e
    rs_f[i, RCOS] = c
    rs_f[i, RSIN] = s
    rs_f[i, RU1] = u1h
    rs_f[i, RU2] = u2h
    rs_f[i, RS] = s_leg
    rs_f[i, RIH] = ih
    rs_i[i, RLEG] = leg
    rs_i[i, RNTICKS] += 1
    sf[i, AU1] = au1
    sf[i, AU2] = au2
    sf[i, A1MAX] = a1max
    sf[i, A2MAX] = a2max
