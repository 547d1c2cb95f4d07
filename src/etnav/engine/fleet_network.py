"""The fleet engine's network (Numba): counter-based random draws by slot, the
Gilbert-Elliott burst chain, loss, outages, the robots' inboxes and the downlink's
:func:`_transmit`. The rules are in ``docs/fleet.md``; the helpers that take arrays are
inlined (see :mod:`etnav.engine.fleet_kernel`).

Random numbers: draw slot ``s`` of robot ``i`` at tick ``k`` is word ``s % 4`` of the
Philox4x64-10 block :func:`etnav.engine.rng.block` ``(seed, NETWORK, i, k, s // 4)``
(layout in :mod:`etnav.engine.fleet_state`), as a uniform on [0, 1) with 53 bits. A draw
is a pure function of ``(seed, robot, tick, slot)``: no generator state, no pre-drawn
array, so a run does not depend on the thread count or on the chunking of the ticks; a
slot whose feature is off is not drawn (its neutral value), and a block none of whose
slots is drawn is not computed (a perfect network computes none).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .fleet_state import (
    B_MSG,
    B_REORDER,
    B_TICK,
    D_DDUP,
    D_DDUPJIT,
    D_DGE,
    D_DJIT,
    D_DLOSS,
    D_DREO,
    D_UGE,
    D_UJIT,
    D_ULOSS,
    D_UREO,
    IARR,
    ILEG,
    ISEQ,
    IU1,
    IU2,
    L_DELAY,
    L_DUP,
    L_JIT,
    L_LB,
    L_LG,
    L_LOSS,
    L_REO,
    L_REOD,
    M_DDUP,
    M_DDUPJIT,
    M_DJIT,
    M_DLOSS,
    M_DREO,
    M_LEG,
    M_SEQ,
    M_U1,
    M_U2,
    ND,
    NET_DOWN,
    NEUTRAL,
    RGEDN,
    RNLOSTDN,
)
from .jit import CACHE, LEAF
from .rng import NETWORK, block, uniform


def draw_map(up, dn) -> np.ndarray:
    """For each of the :data:`ND` draw slots, its index among the slots drawn for this
    network, ``-1`` where the feature is off (its number would never matter): only the
    numbers that can change a result are drawn. The kernel reads whether a slot is drawn;
    where its number comes from is fixed by the slot (see the module doc), so turning a
    feature on does not change the other features' numbers."""
    need = [up.burst is not None, dn.burst is not None, up.loss > 0.0 or up.burst is not None,
            up.jitter > 0.0, dn.loss > 0.0 or dn.burst is not None, dn.jitter > 0.0,
            dn.duplicate > 0.0, dn.duplicate > 0.0 and dn.jitter > 0.0, up.reorder > 0.0,
            dn.reorder > 0.0]
    out = np.full(ND, -1, np.int64)
    out[np.flatnonzero(need)] = np.arange(int(np.sum(need)))
    return out


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _pick(w, dmap, slot):
    """Slot ``slot``'s number from the Philox word ``w``: uniform on [0, 1) on the 2^-53
    grid (``1 - uniform(w)`` is exact, so ``u < p`` has probability ``p``), or the slot's
    neutral value where it is not drawn."""
    if dmap[slot] < 0:
        return NEUTRAL[slot]
    return 1.0 - uniform(w)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _tick_draws(seed, dmap, i, k):
    """The numbers of robot ``i``'s tick ``k``: uplink and downlink burst states, uplink
    loss, jitter and reordering (``(uge, dge, ul, uj, ur)``)."""
    uge = NEUTRAL[D_UGE]
    dge = NEUTRAL[D_DGE]
    ul = NEUTRAL[D_ULOSS]
    uj = NEUTRAL[D_UJIT]
    ur = NEUTRAL[D_UREO]
    if dmap[D_UGE] >= 0 or dmap[D_DGE] >= 0 or dmap[D_ULOSS] >= 0 or dmap[D_UJIT] >= 0:
        w0, w1, w2, w3 = block(seed, NETWORK, i, k, B_TICK)
        uge = _pick(w0, dmap, D_UGE)
        dge = _pick(w1, dmap, D_DGE)
        ul = _pick(w2, dmap, D_ULOSS)
        uj = _pick(w3, dmap, D_UJIT)
    if dmap[D_UREO] >= 0:
        w0, _, _, _ = block(seed, NETWORK, i, k, B_REORDER)
        ur = _pick(w0, dmap, D_UREO)
    return uge, dge, ul, uj, ur


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _message_draws(seed, dmap, i, k, out_f):
    """Write the downlink numbers of the message robot ``i``'s supervisor emits at tick
    ``k`` into its outbox float record ``out_f[i]``: loss, jitter, duplicate, the
    duplicate's jitter, reordering. The message carries them through the queue."""
    out_f[i, M_DLOSS] = NEUTRAL[D_DLOSS]
    out_f[i, M_DJIT] = NEUTRAL[D_DJIT]
    out_f[i, M_DDUP] = NEUTRAL[D_DDUP]
    out_f[i, M_DDUPJIT] = NEUTRAL[D_DDUPJIT]
    out_f[i, M_DREO] = NEUTRAL[D_DREO]
    if dmap[D_DLOSS] >= 0 or dmap[D_DJIT] >= 0 or dmap[D_DDUP] >= 0 or dmap[D_DDUPJIT] >= 0:
        w0, w1, w2, w3 = block(seed, NETWORK, i, k, B_MSG)
        out_f[i, M_DLOSS] = _pick(w0, dmap, D_DLOSS)
        out_f[i, M_DJIT] = _pick(w1, dmap, D_DJIT)
        out_f[i, M_DDUP] = _pick(w2, dmap, D_DDUP)
        out_f[i, M_DDUPJIT] = _pick(w3, dmap, D_DDUPJIT)
    if dmap[D_DREO] >= 0:
        _, w1, _, _ = block(seed, NETWORK, i, k, B_REORDER)
        out_f[i, M_DREO] = _pick(w1, dmap, D_DREO)


