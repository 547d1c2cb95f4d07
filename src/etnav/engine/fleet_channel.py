"""The fleet's shared downlink channel (Numba), run serially after each tick's parallel
robot loop: channel accounting and, with a finite capacity, admission in a deterministic
order (FIFO queue or drop; new commands in robot order starting at robot ``k mod N``).
The rules are in ``docs/fleet.md`` ("Capacity"); record layouts in
:mod:`etnav.engine.fleet_state`.
"""

from __future__ import annotations

import numba as nb

from .fleet_network import _transmit
from .fleet_state import (
    C_DROPPED,
    C_OFFERED,
    C_QUEUED,
    C_SENT,
    M_ROBOT,
    NMF,
    NMI,
    Q_DROPPED,
    Q_HEAD,
    Q_LEN,
    SNDROP,
)
from .jit import LEAF


@nb.njit(**LEAF)
def channel_tick(k, kd, t, cap, policy, qlim, sent, out_f, out_i, queue_f, queue_i, qstate,
                 chan, sp_i, netf, outages, rs_i, inbox_f, inbox_i, inbox_n):
    """Account tick ``k`` (chunk column ``kd``, time ``t``) in ``chan[k]`` and, when
    ``cap > 0``, admit the outbox's messages (``policy`` 0: queue of at most ``qlim``,
    1: drop) and transmit at most ``cap`` of them."""
    n = out_i.shape[0]
    offered = 0
    for i in range(n):
        if cap == 0:
            offered += sent[i, kd]
        elif out_i[i, M_ROBOT] >= 0:
            offered += 1
    chan[k, C_OFFERED] = offered
    if cap == 0:
        # unlimited: every message went straight into its robot's inbox in the robot loop
        chan[k, C_SENT] = offered
        return
    qn = queue_f.shape[0]
    dropped = 0
    nsent = 0
    start = k % n
    if policy == 0:
        for jj in range(n):
            i = (start + jj) % n
            if out_i[i, M_ROBOT] < 0:
                continue
            if qstate[Q_LEN] >= qlim:
                dropped += 1
                sp_i[i, SNDROP] += 1
                continue
            slot = (qstate[Q_HEAD] + qstate[Q_LEN]) % qn
            for f in range(NMF):
                queue_f[slot, f] = out_f[i, f]
            for f in range(NMI):
                queue_i[slot, f] = out_i[i, f]
            qstate[Q_LEN] += 1
        while nsent < cap and qstate[Q_LEN] > 0:
            slot = qstate[Q_HEAD]
            i = queue_i[slot, M_ROBOT]
            _transmit(i, t, queue_f[slot], queue_i[slot], netf, outages, rs_i, inbox_f,
                      inbox_i, inbox_n)
            qstate[Q_HEAD] = (slot + 1) % qn
            qstate[Q_LEN] -= 1
            nsent += 1
    else:
        for jj in range(n):
            i = (start + jj) % n
            if out_i[i, M_ROBOT] < 0:
                continue
            if nsent < cap:
                _transmit(i, t, out_f[i], out_i[i], netf, outages, rs_i, inbox_f, inbox_i,
                          inbox_n)
                nsent += 1
            else:
                dropped += 1
                sp_i[i, SNDROP] += 1
    chan[k, C_SENT] = nsent
    chan[k, C_QUEUED] = qstate[Q_LEN]
    chan[k, C_DROPPED] = dropped
    qstate[Q_DROPPED] += dropped
