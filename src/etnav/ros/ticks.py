"""The supervisor's per-tick work for all robots at once, as NumPy arrays: the reports
of a tick decoded together (:func:`decode_reports`), the newest report per robot and
the run's logs (:class:`ReportBook`), and the missions' decisions (:class:`Decisions`:
waypoints reached, the law and the trigger, time limits, lost robots, repairs and
keepalives), each a handful of vectorised steps instead of Python work per robot.

The decisions are those :func:`etnav.ros.supervisor.run_supervisor` made robot by robot
before (``docs/ros.md``), in the same order: which robots get a command at a tick, and
the order of the commands (so the same sequence numbers), are unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..laws.base import Law
from .messages import quaternion_yaws

__all__ = ["Decisions", "ReportBook", "decode_reports", "decode_rows", "keyed_reports"]

_PREFIX = b"robot_"
_SUFFIX = b"/base_link\x00"
_I4 = np.dtype("<i4")
_U4 = np.dtype("<u4")
_F8 = np.dtype("<f8")


def _group(raws: Sequence[bytes], rows: list[int], n: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """Decode the reports ``raws[rows]`` of one layout (length and frame ids' lengths:
    the first one's; a row of another is left out); ``None`` when the first one is no
    etnav ``Odometry``."""
    import struct

    r0 = raws[rows[0]]
    if r0[:4] != b"\x00\x01\x00\x00" or len(r0) < 16:
        return None
    (n1,) = struct.unpack_from("<I", r0, 12)
    o = 12 + n1
    o += -o % 4  # (offsets after the 4-byte encapsulation header, as CDR aligns them)
    if o + 8 > len(r0):
        return None
    (n2,) = struct.unpack_from("<I", r0, 4 + o)
    c0 = 4 + o + 4  # the child frame id
    digits = n2 - len(_PREFIX) - len(_SUFFIX)
    po = o + 4 + n2
    po = 4 + po + (-po % 8)  # the pose's first float64
    if not 1 <= digits <= 9 or po + 49 * 8 > len(r0):
        return None
    buf = np.frombuffer(b"".join(raws[a] for a in rows), np.uint8).reshape(len(rows), -1)
    ok = np.all(buf[:, :4] == buf[0, :4], axis=1) & np.all(buf[:, 12:c0] == buf[0, 12:c0],
                                                           axis=1)
    ok &= np.all(buf[:, c0:c0 + len(_PREFIX)] == np.frombuffer(_PREFIX, np.uint8), axis=1)
    d0 = c0 + len(_PREFIX)
    ok &= np.all(buf[:, d0 + digits:d0 + digits + len(_SUFFIX)]
                 == np.frombuffer(_SUFFIX, np.uint8), axis=1)
    dig = buf[:, d0:d0 + digits].astype(np.int64) - 48
    ok &= np.all((dig >= 0) & (dig <= 9), axis=1)
    if digits > 1:
        ok &= dig[:, 0] != 0  # robot_<i> has no leading zero
    idx = dig @ (10 ** np.arange(digits - 1, -1, -1, dtype=np.int64))
    ok &= idx < n
    sec = np.ascontiguousarray(buf[:, 4:8]).view(_I4)[:, 0].astype(np.float64)
    nsec = np.ascontiguousarray(buf[:, 8:12]).view(_U4)[:, 0].astype(np.float64)
    f = np.ascontiguousarray(buf[:, po:po + 49 * 8]).view(_F8)
    t = sec + nsec * 1e-9
    # the yaw with odometry_fields' scalar atan2 (not NumPy's SIMD kernel): the same bits
    X = np.column_stack([f[:, 0], f[:, 1], quaternion_yaws(f[:, 5], f[:, 6])])
    V = np.column_stack([f[:, 43], f[:, 48]])
    return ok, idx, t, X, V


def decode_rows(raws: Sequence[bytes], n: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`decode_reports` with each decoded report's position in ``raws`` first:
    ``(pos, idx, t, X, V)``, ``pos`` ascending (the rows left out are those not in
    ``pos``)."""
    # one layout per group: the length and the bytes from the frame id's length to the
    # child frame id's (for the frame "odom"; other layouts decode as their own group, or
    # are left out where a row does not match its group's first)
    groups: dict[tuple[int, bytes], list[int]] = {}
    for a, r in enumerate(raws):
        groups.setdefault((len(r), r[12:28]), []).append(a)
    parts = []
    for rows in groups.values():
        g = _group(raws, rows, n)
        if g is not None:
            ok = g[0]
            parts.append((np.asarray(rows)[ok], *(v[ok] for v in g[1:])))
    if not parts:
        return (np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 3)),
                np.zeros((0, 2)))
    pos, idx, t, X, V = (np.concatenate(v) for v in zip(*parts, strict=True))
    o = np.argsort(pos, kind="stable")
    return pos[o], idx[o], t[o], X[o], V[o]


