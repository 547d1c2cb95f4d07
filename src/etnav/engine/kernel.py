"""The compiled sampled-data engine (Numba).

One robot per ``prange`` iteration; each robot runs its own loop over samples and
leaves it as soon as it stops, so finished robots cost nothing (see
``docs/performance.md``). The scalar formulas here are the same as the array
functions of :mod:`etnav.laws.efimov_math` and :mod:`etnav.model.unicycle`; ``tests/test_kernel.py``
checks them against each other and against a pure-Python reference engine.

Per sample of length ``h`` the engine:

1. computes the control law's command (5 by default) from the state at the tick and,
   for the trigger, the law's ``W`` (3) under the held and the fresh command;
2. asks the trigger's ``decide`` function whether to send the fresh command (steps 1-2
   are :func:`etnav.engine.step.decision`, inlined here and in the fleet engine);
3. moves the robot on the exact arc (half-angle form, no branch at ``u2 = 0``;
   :mod:`etnav.engine.arcs`);
4. looks for the first entry into the ``eps`` circle along the arc (a root of
   ``|p(tau)|^2 - eps^2``; an arc may enter and leave the circle within one sample);
5. accumulates ``s`` and the heading integral ``int |e| dt``: the quintic Hermite
   interpolant of ``e`` from its values and rates at the start, middle and end of the
   arc, integrated exactly with its kinks where ``e`` crosses 0 or ``+-pi``
   (:func:`etnav.engine.heading.sample_heading`).

The heading's ``(cos, sin)`` is carried from sample to sample by the arc's rotation
instead of being recomputed, and the arc's quarter-turn and the turn of ``theta_d``
over a sample use short series (:func:`~etnav.engine.arcs.sincos_small`,
:func:`~etnav.engine.arcs.atan_small`) where their
arguments are small, as they are away from the waypoint: the libm calls were most of a
sample's cost (``docs/performance.md``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from .arcs import first_entry, wrap
from .blocks import run_blocks
from .fleet_avoid import A_ACT, filter_piece, progress
from .heading import sample_heading
from .jit import CACHE, LOOP, borrowed
from .selftrig import schedule
from .stages import (
    BTH,
    BX,
    BY,
    D1,
    D2,
    NTH,
    NXY,
    OBS,
    OBS_EKF,
    OBS_NONE,
    R_FLOOR,
    SL1,
    SL2,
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
from .step import (
    DYNAMIC,
    EFIMOV,
    EVENT,
    PAPER_RULES,
    PERIODIC,
    RELATIVE,
    SELF,
    book_send,
    decide_event,
    decide_periodic,
    decide_self,
    decision,
    paper_decision,
)
from .trigger_rules import decide_dynamic, decide_relative

CONVERGED = 0
TIME_LIMIT = 1
INVALID_INPUT = 2
#: No progress towards the waypoint over the stall window (only with the default time
#: limit; see :func:`etnav.simulate`). New codes go after the existing ones: the fleet
#: engine imports these.
STALLED = 3


# inlined by Numba: as a real call (nine results) it cost the engine 20 %
@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def advance_arc(x, y, th, c, s, q, r2, e, u1, u2, L, eps, search):
    """Move over ``L`` seconds (a sample or a piece of one) under the held ``(u1, u2)``,
    stopping at the first entry into the ``eps`` circle when ``search`` (only arcs that
    can reach it are searched). Returns ``(tau, tau_s, *sample_heading(...))``: the
    entry time or ``-1.0``, the time moved, then :func:`sample_heading`'s results.
    Shared by both engines, which must stay bit-equal on a perfect network."""
    tau = -1.0
    if search:
        reach = eps + abs(u1) * L
        if r2 <= reach * reach:
            tau = first_entry(x, y, c, s, u1, u2, L, eps * eps)
    tau_s = L if tau < 0.0 else tau
    dih, ee_w, xe, ye, the, ce, se = sample_heading(x, y, th, c, s, q, r2, e, u1, u2, tau_s)
    return tau, tau_s, dih, ee_w, xe, ye, the, ce, se


def mixed_order(n: int) -> NDArray[np.int64]:
    """A fixed, well-mixed permutation of ``range(n)`` (multiplicative hashing), so
    that the engine's threads get balanced work whatever the order of the batch."""
    step = 2654435761 % max(n, 1) or 1
    while math.gcd(step, n) != 1:
        step += 1
    return (np.arange(n, dtype=np.int64) * step) % max(n, 1)


