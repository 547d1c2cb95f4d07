"""The robot host (many robots in one process, etnav.ros.host) and the fast Odometry
codec it and the live link use: bytes equal to rosbags' serialiser, fields equal to its
deserialiser, the host's vectorised motion equal to the single robot's, and a host of
two robots completing their missions under the live supervisor."""

import math
import threading

import numpy as np
import pytest

from etnav.ros import messages as M
from etnav.ros.host import HostReport, _advance
from etnav.ros.link import dds_type_name
from etnav.ros.robot import RobotReport, _move


@pytest.mark.numerics
def test_odometry_codec_is_rosbags() -> None:
    rng = np.random.default_rng(5)
    for name in ("r", "ab", "robot_0", "robot_999", "a/b_c"):
        for _ in range(20):
            t = float(rng.uniform(0, 1e5))
            x, y, th, u1, u2 = rng.normal(0, 100, 5)
            raw = M.serialize(M.odometry(t, name, x, y, th, u1, u2))
            assert M.odometry_bytes(t, name, x, y, th, u1, u2) == raw
            m = M.typestore().deserialize_cdr(raw, M.ODOMETRY)
            f = M.odometry_fields(raw)
            q = m.pose.pose.orientation
            # the yaw by the codec's formula and function (math.atan2): np.arctan2 runs
            # a SIMD kernel whose last bit depends on the CPU (not the codec's question)
            assert f == (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                         m.pose.pose.position.x, m.pose.pose.position.y,
                         2.0 * math.atan2(q.z, q.w), m.twist.twist.linear.x,
                         m.twist.twist.angular.z, m.child_frame_id)
    with pytest.raises(ValueError):
        M.odometry_fields(b"\x00\x00\x00\x00" + bytes(800))
    for u1, u2 in rng.normal(0, 2, (20, 2)):
        raw = M.serialize(M.twist(u1, u2))
        assert M.twist_bytes(u1, u2) == raw
        assert M.twist_fields(raw) == (u1, u2)


def test_host_motion_is_the_robots() -> None:
    rng = np.random.default_rng(9)
    n = 12
    X = rng.normal(0, 3, (n, 3))
    U = rng.uniform(-1, 1, (n, 2))
    U[3] = 0.0
    t_cmd = rng.uniform(0, 0.6, n)
    t_cur = np.full(n, 0.2)
    ref = []
    stops = 0
    for i in range(n):
        r = RobotReport(name="r")
        Xi, Ui = _move(X[i], U[i], 0.2, 0.8, t_cmd[i], 0.5, r)
        ref.append((Xi, Ui))
        stops += r.watchdog_stops
    rep = HostReport(robots=n)
    _advance(X, U, t_cur, t_cmd, 0.8, 0.5, rep, slice(None))
    for i in range(n):
        np.testing.assert_allclose(X[i], ref[i][0], atol=1e-12)
        assert np.array_equal(U[i], ref[i][1])
    assert rep.watchdog_stops == stops > 0 and np.all(t_cur == 0.8)
    # one end time per robot (the host's commands arriving between ticks)
    U = rng.uniform(-1, 1, (n, 2))
    t_to = rng.uniform(0.8, 1.6, n)
    t_cmd = np.full(n, 0.7)
    ref = [_move(X[i], U[i], 0.8, t_to[i], 0.7, 0.5, RobotReport(name="r")) for i in range(n)]
    sel = np.arange(n)[::-1]  # any order of robots
    _advance(X, U, t_cur, t_cmd, t_to[sel], 0.5, rep, sel)
    for i in range(n):
        np.testing.assert_allclose(X[i], ref[i][0], atol=1e-12)
        assert np.array_equal(U[i], ref[i][1])
    assert np.array_equal(t_cur, t_to)


TWO = """
name = "host2"
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 1.0]]
[[robots]]
pose = [0.0, 3.0, 0.0]
waypoints = [[3.0, 3.0], [3.0, 5.0]]
"""


