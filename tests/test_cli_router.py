"""``etnav router``: the router a user starts by hand, then ``etnav supervise`` and
``etnav robot`` against it (real processes, real Zenoh sessions on loopback)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from etnav.ros.link import free_port

TINY = """
name = "tiny_router"
[trigger]
kind = "event"
alpha = 0.9
gamma = 100.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[1.5, 0.0]]
[[robots]]
pose = [0.0, 2.0, 1.0]
waypoints = [[1.5, 2.5]]
"""


def _etnav(*args: str) -> list[str]:
    return [sys.executable, "-m", "etnav", *args]


def test_supervise_and_robots_run_on_a_router_started_by_hand(tmp_path: Path) -> None:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    port = str(free_port())
    env = dict(os.environ)
    router = subprocess.Popen(_etnav("router", str(p), "--port", port, "--json"),
                              stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert router.stdout is not None
        info = json.loads(router.stdout.readline())  # printed once it listens
        assert info == {"router": f"tcp/127.0.0.1:{port}", "scenario": "tiny_router",
                        "robots": 2, "secure": False}
        common = ["--port", port, "--time-scale", "5", "--json"]
        robots = subprocess.Popen(_etnav("robot", str(p), "--robots", "0:2", *common),
                                  stdout=subprocess.PIPE, text=True, env=env)
        sup = subprocess.run(_etnav("supervise", str(p), *common, "--timeout", "120"),
                             capture_output=True, text=True, env=env, timeout=240)
        robots.wait(timeout=120)
        assert sup.returncode == 0, sup.stderr[-2000:]
        s = json.loads(sup.stdout)
        assert s["robots"] == 2 and s["completed"] == 2
    finally:
        router.send_signal(signal.SIGINT)  # Ctrl-C: the router stops cleanly
        router.communicate(timeout=30)
    assert router.returncode == 0


def test_router_refuses_a_taken_port_and_bad_options(tmp_path: Path) -> None:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    port = str(free_port())
    first = subprocess.Popen(_etnav("router", str(p), "--port", port, "--json"),
                             stdout=subprocess.PIPE, text=True)
    try:
        assert first.stdout is not None
        first.stdout.readline()
        t0 = time.time()
        second = subprocess.run(_etnav("router", str(p), "--port", port), capture_output=True,
                                text=True, timeout=60)
        assert time.time() - t0 < 60
        assert second.returncode == 2 and f"--port = {port}" in second.stderr
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=30)
    for args, word in ((["--port", "0"], "port"), (["--timeout", "-1"], "--timeout"),
                       (["--secure"], "--secure")):
        r = subprocess.run(_etnav("router", str(p), *args), capture_output=True, text=True,
                           timeout=60)
        assert r.returncode == 2 and word in r.stderr, (args, r.stderr)
