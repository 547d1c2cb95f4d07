"""``cmd_vel`` as ``geometry_msgs/msg/TwistStamped`` on the live link
(``--cmd-vel-stamped``): the packed bytes are rosbags' serialisation, the robots read
either type by its key, and a live run with stamped commands completes as the
simulated fleet does, every command on the TwistStamped key."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from live_helpers import overhear
from scenarios import TWO_LIVE

from etnav.fleet import load_scenario
from etnav.ros import messages as M
from etnav.ros.guard import GARBAGE, read_twist
from etnav.ros.link import free_port, topic_key
from etnav.ros.live import run_live

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=200, deadline=None)
@given(t=st.floats(0.0, 1e6), robot=st.from_regex(r"robot_[0-9]{1,5}", fullmatch=True),
       u1=finite, u2=finite)
def test_packed_bytes_are_rosbags_cdr(t: float, robot: str, u1: float, u2: float) -> None:
    raw = M.twist_stamped_bytes(t, robot, u1, u2)
    assert raw == M.serialize(M.twist_stamped(t, robot, u1, u2))
    assert M.twist_stamped_fields(raw) == (u1, u2)
    key = topic_key(f"/{robot}/cmd_vel", M.TWIST_STAMPED)
    assert read_twist(raw, key) == (u1, u2)
    assert read_twist(M.twist_bytes(u1, u2), topic_key(f"/{robot}/cmd_vel", M.TWIST)) == \
        (u1, u2)


def test_garbage_is_refused() -> None:
    key = topic_key("/robot_0/cmd_vel", M.TWIST_STAMPED)
    good = M.twist_stamped_bytes(1.0, "robot_0", 0.1, 0.2)
    for bad in (b"", good[:-1], good + b"\x00", M.twist_bytes(0.1, 0.2), b"\x01" + good[1:]):
        with pytest.raises(GARBAGE):
            read_twist(bad, key)


def test_a_live_run_with_stamped_commands(tmp_path: Path) -> None:

    p = tmp_path / "tiny.toml"
    p.write_text(TWO_LIVE)
    port = free_port()
    s, seen = overhear(port, ["0/*/cmd_vel/**"], lambda: run_live(
        str(p), 2, time_scale=5.0, port=port, timeout=240.0, bag=tmp_path / "bag",
        cmd_vel_stamped=True))
    assert s["completed"] == 2 and s["live"]["robots_ok"] == 2
    sim = load_scenario(str(p)).run().summary()
    assert abs(s["messages_per_robot_s"] / sim["messages_per_robot_s"] - 1.0) < 0.10
    stamped = [topic_key(f"/robot_{i}/cmd_vel", M.TWIST_STAMPED) for i in range(2)]
    assert seen and {k for k, _ in seen} <= set(stamped)  # no plain Twist at all
    for k, raw in seen:
        m = M.typestore().deserialize_cdr(raw, M.TWIST_STAMPED)
        assert m.header.frame_id == k.split("/")[1] + "/base_link"
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        assert abs(t / 0.2 - round(t / 0.2)) < 1e-6  # a tick's simulated time
    assert len(seen) == s["messages"] + s["live"]["stop_commands"]
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / "bag"]) as r:
        types = {c.topic: c.msgtype for c in r.connections}
    assert types["/robot_0/cmd_vel"] == M.TWIST_STAMPED
