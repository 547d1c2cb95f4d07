"""The supervisor on the live link (``etnav supervise``): the missions and the event
trigger (9) of a fleet scenario, against live robots.

Every tick ``t_k = k h`` it waits for each active robot's report of ``t_k``
(``/<robot>/odom``) until half a tick has passed, then, for the robots with a fresh
report (all at once, with NumPy: :mod:`etnav.ros.ticks`):
advances the mission when the pose is within the waypoint's radius (the last one: the
mission is complete and a zero ``Twist`` stops the robot), computes the law's command on
the pose relative to the waypoint (the law's NumPy mirror, :meth:`etnav.laws.Law.mirror`)
and asks the trigger whether to send it (the first tick of a leg always sends); with
nothing sent for the network's keepalive period it re-sends the held command (for the
robot's watchdog), as the simulated fleet does (``docs/fleet.md``).

Restart: the supervisor tells each robot its mission's state (``/<robot>/mission``: leg,
state, end time) and the robots echo it with the run's clock epoch
(``/<robot>/mission_state``) whether a supervisor runs or not. A supervisor that finds
the robots already reporting a running mission (instead of waiting to start) resumes
the run: the same clock, each mission at its reported leg, completed ones as they ended.
"""

from __future__ import annotations

import json
import math
import os
import sys
import threading
import time
from typing import Any

import numpy as np

from .._validate import check_real
from ..errors import ValidationError
from ..fleet.missions import pack_missions
from ..fleet.scenario import Scenario
from ..simulate import default_t_max
from ..triggers import EventTriggered, Periodic
from . import messages as M
from .bag import RobotTrack
from .bagstream import BagStream
from .burstlog import BurstLog
from .frames import PUBLISHES as FRAMES
from .frames import LinkFrames
from .graph import declare_node
from .guard import GARBAGE, brief, key_robot, payload, read_mission
from .interrupt import on_sigint, restore_sigint
from .link import (
    Clock,
    Endpoint,
    check_run,
    control_key,
    encode_attachment,
    open_clients,
    topic_key,
)
from .liverun import LiveRun
from .netem import DelayLine, LinkModel, Reports
from .scenario import check_live_scenario, robot_names, scenario_law
from .security import SUPERVISOR, Security
from .stats import Quantiles
from .ticks import Decisions, ReportBook, keyed_reports

__all__ = ["SUPERVISOR_NODE", "LiveRun", "robot_names", "run_supervisor", "scenario_law"]

#: The supervisor's ROS 2 node name (its liveliness tokens, :mod:`etnav.ros.graph`).
SUPERVISOR_NODE = "etnav_supervisor"


