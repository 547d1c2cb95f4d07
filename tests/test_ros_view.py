"""The live view in Foxglove (etnav.ros.view): read as the Foxglove app reads it, with a
real WebSocket client speaking the Foxglove protocol and the channels' advertised
protobuf schemas decoded by ``protobuf``; and served by a live run."""

from __future__ import annotations

import asyncio
import base64
import json
import math
import struct
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scenarios import TWO_LIVE
from typer.testing import CliRunner

from etnav.cli import app
from etnav.errors import ValidationError
from etnav.ros.link import free_port
from etnav.ros.live import run_live
from etnav.ros.view import LiveView


def _decoder(channel: dict[str, Any]) -> Any:
    """A parser of the channel's messages: JSON, or the protobuf class of its schema."""
    if channel["encoding"] == "json":
        return lambda raw: json.loads(raw)
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
    return cls.FromString


async def _listen(port: int, topics: list[str], until: Any, timeout: float
                  ) -> list[tuple[str, int, Any]]:
    """Connect (retrying until the server is up), subscribe to ``topics`` and collect
    ``(topic, log_time_ns, message)`` until ``until(collected)`` or ``timeout`` s."""
    import websockets

    t0 = time.time()
    while True:
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}",
                                          subprotocols=["foxglove.sdk.v1"])  # type: ignore[list-item]
            break
        except OSError:
            if time.time() - t0 > timeout:
                raise
            await asyncio.sleep(0.1)
    got: list[tuple[str, int, Any]] = []
    async with ws:
        chans: dict[str, dict[str, Any]] = {}
        while set(topics) - set(chans):
            msg = json.loads(await asyncio.wait_for(ws.recv(), timeout))
            if msg["op"] == "advertise":
                chans.update({c["topic"]: c for c in msg["channels"]})
        subs = {j: t for j, t in enumerate(topics)}
        dec = {j: _decoder(chans[t]) for j, t in subs.items()}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": j, "channelId": chans[t]["id"]} for j, t in subs.items()]}))
        while not until(got) and time.time() - t0 < timeout:
            try:
                raw = await asyncio.wait_for(ws.recv(), 1.0)
            except TimeoutError:
                continue
            except Exception:  # the server stopped: what came is what there is
                break
            if isinstance(raw, bytes) and raw[0] == 1:  # message data
                sid, ns = struct.unpack_from("<IQ", raw, 1)
                got.append((subs[sid], ns, dec[sid](raw[13:])))
    return got


def test_channels_as_the_app_reads_them() -> None:
    view = LiveView(["a", "b", "c"], [0.25, 0.3, 0.2], port=0, has_map=True)
    topics = ["/tf", "/robots", "/fleet/status"]
    X = np.array([[1.0, 2.0, 0.5], [-3.0, 0.25, -2.0], [0.0, 0.0, 0.0]])
    seen = np.array([True, True, False])

    def publish() -> None:
        time.sleep(1.0)  # (after the client's subscription)
        view.tick(2.4, X, seen, ["running", "completed", "running"], np.array([0, 2, 0]),
                  np.array([5, 9, 0]), scene=True)

    th = threading.Thread(target=publish)
    try:
        th.start()
        got = asyncio.run(_listen(view.port, topics, lambda g: len(g) >= 3, 20.0))
    finally:
        th.join()
        view.close()
    by = {t: (ns, m) for t, ns, m in got}
    assert set(by) == set(topics)
    assert all(ns == 2_400_000_000 for ns, _ in by.values())  # simulated time
    _, tf = by["/tf"]
    first, *robots = tf.transforms
    assert (first.parent_frame_id, first.child_frame_id) == ("map", "odom")
    assert [t.child_frame_id for t in robots] == ["a/base_link", "b/base_link"]  # c: none
    for t, (x, y, th) in zip(robots, X[:2], strict=True):
        assert t.parent_frame_id == "odom"
        assert (t.translation.x, t.translation.y) == (x, y)
        assert (t.rotation.z, t.rotation.w) == (math.sin(th / 2), math.cos(th / 2))
        assert (t.timestamp.seconds, t.timestamp.nanos) == (2, 400_000_000)
    _, scene = by["/robots"]
    assert [e.frame_id for e in scene.entities] == ["a/base_link", "b/base_link", "c/base_link"]
    assert [e.cylinders[0].size.x for e in scene.entities] == [0.5, 0.6, 0.4]
    assert all(e.frame_locked for e in scene.entities)
    _, st = by["/fleet/status"]
    assert st["t"] == 2.4 and st["states"] == {"running": 2, "completed": 1}
    assert [r["messages"] for r in st["robots"]] == [5, 9, 0]


def test_a_port_in_use_and_bad_ports() -> None:
    view = LiveView(["a"], 0.25, port=0)
    try:
        with pytest.raises(ValidationError, match=r"--foxglove.*a free TCP port"):
            LiveView(["a"], 0.25, port=view.port)
    finally:
        view.close()
    with pytest.raises(ValidationError, match="--foxglove"):
        LiveView(["a"], 0.25, port=70000)
    r = CliRunner().invoke(app, ["live", "warehouse20", "--foxglove", "70000"])
    assert r.exit_code == 2 and "--foxglove = 70000 is not allowed" in r.output


def test_a_live_run_is_served(tmp_path: Path) -> None:
    p = tmp_path / "tiny.toml"
    p.write_text(TWO_LIVE)
    port = free_port()
    out: dict[str, Any] = {}
    th = threading.Thread(target=lambda: out.update(s=run_live(
        str(p), 2, time_scale=5.0, timeout=240.0, foxglove_port=port)))
    th.start()

    def over(g: list[tuple[str, int, Any]]) -> bool:
        return any(t == "/fleet/status" and m["states"].get("completed") == 2
                   for t, _, m in g)

    try:
        got = asyncio.run(_listen(port, ["/tf", "/fleet/status"], over, 120.0))
    finally:
        th.join(timeout=300)
    assert not th.is_alive() and out["s"]["completed"] == 2
    assert over(got)
    status = [m for t, _, m in got if t == "/fleet/status"]
    times = [m["t"] for m in status]
    assert times == sorted(times) and len(times) >= 3
    frames = {t.child_frame_id for top, _, m in got if top == "/tf" for t in m.transforms}
    assert frames == {"robot_0/base_link", "robot_1/base_link"}
    # commands sent, with the zero command that ends each mission
    s = out["s"]
    assert sum(r["messages"] for r in status[-1]["robots"]) == \
        s["messages"] + s["live"]["stop_commands"]