def _run_range(lo, hi, order, law_u, law_w, law_id, lawp, decide, kind, self_sched, X0,
    u1max, u2max, eps, h, t_max, stall_k, stall_shrink2, tparams, tstate, stop_at_tick,
    record, status, T, s_out, ih_out, e_init, final, updates, min_iet, first_send,
    last_send, n_ticks, rec_X, rec_U, rec_sent, sp, n_hist, u_app, rec_obs, wp, avd):
    """Runs ``order[lo:hi]`` of :func:`run_batch`, one after the other (each from its start
    to the ``eps`` circle, its time limit or a stall). A plain compiled loop, not a
    ``prange``: Numba's parallel passes over this body cost more first-use compile than
    the rest of it, so :func:`run_batch` spreads blocks over threads itself."""
    for j in range(lo, hi):
        i = order[j]
        x = X0[i, 0]
        y = X0[i, 1]
        th = wrap(X0[i, 2])
        hi_ = h[i]
        eps2 = eps[i] * eps[i]
        p_i = borrowed(tparams[i])
        s_i = borrowed(tstate[i])
        l_i = borrowed(lawp[i])
        u1m = u1max[i]
        u2m = u2max[i]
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
        xl = np.nan  # observation at the last send
        yl = np.nan
        thl = np.nan
        st = TIME_LIMIT
        kmax = math.ceil(t_max[i] / hi_ - 1e-9)  # an int64, as in Python
        r2 = x * x + y * y
        k = 0
        r2_mark = r2 * stall_shrink2
        k_mark = 0
        win = stall_k[i]
        c = math.cos(th)
        s = math.sin(th)
        if sp is not None:
            sp_i = borrowed(sp[i])
            # the run's scratch, passed to the per-tick helpers as borrowed views (see
            # jit.borrowed); the owners are written once more after the run's loop, which
            # keeps them alive until then
            hist_o = np.zeros((n_hist, 2))
            P_o = np.zeros((3, 3))
            hist = borrowed(hist_o)
            P = borrowed(P_o)
            obs_kind = int(sp_i[OBS])
            exact = (sp_i[NXY] == 0.0 and sp_i[NTH] == 0.0 and sp_i[BX] == 0.0
                     and sp_i[BY] == 0.0 and sp_i[BTH] == 0.0)
            delayed = sp_i[TAU_A] > 0.0 or sp_i[TAU_B] > 0.0
            plain_act = (not delayed and sp_i[D1] == 0.0 and sp_i[D2] == 0.0
                         and sp_i[SL1] == 1.0 and sp_i[SL2] == 1.0)
            ex = x
            ey = y
            eth = th
            ec = c
            es = s
            ee = e
            a1max = 0.0
            a2max = 0.0
        if r2 <= eps2:
            st = CONVERGED
        else:
            while k < kmax:
                q = x * s - y * c
                if sp is None:  # the supervisor observes the true state
                    ox, oy, oth, oc, os_, oe, or2 = x, y, th, c, s, e, r2
                else:
                    # sensor, then the observer's estimate at t_k (see engine.stages)
                    zx, zy, zth, got = sense(sp_i, k, x, y, th)
                    if k == 0:
                        P[0, 0] = P[1, 1] = max(sp_i[NXY] * sp_i[NXY], R_FLOOR)
                        P[2, 2] = max(sp_i[NTH] * sp_i[NTH], R_FLOOR)
                    elif obs_kind != OBS_NONE:
                        # dead-reckon the estimate over the last sample's pieces
                        ta = int(sp_i[TAU_A])
                        tb = sp_i[TAU_B]
                        for piece in range(2):
                            if piece == 0:
                                if tb <= 0.0:
                                    continue
                                pu1, pu2 = held_at(hist, k - ta - 2)
                                L = tb
                            elif delayed:
                                pu1, pu2 = held_at(hist, k - ta - 1)
                                L = hi_ - tb
                            else:  # tick k - 1's command, which the robot still holds
                                pu1, pu2 = u1h, u2h
                                L = hi_
                            if obs_kind == OBS_EKF:
                                ex, ey, eth, ec, es, ee = ekf_predict(
                                    sp_i, P, ex, ey, eth, ec, es, ee, pu1, pu2, L)
                            elif k - ta - 2 + piece >= 0:  # else: standing still
                                ex, ey, eth, ec, es, ee = arc_pose(
                                    ex, ey, eth, ec, es, ee, pu1, pu2, L)
                    if got:
                        if obs_kind == OBS_EKF and k > 0:
                            nx, ny, nth = ekf_update(sp_i, P, ex, ey, eth, zx, zy, zth)
                            ec, es, ee = reframe(ex, ey, eth, ec, es, ee, nx, ny, nth)
                            ex, ey, eth = nx, ny, nth
                        elif exact:  # the true state, with the engine's carried values
                            ex, ey, eth, ec, es, ee = x, y, th, c, s, e
                        else:
                            ec, es, ee = reframe(x, y, th, c, s, e, zx, zy, zth)
                            ex, ey, eth = zx, zy, zth
                    ox, oy, oth, oc, os_, oe = ex, ey, eth, ec, es, ee
                    if delayed and obs_kind != OBS_NONE:
                        ox, oy, oth, oc, os_, oe = predict_delay(sp_i, hist, k, hi_, ox, oy,
                                                                 oth, oc, os_, oe)
                    or2 = ox * ox + oy * oy
                # one inlined decision step for both branches (each copy costs compile
                # time); Numba prunes one of these two before it inlines
                if law_id is None:  # the paper's method alone (see run_batch)
                    send, u1n, u2n, xo, yo, tho = paper_decision(
                        law_u, law_w, law_id, l_i, decide, kind, p_i, s_i, k == 0, t, t_last,
                        ox, oy, oth, oc, os_, oe, or2, u1m, u2m, u1h, u2h, xl, yl, thl,
                    )
                else:
                    send, u1n, u2n, xo, yo, tho = decision(
                        law_u, law_w, law_id, l_i, decide, kind, p_i, s_i, k == 0, t, t_last,
                        ox, oy, oth, oc, os_, oe, or2, u1m, u2m, u1h, u2h, xl, yl, thl,
                    )
                if sp is not None:
                    if record:
                        ro = rec_obs[i, k]
                        ro[0] = ox
                        ro[1] = oy
                        ro[2] = oth
                        ro[3] = ex
                        ro[4] = ey
                        ro[5] = eth
                        ro[6] = P[0, 0]
                        ro[7] = P[0, 1]
                        ro[8] = P[0, 2]
                        ro[9] = P[1, 1]
                        ro[10] = P[1, 2]
                        ro[11] = P[2, 2]
                if send:
                    nup, t_first, t_last, miet = book_send(t, nup, t_first, t_last, miet)
                    u1h = u1n
                    u2h = u2n
                    xl = xo
                    yl = yo
                    thl = tho
                    # the self-triggered rule's scheduler: ``self_sched`` is None for every other
                    # rule, so Numba compiles it only where it is used
                    if self_sched is not None and decide is None and kind == SELF:
                        s_i[0] = schedule(law_u, law_w, law_id, l_i, p_i, k, hi_, kmax,
                                          eps[i], not stop_at_tick, xo, yo, tho, oc, os_, oe,
                                          u1h, u2h, u1m, u2m)
                if record:
                    rec_X[i, k, 0] = x
                    rec_X[i, k, 1] = y
                    rec_X[i, k, 2] = th
                    rec_U[i, k, 0] = u1h
                    rec_U[i, k, 1] = u2h
                    rec_sent[i, k] = send
                if sp is None or plain_act:
                    if sp is None:
                        a1 = u1h
                        a2 = u2h
                    else:
                        # no delay, slip or disturbance: one arc under the held command,
                        # applied as the general case below computes it (``1.0 u + 0.0``:
                        # a -0.0 held command is applied as +0.0 there too), without the
                        # ring of held commands (the observer takes u1h, u2h directly)
                        a1 = u1h + 0.0
                        a2 = u2h + 0.0
                        a1max = max(a1max, abs(a1))
                        a2max = max(a2max, abs(a2))
                    act = False
                    if avd is not None:  # the onboard safety filter (the fleet's)
                        a1, a2, act = filter_piece(i, k, True, x, y, c, s, a1, a2, u1m, u2m,
                                                   wp, 0, avd)
                    tau, tau_s, dih, ee_w, xe, ye, the, c, s = advance_arc(
                        x, y, th, c, s, q, r2, e, a1, a2, hi_, eps[i], not stop_at_tick
                    )
                    if act:
                        avd[10][i, A_ACT] += tau_s
                    ih += dih
                    s_acc += abs(a1) * tau_s
                    x = xe
                    y = ye
                    th = the
                    e = ee_w
                    r2 = x * x + y * y
                    t_in = 0.0
                else:
                    # the robot applies slip * u(t - tau) + d: one or two exact arcs
                    hist[k % n_hist, 0] = u1h
                    hist[k % n_hist, 1] = u2h
                    d1, d2 = disturbance(sp_i, k)
                    ta = int(sp_i[TAU_A])
                    tb = sp_i[TAU_B]
                    t_in = 0.0
                    tau = -1.0
                    for piece in range(2):
                        if piece == 0:
                            if tb <= 0.0:
                                continue
                            j = k - ta - 1
                            L = tb
                        else:
                            j = k - ta
                            L = hi_ - tb
                        pu1, pu2 = held_at(hist, j)
                        act = False
                        if avd is not None:  # the filter, then slip and disturbance
                            pu1, pu2, act = filter_piece(i, k, piece == 0 or tb <= 0.0, x, y,
                                                         c, s, pu1, pu2, u1m, u2m, wp, 0, avd)
                        a1, a2 = applied(sp_i, pu1, pu2, d1, d2)
                        a1max = max(a1max, abs(a1))
                        a2max = max(a2max, abs(a2))
                        if j < 0 and a1 == 0.0 and a2 == 0.0:
                            # no command yet: the robot stands still, exactly
                            ih += abs(e) * L
                            t_in += L
                            continue
                        tau, tau_s, dih, ee_w, xe, ye, the, c, s = advance_arc(
                            x, y, th, c, s, x * s - y * c, r2, e, a1, a2, L, eps[i],
                            not stop_at_tick
                        )
                        if act:
                            avd[10][i, A_ACT] += tau_s
                        ih += dih
                        s_acc += abs(a1) * tau_s
                        x = xe
                        y = ye
                        th = the
                        e = ee_w
                        r2 = x * x + y * y
                        if tau >= 0.0:
                            break
                        t_in += L
                k += 1
                if tau >= 0.0:
                    t = (k - 1) * hi_ + t_in + tau
                    st = CONVERGED
                    break
                t = k * hi_
                if stop_at_tick and r2 <= eps2:
                    st = CONVERGED
                    break
                if avd is not None:  # the filter's deadlock watch
                    progress(i, k, x, y, 0, avd)
                if r2 < r2_mark:
                    r2_mark = r2 * stall_shrink2
                    k_mark = k
                elif k - k_mark >= win:
                    st = STALLED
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
        if sp is not None:
            u_app[i, 0] = a1max
            u_app[i, 1] = a2max
            hist_o[0, 0] = P_o[0, 0] = 0.0  # owners alive up to here
        if record:
            rec_X[i, k, 0] = x
            rec_X[i, k, 1] = y
            rec_X[i, k, 2] = th


