"""A supervisor killed mid-run and restarted (issue 12, section 4): the robots stop within
their watchdog and hold still while none runs, keep reporting their mission's state, and
a new ``etnav supervise`` resumes every mission at its reported leg and completes it;
every process ends by itself."""

import json
import math
import subprocess
import sys
import threading
import time
from pathlib import Path

from etnav.fleet import load_scenario
from etnav.ros import messages as M
from etnav.ros.link import Endpoint, control_key, free_port, session_config, topic_key

TOML = """
name = "resume"
t_max = 200.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 0.0], [2.0, 4.0], [-1.0, 4.0]]
radius = [0.5, 0.5, 0.1]
pass_through = [true, true, false]
[[robots]]
pose = [0.0, -3.0, 0.0]
waypoints = [[4.0, -3.0], [4.0, -6.0]]
radius = [0.5, 0.1]
pass_through = [true, false]
"""


def test_mission_status_round_trip() -> None:
    raw = M.serialize(M.mission_status("robot_3", {"leg": 2, "state": "running",
                                                   "t_end": math.nan, "epoch": 1.75e9 + 0.1}))
    robot, vals = M.mission_values(raw)
    assert robot == "robot_3"
    assert vals["leg"] == "2" and vals["state"] == "running"
    assert float(vals["epoch"]) == 1.75e9 + 0.1  # repr: the epoch reads back exactly
    assert math.isnan(float(vals["t_end"]))


def test_restarted_supervisor_resumes_the_missions(tmp_path: Path) -> None:
    import zenoh

    p = tmp_path / "resume.toml"
    p.write_text(TOML)
    sc = load_scenario(str(p))
    ep = Endpoint(free_port())
    run = "resume"
    router = zenoh.open(session_config("router", ep))
    started = threading.Event()
    lock = threading.Lock()
    odom: list[tuple[float, str, float, float, float, float]] = []  # wall, robot, x, y, u1, u2
    legs: dict[str, list[int]] = {"robot_0": [], "robot_1": []}

    def on_odom(s) -> None:
        m = M.typestore().deserialize_cdr(bytes(s.payload.to_bytes()), M.ODOMETRY)
        with lock:
            odom.append((time.time(), str(s.key_expr).split("/")[1], m.pose.pose.position.x,
                         m.pose.pose.position.y, m.twist.twist.linear.x,
                         m.twist.twist.angular.z))

    def on_state(s) -> None:
        robot, vals = M.mission_values(bytes(s.payload.to_bytes()))
        with lock:
            legs[robot].append(int(vals["leg"]))

    watcher = zenoh.open(session_config("client", ep))
    subs = [watcher.declare_subscriber(control_key(run, "start"), lambda s: started.set())]
    for i in range(2):
        subs.append(watcher.declare_subscriber(topic_key(f"/robot_{i}/odom", M.ODOMETRY),
                                               on_odom))
        subs.append(watcher.declare_subscriber(
            topic_key(f"/robot_{i}/mission_state", M.MISSION), on_state))
    common = ["--port", str(ep.port), "--time-scale", "5", "--run", run, "--json"]
    procs = [subprocess.Popen([sys.executable, "-m", "etnav", "robot", "--name", f"robot_{i}",
                               str(p), *common], stdout=subprocess.PIPE,
                              text=True) for i in range(2)]
    sup = subprocess.Popen([sys.executable, "-m", "etnav", "supervise", str(p), *common],
                           stdout=subprocess.PIPE, text=True)
    sup2 = None
    try:
        assert started.wait(150)
        time.sleep(0.5 + 1.2)  # start epoch, then 6 simulated s: robot_0 past its 1st leg
        sup.kill()
        sup.wait()
        t_kill = time.time()
        time.sleep(1.5)  # 7.5 simulated s without a supervisor
        t_restart = time.time()
        sup2 = subprocess.Popen([sys.executable, "-m", "etnav", "supervise", str(p), *common],
                                stdout=subprocess.PIPE, text=True)
        out2, _ = sup2.communicate(timeout=180)
        outs = [pr.communicate(timeout=60)[0] for pr in procs]  # they end by themselves
    finally:
        for pr in [*procs, sup, *([sup2] if sup2 else [])]:
            if pr.poll() is None:
                pr.kill()
        for s in subs:
            s.undeclare()
        watcher.close()
        router.close()
    assert sup2.returncode == 0
    summary = json.loads(out2.strip().splitlines()[-1])
    live = summary["live"]
    # the new supervisor resumed the old clock, some seconds into the run, at the legs the
    # robots last reported before it started
    assert live["resumed_at"] is not None and live["resumed_at"] > 6.0
    with lock:
        before = {r: [o for o in odom if o[1] == r and o[0] < t_restart] for r in legs}
    assert live["resumed_legs"][0] >= 1  # robot_0 was past its first waypoint
    assert summary["completed"] == 2 and summary["time_limit"] == 0
    assert all(json.loads(o.strip().splitlines()[-1])["ended_by"] == "end" for o in outs)
    for i, r in enumerate(legs):
        rows = [o for o in odom if o[1] == r]
        # moving before the kill; still (zero velocity, one pose) from the watchdog
        # (0.5 simulated s = 0.1 wall s at x5, plus slack) until the restart
        assert any(o[4] > 0.1 for o in rows if o[0] < t_kill)
        still = [o for o in before[r] if o[0] > t_kill + 0.4]
        assert len(still) > 10
        assert all(o[4] == 0.0 and o[5] == 0.0 for o in still)
        assert len({(o[2], o[3]) for o in still}) == 1
        # then moving again, and the last pose within the last waypoint's radius
        assert any(o[4] > 0.1 for o in rows if o[0] > t_restart)
        wp = sc.missions[i].waypoints[-1]
        assert math.hypot(rows[-1][2] - wp[0], rows[-1][3] - wp[1]) <= 0.1 + 1e-9
        # the reported legs never go back, and end on the last one
        assert legs[r] == sorted(legs[r]) and legs[r][-1] == len(sc.missions[i].waypoints) - 1