def _under_supervisor(tmp_path, run: str, hosts: list[tuple[list[int], dict]]):  # type: ignore[no-untyped-def]
    """The TWO scenario's supervisor (this thread) and robot hosts (threads: per host its
    robots and more ``run_host`` options) on a fresh router, at x5: ``(scenario,
    LiveRun, [HostReport])``."""
    import zenoh

    from etnav.fleet import load_scenario
    from etnav.ros.host import run_host
    from etnav.ros.link import Endpoint, free_port, session_config
    from etnav.ros.supervisor import run_supervisor

    p = tmp_path / "two.toml"
    p.write_text(TWO)
    sc = load_scenario(str(p))
    ep = Endpoint(free_port())
    router = zenoh.open(session_config("router", ep))
    out: dict = {}
    ths = [threading.Thread(target=lambda j=j, idx=idx, kw=kw: out.update({j: run_host(
        [f"robot_{i}" for i in idx], sc.x0[idx], 0.2, ep, run=run, time_scale=5.0,
        lifetime=200.0, **kw)})) for j, (idx, kw) in enumerate(hosts)]
    try:
        for th in ths:
            th.start()
        res = run_supervisor(sc, ep, run=run, time_scale=5.0, wait=120.0)
        for th in ths:
            th.join(timeout=60)
    finally:
        router.close()
    assert not any(th.is_alive() for th in ths)
    return sc, res, [out[j] for j in range(len(hosts))]


def test_host_robots_complete_under_the_supervisor(tmp_path) -> None:
    log = tmp_path / "commands.csv"
    sc, res, (h,) = _under_supervisor(tmp_path, "host", [([0, 1], {"command_log": log})])
    assert res.status == ["completed", "completed"]
    assert h.ended_by == "end"
    # every command the supervisor sent reached the host, in order per robot
    n_sent = int(res.updates.sum() + res.keepalives.sum() + res.stops.sum())
    assert h.commands == n_sent
    rows = np.loadtxt(log, np.int64, delimiter=",", skiprows=1, ndmin=2)
    assert log.read_text().splitlines()[0] == "seq,put_ns,arrival_ns,robot"
    seqs = rows[:, 0].tolist()
    assert sorted(seqs) == list(range(n_sent))
    # the report's latency sketch counts the rows' latencies, within HDR's 0.1 %
    lat = (rows[:, 2] - rows[:, 1]) * 1e-6
    assert h.command_latency_ms.count == n_sent
    assert h.command_latency_ms.max == pytest.approx(lat.max())
    assert h.command_latency_ms.quantile(50) == pytest.approx(
        np.percentile(lat, 50, method="inverted_cdf"), rel=2e-3, abs=1e-3)
    assert h.tick_lateness_ms.count == h.ticks
    # the last reports put each robot inside its last waypoint's radius
    for i, tr in enumerate(res.tracks):
        wp = sc.missions[i].waypoints[-1]
        assert np.hypot(*(tr.X[-1, :2] - wp)) <= float(sc.eps) + 1e-9


# --- the host at parity with `etnav robot` (mission echo, liveliness, network model) ---

def _cli(*args: str) -> list[str]:
    import sys

    return [sys.executable, "-m", "etnav", *args]


RESUME = """
name = "hostresume"
t_max = 200.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 0.0], [2.0, 4.0], [-1.0, 4.0]]
radius = [0.5, 0.5, 0.1]
pass_through = [true, true, false]
[[robots]]
pose = [0.0, -3.0, 0.0]
waypoints = [[4.0, -3.0], [4.0, -6.0]]
radius = [0.5, 0.1]
pass_through = [true, false]
"""


