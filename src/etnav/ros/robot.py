"""One simulated robot on the live link (``etnav robot``): its exact unicycle motion
under the held command, the watchdog, and its report every tick.

The robot subscribes to ``/<name>/cmd_vel`` (``geometry_msgs/msg/Twist``) and publishes
``/<name>/odom`` (``nav_msgs/msg/Odometry``: true pose, held velocity, stamped with the
tick's simulated time) on ``rmw_zenoh``'s keys (:mod:`etnav.ros.link`). A command
takes effect when it arrives (its arrival's simulated time); between events the pose
follows the exact arc (:func:`etnav.model.unicycle.arc_step`). The watchdog stops the
robot ``watchdog`` simulated seconds after the last command arrived. The robot ends by
itself: on the supervisor's end message, or past its lifetime.

The robot also keeps its mission's state for the supervisor: the last
``/<name>/mission`` message (``diagnostic_msgs/msg/DiagnosticStatus``: current leg,
state, end time) is echoed on ``/<name>/mission_state`` with the run's clock epoch,
every simulated second and at once when it changes, with or without a supervisor
running. A restarted supervisor resumes every mission from these reports
(:func:`etnav.ros.supervisor.run_supervisor`).

What comes from the wire is checked (:mod:`etnav.ros.guard`): a non-finite command is
refused (the held one stays), a finite one is clamped to the robot's limits, and a
payload on ``cmd_vel``, ``mission`` or the start key that does not decode is ignored;
each logged once per burst (:class:`etnav.ros.burstlog.BurstLog`), counted in the
report's ``warnings``.
"""

from __future__ import annotations

import collections
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validate import check_real
from ..model.limits import Limits
from ..model.unicycle import arc_step
from . import messages as M
from .burstlog import BurstLog
from .graph import declare_node
from .guard import GARBAGE, admit_command, brief, payload, read_mission, read_start, read_twist
from .link import (
    Clock,
    Endpoint,
    check_run,
    control_key,
    decode_attachment,
    encode_attachment,
    open_client,
    topic_key,
)
from .netem import DelayLine, LinkModel
from .security import Security
from .stats import CommandLog, Quantiles

__all__ = ["MissionEcho", "RobotReport", "RunControl", "Uplink", "robot_node", "run_robot"]


@dataclass
class RobotReport:
    """What a robot process did (printed as JSON by ``etnav robot --json``)."""

    name: str
    ticks: int = 0
    commands: int = 0
    watchdog_stops: int = 0
    ended_by: str = ""
    final: list[float] = field(default_factory=list)
    #: wall-clock latency of the commands, ms: arrival minus the attachment's timestamp
    #: (a sketch: :class:`etnav.ros.stats.Quantiles`, bounded memory)
    command_latency_ms: Quantiles = field(default_factory=Quantiles)
    #: commands ignored as older than the held one; reports the network model lost
    stale: int = 0
    lost_reports: int = 0
    #: what was refused, clamped or did not decode: each kind's count
    #: (:class:`etnav.ros.burstlog.BurstLog`'s, e.g. ``"refused cmd_vel"``)
    warnings: dict[str, int] = field(default_factory=dict)


#: The topics of a robot's node (:func:`robot_node`): its publishers, its subscriptions.
#: A robot takes ``cmd_vel`` as ``Twist`` or ``TwistStamped`` (whichever the supervisor
#: sends, ``--cmd-vel-stamped``), so its node has a subscription of each type, as a ROS 2
#: node with two subscriptions on that topic would.
ROBOT_PUBLISHES = (("odom", M.ODOMETRY), ("mission_state", M.MISSION))
ROBOT_SUBSCRIBES = (("cmd_vel", M.TWIST), ("cmd_vel", M.TWIST_STAMPED), ("mission", M.MISSION))


def robot_node(session: Any, name: str, domain_id: int = 0, node_id: int = 0) -> list[Any]:
    """The liveliness tokens of robot ``name``'s node (``rmw_zenoh``'s, so that ROS 2
    graph tools see the node and its topics): node ``node_id`` of the session's context,
    its entities numbered from ``node_id + 1`` (one counter per context, as in
    ``rmw_zenoh``; a robot host has one context for all its robots)."""
    return declare_node(session, name, [(f"/{name}/{t}", ty) for t, ty in ROBOT_PUBLISHES],
                        [(f"/{name}/{t}", ty) for t, ty in ROBOT_SUBSCRIBES], domain_id,
                        node_id=node_id)


