"""Many simulated robots in one process on the live link (a "robot host", ``etnav robot``
with several ``--name`` or ``--robots``): the same motion, watchdog, stale-command rule,
keys, messages, mission-state echo, liveliness tokens and network model as
:mod:`etnav.ros.robot` (its :class:`~etnav.ros.robot.RunControl`,
:class:`~etnav.ros.robot.MissionEcho`, :class:`~etnav.ros.robot.Uplink` and
:func:`~etnav.ros.robot.robot_node`), with one Zenoh session for all of them (and one
for their publishers and tokens) and one tick loop (the poses advanced together with NumPy).

A thousand ``etnav robot`` processes do not fit on a small machine; a host runs them
as one client of the router. Each robot still has its own ``cmd_vel``, ``odom``,
``mission`` and ``mission_state`` keys, its ready message and its ROS 2 node (one
``rmw_zenoh`` context with a node per robot), so the supervisor cannot tell the
difference. A host does not log in (a login is one robot's: the access control lets a
robot see only its own topics), so it does not run on a secured link. It checks what
comes from the wire as a robot process does (:mod:`etnav.ros.guard`): a command counts
for the robot of its key, a non-finite one is refused, a finite one clamped to that
robot's limits, a payload that does not decode ignored; each logged once per burst.
"""

from __future__ import annotations

import collections
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import check_real
from ..model.limits import Limits
from ..model.unicycle import arc_step
from . import messages as M
from .burstlog import BurstLog
from .guard import GARBAGE, admit_command, brief, key_robot, payload, read_twist
from .hostkeys import robot_patterns
from .link import (
    Clock,
    Endpoint,
    check_run,
    decode_attachment,
    encode_attachment,
    open_clients,
    topic_key,
)
from .netem import LinkModel
from .robot import NODE_IDS, MissionEcho, RunControl, Uplink, robot_node
from .stats import CommandLog, Quantiles, report_dict

__all__ = ["HostReport", "run_host"]


@dataclass
class HostReport:
    """What a robot host did, in memory that does not grow with the run's length.
    ``commands``: the commands received; ``command_latency_ms``: their latency (arrival
    less the supervisor's put, wall clock) and ``tick_lateness_ms``: each tick's start
    less its instant, as :class:`etnav.ros.stats.Quantiles` sketches (each command's row
    goes to :func:`run_host`'s ``command_log`` file on request).
    ``lost_reports``: per robot, the reports the network model lost; ``stale``: commands
    ignored as older than the held one; ``epoch``: the run's clock (Unix s)."""

    robots: int
    ticks: int = 0
    watchdog_stops: int = 0
    ended_by: str = ""
    tick_lateness_ms: Quantiles = field(default_factory=Quantiles)
    commands: int = 0
    command_latency_ms: Quantiles = field(default_factory=Quantiles)
    stale: int = 0
    lost_reports: list[int] = field(default_factory=list)
    epoch: float = float("nan")
    final: list[list[float]] = field(default_factory=list)
    #: what was refused, clamped or did not decode: each kind's count (as a robot's)
    warnings: dict[str, int] = field(default_factory=dict)
    #: CPU time of the process from the start message to the end, s (all its threads)
    cpu_s: float = 0.0
    #: commands for robots of other hosts that reached this one (dropped): none where it
    #: subscribes by its robots' name prefixes (``run_host``'s ``n_total``)
    others: int = 0

    def to_json(self) -> str:
        """The report as one JSON line (the sketches as :meth:`Quantiles.to_dict`)."""
        import json

        return json.dumps(report_dict(self))


