"""The fleet engine's network (Numba): random draws by slot, the Gilbert-Elliott burst
chain, loss, outages, the robots' inboxes and the downlink's :func:`_transmit`. The rules
are in ``docs/fleet.md``; the helpers that take arrays are inlined (see
:mod:`etnav.engine.fleet_kernel`).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .fleet_state import (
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
    ND,
    NEUTRAL,
    NL,
    RGEDN,
    RNLOSTDN,
)
from .jit import CACHE


def draw_map(up, dn) -> np.ndarray:
    """Column of ``draws`` for each of the :data:`ND` draw slots, ``-1`` where the
    feature is off for this network (its number would never matter): only the numbers
    that can change a result are drawn."""
    need = [up.burst is not None, up.loss > 0.0 or up.burst is not None, up.jitter > 0.0,
            up.reorder > 0.0, dn.burst is not None, dn.loss > 0.0 or dn.burst is not None,
            dn.jitter > 0.0, dn.duplicate > 0.0, dn.duplicate > 0.0 and dn.jitter > 0.0,
            dn.reorder > 0.0]
    out = np.full(ND, -1, np.int64)
    out[np.flatnonzero(need)] = np.arange(int(np.sum(need)))
    return out


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _u(draws, dmap, kd, i, slot):
    """Draw ``slot`` of robot ``i`` at chunk tick ``kd``: uniform on [0, 1) from the top
    24 bits of a raw 32-bit word, or the slot's neutral value where it is not drawn."""
    j = dmap[slot]
    if j < 0:
        return NEUTRAL[slot]
    return float(draws[kd, i, j] >> np.uint32(8)) * (1.0 / 16777216.0)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def _ge_step(state, u, k, pgb, pbg, bad_fraction):
    """Gilbert-Elliott chain: stationary start at tick 0, then one transition per tick."""
    if k == 0:
        return 1 if u < bad_fraction else 0
    if state == 0:
        return 1 if u < pgb else 0
    return 0 if u < pbg else 1


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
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
    """Send one command (floats ``mf``, ints ``mi``) of robot ``i`` at tick time ``t``."""
    o = NL
    if _cut(outages, i, t) or _lost(mf[2], rs_i[i, RGEDN], netf[o + L_LOSS], netf[o + L_LG],
                                     netf[o + L_LB]):
        rs_i[i, RNLOSTDN] += 1
        return
    d = netf[o + L_DELAY] + netf[o + L_JIT] * mf[3]
    if mf[6] < netf[o + L_REO]:
        d += netf[o + L_REOD]
    if not _inbox_push(inbox_f, inbox_i, inbox_n, i, t + d, mf[0], mf[1], mi[1], mi[2]):
        rs_i[i, RNLOSTDN] += 1
    if mf[4] < netf[o + L_DUP]:
        d2 = netf[o + L_DELAY] + netf[o + L_JIT] * mf[5]
        _inbox_push(inbox_f, inbox_i, inbox_n, i, t + d2, mf[0], mf[1], mi[1], mi[2])
