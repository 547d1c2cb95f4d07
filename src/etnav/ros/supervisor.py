"""The supervisor on the live link (``etnav supervise``): the missions and the event
trigger (9) of a fleet scenario, against live robots.

Every tick ``t_k = k h`` it waits for each active robot's report of ``t_k``
(``/<robot>/odom``) until half a tick has passed, then, per robot with a fresh report:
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
import threading
import time
from typing import Any

import numpy as np

from ..errors import ValidationError
from ..fleet.missions import pack_missions
from ..fleet.scenario import Scenario
from ..simulate import default_t_max
from ..triggers import EventTriggered, Periodic
from . import messages as M
from .bag import RobotTrack
from .graph import declare_node
from .link import Clock, Endpoint, control_key, encode_attachment, session_config, topic_key
from .liverun import LiveRun
from .netem import DelayLine, LinkModel, Reports
from .scenario import check_live_scenario, robot_names, scenario_law
from .security import SUPERVISOR, Security

__all__ = ["SUPERVISOR_NODE", "LiveRun", "robot_names", "run_supervisor", "scenario_law"]

#: The supervisor's ROS 2 node name (its liveliness tokens, :mod:`etnav.ros.graph`).
SUPERVISOR_NODE = "etnav_supervisor"


def run_supervisor(sc: Scenario, endpoint: Endpoint, *, run: str = "etnav",
                   time_scale: float = 1.0, wait: float = 120.0, domain_id: int = 0,
                   start_delay: float = 0.5, security: Security | None = None,
                   lost_after: float = 30.0, emulate: bool = False) -> LiveRun:
    """Supervise the scenario's robots (``etnav robot`` processes, named
    :func:`robot_names`) until every mission is over; then publish the end message.

    Waits up to ``wait`` wall-clock seconds for every robot's ready message, then
    publishes the start epoch ``start_delay`` s ahead. A robot whose newest report is
    older than ``lost_after`` simulated seconds is marked ``"lost"`` and the others go
    on (a killed robot process; the robot's own watchdog stops a robot that is only
    cut off). With ``emulate`` the scenario's network model (``sc.network``, draws of
    ``sc.seed``; :mod:`etnav.ros.netem`) acts on the link: commands are lost, delayed and
    duplicated as in the simulated fleet, a report counts from its modelled arrival on,
    and lost commands are repaired as the fleet does (the robots must emulate too)."""
    import zenoh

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
    alpha = float(np.asarray(trig.alpha)) if isinstance(trig, EventTriggered) else 0.0
    strict = isinstance(trig, EventTriggered) and trig.tie == "hold"
    net = sc.network
    models = [LinkModel(net, sc.seed, i, h) for i in range(n)] if emulate else None
    inbox = [Reports(m) for m in models] if models is not None else None
    dline = DelayLine() if models is not None else None
    dmax = net.downlink.max_delay

    lock = threading.Condition()
    latest: list[tuple[float, np.ndarray, np.ndarray] | None] = [None] * n
    fresh = np.zeros(n, bool)
    ready: set[str] = set()
    states: dict[int, dict[str, str]] = {}  # the robots' mission_state echoes
    awaited: set[int] = set()  # robots whose report of the tick want[0] has not come
    want = [math.inf]
    odom_t: list[list[float]] = [[] for _ in range(n)]
    odom_X: list[list[np.ndarray]] = [[] for _ in range(n)]
    odom_V: list[list[np.ndarray]] = [[] for _ in range(n)]
    rep_lat: list[float] = []
    clock_box: list[Clock] = []
    index = {nm: i for i, nm in enumerate(names)}

    def on_odom(sample: Any) -> None:
        tw = time.time()
        name = str(sample.key_expr).split("/")[1]
        i = index.get(name)
        if i is None:
            return
        t, x, y, th, u1, u2, _ = M.odometry_fields(bytes(sample.payload.to_bytes()))
        X = np.array([x, y, th])
        V = np.array([u1, u2])
        with lock:
            if inbox is not None:
                inbox[i].add(round(t / h), (t, X, V))
            odom_t[i].append(t)
            odom_X[i].append(X)
            odom_V[i].append(V)
            if clock_box:
                c = clock_box[0]
                rep_lat.append((tw - (c.epoch + t / c.time_scale)) * 1e3)
            cur = latest[i]
            if cur is None or t > cur[0]:
                latest[i] = (t, X, V)
                fresh[i] = True
            if inbox is not None:
                lock.notify_all()
            elif i in awaited and t >= want[0] - 1e-9:
                # wake the tick loop once, when the last awaited report is in (not at
                # every report: with a thousand robots that was most of a tick's time)
                awaited.discard(i)
                if not awaited:
                    lock.notify_all()

    def on_state(sample: Any) -> None:
        robot, vals = M.mission_values(bytes(sample.payload.to_bytes()))
        i = index.get(robot)
        if i is not None:
            states[i] = vals

    def on_ready(sample: Any) -> None:
        with lock:
            ready.add(str(sample.key_expr).rsplit("/", 1)[1])
            lock.notify_all()

    M.warm_up()
    session = zenoh.open(session_config("client", endpoint, security, SUPERVISOR))
    try:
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
        # that the wait for the robots drains, and that afterwards drops them unread (a
        # thousand robots echo a thousand a second)
        state_subs = [session.declare_subscriber(
            topic_key(f"/{nm}/mission_state", M.MISSION, domain_id),
            zenoh.handlers.RingChannel(max(1024, 4 * n))) for nm in who]
        subs += state_subs
        subs += [session.declare_subscriber(control_key(run, "ready", "*"), on_ready)]
        pubs = [session.declare_publisher(topic_key(f"/{nm}/cmd_vel", M.TWIST, domain_id))
                for nm in names]
        mpubs = [session.declare_publisher(topic_key(f"/{nm}/mission", M.MISSION, domain_id))
                 for nm in names]

        def drain() -> None:
            for sub in odom_subs:
                while (smp := sub.try_recv()) is not None:
                    on_odom(smp)

        tokens = declare_node(
            session, SUPERVISOR_NODE,
            [(f"/{nm}/{t}", ty) for nm in names for t, ty in (("cmd_vel", M.TWIST),
                                                             ("mission", M.MISSION))],
            [(f"/{nm}/{t}", ty) for nm in names for t, ty in (("odom", M.ODOMETRY),
                                                             ("mission_state", M.MISSION))],
            domain_id)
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
        # robots reporting a running clock: resume that run (a restarted supervisor);
        # the start is sent either way, for robots still waiting for one
        epoch = float(next(iter(resumed.values()))["epoch"]) if resumed \
            else time.time() + start_delay
        clock = Clock(epoch, time_scale)
        session.put(control_key(run, "start"), json.dumps({"epoch": clock.epoch}).encode())
        with lock:
            clock_box.append(clock)
        clock.sleep_until(0.0)
        wall0 = time.perf_counter()

        leg = np.zeros(n, np.int64)
        leg_eval = np.full(n, -1, np.int64)
        Uh = np.zeros((n, 2))
        k_tx = np.zeros(n, np.int64)
        done = np.zeros(n, bool)
        status = ["running"] * n
        T = np.full(n, np.nan)
        updates = np.zeros(n, np.int64)
        keepalives = np.zeros(n, np.int64)
        stops = np.zeros(n, np.int64)
        missed = np.zeros(n, np.int64)
        repairs = np.zeros(n, np.int64)
        lost_dn = np.zeros(n, np.int64)
        now_rep: dict[int, tuple[float, np.ndarray]] = {}
        cmd_t: list[list[float]] = [[] for _ in range(n)]
        cmd_u: list[list[np.ndarray]] = [[] for _ in range(n)]
        goal_t: list[list[float]] = [[] for _ in range(n)]
        goals: list[list[np.ndarray]] = [[] for _ in range(n)]
        diag: list[tuple[float, list[tuple[int, str, dict[str, Any]]]]] = []
        late: list[float] = []
        seq = 0
        t_dec = 0
        sent_log: list[tuple[int, int]] = []  # (sequence number, decision instant, ns)
        k = 0
        for i, v in resumed.items():
            leg[i] = min(int(v["leg"]), int(nwp[i]) - 1)
            if v["state"] in ("completed", "time_limit"):
                done[i] = True
                status[i] = v["state"]
                T[i] = float(v["t_end"])
        if resumed:
            k = math.floor(clock.now() / h) + 1
        k_tx[:] = k
        t_resume = k * h if resumed else None

        def send_mission(i: int) -> None:
            mpubs[i].put(M.serialize(M.mission_status(names[i], {
                "leg": int(leg[i]), "state": status[i], "t_end": float(T[i]),
                "epoch": clock.epoch})))

        def send(i: int, u: np.ndarray, t: float, stop: bool = False) -> None:
            # a stop is the mission's end, which the simulated robot makes by itself:
            # never lost nor delayed by the model
            nonlocal seq
            raw = M.twist_bytes(u[0], u[1])
            if models is None or dline is None or stop:
                pubs[i].put(raw, attachment=encode_attachment(seq, time.time_ns(), gid))
            else:
                delays = models[i].command(round(t / h))
                lost_dn[i] += not delays
                for d in delays:
                    def put(i: int = i, s: int = seq) -> None:
                        pubs[i].put(raw, attachment=encode_attachment(s, time.time_ns(), gid))
                    dline.submit(clock.epoch + (t + d) / time_scale, put)
            seq += 1
            cmd_t[i].append(t)
            cmd_u[i].append(np.array(u, float))
            sent_log.append((seq - 1, t_dec))

        step = max(1, round(1.0 / h))
        while not done.all():
            tk = k * h
            deadline = clock.epoch + (tk + 0.5 * h) / time_scale
            # (a modelled delay lets a tick's due report arrive before the tick itself)
            clock.sleep_until(tk)
            with lock:
                if inbox is None:
                    want[0] = tk
                    awaited.clear()
                    awaited.update(i for i in range(n) if not done[i] and (
                        latest[i] is None or latest[i][0] < tk - 1e-9))  # type: ignore[index]
                    drain()
                    while awaited and time.time() < deadline:
                        lock.wait(max(0.0, min(deadline - time.time(), 5e-4)))
                        drain()
                    waiting = sorted(awaited)
                    awaited.clear()
                while inbox is not None:
                    drain()
                    waiting = [i for i in range(n) if not done[i] and inbox[i].owed(k)]
                    if not waiting or time.time() >= deadline:
                        break
                    lock.wait(max(0.0, min(deadline - time.time(), 5e-4)))
                t_dec = time.time_ns()  # the tick's decision instant
                late.append((t_dec * 1e-9 - (clock.epoch + tk / time_scale)) * 1e3)
                if inbox is None:
                    reps = [(i, latest[i]) for i in range(n) if fresh[i] and not done[i]]
                    for i, _ in reps:
                        fresh[i] = False
                else:
                    reps = [(i, r) for i in range(n) if not done[i]
                            and (r := inbox[i].take(k)) is not None]
            for i in waiting:
                missed[i] += 1
            due = []
            now_rep.clear()
            sent_now = set()
            for i, r in reps:
                assert r is not None
                t_rep, X, V_rep = r
                now_rep[i] = (t_rep, V_rep)
                j = int(leg[i])
                while not done[i] and math.hypot(X[0] - wp[i, j, 0], X[1] - wp[i, j, 1]) \
                        <= rad[i, j]:
                    if j + 1 >= nwp[i]:
                        done[i] = True
                        status[i] = "completed"
                        T[i] = t_rep
                        stops[i] += 1
                        send(i, np.zeros(2), tk, stop=True)
                        send_mission(i)
                    else:
                        j += 1
                leg[i] = j
                if not done[i]:
                    due.append((i, X))
            if due:
                idx = np.array([d[0] for d in due])
                Xr = np.array([d[1] for d in due])
                Xr[:, 0] -= wp[idx, leg[idx], 0]
                Xr[:, 1] -= wp[idx, leg[idx], 1]
                Un = np.asarray(law.mirror(Xr, u1max[idx], u2max[idx]), float)
                forced = (leg_eval[idx] != leg[idx]) | (updates[idx] == 0)
                if is_event:
                    Wh = np.asarray(law.W(Xr, Uh[idx]), float)
                    Wn = np.asarray(law.W(Xr, Un), float)
                    fire = (Wh > alpha * Wn) if strict else (Wh >= alpha * Wn)
                else:
                    fire = np.ones(len(idx), bool)
                for a, i in enumerate(idx):
                    if forced[a]:
                        leg_eval[i] = leg[i]
                        goal_t[i].append(tk)
                        goals[i].append(wp[i, leg[i]].copy())
                        send_mission(int(i))
                    if forced[a] or fire[a]:
                        Uh[i] = Un[a]
                        updates[i] += 1
                        k_tx[i] = k
                        sent_now.add(int(i))
                        send(int(i), Uh[i], tk)
            for i in range(n):
                if done[i]:
                    continue
                seen = latest[i][0] if latest[i] is not None else 0.0  # type: ignore[index]
                if tk - seen > lost_after:
                    done[i] = True
                    status[i] = "lost"
                    T[i] = seen
                elif tk >= tmax[i]:
                    done[i] = True
                    status[i] = "time_limit"
                    T[i] = tk
                    stops[i] += 1
                    send(i, np.zeros(2), tk, stop=True)
                    send_mission(i)
                elif (models is not None and net.repair and i in now_rep
                      and i not in sent_now and updates[i] > 0 and leg_eval[i] == leg[i]
                      and np.any(now_rep[i][1] != Uh[i])
                      and now_rep[i][0] >= k_tx[i] * h + dmax - 1e-9):
                    # the report shows the robot not holding the last command although it
                    # had time to arrive (lost, or the watchdog stopped it): the fleet's
                    # repair rule
                    repairs[i] += 1
                    k_tx[i] = k
                    send(i, Uh[i], tk)
                elif i not in sent_now and nka > 0 and updates[i] > 0 \
                        and k - k_tx[i] >= nka:
                    keepalives[i] += 1
                    k_tx[i] = k
                    send(i, Uh[i], tk)
            if k % step == 0 or done.all():
                diag.append((tk, [(M.OK if s in ("running", "completed") else M.ERROR, s,
                                   {"legs_done": int(leg[i]) + (s == "completed"),
                                    "waypoints": int(nwp[i]),
                                    "messages": len(cmd_t[i])})
                                  for i, s in enumerate(status)]))
            k += 1
        wall = time.perf_counter() - wall0
        if dline is not None:
            dline.close()
        session.put(control_key(run, "end"), b"1")
        time.sleep(0.2)  # the end message and the last reports on their way
        drain()
        for s in subs:
            s.undeclare()
        for tok in tokens:
            tok.undeclare()
        with lock:
            tracks = [RobotTrack(
                name=nm, t=np.asarray(odom_t[i]), X=np.asarray(odom_X[i]).reshape(-1, 3),
                V=np.asarray(odom_V[i]).reshape(-1, 2), cmd_t=np.asarray(cmd_t[i]),
                cmd_u=np.asarray(cmd_u[i]).reshape(-1, 2), goal_t=np.asarray(goal_t[i]),
                goals=np.asarray(goals[i]).reshape(-1, 2),
                status=[d[1][i] for d in diag]) for i, nm in enumerate(names)]
            rl = np.asarray(rep_lat)
        return LiveRun(
            names=names, h=h, status=status, T=T, updates=updates, keepalives=keepalives,
            stops=stops, missed_reports=missed, legs_done=np.where(
                np.array(status) == "completed", nwp, leg), tracks=tracks,
            diag_t=np.array([d[0] for d in diag]), wall_time=wall,
            tick_lateness_ms=np.asarray(late), report_latency_ms=rl,
            extra={"trigger": trig.name, "time_scale": time_scale, "resumed_at": t_resume,
                   "repairs": int(repairs.sum()), "lost_commands": int(lost_dn.sum())
                   if models is not None else None, "emulated": models is not None,
                   "sent_log": sent_log, "reports": int(sum(len(v) for v in odom_t)),
                   "resumed_legs": [int(resumed[i]["leg"]) if i in resumed else None
                                    for i in range(n)] if resumed else None})
    finally:
        session.close()