def run_host(names: Sequence[str], x0: np.ndarray, h: float, endpoint: Endpoint, *,
             run: str = "etnav", time_scale: float = 1.0, watchdog: float = 0.5,
             lifetime: float = 600.0, wait: float = 120.0, domain_id: int = 0,
             models: Sequence[LinkModel] | None = None, discard_stale: bool = True,
             limits: Limits | None = None,
             command_log: str | os.PathLike[str] | None = None,
             n_total: int | None = None) -> HostReport:
    """Run the robots ``names`` from the poses ``x0`` (N, 3) with tick ``h`` s until the
    supervisor's end message, ``lifetime`` simulated s, or no start within ``wait`` s.
    With ``models`` (one :class:`etnav.ros.netem.LinkModel` per robot) each report is
    lost or delayed as the fleet's uplink model draws it; with ``discard_stale`` a
    command older than the held one (same publisher) is ignored: as
    :func:`etnav.ros.robot.run_robot` does for one robot. Commands are clamped to
    ``limits`` (scalar bounds or one per robot; its defaults without), non-finite ones
    refused. With ``command_log`` (a file path) each command received is a row of
    that CSV file as it comes (``seq,put_ns,arrival_ns,robot``: sequence number, the
    supervisor's put and the arrival, wall ns, robot index), instead of nothing: the
    report itself keeps counts and sketches only. With ``n_total`` (the scenario's
    number of robots; ``names`` are ``robot_<i>``) the host subscribes to its own robots'
    commands only, by name prefix (:mod:`etnav.ros.hostkeys`), where a few prefixes
    cover them; else (and without it) to every robot's, dropping the others'."""

    n = len(names)
    check_run("run", run)
    wait = float(check_real("wait", wait, low=0.0, where="run_host"))
    lim = limits if limits is not None else Limits()
    u1max = np.broadcast_to(np.asarray(lim.u1max, float), (n,)).tolist()
    u2max = np.broadcast_to(np.asarray(lim.u2max, float), (n,)).tolist()
    index = {nm: i for i, nm in enumerate(names)}
    rep = HostReport(robots=n, lost_reports=[0] * n)
    log = BurstLog(f"robot host ({n} robots)")
    # arrival (wall s), robot, u1, u2, sequence number, publisher GID
    inbox: collections.deque[tuple[float, int, float, float, int, bytes]] = collections.deque()
    echo = MissionEcho(names, log)
    rows: CommandLog | None = None

    # (arrival wall ns, sample): Zenoh's thread only stamps and queues each command
    arrived: collections.deque[tuple[int, Any]] = collections.deque()

    def on_arrival(sample: Any) -> None:
        arrived.append((time.time_ns(), sample))

    def on_cmd(sample: Any, t_ns: int) -> None:
        # decoded, checked and logged by the tick loop, with the instant it arrived
        i = index.get(key_robot(sample.key_expr))
        if i is None:
            rep.others += 1
            return
        raw = payload(sample)
        try:
            u1, u2 = read_twist(raw, sample.key_expr)
            seq, t_src, gid = (-1, None, b"") if sample.attachment is None \
                else decode_attachment(sample.attachment)
        except GARBAGE as exc:
            log.event("bad cmd_vel", f"{brief(raw)} for {names[i]} ignored "
                      f"({type(exc).__name__}: {exc})")
            return
        u = admit_command(u1, u2, u1max[i], u2max[i], log)
        if u is None:
            return
        rep.commands += 1
        if t_src is not None:
            rep.command_latency_ms.add((t_ns - t_src) * 1e-6)
            if rows is not None:
                rows.row(seq, t_src, t_ns, i)
        inbox.append((t_ns * 1e-9, i, u[0], u[1], seq, gid))

    def any_robot(topic: str, msgtype: str) -> str:
        return topic_key(f"/robot/{topic}", msgtype, domain_id).replace("/robot/", "/*/", 1)

    M.warm_up()
    session, tx = open_clients(endpoint)  # receive; the publishers and tokens
    try:
        if command_log is not None:
            rows = CommandLog(command_log)  # (closed at the end)
        ctl = RunControl(session, run, log)
        # commands as Twist or TwistStamped, whichever the supervisor sends (``**``: any
        # type), of this host's robots only where a few name prefixes cover them
        # (a callback that stamps and queues: the tick loop then sleeps to its tick
        # instead of polling a FIFO every 0.5 ms, whose wake-ups cost each host about
        # 4 % of a core; docs/performance.md)
        cmd_subs = [session.declare_subscriber(f"{domain_id}/{p}/cmd_vel/**", on_arrival)
                    for p in robot_patterns(names, n_total)]

        def drain() -> None:
            while arrived:
                t_ns, smp = arrived.popleft()
                on_cmd(smp, t_ns)

        def on_mission(sample: Any) -> None:
            # (the key names another host's robot: not this host's to check or log)
            if (robot := key_robot(sample.key_expr)) in index:
                echo.receive(payload(sample), robot)

        subs: list[Any] = [*cmd_subs, *ctl.subs, session.declare_subscriber(
            any_robot("mission", M.MISSION), on_mission)]
        pubs = [tx.declare_publisher(topic_key(f"/{nm}/odom", M.ODOMETRY, domain_id))
                for nm in names]
        state_pubs = [tx.declare_publisher(topic_key(f"/{nm}/mission_state", M.MISSION,
                                                          domain_id)) for nm in names]
        tokens = [t for j, nm in enumerate(names)
                  for t in robot_node(tx, nm, domain_id, node_id=j * NODE_IDS)]
        gid = os.urandom(16)
        epoch = ctl.wait_start(session, names, wait, 0.5)
        if epoch is None:
            rep.ended_by = "no start"
            rep.warnings = dict(log.counts)
            return rep
        clock = Clock(epoch, time_scale)
        rep.epoch = clock.epoch
        cpu0 = time.process_time()
        up = Uplink(models, n)
        X = np.asarray(x0, dtype=np.float64).reshape(n, 3).copy()
        U = np.zeros((n, 2))
        t_cur = np.zeros(n)
        t_cmd = np.zeros(n)
        held_seq = np.full(n, -1, np.int64)  # sequence number and publisher held
        held_gid = [b""] * n
        k = 0
        every = max(1, round(1.0 / h))
        while not ctl.ended.is_set():
            tk = k * h
            if tk > lifetime:
                rep.ended_by = "lifetime"
                break
            t_wall = clock.epoch + tk / time_scale
            while (left := t_wall - time.time()) > 0:
                time.sleep(left)
            drain()
            rep.tick_lateness_ms.add((time.time() - clock.epoch - tk / time_scale) * 1e3)
            due = []
            while inbox and (inbox[0][0] - clock.epoch) * time_scale <= tk:
                tw, i, u1, u2, seq, pub = inbox.popleft()
                if discard_stale and pub == held_gid[i] and seq < held_seq[i]:
                    rep.stale += 1
                    continue
                held_seq[i], held_gid[i] = seq, pub
                due.append((tw, i, u1, u2))
            # the commands that arrived before this tick, each at its instant: in rounds
            # (each robot's first, then its second...), each round vectorised
            while due:
                first: dict[int, tuple[float, float, float]] = {}
                later = []
                for tw, i, u1, u2 in due:
                    if i in first:
                        later.append((tw, i, u1, u2))
                    else:
                        first[i] = ((tw - clock.epoch) * time_scale, u1, u2)
                idx = np.fromiter(first, np.int64, len(first))
                v = np.array(list(first.values()))
                ta = np.maximum(t_cur[idx], v[:, 0])
                _advance(X, U, t_cur, t_cmd, ta, watchdog, rep, idx)
                U[idx] = v[:, 1:]
                t_cmd[idx] = ta
                due = later
            _advance(X, U, t_cur, t_cmd, tk, watchdog, rep, slice(None))
            for i, nm in enumerate(names):
                raw = M.odometry_bytes(tk, nm, X[i, 0], X[i, 1], X[i, 2], U[i, 0], U[i, 1])
                if models is None:  # (the common case without a closure per robot)
                    pubs[i].put(raw, attachment=encode_attachment(k, time.time_ns(), gid))
                    continue

                def put(i: int = i, raw: bytes = raw, k: int = k) -> None:
                    pubs[i].put(raw, attachment=encode_attachment(k, time.time_ns(), gid))
                up.send(i, k, t_wall, time_scale, put)
            echo.tick(k, every, clock.epoch, lambda i, raw: state_pubs[i].put(raw))
            rep.ticks += 1
            k += 1
        up.close()
        rep.cpu_s = time.process_time() - cpu0
        drain()  # (commands that came with the end message: recorded, not applied)
        rep.lost_reports = list(up.lost)
        if not rep.ended_by:
            rep.ended_by = "end"
        rep.final = X.tolist()
        for s in subs:
            s.undeclare()
        log.flush()
        rep.warnings = dict(log.counts)
        for tok in tokens:
            tok.undeclare()
        return rep
    finally:
        tx.close()
        session.close()
        if rows is not None:
            rows.close()


def _advance(X: np.ndarray, U: np.ndarray, t_cur: np.ndarray, t_cmd: np.ndarray, t: Any,
             watchdog: float, rep: HostReport, sel: Any) -> None:
    """Move the robots ``sel`` from ``t_cur`` to ``t`` (s, one or one per robot) under
    their held ``U`` (exact arcs),
    stopping each at ``t_cmd + watchdog`` (then ``U`` = 0, the stop counted)."""
    t_stop = t_cmd[sel] + watchdog
    moving = np.any(U[sel] != 0.0, axis=-1)
    dt = np.clip(np.minimum(t, t_stop) - t_cur[sel], 0.0, None)
    dt = np.where(moving, np.where(t > t_stop, dt, t - t_cur[sel]), 0.0)
    X[sel] = arc_step(X[sel], U[sel], dt)
    stop = moving & (t > t_stop)
    if np.any(stop):
        rep.watchdog_stops += int(stop.sum())
        Us = U[sel]
        Us[stop] = 0.0
        U[sel] = Us
    t_cur[sel] = t
