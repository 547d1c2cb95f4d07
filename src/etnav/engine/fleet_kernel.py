"""The compiled fleet engine (Numba): robots, supervisor and network, tick by tick.

Time is ticks ``t_k = k h``. One call of :func:`advance` runs ticks ``k_start`` to
``k_end - 1``; for each tick a parallel loop over robots does, per robot ``i``:

1. **robot**: move over the sample ``[t_{k-1}, t_k)`` on exact arcs, split at every
   command arrival and at the watchdog's firing time (piecewise sample-and-hold), with
   the same scalar step (:func:`etnav.engine.kernel.advance_arc`: stop search, arc and the
   ``m_h`` rule) and the same order of floating-point operations as
   :func:`etnav.engine.kernel.run_batch`, so that a perfect network reproduces it bit for bit;
   leave a waypoint the moment the arc enters its radius;
2. **uplink**: send the state report of ``t_k`` (lossy, late);
3. **supervisor**: take the newest report that has arrived, compute the law's command
   in the frame of the report's waypoint and ask the trigger (forced on the first report
   of each leg): the same inlined :func:`etnav.engine.step.decision` as the single-robot
   engine; or send a keepalive; a command is one message;
4. **downlink** (unlimited capacity): draw the command's fate (loss, delay, duplicate,
   reorder) and put it in the robot's inbox with its arrival time.

With a finite capacity step 4 runs after the loop, serially, in a deterministic order
(FIFO queue, new commands in robot order starting at ``k mod N``;
:func:`etnav.engine.fleet_channel.channel_tick`). Every random number is a counter-based
Philox draw of ``(seed, robot, tick, slot)`` made where it is used
(:mod:`etnav.engine.fleet_network`), so the result depends neither on the number of
threads nor on the chunking of the ticks; only the slots of the features the network has
are drawn (:func:`draw_map`). Every rule is documented in ``docs/fleet.md``.

The helpers that take arrays and run per robot and tick are inlined by Numba
(``inline="always"``): a call that passes arrays updates their reference counts, atomic
operations on counters both threads share, and that was a third of a lossy 1,000-robot
run (``docs/performance.md``). It costs ~12 s more in the first, uncached compilation.
"""

from __future__ import annotations

import math
import types
from typing import Any

import numba as nb
import numpy as np

from .arcs import arc_point, wrap
from .fleet_avoid import progress, snapshot
from .fleet_channel import channel_tick
from .fleet_network import _ge_step, _message_draws, _tick_draws, _transmit
from .fleet_robot import advance_robot, advance_robot_staged
from .fleet_schedule import schedule_leg
from .fleet_stages import keep_up, observe, record_estimate
from .fleet_state import (
    COMPLETED,
    FLAG_RETIRED,
    FLAG_SENT,
    FLAG_WATCHDOG,
    L_BAD,
    L_DELAY,
    L_JIT,
    L_PBG,
    L_PGB,
    L_REO,
    L_REOD,
    LKA,
    LREP,
    LS,
    LUPD,
    M_KIND,
    M_LEG,
    M_ROBOT,
    M_SEQ,
    M_U1,
    M_U2,
    MSG_COMMAND,
    MSG_KEEPALIVE,
    MSG_NONE,
    MSG_REPAIR,
    N_CAP,
    N_DISCARD,
    N_NKA,
    N_POLICY,
    N_PREDICT,
    N_QLIM,
    N_REPAIR,
    NET_DOWN,
    NET_UP,
    Q_TICKS,
    RGEDN,
    RGEUP,
    RLASTK,
    RLEG,
    RRETIRED,
    RS,
    RSTATUS,
    RT,
    RTH,
    RU1,
    RU2,
    RUNNING,
    RWDSINCE,
    RWDSTOP,
    RWDTIME,
    RX,
    RY,
    SC,
    SDONE,
    SE,
    SHAS,
    SKLASTTX,
    SLEG,
    SLEGEVAL,
    SMIET,
    SNEW,
    SNKA,
    SNREP,
    SNUP,
    SS,
    SSEQ,
    STFIRST,
    STH,
    STHL,
    STLAST,
    STREP,
    SU1H,
    SU1R,
    SU2H,
    SU2R,
    SX,
    SXL,
    SY,
    SYL,
    TIME_LIMIT,
)
from .fleet_uplink import _send_report, _take_report
from .jit import CACHE, LOOP, borrowed
from .step import book_send, decision


