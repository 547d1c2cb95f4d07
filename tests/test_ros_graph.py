"""rmw_zenoh's liveliness tokens on the live link (etnav.ros.graph): the key strings of
rmw_zenoh's design document, and a liveliness subscriber and get on a loopback router
that see the tokens of a running robot and supervisor (and their withdrawal)."""

import struct
import threading
import time
from pathlib import Path

import pytest
from live_helpers import client_when_up

from etnav.errors import ValidationError
from etnav.ros import messages as M
from etnav.ros.graph import DEFAULT_QOS, entity_token, node_token
from etnav.ros.link import (
    dds_type_name,
    decode_attachment,
    encode_attachment,
    free_port,
    topic_key,
)
from etnav.ros.live import run_live
from etnav.ros.supervisor import SUPERVISOR_NODE

# verbatim from ros2/rmw_zenoh docs/design.md, "Graph Cache" (demo_nodes_cpp examples)
ZID_L = "aac3178e146ba6f1fc6e6a4085e77f21"
ZID_T = "8b20917502ee955ac4476e0266340d5c"
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
DOC_NODE = f"@ros2_lv/2/{ZID_L}/0/0/NN/%/%/listener"
DOC_SUB = (f"@ros2_lv/2/{ZID_L}/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/"
           f"{STRING_HASH}/::,10:,:,:,,")
DOC_PUB = (f"@ros2_lv/2/{ZID_T}/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
           f"{STRING_HASH}/::,7:,:,:,,")

TINY = """
name = "graph"
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[1.5, 0.0]]
"""


def test_tokens_are_the_design_documents() -> None:
    from etnav.ros.graph import qos_keyexpr

    assert node_token(2, ZID_L, 0, "listener") == DOC_NODE
    # the type hash is rosbags' REP 2011 hash of std_msgs/msg/String: the document's
    h = M.type_hash("std_msgs/msg/String")
    assert h == STRING_HASH
    assert entity_token(2, ZID_L, 0, 10, "MS", "listener", "/chatter",
                        "std_msgs/msg/String", h) == DOC_SUB
    assert entity_token(2, ZID_T, 0, 10, "MP", "talker", "/chatter", "std_msgs/msg/String",
                        h, qos=qos_keyexpr(7)) == DOC_PUB
    assert DEFAULT_QOS == "::,10:,:,:,,"
    # a namespaced topic is mangled whole; bad kinds and names are named errors
    k = entity_token(0, "ab", 0, 1, "MP", "robot_0", "/robot_0/odom", M.ODOMETRY,
                     M.type_hash(M.ODOMETRY))
    assert k.split("/")[9] == "%robot_0%odom"
    assert k.split("/")[10] == "nav_msgs::msg::dds_::Odometry_"
    with pytest.raises(ValidationError, match="kind"):
        entity_token(0, "ab", 0, 1, "XX", "n", "/t", M.TWIST, "h")
    with pytest.raises(ValidationError, match="topic"):
        entity_token(0, "ab", 0, 1, "MP", "n", "t", M.TWIST, "h")


def test_attachment_is_the_design_documents_layout() -> None:
    # docs/design.md, "Publishers": int64 LE sequence number, int64 LE timestamp (ns),
    # one byte GID length (16), the 16-byte GID
    gid = bytes(range(100, 116))
    raw = encode_attachment(7, 1_765_000_000_000_000_123, gid)
    assert raw == struct.pack("<qqB", 7, 1_765_000_000_000_000_123, 16) + gid
    # ... which is what Zenoh's own serialiser makes of (Int64, Int64, bytes)
    from zenoh import ext

    z = ext.z_serialize((ext.Int64(7), ext.Int64(1_765_000_000_000_000_123), gid))
    assert bytes(z.to_bytes()) == raw
    assert decode_attachment(z) == (7, 1_765_000_000_000_000_123, gid)


def test_liveliness_sees_running_robot_and_supervisor(tmp_path: Path) -> None:

    p = tmp_path / "graph.toml"
    p.write_text(TINY)
    port = free_port()
    out: dict = {}
    th = threading.Thread(target=lambda: out.update(s=run_live(
        str(p), 1, time_scale=5.0, port=port, timeout=200.0)))
    th.start()
    sess = client_when_up(port)
    events: list[tuple[str, str]] = []
    lock = threading.Lock()

    def on(s) -> None:
        with lock:
            events.append((str(s.key_expr), str(s.kind)))

    sub = sess.liveliness().declare_subscriber("@ros2_lv/0/**", on, history=True)
    got: set[str] = set()
    t0 = time.time()
    while th.is_alive() and time.time() - t0 < 120:
        got = {str(r.ok.key_expr) for r in sess.liveliness().get("@ros2_lv/0/**", timeout=2.0)
               if r.ok is not None}
        if any("/NN/%/%/robot_0" in k for k in got) and any(
                f"/NN/%/%/{SUPERVISOR_NODE}" in k for k in got):
            break
        time.sleep(0.1)
    th.join(timeout=200)
    assert not th.is_alive() and out["s"]["completed"] == 1
    time.sleep(0.5)
    sub.undeclare()
    sess.close()

    def kinds(node: str) -> dict[str, set[str]]:
        d: dict[str, set[str]] = {}
        for k in got:
            c = k.split("/")
            if c[8] == node:
                d.setdefault(c[5], set()).add(f"{c[9]} {c[10]}" if len(c) > 10 else "")
        return d

    rob, sup = kinds("robot_0"), kinds(SUPERVISOR_NODE)
    def ent(topic: str, ty: str) -> str:
        return f"{topic} {dds_type_name(ty)}"

    e_odom, e_ms = ent("%robot_0%odom", M.ODOMETRY), ent("%robot_0%mission_state", M.MISSION)
    mission = ent("%robot_0%mission", M.MISSION)
    # the robot takes cmd_vel as either type: a subscription of each
    assert rob == {"NN": {""}, "MP": {e_odom, e_ms},
                   "MS": {ent("%robot_0%cmd_vel", M.TWIST),
                          ent("%robot_0%cmd_vel", M.TWIST_STAMPED), mission}}
    assert sup == {"NN": {""}, "MP": {ent("%robot_0%cmd_vel", M.TWIST), mission,
                                      ent("%tf", M.TF), ent("%clock", M.CLOCK)},
                   "MS": {e_odom, e_ms}}
    # two contexts (sessions); a token's type and hash are those of the data key
    zids = {k.split("/")[2] for k in got}
    assert len(zids) == 2
    odom = next(k for k in got if "/MP/" in k and k.endswith(DEFAULT_QOS)
                and "%robot_0%odom" in k)
    c = odom.split("/")
    assert "/".join(["0", "robot_0", "odom", c[10], c[11]]) == topic_key("/robot_0/odom",
                                                                       M.ODOMETRY)
    # the subscriber saw every token come and go (the processes ended)
    with lock:
        puts = {k for k, kind in events if kind.endswith("PUT")}
        dels = {k for k, kind in events if kind.endswith("DELETE")}
    assert got <= puts and got <= dels