@nb.njit(**LEAF)
def _ge_step(state, u, k, pgb, pbg, bad_fraction):
    """Gilbert-Elliott chain: stationary start at tick 0, then one transition per tick."""
    if k == 0:
        return 1 if u < bad_fraction else 0
    if state == 0:
        return 1 if u < pgb else 0
    return 0 if u < pbg else 1


@nb.njit(**LEAF)
def _lost(u, state, loss, lg, lb):
    pstate = lb if state == 1 else lg
    p = 1.0 - (1.0 - loss) * (1.0 - pstate)
    return u < p


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _cut(outages, i, t):
    for j in range(outages.shape[0]):
        r = outages[j, 0]
        if (r < 0.0 or r == i) and outages[j, 1] <= t < outages[j, 2]:
            return True
    return False


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _earliest(inbox_f, inbox_i, inbox_n, i, t0, h):
    """Index of the earliest inbox entry arriving before ``t0 + h`` (ties: lower seq)."""
    best = -1
    for b in range(inbox_n[i]):
        a = inbox_f[i, b, IARR]
        if a - t0 < h:
            if best < 0:
                best = b
            else:
                ab = inbox_f[i, best, IARR]
                if a < ab or (a == ab and inbox_i[i, b, ISEQ] < inbox_i[i, best, ISEQ]):
                    best = b
    return best


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _inbox_push(inbox_f, inbox_i, inbox_n, i, arr, u1, u2, seq, leg):
    b = inbox_n[i]
    if b >= inbox_f.shape[1]:
        return False
    inbox_f[i, b, IARR] = arr
    inbox_f[i, b, IU1] = u1
    inbox_f[i, b, IU2] = u2
    inbox_i[i, b, ISEQ] = seq
    inbox_i[i, b, ILEG] = leg
    inbox_n[i] = b + 1
    return True


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _transmit(i, t, mf, mi, netf, outages, rs_i, inbox_f, inbox_i, inbox_n):
    """Send one command (message record: floats ``mf``, ints ``mi``) of robot ``i`` at
    tick time ``t``."""
    o = NET_DOWN
    if _cut(outages, i, t) or _lost(mf[M_DLOSS], rs_i[i, RGEDN], netf[o + L_LOSS],
                                     netf[o + L_LG], netf[o + L_LB]):
        rs_i[i, RNLOSTDN] += 1
        return
    d = netf[o + L_DELAY] + netf[o + L_JIT] * mf[M_DJIT]
    if mf[M_DREO] < netf[o + L_REO]:
        d += netf[o + L_REOD]
    if not _inbox_push(inbox_f, inbox_i, inbox_n, i, t + d, mf[M_U1], mf[M_U2], mi[M_SEQ],
                       mi[M_LEG]):
        rs_i[i, RNLOSTDN] += 1
    if mf[M_DDUP] < netf[o + L_DUP]:
        d2 = netf[o + L_DELAY] + netf[o + L_JIT] * mf[M_DDUPJIT]
        _inbox_push(inbox_f, inbox_i, inbox_n, i, t + d2, mf[M_U1], mf[M_U2], mi[M_SEQ],
                    mi[M_LEG])
