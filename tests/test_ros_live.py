"""The live link over Zenoh (issue 12, section 2): keys, wire bytes, loopback-only
configuration, the robot's motion and watchdog, and a real run of separate processes
(router, supervisor, robots) on a short scenario at a high time scale."""

import json
import struct
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from live_helpers import client_when_up

from etnav.errors import ValidationError
from etnav.fleet import load_scenario
from etnav.model.unicycle import arc_step
from etnav.ros import messages as M
from etnav.ros.link import (
    Clock,
    Endpoint,
    control_key,
    decode_attachment,
    encode_attachment,
    free_port,
    session_config,
    topic_key,
)
from etnav.ros.live import run_live
from etnav.ros.robot import RobotReport, _move

# the key of /<ns>/cmd_vel as deployed ROS 2 (rmw_zenoh) systems publish it: the type
# hash is ROS 2's own (REP 2011), not one we computed
TWIST_HASH = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"

TINY = """
name = "tiny_live"
[trigger]
kind = "event"
alpha = 0.9
gamma = 100.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 0.0], [2.0, 2.0]]
radius = [0.5, 0.1]
pass_through = [true, false]
[[robots]]
pose = [0.0, 2.0, 1.0]
waypoints = [[2.0, 3.0]]
"""


def test_keys_follow_rmw_zenoh_layout() -> None:
    assert topic_key("/robot_0/cmd_vel", M.TWIST) == (
        f"0/robot_0/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}")
    k = topic_key("/r/odom", M.ODOMETRY, domain_id=7)
    assert k.startswith("7/r/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_")
    assert len(k.rsplit("/", 1)[1]) == len("RIHS01_") + 64
    for bad in ("robot/cmd_vel", "/robot/", "/a//b"):
        with pytest.raises(ValidationError, match="topic"):
            topic_key(bad, M.TWIST)
    with pytest.raises(ValidationError, match="domain_id"):
        topic_key("/a", M.TWIST, domain_id=300)
    assert control_key("abc", "ready", "robot_1") == "@etnav/abc/ready/robot_1"


def test_twist_bytes_are_ros2_cdr() -> None:
    # CDR little endian: encapsulation 00 01 00 00, then six float64 (REP 103 axes)
    raw = M.serialize(M.twist(0.3, -1.2))
    assert raw == b"\x00\x01\x00\x00" + struct.pack("<6d", 0.3, 0.0, 0.0, 0.0, 0.0, -1.2)
    odom = M.serialize(M.odometry(1.25, "robot_0", 1.0, 2.0, 0.5, 0.3, -0.1))
    back = M.typestore().deserialize_cdr(odom, M.ODOMETRY)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (1, 250_000_000)
    assert back.child_frame_id == "robot_0/base_link" and back.header.frame_id == "odom"
    assert back.pose.pose.orientation.z == pytest.approx(np.sin(0.25))
    assert M.serialize(back) == odom


def test_attachment_round_trip() -> None:
    gid = bytes(range(16))
    assert decode_attachment(encode_attachment(42, 1_700_000_000_123, gid)) == (
        42, 1_700_000_000_123, gid)


def test_sessions_stay_on_loopback() -> None:
    ep = Endpoint(17447)
    r = session_config("router", ep)
    c = session_config("client", ep)
    for cfg in (r, c):
        assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
        assert json.loads(cfg.get_json("scouting/gossip/enabled")) is False
    assert json.loads(r.get_json("listen/endpoints")) == ["tcp/127.0.0.1:17447"]
    assert json.loads(c.get_json("connect/endpoints")) == ["tcp/127.0.0.1:17447"]
    assert json.loads(c.get_json("listen/endpoints")) == []
    with pytest.raises(ValidationError, match="port"):
        Endpoint(0)