def test_restarted_supervisor_resumes_host_robots(tmp_path) -> None:
    """Both robots in one host process (``etnav robot --robots 0:2``); the supervisor is
    killed mid-run and a new one resumes the missions from the host's mission echoes."""
    import json
    import subprocess
    import time

    import zenoh

    from etnav.ros.link import Endpoint, control_key, free_port, session_config, topic_key

    p = tmp_path / "resume.toml"
    p.write_text(RESUME)
    ep = Endpoint(free_port())
    run = "hostresume"
    router = zenoh.open(session_config("router", ep))
    started = threading.Event()
    lock = threading.Lock()
    odom: list[tuple[float, float, float, float]] = []  # wall, x, y, u1 of robot_0

    def on_odom(s) -> None:
        _, x, y, _, u1, _, _ = M.odometry_fields(bytes(s.payload.to_bytes()))
        with lock:
            odom.append((time.time(), x, y, u1))

    watcher = zenoh.open(session_config("client", ep))
    subs = [watcher.declare_subscriber(control_key(run, "start"), lambda s: started.set()),
            watcher.declare_subscriber(topic_key("/robot_0/odom", M.ODOMETRY), on_odom)]
    common = ["--port", str(ep.port), "--time-scale", "5", "--run", run, "--json"]
    host = subprocess.Popen(_cli("robot", "--robots", "0:2", str(p), *common),
                            stdout=subprocess.PIPE, text=True)
    sup = subprocess.Popen(_cli("supervise", str(p), *common), stdout=subprocess.PIPE,
                           text=True)
    sup2 = None
    try:
        assert started.wait(150)
        time.sleep(0.5 + 1.2)  # the start epoch, then 6 simulated s
        sup.kill()
        sup.wait()
        t_kill = time.time()
        time.sleep(1.5)  # 7.5 simulated s without a supervisor
        t_restart = time.time()
        sup2 = subprocess.Popen(_cli("supervise", str(p), *common), stdout=subprocess.PIPE,
                                text=True)
        out2, _ = sup2.communicate(timeout=180)
        out_h, _ = host.communicate(timeout=60)  # the host ends by itself
    finally:
        for pr in [host, sup, *([sup2] if sup2 else [])]:
            if pr.poll() is None:
                pr.kill()
        for s in subs:
            s.undeclare()
        watcher.close()
        router.close()
    assert sup2.returncode == 0 and host.returncode == 0
    summary = json.loads(out2.strip().splitlines()[-1])
    live = summary["live"]
    assert live["resumed_at"] is not None and live["resumed_at"] > 6.0
    assert live["resumed_legs"][0] >= 1  # robot_0 was past its first waypoint
    assert summary["completed"] == 2 and summary["time_limit"] == 0
    h = json.loads(out_h.strip().splitlines()[-1])
    assert h["robots"] == 2 and h["ended_by"] == "end" and h["watchdog_stops"] >= 2
    # both final poses within their last waypoint's radius
    sc = load(p)
    for i, xf in enumerate(h["final"]):
        assert np.hypot(*(np.asarray(xf[:2]) - sc.missions[i].waypoints[-1])) <= 0.1 + 1e-9
    with lock:
        still = [o for o in odom if t_kill + 0.4 < o[0] < t_restart]
        later = [o for o in odom if o[0] > t_restart]
    # the host's watchdog stopped robot_0 while no supervisor ran; then it moved again
    assert len(still) > 10 and all(o[3] == 0.0 for o in still)
    assert len({(o[1], o[2]) for o in still}) == 1
    assert any(o[3] > 0.1 for o in later)


def load(p):
    from etnav.fleet import load_scenario

    return load_scenario(str(p))


