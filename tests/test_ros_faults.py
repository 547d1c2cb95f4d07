"""A robot process killed during a live run (issue 12, section 4, first item): the
supervisor marks it lost after ``lost_after`` and completes the other missions; every
process ends by itself."""

import re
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
    common = [str(p), "--port", str(ep.port), "--time-scale", "10", "--run",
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


def test_killed_supervisor_robots_stop_within_the_watchdog(tmp_path: Path) -> None:
    import zenoh

    from etnav.ros import messages as M
    from etnav.ros.link import topic_key

    p = tmp_path / "two.toml"
    p.write_text(TOML.replace('name = "two"', 'name = "two"\nt_max = 20.0'))
    ep = Endpoint(free_port())
    run = "nosup"
    router = zenoh.open(session_config("router", ep))
    started = threading.Event()
    odom: list[tuple[float, str, float, float, float]] = []  # wall, robot, x, u1, u2
    lock = threading.Lock()

    def on_odom(s) -> None:
        m = M.typestore().deserialize_cdr(bytes(s.payload.to_bytes()), M.ODOMETRY)
        with lock:
            odom.append((time.time(), str(s.key_expr).split("/")[1], m.pose.pose.position.x,
                         m.twist.twist.linear.x, m.twist.twist.angular.z))

    watcher = zenoh.open(session_config("client", ep))
    subs = [watcher.declare_subscriber(control_key(run, "start"), lambda s: started.set())]
    subs += [watcher.declare_subscriber(topic_key(f"/robot_{i}/odom", M.ODOMETRY), on_odom)
             for i in range(2)]
    common = ["--port", str(ep.port), "--time-scale", "10", "--run", run, "--json"]
    procs = [subprocess.Popen([sys.executable, "-m", "etnav", "robot", "--name", f"robot_{i}",
                               str(p), *common], stdout=subprocess.PIPE,
                              text=True) for i in range(2)]
    sup = subprocess.Popen([sys.executable, "-m", "etnav", "supervise", str(p), *common],
                           stdout=subprocess.PIPE, text=True)
    try:
        assert started.wait(150)
        time.sleep(0.5 + 0.2)  # start epoch, then 2 simulated s of driving
        sup.kill()
        t_kill = time.time()
        outs = [pr.communicate(timeout=120)[0] for pr in procs]  # they end by themselves
    finally:
        for pr in [*procs, sup]:
            if pr.poll() is None:
                pr.kill()
        for s in subs:
            s.undeclare()
        watcher.close()
        router.close()
    assert all('"ended_by": "lifetime"' in o for o in outs)
    # at least the stop after the kill (a late keepalive on a loaded machine may add one)
    stops = [re.search(r'"watchdog_stops": (\d+)', o) for o in outs]
    assert all(m is not None and int(m.group(1)) >= 1 for m in stops)
    # moving before the kill; still (zero velocity, same pose) from the watchdog on:
    # 0.5 simulated s = 0.05 wall s at x10, plus a tick and scheduling slack
    for r in ("robot_0", "robot_1"):
        rows = [o for o in odom if o[1] == r]
        assert any(o[3] > 0.1 for o in rows if o[0] < t_kill)
        after = [o for o in rows if o[0] > t_kill + 0.3]
        assert len(after) > 10
        assert all(o[3] == 0.0 and o[4] == 0.0 for o in after)
        assert len({o[2] for o in after}) == 1
