"""``/tf`` and ``/clock`` on the live link (etnav.ros.frames): the struct-packed CDR
against ``rosbags``' serialiser, and a live run whose supervisor publishes them: every
transform the odometry report of the same robot and stamp, no stamp repeated per robot,
the clock at the ticks in order."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from live_helpers import overhear
from scenarios import TWO_LIVE

from etnav.ros import messages as M
from etnav.ros.link import free_port, topic_key
from etnav.ros.live import run_live

finite = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 12_000), st.floats(0.0, 1e5), finite, finite,
                          st.floats(-7.0, 7.0)), max_size=12))
def test_tf_bytes_are_rosbags_cdr(rows: list[tuple[int, float, float, float, float]]) -> None:
    T = M.typestore().types
    msg = T[M.TF](transforms=[
        T["geometry_msgs/msg/TransformStamped"](
            header=M._header(t, M.WORLD_FRAME), child_frame_id=f"robot_{i}/base_link",
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
                rotation=M._pose(x, y, th).orientation))
        for i, t, x, y, th in rows])
    got = M.tf_bytes([r[1] for r in rows], M.WORLD_FRAME,
                     [f"robot_{r[0]}/base_link" for r in rows], [r[2:] for r in rows])
    assert got == M.serialize(msg)


@given(st.floats(0.0, 1e7))
def test_clock_bytes_are_rosbags_cdr(t: float) -> None:
    assert M.clock_bytes(t) == M.serialize(M.clock(t))


def test_the_supervisor_publishes_tf_and_clock(tmp_path: Path) -> None:
    p = tmp_path / "two.toml"
    p.write_text(TWO_LIVE)
    port = free_port()
    keys = [topic_key("/tf", M.TF), topic_key("/clock", M.CLOCK),
            *(topic_key(f"/robot_{i}/odom", M.ODOMETRY) for i in range(2))]
    summary, seen = overhear(port, keys, lambda: run_live(str(p), 2, time_scale=5.0,
                                                          port=port, timeout=240.0))
    assert summary["completed"] == 2
    ts = M.typestore()
    odom: dict[tuple[str, int], tuple[float, ...]] = {}
    clocks, tfs = [], []
    for k, raw in seen:
        if k == keys[1]:
            m = ts.deserialize_cdr(raw, M.CLOCK)
            clocks.append(m.clock.sec * 10**9 + m.clock.nanosec)
        elif k == keys[0]:
            tfs.append(ts.deserialize_cdr(raw, M.TF))
        else:
            m = ts.deserialize_cdr(raw, M.ODOMETRY)
            p_ = m.pose.pose
            odom[(m.child_frame_id, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)] = (
                p_.position.x, p_.position.y, p_.orientation.z, p_.orientation.w)
    # one clock per tick of the supervisor, 0.2 s apart, in order
    assert len(clocks) > 20 and np.all(np.diff(clocks) == 200_000_000) and clocks[0] == 0
    per_robot: dict[str, list[int]] = defaultdict(list)
    n = 0
    for m in tfs:
        for tf in m.transforms:
            stamp = tf.header.stamp.sec * 10**9 + tf.header.stamp.nanosec
            assert tf.header.frame_id == M.WORLD_FRAME
            tr, q = tf.transform.translation, tf.transform.rotation
            # the pose of that robot's report of that stamp: the position bit for bit,
            # the rotation through the supervisor's yaw (atan2, then sin and cos again)
            x, y, qz, qw = odom[(tf.child_frame_id, stamp)]
            assert (tr.x, tr.y) == (x, y)
            assert abs(q.z - qz) < 1e-12 and abs(q.w - qw) < 1e-12
            per_robot[tf.child_frame_id].append(stamp)
            n += 1
    assert set(per_robot) == {"robot_0/base_link", "robot_1/base_link"}
    for stamps in per_robot.values():
        assert stamps == sorted(set(stamps))  # newer each time: never a repeated stamp
        assert len(stamps) > 0.8 * len(clocks) - 5  # (about one per tick while running)
