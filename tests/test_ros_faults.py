"""A robot process killed during a live run (issue 12, section 4, first item): the
supervisor marks it lost after ``lost_after`` and completes the other missions; every
process ends by itself."""

import subprocess
import sys
import threading
import time
from pathlib import Path

from etnav.fleet import load_scenario
from etnav.ros.link import Endpoint, control_key, free_port, session_config
from etnav.ros.supervisor import run_supervisor

TOML = """
name = "two"
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 1.0]]
[[robots]]
pose = [0.0, 3.0, 0.0]
waypoints = [[20.0, 3.0]]
"""


def test_killed_robot_is_lost_and_the_other_completes(tmp_path: Path) -> None:
    import zenoh

    p = tmp_path / "two.toml"
    p.write_text(TOML)
    sc = load_scenario(str(p))
    ep = Endpoint(free_port())
    run = "faults"
    router = zenoh.open(session_config("router", ep))
    started = threading.Event()
    watcher = zenoh.open(session_config("client", ep))
    sub = watcher.declare_subscriber(control_key(run, "start"), lambda s: started.set())
    common = ["--scenario", str(p), "--port", str(ep.port), "--time-scale", "10", "--run",
              run, "--json"]
    robots = [subprocess.Popen([sys.executable, "-m", "etnav", "robot", "--name", f"robot_{i}",
                                *common], stdout=subprocess.PIPE, text=True)
              for i in range(2)]
    out: dict = {}
    th = threading.Thread(target=lambda: out.update(res=run_supervisor(
        sc, ep, run=run, time_scale=10.0, wait=120.0, lost_after=2.0)))
    try:
        th.start()
        assert started.wait(150)
        time.sleep(0.8)  # start epoch 0.5 s ahead, then 3 simulated s: robot_1 is on its way
        robots[1].kill()
        th.join(timeout=120)
        assert not th.is_alive()
        r0_out, _ = robots[0].communicate(timeout=60)
    finally:
        for r in robots:
            if r.poll() is None:
                r.kill()
        sub.undeclare()
        watcher.close()
        router.close()
    res = out["res"]
    assert res.status == ["completed", "lost"]
    # lost at its last report, 2 s before the supervisor gave up on it
    assert 2.0 < res.T[1] < 6.0
    assert res.summary()["live"]["lost_robots"] == ["robot_1"]
    assert res.summary()["completed"] == 1
    assert '"ended_by": "end"' in r0_out  # the survivor ended on the supervisor's word
