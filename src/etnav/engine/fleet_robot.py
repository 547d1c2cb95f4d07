"""The robot's side of a fleet tick (Numba): :func:`_advance_robot` moves one robot over
a sample, split at command arrivals and at the watchdog, on the same exact arcs as the
single-robot engine (:func:`etnav.engine.kernel.advance_arc`). Inlined into
:func:`etnav.engine.fleet_kernel.advance`.
"""

from __future__ import annotations

import math

import numba as nb

from .arcs import wrap
from .fleet_avoid import A_ACT, filter_piece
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
)
from .jit import CACHE
from .kernel import advance_arc


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _advance_robot(i, t0, h, wp, rad, pthru, nwp, u1max_i, u2max_i, netf, discard,
                   rs_f, rs_i, inbox_f, inbox_i, inbox_n, leg_f, ks, avd):
    """Move robot ``i`` over the sample ``[t0, t0 + h)`` (see the module doc), sample
    ``ks``; ``avd``: ``None`` or the safety filter's arrays
    (:mod:`etnav.engine.fleet_avoid`), which filters the held command per piece."""
    x = rs_f[i, RX]
    y = rs_f[i, RY]
    th = rs_f[i, RTH]
    e = rs_f[i, RE]
    u1h = rs_f[i, RU1]
    u2h = rs_f[i, RU2]
    s_leg = rs_f[i, RS]
    ih = rs_f[i, RIH]
    leg = rs_i[i, RLEG]
    rr = rad[i, leg]
    eps2 = rr * rr
    wd = netf[NET_WATCHDOG]
    tau0 = 0.0
    # (cos th, sin th), carried along the arcs as the single-robot engine does
    c = rs_f[i, RCOS]
    s = rs_f[i, RSIN]
    first = True
    while True:
        # commands arriving at or before tau0, in arrival order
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
            else:
                rs_i[i, RNIGN] += 1
            last = inbox_n[i] - 1
            for f in range(NIF):
                inbox_f[i, nxt, f] = inbox_f[i, last, f]
            for f in range(NII):
                inbox_i[i, nxt, f] = inbox_i[i, last, f]
            inbox_n[i] = last
            nxt = _earliest(inbox_f, inbox_i, inbox_n, i, t0, h)
        # watchdog
        if rs_i[i, RARMED] == 1 and rs_f[i, RTACC] + wd - t0 <= tau0:
            u1h = 0.0
            u2h = 0.0
            rs_i[i, RARMED] = 0
            rs_i[i, RWDSTOP] = 1
            rs_i[i, RWDCOUNT] += 1
            rs_f[i, RWDSINCE] = rs_f[i, RTACC] + wd
        nxt_off = h
        if nxt >= 0:
            a = inbox_f[i, nxt, IARR] - t0
            if a < nxt_off:
                nxt_off = a
        if rs_i[i, RARMED] == 1:
            fo = rs_f[i, RTACC] + wd - t0
            if fo < nxt_off:
                nxt_off = fo
        L = nxt_off - tau0
        if L <= 0.0:
            tau0 = nxt_off
            if tau0 >= h:
                break
            continue
        u1a = u1h
        u2a = u2h
        act = False
        if avd is not None:  # the onboard safety filter, in the world frame
            u1a, u2a, act = filter_piece(i, ks, first, x, y, c, s, u1h, u2h, u1max_i,
                                         u2max_i, wp, leg, avd)
            first = False
        tau, tau_s, dih, ee_w, xe, ye, the, c, s = advance_arc(
            x, y, th, c, s, x * s - y * c, x * x + y * y, e, u1a, u2a, L, rr, True
        )
        if act:
            avd[10][i, A_ACT] += tau_s
        ih += dih
        s_leg += abs(u1a) * tau_s
        x = xe
        y = ye
        th = the
        e = ee_w
        if tau < 0.0:
            tau0 = nxt_off
            if tau0 >= h:
                break
            continue
        # entered the radius of waypoint `leg`
        tau0 = tau0 + tau
        tc = t0 + tau0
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
                u1h = 0.0
                u2h = 0.0
                rs_i[i, RARMED] = 0
            leg += 1
            rr = rad[i, leg]
            eps2 = rr * rr
            s_leg = 0.0
            ih = 0.0
            leg_f[i, leg, LT0] = tc
            leg_f[i, leg, LX0] = x
            leg_f[i, leg, LY0] = y
            leg_f[i, leg, LEINIT] = abs(e)
            if x * x + y * y > eps2:
                break
        if done:
            rs_i[i, RSTATUS] = COMPLETED
            rs_f[i, RT] = tc
            u1h = 0.0
            u2h = 0.0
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