def test_host_tokens_appear_and_vanish(tmp_path) -> None:
    """A host of three robots declares each robot's ROS 2 node and its four topics in one
    context (node ids 0, 5, 10: one counter for nodes and entities) and withdraws them
    all when it ends (here on an end message before any start)."""
    import subprocess
    import time

    import zenoh

    from etnav.ros.link import Endpoint, control_key, free_port, session_config

    p = tmp_path / "three.toml"
    p.write_text(TWO + "[[robots]]\npose = [0.0, 6.0, 0.0]\nwaypoints = [[3.0, 6.0]]\n")
    ep = Endpoint(free_port())
    run = "hosttokens"
    router = zenoh.open(session_config("router", ep))
    sess = zenoh.open(session_config("client", ep))
    events: list[tuple[str, str]] = []
    lock = threading.Lock()

    def on(s) -> None:
        with lock:
            events.append((str(s.key_expr), str(s.kind)))

    lsub = sess.liveliness().declare_subscriber("@ros2_lv/0/**", on, history=True)
    host = subprocess.Popen(_cli("robot", "--robots", "0:3", str(p), "--port",
                                 str(ep.port), "--run", run, "--timeout", "60", "--json"),
                            stdout=subprocess.PIPE, text=True)
    try:
        got: set[str] = set()
        t0 = time.time()
        while len(got) < 15 and time.time() - t0 < 60 and host.poll() is None:
            got = {str(r.ok.key_expr) for r in sess.liveliness().get("@ros2_lv/0/**",
                                                                     timeout=2.0)
                   if r.ok is not None}
            time.sleep(0.1)
        sess.put(control_key(run, "end"), b"1")
        out, _ = host.communicate(timeout=60)
        time.sleep(0.5)
        after = [r for r in sess.liveliness().get("@ros2_lv/0/**", timeout=2.0)
                 if r.ok is not None]
    finally:
        if host.poll() is None:
            host.kill()
        lsub.undeclare()
        sess.close()
        router.close()
    assert host.returncode == 0 and '"ended_by": "end"' in out
    assert len(got) == 18 and len({k.split("/")[2] for k in got}) == 1  # one context
    rows = sorted((int(c[4]), c[5], c[3], c[8], c[9] if len(c) > 9 else "",
                   c[10] if len(c) > 10 else "") for c in (k.split("/") for k in got))
    ref = []
    for j in range(3):
        nm, n0 = f"robot_{j}", 6 * j
        ref += [(n0 + e, kind, str(n0), nm, f"%{nm}%{topic}" if topic else "",
                 dds_type_name(ty) if ty else "")
                for e, (kind, topic, ty) in enumerate([
                    ("NN", "", ""), ("MP", "odom", M.ODOMETRY), ("MP", "mission_state", M.MISSION),
                    ("MS", "cmd_vel", M.TWIST), ("MS", "cmd_vel", M.TWIST_STAMPED),
                    ("MS", "mission", M.MISSION)])]
    assert rows == ref
    assert after == []
    with lock:
        puts = {k for k, kind in events if kind.endswith("PUT")}
        dels = {k for k, kind in events if kind.endswith("DELETE")}
    assert got <= puts and got <= dels


NET3 = """
name = "hostnet"
seed = 77
t_max = 12.0
[trigger]
kind = "periodic"
rate_hz = 5.0
[network]
keepalive = false
repair = false
watchdog = 0.5
outages = [[1, 4.0, 6.0]]
[network.uplink]
delay = 0.02
jitter = 0.05
loss = 0.08
reorder = 0.1
reorder_delay = 0.3
[network.uplink.burst]
loss_rate = 0.1
mean_burst = 3.0
[network.downlink]
delay = 0.02
jitter = 0.05
loss = 0.08
duplicate = 0.15
[network.downlink.burst]
loss_rate = 0.1
mean_burst = 3.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[500.0, 100.0]]
[[robots]]
pose = [0.0, 3.0, 0.0]
waypoints = [[500.0, 103.0]]
[[robots]]
pose = [0.0, 6.0, 0.0]
waypoints = [[500.0, 106.0]]
"""