def test_robot_motion_and_watchdog() -> None:
    rep = RobotReport(name="r")
    X0 = np.array([0.0, 0.0, 0.3])
    U = np.array([0.5, 0.4])
    # within the watchdog: the exact arc
    X, U1 = _move(X0, U, 0.0, 0.3, 0.0, 0.5, rep)
    np.testing.assert_allclose(X, arc_step(X0, U, 0.3), atol=0)
    assert rep.watchdog_stops == 0 and np.all(U1 == U)
    # past it: the arc up to t_cmd + watchdog, then still, velocity zero, one stop
    X, U2 = _move(X0, U, 0.0, 2.0, 0.0, 0.5, rep)
    th = 0.3 + 0.4 * 0.5
    R = 0.5 / 0.4
    ref = [R * (np.sin(th) - np.sin(0.3)), -R * (np.cos(th) - np.cos(0.3)), th]
    np.testing.assert_allclose(X, ref, atol=1e-12)
    assert rep.watchdog_stops == 1 and np.all(U2 == 0.0)


def test_clock() -> None:
    c = Clock(epoch=time.time() - 2.0, time_scale=10.0)
    assert 19.9 < c.now() < 21.0
    with pytest.raises(ValidationError, match="time_scale"):
        Clock(0.0, 0.0)


def test_live_run_processes(tmp_path: Path) -> None:
    """Router, supervisor and two robot processes; a listener on the same router sees
    ROS 2 CDR on rmw_zenoh's keys. Outcomes against the simulated fleet."""

    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    port = free_port()
    out: dict = {}

    def go() -> None:
        # x5: a tick is 40 ms of wall time, slack for a loaded CI machine
        out["summary"] = run_live(str(p), 2, time_scale=5.0, bag=tmp_path / "bag", port=port,
                                  timeout=240.0)

    th = threading.Thread(target=go)
    th.start()
    seen: list[tuple[str, bytes]] = []
    lock = threading.Lock()

    def on(sample) -> None:
        with lock:
            seen.append((str(sample.key_expr), bytes(sample.payload.to_bytes())))

    sess = client_when_up(port)
    sub = sess.declare_subscriber("0/**", on)
    th.join(timeout=300)
    assert not th.is_alive()
    sub.undeclare()
    sess.close()
    s = out["summary"]
    sim = load_scenario(str(p)).run()
    assert s["robots"] == 2 and s["completed"] == 2 and s["live"]["robots_ok"] == 2
    assert s["live"]["robots_ended_by"] == ["end"]
    # messages per robot per second within 10 % of the simulated fleet
    ref = sim.summary()["messages_per_robot_s"]
    assert abs(s["messages_per_robot_s"] / ref - 1.0) < 0.10
    # mission times: the live supervisor sees the eps circle at ticks (at most a few
    # ticks after the simulated exact crossing), never before it
    assert sim.summary()["time_s"] - 0.2 <= s["time_s"] <= sim.summary()["time_s"] + 1.0
    # what went over the router: rmw_zenoh keys, bytes that rosbags re-serialises exactly
    keys = {k for k, _ in seen}
    assert topic_key("/robot_0/cmd_vel", M.TWIST) in keys
    assert topic_key("/robot_1/odom", M.ODOMETRY) in keys
    n_cmd = 0
    for k, raw in seen:
        typ = (M.TWIST if "/cmd_vel/" in k else M.ODOMETRY if "/odom/" in k else
               M.TF if k.startswith("0/tf/") else M.CLOCK if k.startswith("0/clock/") else
               M.MISSION)
        msg = M.typestore().deserialize_cdr(raw, typ)
        assert M.serialize(msg) == raw
        n_cmd += typ == M.TWIST
    assert n_cmd == s["messages"] + s["live"]["stop_commands"]
    # the live bag: one cmd_vel per command sent, goals per leg
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "bag"]) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
    assert counts["/robot_0/cmd_vel"] + counts["/robot_1/cmd_vel"] == n_cmd
    assert counts["/robot_0/goal"] == 2 and counts["/robot_1/goal"] == 1
    assert counts["/robot_0/odom"] >= s["time_s"] / 0.2
