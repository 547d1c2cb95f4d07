"""The fleet's uplink and the supervisor's inbox of state reports (Numba): a robot's report
of tick ``t_k`` goes out (lost, or late by its delay draw) into the report buffer, and the
supervisor takes the newest report that has arrived. Inlined into
:func:`etnav.engine.fleet_kernel.advance` (see its module doc); record layouts in
:mod:`etnav.engine.fleet_state`.
"""

from __future__ import annotations

import numba as nb

from .fleet_network import _cut, _lost
from .fleet_state import (
    L_DELAY,
    L_JIT,
    L_LB,
    L_LG,
    L_LOSS,
    L_REO,
    L_REOD,
    NET_UP,
    PARR,
    PC,
    PDONE,
    PE,
    PLEG,
    PS,
    PT,
    PTH,
    PTICK,
    PU1,
    PU2,
    PUSED,
    PX,
    PY,
    RCOS,
    RE,
    RGEUP,
    RLEG,
    RNLOSTUP,
    RSIN,
    RTH,
    RU1,
    RU2,
    RX,
    RY,
    SC,
    SDONE,
    SE,
    SHAS,
    SLEG,
    SNEW,
    SS,
    STH,
    STICK,
    STREP,
    SU1R,
    SU2R,
    SX,
    SY,
)
from .jit import CACHE


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _send_report(i, k, t, done, ul, uj, ur, netf, outages, rs_f, rs_i, rep_f, rep_i):
    """Robot ``i`` reports its state of tick ``k`` (time ``t``; ``done``: its mission is
    completed) with the uplink draws ``ul`` (loss), ``uj`` (jitter), ``ur`` (reordering):
    lost, or into the first free slot of the report buffer (else the oldest one)."""
    U = NET_UP
    if _cut(outages, i, t) or _lost(ul, rs_i[i, RGEUP], netf[U + L_LOSS],
                                    netf[U + L_LG], netf[U + L_LB]):
        rs_i[i, RNLOSTUP] += 1
    else:
        d = netf[U + L_DELAY] + netf[U + L_JIT] * uj
        if ur < netf[U + L_REO]:
            d += netf[U + L_REOD]
        slot = -1
        oldest = -1
        for r in range(rep_i.shape[1]):
            if rep_i[i, r, PUSED] == 0:
                slot = r
                break
            if oldest < 0 or rep_i[i, r, PTICK] < rep_i[i, oldest, PTICK]:
                oldest = r
        if slot < 0:
            slot = oldest
        rep_f[i, slot, PARR] = t + d
        rep_f[i, slot, PX] = rs_f[i, RX]
        rep_f[i, slot, PY] = rs_f[i, RY]
        rep_f[i, slot, PTH] = rs_f[i, RTH]
        rep_f[i, slot, PU1] = rs_f[i, RU1]
        rep_f[i, slot, PU2] = rs_f[i, RU2]
        rep_f[i, slot, PT] = t
        rep_f[i, slot, PC] = rs_f[i, RCOS]
        rep_f[i, slot, PS] = rs_f[i, RSIN]
        rep_f[i, slot, PE] = rs_f[i, RE]
        rep_i[i, slot, PUSED] = 1
        rep_i[i, slot, PTICK] = k
        rep_i[i, slot, PLEG] = rs_i[i, RLEG]
        rep_i[i, slot, PDONE] = 1 if done else 0


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def _take_report(i, t, rep_f, rep_i, sp_f, sp_i):
    """The supervisor takes robot ``i``'s reports that have arrived by ``t``; the newest
    (by tick) becomes its view of the robot."""
    for r in range(rep_i.shape[1]):
        if rep_i[i, r, PUSED] == 1 and rep_f[i, r, PARR] <= t:
            rep_i[i, r, PUSED] = 0
            if rep_i[i, r, PTICK] > sp_i[i, STICK]:
                sp_i[i, STICK] = rep_i[i, r, PTICK]
                sp_i[i, SHAS] = 1
                sp_i[i, SNEW] = 1
                sp_i[i, SLEG] = rep_i[i, r, PLEG]
                sp_i[i, SDONE] = rep_i[i, r, PDONE]
                sp_f[i, SX] = rep_f[i, r, PX]
                sp_f[i, SY] = rep_f[i, r, PY]
                sp_f[i, STH] = rep_f[i, r, PTH]
                sp_f[i, SU1R] = rep_f[i, r, PU1]
                sp_f[i, SU2R] = rep_f[i, r, PU2]
                sp_f[i, STREP] = rep_f[i, r, PT]
                sp_f[i, SC] = rep_f[i, r, PC]
                sp_f[i, SS] = rep_f[i, r, PS]
                sp_f[i, SE] = rep_f[i, r, PE]