def test_host_robots_under_the_network_model_lose_the_fleets_messages(tmp_path) -> None:
    """Three host robots (``etnav robot --robots 0:3 --network-model``) under a lossy,
    bursty, jittery, duplicating network with an outage, periodic trigger (a command at
    every tick with a new report), no keepalive or repair: the live supervisor sends at
    exactly the ticks the compiled fleet sends at, the host receives every command but
    the lost ones, which are as many as the fleet loses (plus the live run's last tick,
    which the fleet does not reach), and the host loses exactly the fleet's reports."""
    import json
    import subprocess

    import zenoh

    from etnav.engine import fleet_state as S
    from etnav.fleet import simulate_fleet
    from etnav.ros.link import Endpoint, free_port, session_config
    from etnav.ros.netem import LinkModel
    from etnav.ros.supervisor import run_supervisor

    p = tmp_path / "net3.toml"
    p.write_text(NET3)
    sc = load(p)
    h = 0.2
    K = round(float(sc.t_max) / h)  # the fleet decides at ticks 0 .. K-1
    fr = sc.run(record=True)
    sent = (fr.flags & int(S.FLAG_SENT)) != 0
    ep = Endpoint(free_port())
    router = zenoh.open(session_config("router", ep))
    log = tmp_path / "commands.csv"
    host = subprocess.Popen(_cli("robot", "--robots", "0:3", str(p), "--port",
                                 str(ep.port), "--time-scale", "2", "--run", "hostnet",
                                 "--network-model", "--command-log", str(log), "--json"),
                            stdout=subprocess.PIPE, text=True)
    try:
        res = run_supervisor(sc, ep, run="hostnet", time_scale=2.0, wait=120.0, emulate=True)
        out, _ = host.communicate(timeout=60)
    finally:
        if host.poll() is None:
            host.kill()
        router.close()
    assert host.returncode == 0
    rep = json.loads(out.strip().splitlines()[-1])
    assert rep["ended_by"] == "end"
    assert res.status == ["time_limit"] * 3
    cmds = np.loadtxt(log, np.int64, delimiter=",", skiprows=1, ndmin=2).reshape(-1, 4)
    assert rep["commands"] == len(cmds)
    for i in range(3):
        ticks = [round(t / h) for t in res.tracks[i].cmd_t]
        moves, stop_tick = ticks[:-1], ticks[-1]  # the last one is the time limit's stop
        assert stop_tick >= K
        assert [k for k in moves if k < K] == list(np.flatnonzero(sent[i, :K]))
        lm = LinkModel(sc.network, sc.seed, i, h)
        fates = [lm.command(k) for k in moves]
        lost_after = sum(not f for k, f in zip(moves, fates, strict=True) if k >= K)
        mine = cmds[cmds[:, 3] == i, 0]
        lost = len(ticks) - len(set(mine.tolist()))  # sent (stop included) - arrived
        assert lost == fr.lost_down[i] + lost_after
        assert len(mine) - len(set(mine.tolist())) == sum(len(f) == 2 for f in fates)
    assert fr.lost_down.sum() > 0
    # the uplink: the host lost the reports the fleet loses over as many ticks
    fr2 = simulate_fleet(sc.x0, sc.missions, trigger=sc.trigger, network=sc.network,
                         seed=sc.seed, t_max=rep["ticks"] * h)
    assert rep["lost_reports"] == fr2.lost_up.tolist() and fr2.lost_up.min() > 0


@pytest.mark.parametrize("by_prefix", [True, False])
def test_two_hosts_do_not_refuse_each_others_missions(tmp_path, caplog, by_prefix) -> None:
    """Each host sees the mission messages of every robot (one wildcard subscriber):
    the other host's are not its to check, and no warning is logged for them. With the
    scenario's robot count (``n_total``) a host takes its own robots' commands only;
    without, every robot's, and drops the other host's."""
    import logging

    caplog.set_level(logging.WARNING, logger="etnav.ros")
    _, res, reps = _under_supervisor(tmp_path, "hosts2", [
        ([i], {"n_total": 2 if by_prefix else None}) for i in range(2)])
    assert res.status == ["completed", "completed"]
    assert [r.ended_by for r in reps] == ["end", "end"]
    assert [r.warnings for r in reps] == [{}, {}]
    assert not [r for r in caplog.records if "mission" in r.getMessage()]
    mine = [r.commands for r in reps]
    assert sum(mine) == int(res.updates.sum() + res.keepalives.sum() + res.stops.sum())
    others = [r.others for r in reps]
    assert others == ([0, 0] if by_prefix else mine[::-1])  # (each got the other's)
