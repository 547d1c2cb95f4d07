"""What ROS 2 tools expect in etnav's bags: ``/tf`` (``odom -> <robot>/base_link`` per
robot and tick, ``map -> odom`` with a map), ``/clock`` (simulated time), each topic's
offered QoS profile in ``metadata.yaml`` as ``ros2 bag record`` writes it, and
``cmd_vel`` as ``TwistStamped`` on request; read back with ``rosbags``' AnyReader and
the metadata with PyYAML, and checked against the runs and the odometry."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

import etnav
from etnav.cli import app
from etnav.fleet import load_scenario
from etnav.ros.bag import write_fleet_bag, write_run_bag
from etnav.study.fleet_axes import first_robots

INF = {"sec": 9223372036, "nsec": 854775807}


def _read(path: Path) -> tuple[dict[str, list[tuple[int, object]]], dict[str, str]]:
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, object]]] = defaultdict(list)
    types: dict[str, str] = {}
    with AnyReader([path]) as reader:
        for conn in reader.connections:
            types[conn.topic] = conn.msgtype
        for conn, ts, raw in reader.messages():
            out[conn.topic].append((ts, reader.deserialize(raw, conn.msgtype)))
    return out, types


def _qos(path: Path) -> dict[str, list[dict[str, object]]]:
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
            for t in meta["topics_with_message_count"]}


def _ns(stamp: object) -> int:
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)  # type: ignore[attr-defined]


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, object, Path, Path]:
    sc = first_robots(load_scenario("swap16"), 4)  # a world ([map] bounds): map -> odom
    res = sc.run(record=True)
    d = tmp_path_factory.mktemp("bags")
    plain = write_fleet_bag(d / "plain", res, scenario=sc.name, world=sc.world)
    stamped = write_fleet_bag(d / "stamped", res, scenario=sc.name, world=sc.world,
                              cmd_vel_stamped=True)
    return sc, res, plain, stamped


def test_tf_is_the_odometry_per_tick(fleet: tuple) -> None:  # type: ignore[type-arg]
    _, res, plain, _ = fleet
    msgs, types = _read(plain)
    assert types["/tf"] == "tf2_msgs/msg/TFMessage"
    tf = msgs["/tf"]
    ticks = [round(t * 1e9) for t in res.times]
    assert [ts for ts, _ in tf] == ticks  # one per tick, in order
    for k, (ts, m) in enumerate(tf):
        first, *robots = m.transforms  # type: ignore[attr-defined]
        assert (first.header.frame_id, first.child_frame_id) == ("map", "odom")
        assert (first.transform.translation.x, first.transform.rotation.w) == (0.0, 1.0)
        assert [r.child_frame_id for r in robots] == [f"robot_{i}/base_link"
                                                      for i in range(len(res))]
        for i, r in enumerate(robots):
            assert r.header.frame_id == "odom" and _ns(r.header.stamp) == ts
            x, y, th = res.positions[i, k]
            assert (r.transform.translation.x, r.transform.translation.y) == (x, y)
            q = r.transform.rotation
            assert np.isclose(2 * np.arctan2(q.z, q.w), th, atol=1e-12) or \
                np.isclose(abs(2 * np.arctan2(q.z, q.w) - th), 2 * np.pi, atol=1e-12)
    # the transform is the odometry message's pose, field for field
    for i in range(len(res)):
        for (t_od, od), (t_tf, m) in zip(msgs[f"/robot_{i}/odom"], tf, strict=True):
            assert t_od == t_tf
            tr = m.transforms[1 + i].transform  # type: ignore[attr-defined]
            p = od.pose.pose  # type: ignore[attr-defined]
            assert (p.position.x, p.position.y) == (tr.translation.x, tr.translation.y)
            assert (p.orientation.z, p.orientation.w) == (tr.rotation.z, tr.rotation.w)
            assert od.child_frame_id == m.transforms[1 + i].child_frame_id  # type: ignore[attr-defined]


def test_clock_is_simulated_time(fleet: tuple) -> None:  # type: ignore[type-arg]
    _, res, plain, _ = fleet
    msgs, types = _read(plain)
    assert types["/clock"] == "rosgraph_msgs/msg/Clock"
    clock = msgs["/clock"]
    assert [ts for ts, _ in clock] == [round(t * 1e9) for t in res.times]
    assert all(_ns(m.clock) == ts for ts, m in clock)  # type: ignore[attr-defined]


def test_offered_qos_profiles(fleet: tuple) -> None:  # type: ignore[type-arg]
    plain = fleet[2]
    q = _qos(plain)
    expect = {"/map": ("reliable", "transient_local", 1), "/tf": ("reliable", "volatile", 100),
              "/clock": ("best_effort", "volatile", 1)}
    assert {"/map", "/tf", "/clock", "/diagnostics", "/robot_0/cmd_vel"} <= set(q)
    for topic, profiles in q.items():
        (p,) = profiles
        rel, dur, depth = expect.get(topic, ("reliable", "volatile", 10))
        assert (p["reliability"], p["durability"], p["depth"], p["history"]) == \
            (rel, dur, depth, "keep_last"), topic
        assert p["deadline"] == p["lifespan"] == p["liveliness_lease_duration"] == INF
        assert p["liveliness"] == "automatic" and p["avoid_ros_namespace_conventions"] is False


def test_stamped_commands_are_the_twists_with_a_header(fleet: tuple) -> None:  # type: ignore[type-arg]
    _, res, plain, stamped = fleet
    a, ta = _read(plain)
    b, tb = _read(stamped)
    assert ta["/robot_0/cmd_vel"] == "geometry_msgs/msg/Twist"
    assert tb["/robot_0/cmd_vel"] == "geometry_msgs/msg/TwistStamped"
    for i in range(len(res)):
        tw, st = a[f"/robot_{i}/cmd_vel"], b[f"/robot_{i}/cmd_vel"]
        assert len(tw) == len(st) == int(res.n_messages[i]) > 0
        for (t1, m1), (t2, m2) in zip(tw, st, strict=True):
            assert t1 == t2 == _ns(m2.header.stamp)  # type: ignore[attr-defined]
            assert m2.header.frame_id == f"robot_{i}/base_link"  # type: ignore[attr-defined]
            assert (m2.twist.linear.x, m2.twist.angular.z) == (  # type: ignore[attr-defined]
                m1.linear.x, m1.angular.z)  # type: ignore[attr-defined]
    assert set(a) - {"/robot_0/cmd_vel"} == set(b) - {"/robot_0/cmd_vel"}


def test_single_run_bag_has_tf_and_clock_without_a_map(tmp_path: Path) -> None:
    res = etnav.simulate(np.array([[1.0, 0.5, 0.3]]), record=True)
    path = write_run_bag(tmp_path / "b", res)
    msgs, _ = _read(path)
    assert "/map" not in msgs
    odom = msgs["/robot/odom"]
    assert [ts for ts, _ in msgs["/tf"]] == [ts for ts, _ in odom] == \
        [ts for ts, _ in msgs["/clock"]]
    for (_, m), (_, od) in zip(msgs["/tf"], odom, strict=True):
        (tr,) = m.transforms  # type: ignore[attr-defined]
        assert (tr.header.frame_id, tr.child_frame_id) == ("odom", "robot/base_link")
        assert tr.transform.translation.x == od.pose.pose.position.x  # type: ignore[attr-defined]


def test_cli_flag(tmp_path: Path) -> None:
    r = CliRunner().invoke(app, ["simulate", "--x", "1", "--bag", str(tmp_path / "b"),
                                 "--cmd-vel-stamped", "--json"])
    assert r.exit_code == 0, r.output
    _, types = _read(tmp_path / "b")
    assert types["/robot/cmd_vel"] == "geometry_msgs/msg/TwistStamped"
    for cmd in (["simulate", "--x", "1"], ["fleet", "swap16", "--no-compare"]):
        r = CliRunner().invoke(app, [*cmd, "--cmd-vel-stamped"])
        assert r.exit_code == 2, r.output
        assert "--cmd-vel-stamped only with --bag" in r.output
