"""``etnav live`` runs its robots in robot hosts (a few processes, not one per robot):
warehouse20 at 20x real time with its network model on the link completes every mission,
with the simulated fleet's messages per robot-second within 10 %, while another process
keeps one core busy (started here)."""

from __future__ import annotations

import subprocess
import sys

from etnav.fleet import load_scenario
from etnav.ros.link import free_port
from etnav.ros.live import run_live

SPIN = "import time\nt = time.time()\nwhile time.time() - t < 600:\n    pass\n"


def test_warehouse20_at_x20_under_load() -> None:
    load = subprocess.Popen([sys.executable, "-c", SPIN])
    try:
        s = run_live("warehouse20", 20, time_scale=20.0, port=free_port(), timeout=300.0,
                     network_model=True)
    finally:
        load.kill()
        load.wait()
    assert s["robots"] == 20 and s["completed"] == 20
    assert s["live"]["robots_ok"] == 20 and s["live"]["robot_processes"] == 1
    assert s["live"]["robots_ended_by"] == ["end"]
    # the link has no onboard filter: the simulated fleet without it, same network model
    sim = load_scenario("warehouse20").run(avoidance=False).summary()
    assert abs(s["messages_per_robot_s"] / sim["messages_per_robot_s"] - 1.0) < 0.10