run_range = nb.njit(cache=CACHE, **LOOP)(_run_range)
# user rules: a dispatcher argument gives a type that no disk cache can reuse
run_range_uncached = nb.njit(**LOOP)(_run_range)


def paper_method(law_u: object, law_id: int, decide: object, kind: int) -> bool:
    """Whether :func:`run_batch` runs these rules (see there) in the loop's specialisation
    for the paper's method: its law (5) with a built-in rule of the (9) family
    (:data:`etnav.engine.step.PAPER_RULES`). That specialisation (``law_id`` passed as
    ``None``) compiles in about half the time, as it leaves the other rules out; the
    results are the same bits either way (``tests/test_paper_kernel.py``)."""
    return law_u is None and law_id == EFIMOV and decide is None and kind in PAPER_RULES


#: Blocks per thread: the threads take blocks from a queue, so a slow block (long runs)
#: does not hold the others up.
BLOCKS_PER_THREAD = 16


def run_batch(law_u, law_w, law_id, lawp, decide, kind, self_sched, order, X0, u1max, u2max,
    eps, h, t_max, stall_k, stall_shrink2, tparams, tstate, stop_at_tick, record, status, T,
    s_out, ih_out, e_init, final, updates, min_iet, first_send, last_send, n_ticks, rec_X,
    rec_U, rec_sent, sp, n_hist, u_app, rec_obs, wp=None, avd=None, *, builtin=True):
    """Advance every robot to the ``eps`` circle or its time limit (see module doc).

    ``order`` is a permutation of the runs: the threads take contiguous blocks of it,
    so a well-mixed order balances the load when the batch is sorted (a sweep's short
    runs first, long ones last). Results do not depend on it.

    ``law_u``/``law_w`` are a user law's compiled rules (or ``None`` for the built-in law
    ``law_id``), ``decide`` a user trigger's (or ``None`` for the built-in rule ``kind``),
    see :mod:`etnav.engine.step`. A dispatcher argument makes the kernel's type differ in every
    process, so Numba's on-disk cache could never be reused: the built-ins go through
    ``None`` (``builtin=True``: the cached :data:`run_range`), user rules through
    :data:`run_range_uncached` (compiled once per process). ``self_sched`` is ``None``
    unless the rule is the built-in self-triggered one (its scheduler is compiled only
    then).

    Threads: ``numba.get_num_threads()`` of them, the calling one included, each taking
    the next of ``BLOCKS_PER_THREAD`` blocks of ``order`` per thread
    (:func:`etnav.engine.blocks.run_blocks`); one thread (or one run) calls the compiled
    loop directly.

    Inputs are 1-D float64 arrays of length N (``X0`` is (N, 3), ``lawp`` (N, PL) the
    law's parameters, ``tparams`` (N, P) the trigger's, ``tstate`` (N, S) the trigger's
    state, updated in place); outputs are written in place. ``rec_*`` are written only
    when ``record`` is true and must then have room for ``ceil(max(t_max) / h) + 1``
    ticks.

    ``sp`` is ``None`` (no stages: Numba compiles them away) or the (N, C) stage rows of
    :mod:`etnav.engine.stages` (sensor, observer, actuator); ``n_hist`` the length of the
    ring of held commands the delay needs, ``u_app`` (N, 2) receives the largest applied
    ``|u1|``, ``|u2|`` and ``rec_obs`` (when recording with stages) per tick the
    observation, the estimate and its covariance's upper triangle.

    ``avd`` is ``None`` (no onboard collision avoidance: compiled away) or the fleet's
    safety-filter arrays (:mod:`etnav.engine.fleet_avoid`, one row per run, an empty
    neighbour grid: each run is alone with the map), ``wp`` (N, 1, 2) then each run's
    goal in the map's frame; the filter acts on every piece of a sample as in the fleet.

    Stall rule: a run whose squared distance has not fallen below ``stall_shrink2`` times
    its value at the last mark within ``stall_k[i]`` ticks stops with :data:`STALLED`
    (a mark is set at the start and whenever it does fall below). ``stall_k[i]`` above
    the run's tick count switches the rule off. Two comparisons a tick; the run's other
    results do not depend on it.
    """
    if paper_method(law_u, law_id, decide, kind):
        law_id = None  # its specialisation of its own (see paper_method)
    args = (law_u, law_w, law_id, lawp, decide, kind, self_sched, X0, u1max, u2max, eps, h,
        t_max, stall_k, stall_shrink2, tparams, tstate, stop_at_tick, record, status, T,
        s_out, ih_out, e_init, final, updates, min_iet, first_send, last_send, n_ticks,
        rec_X, rec_U, rec_sent, sp, n_hist, u_app, rec_obs, wp, avd)
    kernel = run_range if builtin else run_range_uncached
    n = order.shape[0]
    threads = min(nb.get_num_threads(), n)
    if threads <= 1:
        kernel(0, n, order, *args)
        return
    # the compiled loop releases the GIL (nogil): plain threads run it in parallel
    run_blocks(kernel, n, threads * BLOCKS_PER_THREAD, threads, order, *args)


#: Built-in rules by identity, for callers that pick ``decide=None`` plus a ``kind``
#: (the deadband wrapper has no rule of its own: :class:`etnav.triggers.Deadband`
#: picks :data:`etnav.engine.step.DEADBAND` around a built-in rule).
BUILTIN_KIND = {decide_periodic: PERIODIC, decide_event: EVENT, decide_relative: RELATIVE,
                decide_dynamic: DYNAMIC, decide_self: SELF}