@nb.njit(cache=CACHE, inline="always")
def _rec_velocity(rec_X, i, k, rs_f):
    """With a 7-column record (``rec_X[..., 3:5]``): the velocity the robot holds at
    tick ``k`` (the one its state report carries); columns 5:7 take the command the
    supervisor emits at that tick (NaN where it emits none)."""
    if rec_X.shape[2] >= 7:
        rec_X[i, k, 3] = rs_f[i, RU1]
        rec_X[i, k, 4] = rs_f[i, RU2]


@nb.njit(cache=CACHE, inline="always")
def _travelled(i, lg0, s0, rs_f, rs_i, leg_f):
    """The arc length (m) robot ``i`` drove over the sample just advanced, from leg
    ``lg0`` at path length ``s0`` into it: each leg's ``s`` sums ``|u1| dt`` of the
    applied input, so this is exact (the bound between ticks of
    :mod:`etnav.world.contacts` uses it instead of ``u1max h``)."""
    lg1 = rs_i[i, RLEG]
    if lg1 == lg0:
        return rs_f[i, RS] - s0
    d = leg_f[i, lg0, LS] - s0
    for lg in range(lg0 + 1, lg1):
        d += leg_f[i, lg, LS]
    return d + rs_f[i, RS]


def _robot_ticks(i0, i1, ka, kb, law_u, law_w, law_id, lawp, decide, decide_kind, k_start, k_end, h,
                 seed, dmap, u1max, u2max, tparams, tstate, kmax, wp, rad, pthru, nwp, netf, neti,
                 outages, rs_f, rs_i, inbox_f, inbox_i, inbox_n, sp_f, sp_i, rep_f, rep_i, out_f,
                 out_i, queue_f, queue_i, qstate, leg_f, leg_i, chan, sent, record, rec_X,
                 rec_flag, stg, sch, avd):
    """Ticks ``ka .. kb - 1`` of robots ``i0 .. i1 - 1`` (steps 1-4 of the module doc): the
    body of :func:`advance`'s parallel loop as a real call, one per block of robots and
    chunk (or tick, with a finite capacity; a call per robot cost the fleet 10 %). Typed
    and lowered once, outside the parallel passes, which on the inlined body cost most of
    the first-use compile; the arrays are borrowed views (:func:`etnav.engine.jit.borrowed`),
    so the helpers inlined here update no reference count per tick."""
    (lawp, dmap, u1max, u2max, tparams, tstate, kmax, wp, rad, pthru, nwp, netf, neti, outages,
     rs_f, rs_i, inbox_f, inbox_i, inbox_n, sp_f, sp_i, rep_f, rep_i, out_f, out_i, queue_f,
     queue_i, qstate, leg_f, leg_i, chan, sent, rec_X, rec_flag) = (
        borrowed(lawp), borrowed(dmap), borrowed(u1max), borrowed(u2max), borrowed(tparams),
        borrowed(tstate), borrowed(kmax), borrowed(wp), borrowed(rad), borrowed(pthru),
        borrowed(nwp), borrowed(netf), borrowed(neti), borrowed(outages), borrowed(rs_f),
        borrowed(rs_i), borrowed(inbox_f), borrowed(inbox_i), borrowed(inbox_n), borrowed(sp_f),
        borrowed(sp_i), borrowed(rep_f), borrowed(rep_i), borrowed(out_f), borrowed(out_i),
        borrowed(queue_f), borrowed(queue_i), borrowed(qstate), borrowed(leg_f), borrowed(leg_i),
        borrowed(chan), borrowed(sent), borrowed(rec_X), borrowed(rec_flag))
    cap = neti[N_CAP]
    nka = neti[N_NKA]
    predict = neti[N_PREDICT]
    discard = neti[N_DISCARD]
    U = NET_UP
    D = NET_DOWN
    repair = neti[N_REPAIR]
    dmax = netf[D + L_DELAY] + netf[D + L_JIT] + (netf[D + L_REOD] if netf[D + L_REO] > 0.0
                                                  else 0.0)
    for i in range(i0, i1):
        # the robot's rows, once per chunk, not per tick (each view is a reference
        # count update, atomic between threads)
        lp_i = lawp[i]
        tp_i = tparams[i]
        ts_i = tstate[i]
        for k in range(ka, kb):
            t = k * h
            kd = k - k_start
            out_i[i, M_ROBOT] = MSG_NONE
            sent[i, kd] = 0
            if rs_i[i, RRETIRED] == 1:
                if record:
                    lg = rs_i[i, RLEG]
                    rec_X[i, k, 0] = rs_f[i, RX] + wp[i, lg, 0]
                    rec_X[i, k, 1] = rs_f[i, RY] + wp[i, lg, 1]
                    rec_X[i, k, 2] = rs_f[i, RTH]
                    _rec_velocity(rec_X, i, k, rs_f)
                    if rec_X.shape[2] >= 8:
                        rec_X[i, k, 7] = 0.0
                    rec_flag[i, k] = FLAG_RETIRED
                continue
            # 1. robot moves over the previous sample
            moved = 0.0
            if k > 0 and rs_i[i, RSTATUS] == RUNNING:
                lg0 = rs_i[i, RLEG]
                s0 = rs_f[i, RS]
                if stg is None:
                    advance_robot(i, k - 1, (k - 1) * h, h, wp, rad, pthru, nwp, netf,
                                  discard, rs_f, rs_i, inbox_f, inbox_i, inbox_n, leg_f, stg,
                                  u1max[i], u2max[i], avd)
                else:  # through the actuator (etnav.engine.fleet_stages)
                    advance_robot_staged(i, k - 1, (k - 1) * h, h, wp, rad, pthru, nwp,
                                         netf, discard, rs_f, rs_i, inbox_f, inbox_i,
                                         inbox_n, leg_f, stg, u1max[i], u2max[i], avd)
                if record:
                    moved = _travelled(i, lg0, s0, rs_f, rs_i, leg_f)
                if avd is not None and rs_i[i, RSTATUS] == RUNNING:
                    progress(i, k, rs_f[i, RX], rs_f[i, RY], rs_i[i, RLEG], avd)
            st = rs_i[i, RSTATUS]
            if st == RUNNING and k >= kmax[i]:
                st = TIME_LIMIT
                rs_i[i, RSTATUS] = TIME_LIMIT
                rs_f[i, RT] = t
                if rs_i[i, RWDSTOP] == 1:
                    rs_f[i, RWDTIME] += t - rs_f[i, RWDSINCE]
                    rs_i[i, RWDSTOP] = 0
            flag = 0
            if record:
                lg = rs_i[i, RLEG]
                rec_X[i, k, 0] = rs_f[i, RX] + wp[i, lg, 0]
                rec_X[i, k, 1] = rs_f[i, RY] + wp[i, lg, 1]
                rec_X[i, k, 2] = rs_f[i, RTH]
                _rec_velocity(rec_X, i, k, rs_f)
                if rec_X.shape[2] >= 8:
                    rec_X[i, k, 7] = moved
            if st == TIME_LIMIT or (st != RUNNING and k >= kmax[i]):
                rs_i[i, RRETIRED] = 1
                rs_i[i, RLASTK] = k
                if record:
                    rec_flag[i, k] = FLAG_RETIRED
                continue
            # 2. uplink: the state report of t_k
            # (a draw the network does not use is its neutral value, see _pick)
            uge, dge, ul, uj, ur = _tick_draws(seed, dmap, i, k)
            rs_i[i, RGEUP] = _ge_step(rs_i[i, RGEUP], uge, k, netf[U + L_PGB],
                                      netf[U + L_PBG], netf[U + L_BAD])
            rs_i[i, RGEDN] = _ge_step(rs_i[i, RGEDN], dge, k, netf[D + L_PGB],
                                      netf[D + L_PBG], netf[D + L_BAD])
            _send_report(i, k, t, st == COMPLETED, ul, uj, ur, netf, outages, rs_f, rs_i,
                         rep_f, rep_i)
            # 3. supervisor: newest report that has arrived
            if stg is not None:
                keep_up(i, k, h, stg)
            _take_report(i, t, rep_f, rep_i, sp_f, sp_i)
            if sp_i[i, SDONE] == 1:
                rs_i[i, RRETIRED] = 1
                rs_i[i, RLASTK] = k
                if record:
                    rec_flag[i, k] = FLAG_RETIRED
                continue
            kind = MSG_NONE
            fresh_rep = False
            if sp_i[i, SHAS] == 1 and sp_i[i, SNEW] == 1:
                sp_i[i, SNEW] = 0
                fresh_rep = True
                ok = True
                if stg is None:
                    x = sp_f[i, SX]
                    y = sp_f[i, SY]
                    th = sp_f[i, STH]
                    if predict == 1 and t > sp_f[i, STREP]:
                        tau = t - sp_f[i, STREP]
                        x, y, _, _ = arc_point(x, y, sp_f[i, SC], sp_f[i, SS], sp_f[i, SU1R],
                                               sp_f[i, SU2R], tau)
                        th = wrap(th + sp_f[i, SU2R] * tau)
                        c = math.cos(th)
                        s = math.sin(th)
                        e = wrap(th - math.atan2(-y, -x))
                    else:
                        # the robot's own cos, sin and heading error: same bits as computing
                        # them here from (x, y, th)
                        c = sp_f[i, SC]
                        s = sp_f[i, SS]
                        e = sp_f[i, SE]
                else:  # sensor and observer (etnav.engine.fleet_stages)
                    ok, x, y, th, c, s, e = observe(i, k, t, h, wp, predict, stg,
                                                    sp_f, sp_i)
                    if record and ok:
                        record_estimate(i, k, x, y, th, wp, stg, sp_i, rec_X)
                if ok:
                    r2 = x * x + y * y
                    leg = sp_i[i, SLEG]
                    forced = sp_i[i, SLEGEVAL] != leg
                    if forced:
                        sp_i[i, SLEGEVAL] = leg
                        if sch is not None:  # the leg's gains (engine.fleet_schedule)
                            schedule_leg(i, leg, x, y, e, u1max[i], u2max[i], lp_i, tp_i,
                                         sch)
                    send, u1n, u2n, xo, yo, tho = decision(
                        law_u, law_w, law_id, lp_i, decide, decide_kind, tp_i, ts_i,
                        forced, t, sp_f[i, STLAST], x, y, th, c, s, e, r2,
                        u1max[i], u2max[i], sp_f[i, SU1H], sp_f[i, SU2H], sp_f[i, SXL],
                        sp_f[i, SYL], sp_f[i, STHL],
                    )
                    if send:
                        nup, t_first, t_last, miet = book_send(
                            t, sp_i[i, SNUP], sp_f[i, STFIRST], sp_f[i, STLAST], sp_f[i, SMIET])
                        sp_i[i, SNUP] = nup
                        sp_f[i, STFIRST] = t_first
                        sp_f[i, STLAST] = t_last
                        sp_f[i, SMIET] = miet
                        sp_f[i, SU1H] = u1n
                        sp_f[i, SU2H] = u2n
                        sp_f[i, SXL] = xo
                        sp_f[i, SYL] = yo
                        sp_f[i, STHL] = tho
                        sp_i[i, SSEQ] += 1
                        leg_i[i, leg, LUPD] += 1
                        kind = MSG_COMMAND
            # repair: the report shows the robot not holding the last command although
            # that command had time to arrive (lost, or the watchdog stopped it)
            if (kind == MSG_NONE and repair == 1 and fresh_rep and sp_i[i, SNUP] > 0
                    and sp_i[i, SLEG] == sp_i[i, SLEGEVAL]
                    and (sp_f[i, SU1R] != sp_f[i, SU1H] or sp_f[i, SU2R] != sp_f[i, SU2H])
                    and sp_f[i, STREP] >= sp_i[i, SKLASTTX] * h + dmax):
                kind = MSG_REPAIR
                sp_i[i, SNREP] += 1
                leg_i[i, sp_i[i, SLEGEVAL], LREP] += 1
            if (kind == MSG_NONE and nka > 0 and sp_i[i, SNUP] > 0
                    and k - sp_i[i, SKLASTTX] >= nka):
                kind = MSG_KEEPALIVE
                sp_i[i, SNKA] += 1
                leg_i[i, sp_i[i, SLEGEVAL], LKA] += 1
            if kind != MSG_NONE:
                flag |= FLAG_SENT
                sent[i, kd] = 1
                sp_i[i, SKLASTTX] = k
                out_f[i, M_U1] = sp_f[i, SU1H]
                out_f[i, M_U2] = sp_f[i, SU2H]
                _message_draws(seed, dmap, i, k, out_f)
                out_i[i, M_ROBOT] = i
                out_i[i, M_SEQ] = sp_i[i, SSEQ]
                out_i[i, M_LEG] = sp_i[i, SLEGEVAL]
                out_i[i, M_KIND] = kind
                if record and rec_X.shape[2] >= 7:
                    rec_X[i, k, 5] = out_f[i, M_U1]
                    rec_X[i, k, 6] = out_f[i, M_U2]
                # 4. downlink with unlimited capacity: straight into the robot's inbox
                if cap == 0:
                    _transmit(i, t, out_f[i], out_i[i], netf, outages, rs_i, inbox_f, inbox_i,
                              inbox_n)
            if stg is not None:  # the command the supervisor holds after tick k
                hq = stg[1]
                hq[i, k % hq.shape[1], 0] = sp_f[i, SU1H]
                hq[i, k % hq.shape[1], 1] = sp_f[i, SU2H]
            if record:
                if rs_i[i, RWDSTOP] == 1:
                    flag |= FLAG_WATCHDOG
                rec_flag[i, k] = flag