#: Ids a robot's node takes in its context: the node and one per topic.
NODE_IDS = 1 + len(ROBOT_PUBLISHES) + len(ROBOT_SUBSCRIBES)


class RunControl:
    """A run's control plane on ``session``, as a robot process or host sees it: the
    start message (the clock's epoch), the end message, and the ready messages sent
    until the start. A start message that does not decode is ignored (logged on
    ``log``)."""

    def __init__(self, session: Any, run: str, log: BurstLog | None = None) -> None:
        self.run = run
        self.ended = threading.Event()
        self._start: list[float] = []
        self.log = log if log is not None else BurstLog(run)

        def on_start(sample: Any) -> None:
            if self._start:
                return
            raw = payload(sample)
            try:
                self._start.append(read_start(raw))
            except GARBAGE as exc:
                self.log.event("bad start", f"{brief(raw)} ignored ({type(exc).__name__}: "
                               f"{exc})")

        self.subs = [session.declare_subscriber(control_key(run, "start"), on_start),
                     session.declare_subscriber(control_key(run, "end"),
                                                lambda s: self.ended.set())]

    def wait_start(self, session: Any, names: Sequence[str], wait: float, period: float
                   ) -> float | None:
        """Put each of ``names``' ready message every ``period`` s until the start (or
        the end) comes; the run's epoch (Unix s; now if the end came first), ``None``
        when neither came within ``wait`` wall-clock s."""
        t0 = time.time()
        while not self._start and not self.ended.is_set():
            for nm in names:
                session.put(control_key(self.run, "ready", nm), b"1")
            if time.time() - t0 > wait:
                return None
            time.sleep(period)
        return self._start[0] if self._start else time.time()


class MissionEcho:
    """The mission states of robots ``names`` (each the merge of the ``/<name>/mission``
    messages received: leg, state, end time) and their echo on ``/<name>/mission_state``.

    :meth:`receive` may run in Zenoh's threads: a robot's state is replaced whole, then
    flagged, so that :meth:`tick` (the tick loop) reads the newest one. A message that
    does not decode, or names another robot than its key's, is ignored (logged on
    ``log``)."""

    def __init__(self, names: Sequence[str], log: BurstLog | None = None) -> None:
        self.names = list(names)
        self.log = log if log is not None else BurstLog("mission echo")
        self.index = {nm: i for i, nm in enumerate(self.names)}
        self._state: list[dict[str, str]] = [{"leg": "0", "state": "running", "t_end": "nan"}
                                             for _ in self.names]
        self._changed = [False] * len(self.names)
        self._raw: list[bytes | None] = [None] * len(self.names)  # serialised echo

    def receive(self, raw: bytes, key: str | None = None) -> None:
        """Merge a serialised ``/<robot>/mission`` message into that robot's state (with
        ``key``, the robot the message's key names: it must be the payload's)."""
        try:
            robot, vals = read_mission(raw)
        except GARBAGE as exc:
            self.log.event("bad mission", f"{brief(raw)} ignored ({type(exc).__name__}: "
                           f"{exc})")
            return
        i = self.index.get(robot)
        if i is None or (key is not None and key != robot):
            self.log.event("refused mission", f"a mission message naming {robot!r} on "
                           f"{key!r}'s key ignored")
            return
        new = dict(self._state[i])
        new.update((k, vals[k]) for k in ("leg", "state", "t_end") if k in vals)
        self._state[i] = new
        self._changed[i] = True

    def tick(self, k: int, every: int, epoch: float, put: Callable[[int, bytes], None]
             ) -> None:
        """At tick ``k``: ``put(i, raw)`` each robot's echo (with the run's ``epoch``) that
        is due: every ``every`` ticks (robot ``i`` at the ticks ``k = -i mod every``, a
        host's robots spread over the second) and at once after a change."""
        for i in range(len(self.names)):
            if (k + i) % every != 0 and not self._changed[i]:
                continue
            if self._changed[i] or self._raw[i] is None:
                self._changed[i] = False
                # (serialised once per change: the state is the same between changes)
                self._raw[i] = M.serialize(M.mission_status(
                    self.names[i], {**self._state[i], "epoch": epoch}))
            put(i, self._raw[i])  # type: ignore[arg-type]


