"""The fleet engine's state, declared once: status codes, the columns of the robot,
supervisor, message, leg, report, inbox and channel arrays, the downlink message kinds,
the bits of the per-tick record flags, the random draw slots and their Philox blocks, the
packed network settings (:meth:`etnav.fleet.network.Link._packed` and
:meth:`etnav.fleet.network.Network._packed` pack into them by field name with
:func:`pack`), and :func:`init_fleet`.

Every record layout is declared here and nowhere else: the kernels, the front door and
:mod:`etnav.fleet.result` read the columns by these names. The constants are module
globals, so Numba compiles them in as literals.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numba as nb
import numpy as np

from .arcs import wrap
from .jit import LEAF

RUNNING = -1
COMPLETED = 0
TIME_LIMIT = 1
INVALID = 2

# robot float state
(RX, RY, RTH, RE, RU1, RU2, RTACC, RS, RIH, RWDSINCE, RWDTIME, RT, RU1MAX, RU2MAX, RCOS,
 RSIN) = range(16)
NRF = 16
# robot int state
(RLEG, RSTATUS, RSEQ, RARMED, RWDSTOP, RWDCOUNT, RGEUP, RGEDN, RRETIRED, RNDELIV, RNIGN,
 RNLOSTUP, RNLOSTDN, RNTICKS, RLASTK) = range(15)
NRI = 15
# supervisor float state
# (SXL, SYL, STHL: the observation at the last send, for the trigger)
(SX, SY, STH, SU1R, SU2R, STREP, SU1H, SU2H, STLAST, STFIRST, SMIET, SC, SS, SE, SXL, SYL,
 STHL) = range(17)
NSF = 17
# supervisor int state
(SHAS, STICK, SLEG, SDONE, SNEW, SLEGEVAL, SKLASTTX, SSEQ, SNUP, SNKA, SNDROP, SOUT,
 SNREP) = range(13)
NSI = 13
# --- message records: the outbox (N, NMF / NMI) and the queue (qn, NMF / NMI); a message
# carries its downlink draws, made at the tick it was emitted (see etnav.engine.fleet_network)
MSG_FLOAT_FIELDS = ("u1", "u2", "d_loss", "d_jit", "d_dup", "d_dupjit", "d_reo")
M_U1, M_U2, M_DLOSS, M_DJIT, M_DDUP, M_DDUPJIT, M_DREO = range(len(MSG_FLOAT_FIELDS))
NMF = len(MSG_FLOAT_FIELDS)
MSG_INT_FIELDS = ("robot", "seq", "leg", "kind")
M_ROBOT, M_SEQ, M_LEG, M_KIND = range(len(MSG_INT_FIELDS))
NMI = len(MSG_INT_FIELDS)
# downlink message kinds (the message's int field ``kind``; :class:`etnav.fleet.MessageKind`)
MSG_NONE = -1  # no message this tick (also the outbox's ``robot`` field: empty)
MSG_COMMAND = 0  # a new command, sent by the trigger
MSG_KEEPALIVE = 1  # the held command again, for the robot's watchdog
MSG_REPAIR = 2  # the held command again: the robot's report showed it without it
# bits of the per-tick record flags (FleetResult.flags; :class:`etnav.fleet.TickFlag`)
FLAG_WATCHDOG = 1  # the watchdog holds the robot stopped
FLAG_SENT = 2  # the supervisor emitted a downlink message for the robot
FLAG_RETIRED = 4  # the robot's mission is over (done, time limit or invalid)
# per-leg outputs
LT0, LT1, LS, LIH, LEINIT, LX0, LY0, LX1, LY1 = range(9)
NLF = 9
LUPD, LKA, LREP = range(3)
NLI = 3
# report buffer fields
PARR, PX, PY, PTH, PU1, PU2, PT, PC, PS, PE = range(10)
NPF = 10
PUSED, PTICK, PLEG, PDONE = range(4)
NPI = 4
# inbox fields (a command on its way to the robot)
IARR, IU1, IU2 = range(3)
NIF = 3
ISEQ, ILEG = range(2)
NII = 2
# channel load per tick (FleetResult.channel) and the queue's state
C_OFFERED, C_SENT, C_QUEUED, C_DROPPED = range(4)
NC = 4
Q_HEAD, Q_LEN, Q_DROPPED, Q_TICKS = range(4)
NQ = 4

# --- random draws: ND slots per robot and tick. Slot ``s`` is word ``s % 4`` of the Philox
# block ``s // 4`` of (seed, NETWORK, robot, tick) (etnav.engine.rng.block): block
# B_TICK holds the tick's burst states, uplink loss and jitter; B_MSG the emitted
# message's loss, jitter, duplicate and the duplicate's jitter; B_REORDER both reorderings.
(D_UGE, D_DGE, D_ULOSS, D_UJIT, D_DLOSS, D_DJIT, D_DDUP, D_DDUPJIT, D_UREO,
 D_DREO) = range(10)
ND = 10
B_TICK, B_MSG, B_REORDER = range(3)
#: The value a draw takes where its feature is off and no number is drawn for it (see
#: :func:`etnav.engine.fleet_network.draw_map`): never lost, duplicated or reordered; no
#: jitter.
NEUTRAL = np.array([1.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0])

# --- network settings, packed by field name: Link._packed() gives the LINK_FIELDS of one
# direction, Network._packed() the float row netf (uplink at NET_UP, downlink at NET_DOWN,
# then the watchdog) and the int row neti (NET_INT_FIELDS)
LINK_FIELDS = ("delay", "jitter", "loss", "p_gb", "p_bg", "loss_good", "loss_bad", "reorder",
               "reorder_delay", "duplicate", "bad_fraction")
(L_DELAY, L_JIT, L_LOSS, L_PGB, L_PBG, L_LG, L_LB, L_REO, L_REOD, L_DUP,
 L_BAD) = range(len(LINK_FIELDS))
NL = len(LINK_FIELDS)
NET_UP = 0
NET_DOWN = NL
NET_WATCHDOG = 2 * NL
NNF = 2 * NL + 1
NET_INT_FIELDS = ("keepalive_ticks", "capacity", "policy", "predict", "discard_stale",
                  "queue_limit", "repair")
N_NKA, N_CAP, N_POLICY, N_PREDICT, N_DISCARD, N_QLIM, N_REPAIR = range(len(NET_INT_FIELDS))


def pack(fields: tuple[str, ...], values: Mapping[str, float]) -> list[float]:
    """``values`` in the column order of ``fields`` (a record layout of this module).

    Raises
    ------
    KeyError
        When ``values`` does not name exactly the fields of the layout.
    """
    if set(values) != set(fields):
        raise KeyError(f"fields {sorted(set(values) ^ set(fields))} do not match the layout")
    return [values[f] for f in fields]


@nb.njit(**LEAF)
def init_fleet(X0, wp, rad, nwp, valid, rs_f, rs_i, sp_f, sp_i, leg_f):
    """Put every robot at its start, in the frame of its first waypoint; legs already
    inside their radius at ``t = 0`` are completed at once (zero length)."""
    n = X0.shape[0]
    for i in range(n):
        rs_i[i, RLEG] = 0
        rs_i[i, RSEQ] = -1
        sp_i[i, STICK] = -1
        sp_i[i, SLEG] = -1
        sp_i[i, SLEGEVAL] = -1
        sp_i[i, SKLASTTX] = -1
        sp_i[i, SSEQ] = -1
        sp_f[i, STLAST] = np.nan
        sp_f[i, STFIRST] = np.nan
        sp_f[i, SMIET] = np.inf
        sp_f[i, SXL] = np.nan
        sp_f[i, SYL] = np.nan
        sp_f[i, STHL] = np.nan
        rs_f[i, RTACC] = -np.inf
        if not valid[i]:
            rs_i[i, RSTATUS] = INVALID
            rs_i[i, RRETIRED] = 1
            rs_f[i, RT] = np.nan
            continue
        rs_i[i, RSTATUS] = RUNNING
        x = X0[i, 0] - wp[i, 0, 0]
        y = X0[i, 1] - wp[i, 0, 1]
        th = wrap(X0[i, 2])
        e = wrap(th - math.atan2(-y, -x))
        leg_f[i, 0, LT0] = 0.0
        leg_f[i, 0, LX0] = x
        leg_f[i, 0, LY0] = y
        leg_f[i, 0, LEINIT] = abs(e)
        j = 0
        while x * x + y * y <= rad[i, j] * rad[i, j]:
            leg_f[i, j, LT1] = 0.0
            leg_f[i, j, LS] = 0.0
            leg_f[i, j, LIH] = 0.0
            leg_f[i, j, LX1] = x
            leg_f[i, j, LY1] = y
            if j == nwp[i] - 1:
                rs_i[i, RSTATUS] = COMPLETED
                rs_f[i, RT] = 0.0
                break
            x = x + (wp[i, j, 0] - wp[i, j + 1, 0])
            y = y + (wp[i, j, 1] - wp[i, j + 1, 1])
            e = wrap(th - math.atan2(-y, -x))
            j += 1
            leg_f[i, j, LT0] = 0.0
            leg_f[i, j, LX0] = x
            leg_f[i, j, LY0] = y
            leg_f[i, j, LEINIT] = abs(e)
        rs_i[i, RLEG] = j
        rs_f[i, RX] = x
        rs_f[i, RY] = y
        rs_f[i, RTH] = th
        rs_f[i, RE] = e
        rs_f[i, RCOS] = math.cos(th)
        rs_f[i, RSIN] = math.sin(th)
