"""The robot's side of a fleet tick (Numba), written once: :func:`advance_robot` moves
one robot over a sample, split at command arrivals and at the watchdog, on the same
exact arcs as the single-robot engine (:func:`etnav.engine.kernel.advance_arc`).

``stg`` is ``None`` (no stages: Numba compiles their branches away, and the tick is the
plain one, inlined into :func:`etnav.engine.fleet_kernel.advance`) or the stages' arrays
(:mod:`etnav.engine.fleet_stages`: the command received goes through the actuator's
delay line, slip and disturbance; :func:`advance_robot_staged`, the same body compiled as
a call). ``avd`` is ``None`` or the safety filter's arrays
(:mod:`etnav.engine.fleet_avoid`), which filter the command taking effect per piece.
Where the plain and the staged single-robot engines sum a time in another order, so
does this tick, so that each reproduces its engine bit for bit.
"""

from __future__ import annotations

import math
import types

import numba as nb

from .arcs import wrap
from .fleet_avoid import A_ACT, filter_piece
from .fleet_belief import A1MAX, A2MAX, AANY, AU1, AU2, DHEAD, DLEN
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
from .jit import CACHE, LEAF
from .kernel import advance_arc
from .stages import TAU_A, TAU_B, applied, disturbance


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _push(dl, si, i, m, o, a, b, h, u1, u2):  # pragma: no cover - compiled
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


def _tick(i, m, t0, h, wp, rad, pthru, nwp, netf, discard, rs_f, rs_i, inbox_f, inbox_i,
          inbox_n, leg_f, stg, u1max_i, u2max_i, avd):  # pragma: no cover - compiled
    """Move robot ``i`` over sample ``m`` = ``[t0, t0 + h)`` (see the module doc)."""
    x = rs_f[i, RX]
    y = rs_f[i, RY]
    th = rs_f[i, RTH]
    e = rs_f[i, RE]
    u1h = rs_f[i, RU1]  # the command the robot holds (what it reports)
    u2h = rs_f[i, RU2]
    if stg is not None:
        r = stg[0][i]
        sf = stg[2]
        si = stg[3]
        dl = stg[5]
        au1 = sf[i, AU1]  # the command taking effect now (delayed)
        au2 = sf[i, AU2]
        a1max = sf[i, A1MAX]
        a2max = sf[i, A2MAX]
        ta = int(r[TAU_A])
        tb = r[TAU_B]
        d1, d2 = disturbance(r, m)
        cap = dl.shape[1]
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
                if stg is not None:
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
        # watchdog
        if rs_i[i, RARMED] == 1 and rs_f[i, RTACC] + wd - t0 <= tau0:
            u1h = 0.0
            u2h = 0.0
            rs_i[i, RARMED] = 0
            rs_i[i, RWDSTOP] = 1
            rs_i[i, RWDCOUNT] += 1
            rs_f[i, RWDSINCE] = rs_f[i, RTACC] + wd
            if stg is not None:
                _push(dl, si, i, m, tau0, ta, tb, h, 0.0, 0.0)
        if stg is not None:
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
        if stg is not None:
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
        if stg is None:  # the command taking effect: the one held, or the delayed one
            c1 = u1h
            c2 = u2h
        else:
            c1 = au1
            c2 = au2
        a1 = c1
        a2 = c2
        act = False
        if avd is not None:  # the onboard safety filter, in the world frame
            a1, a2, act = filter_piece(i, m, first, x, y, c, s, c1, c2, u1max_i, u2max_i,
                                       wp, leg, avd)
            first = False
        if stg is not None:  # slip and disturbance, after the filter
            a1, a2 = applied(r, a1, a2, d1, d2)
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
        # entered the radius of waypoint `leg`, at the time as each single-robot engine
        # sums it
        if stg is None:
            tau0 = tau0 + tau
            tc = t0 + tau0
        else:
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
                rs_i[i, RARMED] = 0
                if stg is not None:
                    au1 = 0.0
                    au2 = 0.0
                    si[i, DLEN] = 0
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
            if stg is not None:
                au1 = 0.0
                au2 = 0.0
                si[i, DLEN] = 0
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
    if stg is not None:
        sf[i, AU1] = au1
        sf[i, AU2] = au2
        sf[i, A1MAX] = a1max
        sf[i, A2MAX] = a2max


#: The plain tick (``stg=None``), inlined into the fleet kernel: a call that passes arrays
#: updates their reference counts (``docs/performance.md``).
advance_robot = nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")(_tick)
#: The staged tick, the same body compiled as a call (its compile time stays its own),
#: under its own name: Numba's disk cache keys a function by name and line, and two
#: dispatchers of one function would share (and overwrite) one cache entry.
_tick_staged = types.FunctionType(_tick.__code__, globals(), "_tick_staged")
_tick_staged.__qualname__ = "_tick_staged"
advance_robot_staged = nb.njit(**LEAF)(_tick_staged)