class Uplink:
    """The reports' side of the network model (:class:`etnav.ros.netem.LinkModel`, one
    per robot, or ``None``: a perfect link): each report is put at once, held for its
    modelled delay (:class:`etnav.ros.netem.DelayLine`), or dropped (counted per robot
    in :attr:`lost`)."""

    def __init__(self, models: Sequence[LinkModel] | None, n: int) -> None:
        self.models = models
        self.dline = DelayLine() if models is not None else None
        self.lost = [0] * n

    def send(self, i: int, k: int, t_wall: float, time_scale: float,
             put: Callable[[], None]) -> None:
        """Robot ``i``'s report of tick ``k`` (due at wall time ``t_wall``): ``put`` it."""
        d = self.models[i].report(k) if self.models is not None else 0.0
        if d is None:
            self.lost[i] += 1
        elif d == 0.0 or self.dline is None:
            put()
        else:
            self.dline.submit(t_wall + d / time_scale, put)

    def close(self) -> None:
        if self.dline is not None:
            self.dline.close(flush=False)


def run_robot(name: str, x0: np.ndarray, h: float, endpoint: Endpoint, *, run: str = "etnav",
              time_scale: float = 1.0, watchdog: float = 0.5, lifetime: float = 600.0,
              wait: float = 60.0, domain_id: int = 0,
              security: Security | None = None, model: LinkModel | None = None,
              discard_stale: bool = True, limits: Limits | None = None,
              command_log: str | os.PathLike[str] | None = None) -> RobotReport:
    """Run robot ``name`` from pose ``x0`` (m, m, rad) with tick ``h`` s until the
    supervisor ends the run or ``lifetime`` simulated seconds pass (or no start comes
    within ``wait`` wall-clock seconds). With ``security`` it logs in as ``name``. With
    ``model`` (:class:`etnav.ros.netem.LinkModel` of this robot) each report is lost or
    delayed as the fleet's uplink model draws it. With ``discard_stale`` a command older
    (sequence number, same publisher) than the one held is ignored, as in the fleet.
    A command is clamped to ``limits`` (:class:`etnav.model.limits.Limits`, scalar
    bounds; its defaults without), a non-finite one refused (:mod:`etnav.ros.guard`).
    ``command_log``: a CSV file of the commands received, as
    :func:`etnav.ros.host.run_host` writes it (robot index 0)."""
    check_run("run", run)
    wait = float(check_real("wait", wait, low=0.0, where="run_robot"))
    lim = limits if limits is not None else Limits()
    u1max = float(check_real("limits.u1max", lim.u1max, low=0.0, where="run_robot"))
    u2max = float(check_real("limits.u2max", lim.u2max, low=0.0, where="run_robot"))
    rep = RobotReport(name=name)
    log = BurstLog(name)
    # arrival (wall s), u1, u2, sequence number, publisher GID
    inbox: collections.deque[tuple[float, float, float, int, bytes]] = collections.deque()
    rows: CommandLog | None = None

    def on_cmd(sample: Any) -> None:
        # the arrival instant is taken here, in Zenoh's thread, before anything else
        t_ns = time.time_ns()
        raw = payload(sample)
        try:
            u1, u2 = read_twist(raw, sample.key_expr)
            seq, t_src, gid = (-1, None, b"") if sample.attachment is None \
                else decode_attachment(sample.attachment)
        except GARBAGE as exc:
            log.event("bad cmd_vel", f"{brief(raw)} ignored ({type(exc).__name__}: {exc})")
            return
        u = admit_command(u1, u2, u1max, u2max, log)
        if u is None:
            return
        if t_src is not None:
            rep.command_latency_ms.add((t_ns - t_src) * 1e-6)
            if rows is not None:
                rows.row(seq, t_src, t_ns, 0)
        inbox.append((t_ns * 1e-9, u[0], u[1], seq, gid))

    echo = MissionEcho([name], log)

    M.warm_up()
    session = open_client(endpoint, security, name)
    try:
        if command_log is not None:
            rows = CommandLog(command_log)  # (closed at the end)
        ctl = RunControl(session, run, log)
        # commands as Twist or TwistStamped, whichever the supervisor sends
        subs = [*(session.declare_subscriber(topic_key(f"/{name}/cmd_vel", ty, domain_id),
                                             on_cmd) for ty in (M.TWIST, M.TWIST_STAMPED)),
                session.declare_subscriber(topic_key(f"/{name}/mission", M.MISSION, domain_id),
                                           lambda s: echo.receive(payload(s), name))]
        odom_pub = session.declare_publisher(topic_key(f"/{name}/odom", M.ODOMETRY, domain_id))
        state_pub = session.declare_publisher(topic_key(f"/{name}/mission_state", M.MISSION,
                                                        domain_id))
        tokens = robot_node(session, name, domain_id)
        gid = os.urandom(16)
        epoch = ctl.wait_start(session, [name], wait, 0.1)
        if epoch is None:
            rep.ended_by = "no start"
            rep.warnings = dict(log.counts)
            return rep
        clock = Clock(epoch, time_scale)
        X = np.asarray(x0, dtype=np.float64).copy()
        U = np.zeros(2)
        t_cur = 0.0
        t_cmd = 0.0  # arrival of the last command (simulated time)
        held = (-1, b"")  # sequence number and publisher of the held command
        up = Uplink([model] if model is not None else None, 1)
        k = 0
        every = max(1, round(1.0 / h))
        while not ctl.ended.is_set():
            tk = k * h
            if tk > lifetime:
                rep.ended_by = "lifetime"
                break
            clock.sleep_until(tk)
            # commands that arrived before this tick, in order, each at its instant
            while inbox and (inbox[0][0] - clock.epoch) * time_scale <= tk:
                tw, u1, u2, seq, pub = inbox.popleft()
                if discard_stale and pub == held[1] and seq < held[0]:
                    rep.stale += 1
                    continue
                held = (seq, pub)
                ta = max(t_cur, (tw - clock.epoch) * time_scale)
                X, U = _move(X, U, t_cur, ta, t_cmd, watchdog, rep)
                t_cur = ta
                U = np.array([u1, u2])
                t_cmd = ta
                rep.commands += 1
            X, U = _move(X, U, t_cur, tk, t_cmd, watchdog, rep)
            t_cur = tk
            raw = M.odometry_bytes(tk, name, X[0], X[1], X[2], U[0], U[1])

            def put(raw: bytes = raw, k: int = k) -> None:
                odom_pub.put(raw, attachment=encode_attachment(k, time.time_ns(), gid))
            up.send(0, k, clock.epoch + tk / time_scale, time_scale, put)
            echo.tick(k, every, clock.epoch, lambda i, raw: state_pub.put(raw))
            rep.ticks += 1
            k += 1
        up.close()
        rep.lost_reports = up.lost[0]
        if not rep.ended_by:
            rep.ended_by = "end"
        rep.final = [float(v) for v in X]
        for s in [*subs, *ctl.subs]:
            s.undeclare()
        log.flush()
        rep.warnings = dict(log.counts)
        for tok in tokens:
            tok.undeclare()
        return rep
    finally:
        session.close()
        if rows is not None:
            rows.close()


def _move(X: np.ndarray, U: np.ndarray, t_from: float, t_to: float, t_cmd: float,
          watchdog: float, rep: RobotReport) -> tuple[np.ndarray, np.ndarray]:
    """Pose at ``t_to`` from the pose ``X`` at ``t_from`` under the held ``U``; the
    watchdog stops the robot at ``t_cmd + watchdog`` (then ``U`` becomes zero and the
    stop is counted). Returns ``(X, U)``."""
    t_stop = t_cmd + watchdog
    if t_to <= t_stop or not np.any(U != 0.0):
        return arc_step(X, U, t_to - t_from), U
    if t_from < t_stop:
        X = arc_step(X, U, t_stop - t_from)
    rep.watchdog_stops += 1
    return X, np.zeros(2)