def decode_reports(raws: Sequence[bytes], n: int
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The serialised ``Odometry`` reports ``raws`` of robots ``robot_0 .. robot_<n-1>``
    (named by their child frame id ``robot_<i>/base_link``), decoded together: robot
    index ``(m,)``, stamp ``t`` (s, ``(m,)``), pose ``X`` ``(m, 3)`` and twist ``V``
    ``(m, 2)``, the fields of :func:`etnav.ros.messages.odometry_fields`, in the order of
    ``raws``; a report of another robot, or not an etnav ``Odometry``, is left out."""
    return decode_rows(raws, n)[1:]


def keyed_reports(raws: Sequence[bytes], keys: np.ndarray, n: int
                  ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], int, int]:
    """:func:`decode_reports` of reports that arrived on the keys of robots ``keys``
    (``(len(raws),)``, the index the key expression names, -1 for none): a report
    counts only for the robot of its key, so one whose child frame id names another
    robot is left out (a robot speaking for another). Returns the decoded reports and
    the numbers left out for naming another robot and for not decoding."""
    pos, idx, t, X, V = decode_rows(raws, n)
    own = idx == np.asarray(keys, np.int64)[pos]
    return ((idx[own], t[own], X[own], V[own]), int(pos.size - own.sum()),
            len(raws) - int(pos.size))


class ReportBook:
    """Every report a supervisor received (its bag's tracks; kept only with ``record``),
    each robot's newest one (``t``, ``X``, ``V``; ``t = -inf`` before the first), whether
    it is new since the robot's last decision (``fresh``), the count and the reports'
    latencies (:class:`etnav.ros.stats.Quantiles`)."""

    def __init__(self, n: int, record: bool = True) -> None:
        from .stats import Quantiles

        self.n = n
        self.t = np.full(n, -np.inf)
        self.X = np.zeros((n, 3))
        self.V = np.zeros((n, 2))
        self.fresh = np.zeros(n, bool)
        self.count = 0
        self.record = record
        self._log: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self.latency_ms = Quantiles()

    def add(self, idx: np.ndarray, t: np.ndarray, X: np.ndarray, V: np.ndarray) -> None:
        """Book reports (in arrival order): a robot's newest is the one with the largest
        stamp (the first of equal ones), taken when newer than the one held."""
        if idx.size == 0:
            return
        if self.record:
            self._log.append((idx, t, X, V))
        self.count += idx.size
        pos = np.arange(idx.size)
        o = np.lexsort((-pos, t, idx))  # per robot: stamps ascending, first one last
        last = np.r_[idx[o][1:] != idx[o][:-1], True]
        sel = o[last]
        sel = sel[t[sel] > self.t[idx[sel]]]
        i = idx[sel]
        self.t[i] = t[sel]
        self.X[i] = X[sel]
        self.V[i] = V[sel]
        self.fresh[i] = True

    def per_robot(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Each robot's reports in arrival order: ``(t, X, V)``."""
        if not self._log:
            return [(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 2)))] * self.n
        idx, t, X, V = (np.concatenate(v) for v in zip(*self._log, strict=True))
        return _split(idx, self.n, t, X, V)


def _split(idx: np.ndarray, n: int, *cols: np.ndarray) -> list[Any]:
    o = np.argsort(idx, kind="stable")
    cuts = np.searchsorted(idx[o], np.arange(1, n))
    return list(zip(*(np.split(c[o], cuts) for c in cols), strict=True))