def run_supervisor(sc: Scenario, endpoint: Endpoint, *, run: str = "etnav",
                   time_scale: float = 1.0, wait: float = 120.0, domain_id: int = 0,
                   start_delay: float = 0.5, security: Security | None = None,
                   lost_after: float = 30.0, emulate: bool = False,
                   foxglove_port: int | None = None, cmd_vel_stamped: bool = False,
                   record: bool = True, bag: BagStream | None = None) -> LiveRun:
    """Supervise the scenario's robots (``etnav robot`` processes, named
    :func:`robot_names`) until every mission is over; then publish the end message.

    Waits up to ``wait`` wall-clock seconds for every robot's ready message, then
    publishes the start epoch ``start_delay`` s ahead. A robot whose newest report is
    older than ``lost_after`` simulated seconds is marked ``"lost"`` and the others go
    on (a killed robot process; the robot's own watchdog stops a robot that is only
    cut off). With ``emulate`` the scenario's network model (``sc.network``, draws of
    ``sc.seed``; :mod:`etnav.ros.netem`) acts on the link: commands are lost, delayed and
    duplicated as in the simulated fleet, a report counts from its modelled arrival on,
    and lost commands are repaired as the fleet does (the robots must emulate too).

    A report or mission echo counts only for the robot whose key it came on: one naming
    another robot, or one that does not decode, is ignored and logged once per burst
    (``live.refused_reports`` in the summary). With ``foxglove_port`` the run is served
    live to the Foxglove app on that port of 127.0.0.1 (:class:`etnav.ros.view.LiveView`;
    0: any free port, printed on stderr). With ``cmd_vel_stamped`` the commands are
    ``geometry_msgs/msg/TwistStamped`` (stamped with the tick's simulated time, frame
    ``<robot>/base_link``) instead of ``Twist``; the robots take either.

    With ``record`` (the default) the run keeps what a bag of it needs: every report,
    command, leg start and per-second status (:attr:`LiveRun.tracks`, and the sent log of
    ``extra``), which grows with the run. Without it only running counts and quantile
    sketches are kept (:mod:`etnav.ros.stats`): bounded memory for a long run; the
    tracks are then empty and ``extra["sent_log"]`` is None. With ``bag``
    (:class:`etnav.ros.bagstream.BagStream`, which the caller closes) the run streams its
    reports, commands, leg starts and statuses into that bag as it goes."""
    import zenoh

    check_run("run", run)
    wait = float(check_real("wait", wait, low=0.0, where="run_supervisor"))
    lost_after = float(check_real("lost_after", lost_after, low=0.0, where="run_supervisor"))
    check_live_scenario(sc, "supervise")
    trig = sc.trigger
    if not isinstance(trig, (EventTriggered, Periodic)):
        raise ValidationError("trigger", trig.name, "event or periodic on the live link")
    if np.ndim(trig.rate_hz) != 0:
        raise ValidationError("trigger.rate_hz", trig.rate_hz, "one scalar rate")
    law = scenario_law(sc)
    names = robot_names(sc)
    n = len(names)
    h = 1.0 / float(trig.rate_hz)
    wp, rad, _, nwp = pack_missions(sc.missions, sc.x0, np.full(n, float(sc.eps)))
    u1max = np.broadcast_to(np.asarray(sc.limits.u1max, float), (n,)).copy()
    u2max = np.broadcast_to(np.asarray(sc.limits.u2max, float), (n,)).copy()
    lengths = np.array([m.length(sc.x0[i]) for i, m in enumerate(sc.missions)])
    tmax = (np.broadcast_to(np.asarray(sc.t_max, float), (n,)).copy() if sc.t_max is not None
            else np.asarray(default_t_max(lengths, u1max), float))
    nka = sc.network.keepalive_period(h)
    is_event = isinstance(trig, EventTriggered)
    dec = Decisions(law, wp, rad, nwp, u1max, u2max, tmax, is_event,
                    float(np.asarray(trig.alpha)) if isinstance(trig, EventTriggered) else 0.0,
                    isinstance(trig, EventTriggered) and trig.tie == "hold", int(nka),
                    float(lost_after))
    net = sc.network
    models = [LinkModel(net, sc.seed, i, h) for i in range(n)] if emulate else None
    inbox = [Reports(m) for m in models] if models is not None else None
    dline = DelayLine() if models is not None else None
    dmax = net.downlink.max_delay

    lock = threading.Condition()
    book = ReportBook(n, record)
    refused = [0]  # reports ignored: naming another robot than their key's, or garbage
    ready: set[str] = set()
    states: dict[int, dict[str, str]] = {}  # the robots' mission_state echoes
    clock_box: list[Clock] = []
    index = {nm: i for i, nm in enumerate(names)}
    log = BurstLog("supervisor")
    echo_keys = ("leg", "state", "t_end", "epoch")

    def on_state(sample: Any) -> None:
        raw = payload(sample)
        i = index.get(key_robot(sample.key_expr))
        try:
            robot, vals = read_mission(raw)
            if not all(k in vals for k in echo_keys):
                raise KeyError("leg, state, t_end and epoch")
        except GARBAGE as exc:
            log.event("bad mission_state", f"{brief(raw)} on {sample.key_expr} ignored "
                      f"({type(exc).__name__}: {exc})")
            return
        if i is None or robot != names[i]:
            whose = f"{names[i]!r}'s key" if i is not None else \
                f"{sample.key_expr} (no robot of this scenario)"
            log.event("refused mission_state", f"an echo naming {robot!r} on {whose} "
                      "ignored (a report counts only for the robot of its key)")
            return
        states[i] = vals

    def on_ready(sample: Any) -> None:
        with lock:
            ready.add(str(sample.key_expr).rsplit("/", 1)[1])
            lock.notify_all()

    M.warm_up()
    session, tx = open_clients(endpoint, security, SUPERVISOR)  # receive, publish
    sig_prev: Any = None  # the SIGINT handler the run replaced (restored on the way out)
    view: Any = None  # the Foxglove server, with foxglove_port
    try:
        if foxglove_port is not None:
            from .view import LiveView

            w = sc.world
            # before the robots are awaited: a port in use fails at once
            view = LiveView(names, 0.25 if w is None else w.footprint, port=foxglove_port,
                            has_map=w is not None)
            print(f"foxglove: ws://127.0.0.1:{view.port} (Open connection, Foxglove "
                  "WebSocket)", file=sys.stderr, flush=True)
        # secured: one subscriber per robot on its exact key (a wildcard one would not
        # pass the access control: a robot may see only its own topics); else one
        # wildcard subscriber per topic (zenoh-python runs each subscriber's callbacks
        # in a thread of its own: a thousand of them swamp the process)
        who = names if security is not None else ["*"]
        # the reports wait in a FIFO that the tick loop drains itself: no callback thread
        # fighting the loop for the interpreter lock at every report (with a thousand
        # robots that starved the reports and built up seconds of queue on the router)
        odom_subs = [session.declare_subscriber(
            topic_key(f"/{nm}/odom", M.ODOMETRY, domain_id),
            zenoh.handlers.FifoChannel(1 << 16)) for nm in who]
        subs: list[Any] = list(odom_subs)
        # the echoes matter only until the start (to resume a run): they wait in a ring
        # that the wait for the robots drains, undeclared then (a thousand robots echo a
        # thousand a second, which the router would go on forwarding)
        state_subs = [session.declare_subscriber(
            topic_key(f"/{nm}/mission_state", M.MISSION, domain_id),
            zenoh.handlers.RingChannel(max(1024, 4 * n))) for nm in who]
        subs += [session.declare_subscriber(control_key(run, "ready", "*"), on_ready)]
        cmd_type = M.TWIST_STAMPED if cmd_vel_stamped else M.TWIST
        pubs = [tx.declare_publisher(topic_key(f"/{nm}/cmd_vel", cmd_type, domain_id))
                for nm in names]
        mpubs = [tx.declare_publisher(topic_key(f"/{nm}/mission", M.MISSION, domain_id))
                 for nm in names]

        def drain() -> int:
            """Book the reports that came; their number. The payloads only, per sample;
            decoded together (etnav.ros.ticks)."""
            raws = []
            keys = []  # the robot each report's key names (a report counts for it only)
            for sub in odom_subs:
                while (smp := sub.try_recv()) is not None:
                    raws.append(smp.payload.to_bytes())
                    keys.append(index.get(key_robot(smp.key_expr), -1))
            if not raws:
                return 0
            tw = time.time()  # (the arrival instant: this drain's)
            (idx, t, X, V), foreign, bad = keyed_reports(raws, np.asarray(keys, np.int64), n)
            if foreign:
                log.event("refused odom", f"{foreign} report(s) naming another robot than "
                          "the one of their key ignored (a report counts only for the "
                          "robot of its key)")
            if bad:
                log.event("bad odom", f"{bad} report(s) that are no etnav Odometry of "
                          "this scenario's robots ignored")
            refused[0] += foreign + bad
            book.add(idx, t, X, V)
            if bag is not None:
                bag.reports(idx, t, X, V)
            if clock_box:
                c = clock_box[0]
                book.latency_ms.add((tw - (c.epoch + t / c.time_scale)) * 1e3)
            if inbox is not None:
                for a, i in enumerate(idx.tolist()):
                    inbox[i].add(round(t[a] / h), (t[a], X[a], V[a]))
            return len(raws)

        tokens = declare_node(
            tx, SUPERVISOR_NODE,
            [(f"/{nm}/{t}", ty) for nm in names for t, ty in (("cmd_vel", cmd_type),
                                                             ("mission", M.MISSION))]
            + list(FRAMES),
            [(f"/{nm}/{t}", ty) for nm in names for t, ty in (("odom", M.ODOMETRY),
                                                             ("mission_state", M.MISSION))],
            domain_id)
        frames = LinkFrames(tx, names, domain_id)  # /tf and /clock on the link
        gid = os.urandom(16)
        t_wait = time.time()
        with lock:
            while not set(names) <= ready | {names[i] for i in states}:
                if time.time() - t_wait > wait:
                    missing = sorted(set(names) - ready - {names[i] for i in states})
                    raise ValidationError("robots", f"{len(missing)} not ready: "
                                          f"{', '.join(missing[:5])}",
                                          f"every robot of the scenario within {wait} s")
                lock.wait(0.1)
                for sub in state_subs:
                    while (smp := sub.try_recv()) is not None:
                        on_state(smp)
            resumed = {i: dict(v) for i, v in states.items()}
        for sub in state_subs:
            sub.undeclare()
        # robots reporting a running clock: resume that run (a restarted supervisor);
        # the start is sent either way, for robots still waiting for one
        epoch = float(next(iter(resumed.values()))["epoch"]) if resumed \
            else time.time() + start_delay
        clock = Clock(epoch, time_scale)
        tx.put(control_key(run, "start"), json.dumps({"epoch": clock.epoch}).encode())
        clock_box.append(clock)
        clock.sleep_until(0.0)
        wall0 = time.perf_counter()
        cpu0 = (time.process_time(), time.thread_time())

        missed = np.zeros(n, np.int64)
        lost_dn = np.zeros(n, np.int64)
        n_sent = np.zeros(n, np.int64)
        cmd_log: list[tuple[np.ndarray, float, np.ndarray]] = []  # robots, t, commands
        goal_t: list[list[float]] = [[] for _ in range(n)]
        goals: list[list[np.ndarray]] = [[] for _ in range(n)]
        diag: list[tuple[float, list[tuple[int, str, dict[str, Any]]]]] = []
        late = Quantiles()
        seq = 0
        sent_log: list[tuple[int, int, int]] = []  # first sequence number, count, instant
        k = 0
        for i, v in resumed.items():
            dec.leg[i] = min(int(v["leg"]), int(nwp[i]) - 1)
            if v["state"] in ("completed", "time_limit"):
                dec.done[i] = True
                dec.status[i] = v["state"]
                dec.T[i] = float(v["t_end"])
        if resumed:
            k = math.floor(clock.now() / h) + 1
        dec.k_tx[:] = k
        t_resume = k * h if resumed else None

        def send_mission(i: int) -> None:
            mpubs[i].put(M.serialize(M.mission_status(names[i], {
                "leg": int(dec.leg[i]), "state": dec.status[i], "t_end": float(dec.T[i]),
                "epoch": clock.epoch})))

        def send(ids: np.ndarray, U: np.ndarray, t: float, t_dec: int,
                 stop: bool = False) -> None:
            """Commands ``U`` (m, 2) to the robots ``ids``, in that order. A stop is the
            mission's end, which the simulated robot makes by itself: never lost nor
            delayed by the model."""
            nonlocal seq
            if ids.size == 0:
                return
            if record:
                sent_log.append((seq, int(ids.size), t_dec))
                cmd_log.append((ids, t, U.copy()))
            if bag is not None:
                bag.commands(ids, t, U)
            np.add.at(n_sent, ids, 1)
            for i, u1, u2 in zip(ids.tolist(), U[:, 0].tolist(), U[:, 1].tolist(),
                                 strict=True):
                raw = (M.twist_stamped_bytes(t, names[i], u1, u2) if cmd_vel_stamped
                       else M.twist_bytes(u1, u2))
                if models is None or dline is None or stop:
                    pubs[i].put(raw, attachment=encode_attachment(seq, time.time_ns(), gid))
                else:
                    delays = models[i].command(round(t / h))
                    lost_dn[i] += not delays
                    for d in delays:
                        def put(i: int = i, s: int = seq, raw: bytes = raw) -> None:
                            pubs[i].put(raw, attachment=encode_attachment(
                                s, time.time_ns(), gid))
                        dline.submit(clock.epoch + (t + d) / time_scale, put)
                seq += 1

        step = max(1, round(1.0 / h))
        zeros = np.zeros((n, 2))
        # Ctrl-C (SIGINT) ends the run at the next tick with the missions so far
        stop, sig_prev = on_sigint()
        while not dec.done.all() and not stop[0]:
            tk = k * h
            deadline = clock.epoch + (tk + 0.5 * h) / time_scale
            # (a modelled delay lets a tick's due report arrive before the tick itself)
            clock.sleep_until(tk)
            drain()
            if inbox is None:
                waiting = np.flatnonzero(~dec.done & ~(book.t >= tk - 1e-9))
                while waiting.size and time.time() < deadline:
                    time.sleep(max(0.0, min(deadline - time.time(), 5e-4)))
                    if drain():  # (the robots still awaited, looked at only when some came)
                        waiting = waiting[~(book.t[waiting] >= tk - 1e-9)]
            while inbox is not None:
                waiting = np.array([i for i in range(n) if not dec.done[i]
                                    and inbox[i].owed(k)], np.int64)
                if waiting.size == 0 or time.time() >= deadline:
                    break
                time.sleep(max(0.0, min(deadline - time.time(), 5e-4)))
                drain()
            t_dec = time.time_ns()  # the tick's decision instant
            late.add((t_dec * 1e-9 - (clock.epoch + tk / time_scale)) * 1e3)
            if inbox is None:
                ridx = np.flatnonzero(book.fresh & ~dec.done)
                book.fresh[ridx] = False
                r_t, r_X, r_V = book.t[ridx], book.X[ridx], book.V[ridx]
            else:
                got = [(i, r) for i in range(n) if not dec.done[i]
                       and (r := inbox[i].take(k)) is not None]
                ridx = np.array([g[0] for g in got], np.int64)
                r_t = np.array([g[1][0] for g in got], float)
                r_X = np.array([g[1][1] for g in got], float).reshape(-1, 3)
                r_V = np.array([g[1][2] for g in got], float).reshape(-1, 2)
            missed[waiting] += 1
            fin = dec.reach(ridx, r_X, r_t)
            send(fin, zeros[:fin.size], tk, t_dec, stop=True)
            for i in fin.tolist():
                send_mission(i)
            new_leg, upd = dec.decide(ridx, r_X, k)
            for i in new_leg.tolist():
                if record:
                    goal_t[i].append(tk)
                    goals[i].append(wp[i, dec.leg[i]].copy())
                if bag is not None:
                    bag.goal(i, tk, wp[i, dec.leg[i]])
            send(upd, dec.Uh[upd], tk, t_dec)
            sent_now = np.zeros(n, bool)
            sent_now[upd] = True
            repair = None
            if models is not None and net.repair:
                # the report shows the robot not holding the last command although it had
                # time to arrive (lost, or the watchdog stopped it): the fleet's repair rule
                repair = np.zeros(n, bool)
                ok = ((dec.updates[ridx] > 0) & (dec.leg_eval[ridx] == dec.leg[ridx])
                      & np.any(r_V != dec.Uh[ridx], axis=1)
                      & (r_t >= dec.k_tx[ridx] * h + dmax - 1e-9))
                repair[ridx[ok]] = True
                repair &= ~sent_now
            seen = np.where(np.isfinite(book.t), book.t, 0.0)
            todo, kind = dec.upkeep(k, tk, seen, sent_now, repair)
            # one message each, in robot order (stops, repairs and keepalives mixed): in
            # runs of one kind
            cut = np.flatnonzero(np.diff(kind)) + 1
            for ids, kd in zip(np.split(todo, cut) if todo.size else [],
                               kind[np.r_[0, cut]].tolist() if todo.size else [],
                               strict=True):
                send(ids, zeros[:ids.size] if kd == 0 else dec.Uh[ids], tk, t_dec,
                     stop=kd == 0)
                for i in ids.tolist() if kd == 0 else []:
                    send_mission(i)
            # the new legs' mission state after the tick's commands: it is what a
            # restarted supervisor resumes from, not what the robots steer by, and at
            # the start it is one message per robot (1,000 of them at 1,000 robots)
            # that the commands would otherwise wait behind
            for i in new_leg.tolist():
                send_mission(i)
            frames.tick(tk, book.t, book.X)
            if view is not None:
                view.tick(tk, book.X, np.isfinite(book.t), dec.status, dec.leg, n_sent,
                          scene=k % step == 0)
            if (record or bag is not None) and (k % step == 0 or dec.done.all()):
                sts = [(M.OK if s in ("running", "completed") else M.ERROR, s,
                        {"legs_done": int(dec.leg[i]) + (s == "completed"),
                         "waypoints": int(nwp[i]), "messages": int(n_sent[i])})
                       for i, s in enumerate(dec.status)]
                if record:
                    diag.append((tk, sts))
                if bag is not None:
                    bag.diagnostics(tk, sts)
            if bag is not None:
                bag.tick(tk)
            k += 1
        wall = time.perf_counter() - wall0
        cpu = (time.process_time() - cpu0[0], time.thread_time() - cpu0[1], k)
        if dline is not None:
            dline.close()
        tx.put(control_key(run, "end"), b"1")
        time.sleep(0.2)  # the end message and the last reports on their way
        drain()
        log.flush()
        for sb in subs:
            sb.undeclare()
        frames.undeclare()
        for tok in tokens:
            tok.undeclare()
        tracks = []
        if record:
            odom = book.per_robot()
            cmds = _per_robot_commands(cmd_log, n)
            tracks = [RobotTrack(
                name=nm, t=odom[i][0], X=odom[i][1], V=odom[i][2], cmd_t=cmds[i][0],
                cmd_u=cmds[i][1], goal_t=np.asarray(goal_t[i]),
                goals=np.asarray(goals[i]).reshape(-1, 2),
                status=[d[1][i] for d in diag]) for i, nm in enumerate(names)]
        status = dec.status
        return LiveRun(
            names=names, h=h, status=status, T=dec.T, updates=dec.updates,
            keepalives=dec.keepalives, stops=dec.stops, missed_reports=missed,
            legs_done=np.where(np.array(status) == "completed", nwp, dec.leg), tracks=tracks,
            diag_t=np.array([d[0] for d in diag]), wall_time=wall,
            tick_lateness_ms=late, report_latency_ms=book.latency_ms,
            extra={"trigger": trig.name, "time_scale": time_scale, "resumed_at": t_resume,
                   "repairs": int(dec.repairs.sum()), "lost_commands": int(lost_dn.sum())
                   if models is not None else None, "emulated": models is not None,
                   "sent_log": [(q0 + j, t) for q0, m, t in sent_log for j in range(m)]
                   if record else None,
                   "reports": book.count, "refused_reports": refused[0],
                   "interrupted": bool(stop[0]),
                   "cpu_s": cpu[0], "loop_cpu_s": cpu[1], "ticks": cpu[2],
                   "resumed_legs": [int(resumed[i]["leg"]) if i in resumed else None
                                    for i in range(n)] if resumed else None})
    finally:
        restore_sigint(sig_prev)
        if view is not None:
            view.close()
        tx.close()
        session.close()


def _per_robot_commands(log: list[tuple[np.ndarray, float, np.ndarray]], n: int
                        ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each robot's commands ``(t, U)`` in the order sent, from the tick log."""
    if not log:
        return [(np.zeros(0), np.zeros((0, 2)))] * n
    idx = np.concatenate([e[0] for e in log])
    t = np.concatenate([np.full(e[0].size, e[1]) for e in log])
    U = np.concatenate([e[2] for e in log]).reshape(-1, 2)
    o = np.argsort(idx, kind="stable")
    cuts = np.searchsorted(idx[o], np.arange(1, n))
    return list(zip(np.split(t[o], cuts), np.split(U[o], cuts), strict=True))