#: Blocks of robots per parallel loop: enough for any thread count's static shares.
ROBOT_BLOCKS = 64

robot_ticks = nb.njit(cache=CACHE, forceinline=True, **LOOP)(_robot_ticks)
robot_ticks_uncached = nb.njit(**LOOP)(_robot_ticks)


def _advance(
    law_u, law_w, law_id, lawp, decide, decide_kind, k_start, k_end, h, seed, dmap,
    u1max, u2max, tparams, tstate, kmax,
    wp, rad, pthru, nwp,
    netf, neti, outages,
    rs_f, rs_i, inbox_f, inbox_i, inbox_n,
    sp_f, sp_i, rep_f, rep_i,
    out_f, out_i, queue_f, queue_i, qstate,
    leg_f, leg_i, chan, sent,
    record, rec_X, rec_flag, stg, sch, avd,
):
    """Run ticks ``k_start .. k_end - 1``; return the number of robots still active.

    The law (``law_u``, ``law_w``, ``law_id``, parameters ``lawp``) and the trigger
    (``decide``, ``decide_kind``, ``tparams``, state ``tstate``) are those of
    :func:`etnav.engine.kernel.run_batch`, and the supervisor's tick is the same inlined
    :func:`etnav.engine.step.decision`: ``None`` rules are the built-ins by id (cached
    :data:`advance`), user rules go through :data:`advance_uncached`.

    ``sent`` is an (N, k_end - k_start) int8 scratch array. ``seed`` (uint64) is the
    key of the network's Philox draws, ``dmap`` says which of the :data:`ND` slots are
    drawn (:func:`draw_map`; ``-1``: not drawn, the slot's neutral value). State arrays
    are updated in place (layouts: :mod:`etnav.engine.fleet_state`).

    ``stg`` is ``None`` (no stages: Numba compiles them away, the stage-free engine) or
    the sensor, actuator and observer arrays of :mod:`etnav.engine.fleet_stages`;
    ``sch`` likewise ``None`` (fixed gains) or the gain schedule of
    :mod:`etnav.engine.fleet_schedule`, looked up at the first report of each leg.
    """
    n = rs_f.shape[0]
    cap = neti[N_CAP]
    policy = neti[N_POLICY]
    qlim = neti[N_QLIM]
    active = 0
    # unlimited capacity: robots are independent, one robot per thread for the whole
    # chunk (no barrier per tick); otherwise (a finite capacity, or robots that sense each
    # other) one tick at a time, then the channel
    nouter = 1 if cap == 0 and avd is None else k_end - k_start
    # blocks of robots (results do not depend on them; not from get_num_threads(),
    # which would keep Numba from caching this function)
    nblk = min(n, ROBOT_BLOCKS)
    for kk in range(nouter):
        ka = k_start if nouter == 1 else k_start + kk
        kb = k_end if nouter == 1 else ka + 1
        if avd is not None:  # the poses the robots sense during this tick's sample
            snapshot(n, rs_f, rs_i, wp, avd)
        for b in nb.prange(nblk):
            # int64, not the parallel loop's uint64 index: one specialisation of the body.
            # Blocks of n // nblk or one more robots: with ceil(n / nblk) each, 1,000
            # robots gave the first thread's static half 512 of them, the second 488
            i0 = np.int64(b) * n // nblk
            i1 = (np.int64(b) + 1) * n // nblk
            robot_ticks(i0, i1, ka, kb, law_u, law_w, law_id, lawp, decide,
                        decide_kind, k_start, k_end, h, seed, dmap, u1max, u2max, tparams, tstate,
                        kmax, wp, rad, pthru, nwp, netf, neti, outages, rs_f, rs_i, inbox_f,
                        inbox_i, inbox_n, sp_f, sp_i, rep_f, rep_i, out_f, out_i, queue_f, queue_i,
                        qstate, leg_f, leg_i, chan, sent, record, rec_X, rec_flag, stg, sch,
                        avd)
        for k in range(ka, kb):
            # channel accounting and, with a finite capacity, admission (serial, deterministic)
            channel_tick(k, k - k_start, k * h, cap, policy, qlim, sent, out_f, out_i, queue_f,
                         queue_i, qstate, chan, sp_i, netf, outages, rs_i, inbox_f, inbox_i,
                         inbox_n)
        qstate[Q_TICKS] = kb
        active = 0
        for i in range(n):
            if rs_i[i, RRETIRED] == 0:
                active += 1
        if active == 0:
            if cap == 0:
                # robot-outer chunk: the ticks run are those of the last robot to retire
                last = k_start
                for i in range(n):
                    last = max(last, rs_i[i, RLASTK] + 1)
                qstate[Q_TICKS] = last
            return 0
    return active


