"""The robot host (many robots in one process, etnav.ros.host) and the fast Odometry
codec it and the live link use: bytes equal to rosbags' serialiser, fields equal to its
deserialiser, the host's vectorised motion equal to the single robot's, and a host of
two robots completing their missions under the live supervisor."""

import threading

import numpy as np
import pytest

from etnav.ros import messages as M
from etnav.ros.host import HostReport, _advance
from etnav.ros.robot import RobotReport, _move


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
            assert f == (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                         m.pose.pose.position.x, m.pose.pose.position.y,
                         2.0 * np.arctan2(q.z, q.w), m.twist.twist.linear.x,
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


def test_host_robots_complete_under_the_supervisor(tmp_path) -> None:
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
    th = threading.Thread(target=lambda: out.update(h=run_host(
        ["robot_0", "robot_1"], sc.x0, 0.2, ep, run="host", time_scale=5.0, lifetime=200.0)))
    try:
        th.start()
        res = run_supervisor(sc, ep, run="host", time_scale=5.0, wait=120.0)
        th.join(timeout=60)
    finally:
        router.close()
    assert not th.is_alive()
    assert res.status == ["completed", "completed"]
    h = out["h"]
    assert h.ended_by == "end"
    # every command the supervisor sent reached the host, in order per robot
    assert len(h.commands) == int(res.updates.sum() + res.keepalives.sum() + res.stops.sum())
    seqs = [c[0] for c in h.commands]
    assert sorted(seqs) == list(range(len(seqs)))
    # the last reports put each robot inside its last waypoint's radius
    for i, tr in enumerate(res.tracks):
        wp = sc.missions[i].waypoints[-1]
        assert np.hypot(*(tr.X[-1, :2] - wp)) <= float(sc.eps) + 1e-9
