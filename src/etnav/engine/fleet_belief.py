"""The supervisor's belief of the command each robot holds (Numba), for the observer of
:mod:`etnav.engine.fleet_stages`, and that module's per-robot state layout.

**Command belief** (:func:`believe`, :func:`correct`). The kernel writes the command
the supervisor holds after each tick into ``hist``; under downlink loss, a watchdog
stop or an ignored command the robot holds another one, and its report says which
(``SU1R``, ``SU2R``: held at the end of sample ``m - 1``). The observer rewrites the
ring: at ``m - 1`` the reported command, and from ``m`` on the reported command until
the supervisor transmits (its command changes, or its last transmission), then the
supervisor's commands (a command sent before the report's tick is taken as arrived or
lost by it: exact for downlink delays under one tick). Where the report contradicts
the belief at ``m - 1`` by ``du`` (a command lost in a gap of the uplink), the EKF adds
the process noise of a velocity error ``du`` held over each sample it reckons up to
``m`` (``L^2 G diag(du^2) G^T``, as for ``q_v``, ``q_w``): when the robot's command
changed in the gap is unknown. On a perfect network the robot holds what was sent, the
rewrite writes the same values and ``du`` is zero: nothing changes.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .jit import CACHE, LEAF

# per-robot float state: the estimate (at the filter's tick), the applied command, the
# largest applied |u1|, |u2|; the command belief (see believe): the command the robot
# reported holding (held until a transmission), the supervisor's command at the last
# processed tick, the command innovation of the newest report
(EX, EY, ETH, EC, ES, EE, AU1, AU2, A1MAX, A2MAX, HU1, HU2, LR1, LR2, DU1,
 DU2) = range(16)
NSTF = 16
# per-robot int state: filter tick, its leg, initialised; delay line head and length;
# a command has taken effect; the belief's first unprocessed tick, holding the reported
# command, the transmissions of the last 64 ticks (bit j % 64)
OTICK, OLEG, OINIT, DHEAD, DLEN, AANY, BPROC, BHOLD, BTX = range(9)
NSTI = 9


@nb.njit(**LEAF)
def believe(hi, sfi, sii, upto, sktx):
    """Turn robot ``i``'s ring ``hi`` of the supervisor's commands into the command belief
    up to tick ``upto`` (exclusive; ``sfi``, ``sii`` its rows of ``sf``, ``si``): while the
    belief holds the command the robot last reported, it stays until the supervisor
    transmits (its command changes, or ``sktx``, its last transmission); from then on the
    supervisor's command. The transmissions are kept as bits for :func:`correct`."""
    nh = hi.shape[0]
    for j in range(max(sii[BPROC], upto - nh + 1), upto):
        q = j % nh
        r1 = hi[q, 0]
        r2 = hi[q, 1]
        tx = r1 != sfi[LR1] or r2 != sfi[LR2] or j == sktx
        sfi[LR1] = r1
        sfi[LR2] = r2
        bit = np.int64(1) << (j & 63)
        if tx:
            sii[BTX] |= bit
            sii[BHOLD] = 0
        else:
            sii[BTX] &= ~bit
        if sii[BHOLD] == 1:
            hi[q, 0] = sfi[HU1]
            hi[q, 1] = sfi[HU2]
    if upto > sii[BPROC]:
        sii[BPROC] = upto


@nb.njit(**LEAF)
def correct(hi, sfi, sii, m, k, ru1, ru2):
    """A report of tick ``m`` says the robot held ``(ru1, ru2)`` at the end of sample
    ``m - 1``: that is the belief there, and from ``m`` on until the first transmission
    at or after ``m`` (none of which the report can reflect); the ring is believed up to
    ``k``. Keeps the command innovation (reported minus believed) in ``DU1``, ``DU2``."""
    nh = hi.shape[0]
    if m < 1 or m - 1 <= k - nh:
        sfi[DU1] = 0.0
        sfi[DU2] = 0.0
        return
    q = (m - 1) % nh
    sfi[DU1] = ru1 - hi[q, 0]
    sfi[DU2] = ru2 - hi[q, 1]
    hi[q, 0] = ru1
    hi[q, 1] = ru2
    sfi[HU1] = ru1
    sfi[HU2] = ru2
    sii[BHOLD] = 1
    for j in range(m, k):
        if (sii[BTX] >> (j & 63)) & 1:
            sii[BHOLD] = 0
            break
        q = j % nh
        hi[q, 0] = ru1
        hi[q, 1] = ru2


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def command_noise(P, c, s, du1, du2, L):
    """Add the EKF process noise of a velocity error ``(du1, du2)`` held over a piece of
    length ``L`` starting at heading ``(c, s)``: ``L^2 G diag(du1^2, du2^2) G^T``."""
    qv = du1 * L
    qw = du2 * L
    qv2 = qv * qv
    P[0, 0] += qv2 * c * c
    P[0, 1] += qv2 * c * s
    P[1, 0] = P[0, 1]
    P[1, 1] += qv2 * s * s
    P[2, 2] += qw * qw