advance = nb.njit(parallel=True, cache=CACHE, **LOOP)(_advance)
# user rules: the same loop over the uncached body (its global ``robot_ticks`` rebound)
_advance_u = types.FunctionType(_advance.__code__,
                                {**globals(), "robot_ticks": robot_ticks_uncached},
                                "_advance_uncached")
advance_uncached = nb.njit(parallel=True, **LOOP)(_advance_u)
# the same loop without Numba's parallel passes (``prange`` is ``range`` there): for small
# fleets, whose ticks are too short to share out; it compiles without the parallel
# lowering of the body (docs/performance.md, "Cold start")
# Its own name: Numba's disk cache finds a function by module, qualified name, first line
# and bytecode, not by its options, so under ``_advance``'s name the serial and the
# parallel loop would share one cache entry and the loop compiled first would be loaded
# for both (a fleet of 1,000 robots then ran the serial code on every core).
_advance_s = types.FunctionType(_advance.__code__, globals(), "_advance_serial")
_advance_s.__qualname__ = "_advance_serial"
advance_serial = nb.njit(cache=CACHE, **LOOP)(_advance_s)
advance_serial_uncached = nb.njit(**LOOP)(_advance_u)

#: Fleets of at most this many robots run :data:`advance_serial` (one thread): on two
#: cores the parallel loop saves about 1 ms a run there (``benchmarks/fleet_threads.py``)
#: and its first-use compile is 5-6 s longer. Results are the same bits either way.
SERIAL_MAX = 64


def kernel_for(n: int, builtin: bool) -> Any:
    """The compiled fleet loop for ``n`` robots: serial up to :data:`SERIAL_MAX` robots,
    parallel above; the cached one for built-in rules (``builtin``), else the uncached."""
    if n <= SERIAL_MAX:
        return advance_serial if builtin else advance_serial_uncached
    return advance if builtin else advance_uncached