@dataclass
class Decisions:
    """The missions of ``n`` robots on the supervisor's side: waypoints ``wp`` (N, W, 2)
    with radii ``rad`` (N, W) and counts ``nwp`` (N,), the law and the trigger (event:
    ``alpha`` and the tie rule ``strict``; else periodic), the bounds ``u1max``,
    ``u2max`` and time limits ``tmax`` (N,), the keepalive period ``nka`` (ticks, 0 for
    none) and ``lost_after`` (simulated s)."""

    law: Law
    wp: np.ndarray
    rad: np.ndarray
    nwp: np.ndarray
    u1max: np.ndarray
    u2max: np.ndarray
    tmax: np.ndarray
    is_event: bool
    alpha: float
    strict: bool
    nka: int
    lost_after: float

    def __post_init__(self) -> None:
        n = self.nwp.shape[0]
        self.leg = np.zeros(n, np.int64)
        self.leg_eval = np.full(n, -1, np.int64)
        self.Uh = np.zeros((n, 2))
        self.k_tx = np.zeros(n, np.int64)
        self.done = np.zeros(n, bool)
        self.status = ["running"] * n
        self.T = np.full(n, np.nan)
        self.updates = np.zeros(n, np.int64)
        self.keepalives = np.zeros(n, np.int64)
        self.stops = np.zeros(n, np.int64)
        self.repairs = np.zeros(n, np.int64)

    def reach(self, idx: np.ndarray, X: np.ndarray, t_rep: np.ndarray) -> np.ndarray:
        """Advance each reporting robot ``idx`` (ascending) past the waypoints its pose
        ``X`` is within the radius of; returns the robots whose mission this completes
        (their end time ``t_rep``), ascending."""
        live = ~self.done[idx]
        j = self.leg[idx].copy()
        finished = np.zeros(idx.size, bool)
        while True:
            inside = live & ~finished & (np.hypot(X[:, 0] - self.wp[idx, j, 0],
                                                  X[:, 1] - self.wp[idx, j, 1])
                                         <= self.rad[idx, j])
            if not inside.any():
                break
            last = inside & (j + 1 >= self.nwp[idx])
            finished |= last
            j = np.where(inside & ~last, j + 1, j)
        self.leg[idx] = j
        fin = idx[finished]
        self.done[fin] = True
        for a, i in zip(np.flatnonzero(finished).tolist(), fin.tolist(), strict=True):
            self.status[i] = "completed"
            self.T[i] = t_rep[a]
        self.stops[fin] += 1
        return fin

    def decide(self, idx: np.ndarray, X: np.ndarray, k: int
               ) -> tuple[np.ndarray, np.ndarray]:
        """The law and the trigger for the reporting robots ``idx`` (ascending) still
        running, at poses ``X``: returns ``(new_leg, send)``, the robots starting a leg
        (the first tick of a leg always sends) and those the trigger sends a command to
        (their new held command in :attr:`Uh`), both ascending."""
        run = ~self.done[idx]
        idx = idx[run]
        if idx.size == 0:
            return idx, idx
        Xr = X[run].copy()
        lg = self.leg[idx]
        Xr[:, 0] -= self.wp[idx, lg, 0]
        Xr[:, 1] -= self.wp[idx, lg, 1]
        Un = np.asarray(self.law.mirror(Xr, self.u1max[idx], self.u2max[idx]), float)
        forced = (self.leg_eval[idx] != lg) | (self.updates[idx] == 0)
        if self.is_event:
            Wh = np.asarray(self.law.W(Xr, self.Uh[idx]), float)
            Wn = np.asarray(self.law.W(Xr, Un), float)
            fire = (Wh > self.alpha * Wn) if self.strict else (Wh >= self.alpha * Wn)
        else:
            fire = np.ones(idx.size, bool)
        new_leg = idx[forced]
        self.leg_eval[new_leg] = lg[forced]
        go = forced | fire
        s = idx[go]
        self.Uh[s] = Un[go]
        self.updates[s] += 1
        self.k_tx[s] = k
        return new_leg, s

    def upkeep(self, k: int, tk: float, seen: np.ndarray, sent_now: np.ndarray,
               repair: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """The rest of tick ``k`` (``tk`` s) for the robots still running: lost (newest
        report, ``seen`` s, older than ``lost_after``), past the time limit (a stop),
        else a repair (``repair``: the robots whose report shows the last command not
        held, see the fleet's rule) or a keepalive, for robots not sent to at this tick
        (``sent_now``). Returns ``(robots, kind)`` ascending, kind 0 stop, 1 repair, 2
        keepalive: the messages to send in that order."""
        run = ~self.done
        lost = run & (tk - seen > self.lost_after)
        tl = run & ~lost & (tk >= self.tmax)
        rest = run & ~lost & ~tl
        rep = rest & repair if repair is not None else np.zeros_like(rest)
        ka = (rest & ~rep & ~sent_now & (self.nka > 0) & (self.updates > 0)
              & (k - self.k_tx >= self.nka)) if self.nka > 0 else np.zeros_like(rest)
        for i in np.flatnonzero(lost).tolist():
            self.status[i] = "lost"
            self.T[i] = seen[i]
        for i in np.flatnonzero(tl).tolist():
            self.status[i] = "time_limit"
            self.T[i] = tk
        self.done |= lost | tl
        self.stops[tl] += 1
        self.repairs[rep] += 1
        self.keepalives[ka] += 1
        self.k_tx[rep | ka] = k
        kind = np.full(run.size, -1, np.int64)
        kind[tl], kind[rep], kind[ka] = 0, 1, 2
        who = np.flatnonzero(kind >= 0)
        return who, kind[who]
