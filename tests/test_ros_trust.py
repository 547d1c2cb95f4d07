"""What the live link takes from the wire (issue 24, section 2, and its live-link
options of section 5): a report counts only for the robot of its key (a robot cannot
speak for another), a non-finite command is refused and a finite one clamped to the
robot's limits, a malformed payload is one log line (no traceback, the process goes
on), no router is a one-line error, and the options are checked.

The live tests run real Zenoh sessions on 127.0.0.1 (a router in this process, robots
as ``etnav robot`` processes or threads) and take a few seconds each."""

from __future__ import annotations

import json
import logging
import math
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from etnav.cli import app
from etnav.fleet import load_scenario
from etnav.ros import messages as M
from etnav.ros.link import Endpoint, control_key, free_port, session_config, topic_key

runner = CliRunner()

ONE = """
name = "one"
[trigger]
kind = "event"
rate_hz = 20.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[5.0, 0.0]]
"""

TWO = """
name = "two"
[trigger]
kind = "event"
rate_hz = 20.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[5.0, 0.0]]
[[robots]]
pose = [0.0, 3.0, 0.0]
waypoints = [[5.0, 3.0]]
"""


def _file(tmp_path: Path, text: str, name: str = "sc.toml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


# --- the rate-limited log ---

def test_burst_log_logs_once_per_burst_with_a_count(caplog) -> None:
    from etnav.ros.burstlog import BurstLog

    now = [0.0]
    log = BurstLog("robot_0", period=1.0, clock=lambda: now[0])
    with caplog.at_level(logging.WARNING, logger="etnav.ros"):
        for _ in range(50):  # a burst: one line
            log.event("refused cmd_vel", "nan")
            now[0] += 0.01
        log.event("bad start", "junk")  # another kind: its own line
        assert len(caplog.records) == 2
        now[0] = 2.0
        log.event("refused cmd_vel", "inf")  # the next burst: the count of the last one
        log.event("refused cmd_vel", "inf")
        log.flush()
        log.flush()  # (nothing left)
    msgs = [r.getMessage() for r in caplog.records]
    assert msgs[0] == "robot_0: refused cmd_vel: nan"
    assert msgs[1] == "robot_0: bad start: junk"
    assert msgs[2] == "robot_0: refused cmd_vel: inf (and 49 more since the last line)"
    assert msgs[3] == "robot_0: refused cmd_vel: 1 more (the last: inf)"
    assert len(msgs) == 4
    assert log.counts == {"refused cmd_vel": 52, "bad start": 1} and log.total() == 53


def test_admit_command_refuses_non_finite_and_clamps() -> None:
    from etnav.ros.burstlog import BurstLog
    from etnav.ros.guard import admit_command

    log = BurstLog("r")
    for u in ((math.nan, 0.1), (0.1, math.inf), (-math.inf, math.nan)):
        assert admit_command(*u, 0.5, 1.65, log) is None
    assert admit_command(0.2, -0.3, 0.5, 1.65, log) == (0.2, -0.3)
    assert admit_command(5.0, -9.0, 0.5, 1.65, log) == (0.5, -1.65)
    assert admit_command(-0.7, 2.0, 0.5, 1.65, log) == (-0.5, 1.65)
    assert log.counts == {"refused cmd_vel": 3, "clamped cmd_vel": 2}


# --- a report counts for the robot of its key ---

def test_keyed_reports_refuse_a_report_naming_another_robot() -> None:
    from etnav.ros.ticks import decode_reports, keyed_reports

    n = 3
    raws = [M.odometry_bytes(0.1, "robot_0", 1.0, 2.0, 0.3, 0.1, 0.2),
            M.odometry_bytes(0.1, "robot_1", 5.0, 3.0, 0.0, 0.0, 0.0),  # on robot_0's key
            M.odometry_bytes(0.2, "robot_2", 7.0, 8.0, 0.5, 0.4, 0.0),
            b"junk",
            M.odometry_bytes(0.3, "robot_1", 4.0, 4.0, 0.0, 0.0, 0.0)]
    keys = np.array([0, 0, 2, 1, -1])  # the last: a key of no robot of the scenario
    (idx, t, X, _), foreign, bad = keyed_reports(raws, keys, n)
    assert idx.tolist() == [0, 2] and t.tolist() == [0.1, 0.2]
    assert X[:, 0].tolist() == [1.0, 7.0]
    assert foreign == 2 and bad == 1
    # the payload's own robot is what decode_reports (the grouping) reads
    assert decode_reports(raws, n)[0].tolist() == [0, 1, 2, 1]


def test_mission_echo_takes_the_key_robot_only(caplog) -> None:
    from etnav.ros.robot import MissionEcho

    echo = MissionEcho(["robot_0", "robot_1"])
    done = M.serialize(M.mission_status("robot_1", {"leg": 1, "state": "completed",
                                                    "t_end": 3.0}))
    with caplog.at_level(logging.WARNING, logger="etnav.ros"):
        echo.receive(done, "robot_0")  # robot_1's state on robot_0's key
        echo.receive(b"junk", "robot_1")
        echo.receive(M.serialize(M.mission_status("robot_1", {"leg": -3})), "robot_1")
    assert echo._state[1]["state"] == "running" and not any(echo._changed)
    assert len(caplog.records) == 2  # the refusal; the two bad ones in one burst
    echo.receive(done, "robot_1")
    assert echo._state[1]["state"] == "completed" and echo._changed == [False, True]


SPOOF = """
name = "spoof"
t_max = 8.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[1.0, 0.0]]
[[robots]]
pose = [0.0, 3.0, 0.0]
waypoints = [[20.0, 3.0]]
"""


def test_robot_cannot_report_for_another_robot(tmp_path: Path, caplog) -> None:
    """With robot_0's valid credentials, reports on robot_0's own key naming robot_1 at
    robot_1's goal: robot_1 is not completed (it runs into its time limit)."""
    import zenoh

    from etnav.ros.robot import run_robot
    from etnav.ros.security import make_security
    from etnav.ros.supervisor import run_supervisor

    sc = load_scenario(_file(tmp_path, SPOOF))
    names = ["robot_0", "robot_1"]
    sec = make_security(tmp_path / "sec", names)
    ep = Endpoint(free_port(), tls=True)
    run, scale = "spoof", 10.0
    h = 1.0 / float(sc.trigger.rate_hz)
    router = zenoh.open(session_config("router", ep, sec, robots=names))
    rogue = zenoh.open(session_config("client", ep, sec, "robot_0"))
    epoch: list[float] = []
    start = rogue.declare_subscriber(control_key(run, "start"), lambda s: epoch.append(
        json.loads(bytes(s.payload.to_bytes()))["epoch"]))
    pub = rogue.declare_publisher(topic_key("/robot_0/odom", M.ODOMETRY))
    echo = rogue.declare_publisher(topic_key("/robot_0/mission_state", M.MISSION))
    done = M.serialize(M.mission_status("robot_1", {"leg": 0, "state": "completed",
                                                    "t_end": 1.0, "epoch": time.time()}))
    stop = threading.Event()

    def spoof() -> None:  # robot_1 at its goal, stamped now, on robot_0's keys
        while not stop.is_set():
            if epoch:
                t = max(0.0, round((time.time() - epoch[0]) * scale / h) * h)
                pub.put(M.odometry_bytes(t, "robot_1", 20.0, 3.0, 0.0, 0.0, 0.0))
            # robot_1's mission "completed": before the start for a resume, then all along
            # (under load the supervisor may start before an early echo reaches it)
            echo.put(done)
            time.sleep(0.005)

    robots = [threading.Thread(target=run_robot, args=(nm, sc.x0[i], h, ep), kwargs=dict(
        run=run, time_scale=scale, lifetime=20.0, wait=60.0, security=sec))
        for i, nm in enumerate(names)]
    liar = threading.Thread(target=spoof)
    try:
        for th in [*robots, liar]:
            th.start()
        with caplog.at_level(logging.WARNING, logger="etnav.ros"):
            res = run_supervisor(sc, ep, run=run, time_scale=scale, wait=60.0, security=sec)
    finally:
        stop.set()
        liar.join(timeout=10)
        for th in robots:
            th.join(timeout=30)
        start.undeclare()
        rogue.close()
        router.close()
    assert epoch, "the rogue session saw no start"
    assert res.status[1] == "time_limit", res.status
    assert res.extra["resumed_at"] is None  # the echo naming robot_1 did not count
    # the odom reports go on all run long, so their refusal is always logged; whether an
    # echo reaches the supervisor's mission_state subscriber depends on timing under load
    # (test_mission_echo_takes_the_key_robot_only checks that refusal deterministically)
    assert any("refused odom" in r.getMessage() and "naming another robot" in r.getMessage()
               for r in caplog.records)
    assert res.status[0] == "completed"
    # robot_1's track: its own reports only, never at its goal
    X1 = res.tracks[1].X
    assert X1.shape[0] > 10 and np.all(np.hypot(X1[:, 0] - 20.0, X1[:, 1] - 3.0) > 10.0)
    refused = res.summary()["live"]["refused_reports"]
    assert refused > 10
    lines = [r.getMessage() for r in caplog.records if "refused odom" in r.getMessage()]
    # once per burst (a second), with the counts, not once per report
    assert 1 <= len(lines) < refused / 5 and "naming another robot" in lines[0]


# --- commands: refused when not finite, clamped to the limits; garbage is a log line ---

def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "etnav", *args]


class _Supervisor:
    """The test's side of a run: a router, a client that plays the supervisor (ready,
    start, commands, end) and records each robot's reports (wall s, t, x, y, theta, u1,
    u2)."""

    def __init__(self, run: str, names: list[str]) -> None:
        import zenoh

        self.ep = Endpoint(free_port())
        self.run = run
        self.router = zenoh.open(session_config("router", self.ep))
        self.s = zenoh.open(session_config("client", self.ep))
        self.ready: set[str] = set()
        self.odom: dict[str, list[tuple[float, ...]]] = {nm: [] for nm in names}
        self.lock = threading.Lock()

        def on_odom(smp) -> None:
            t, x, y, th, u1, u2, child = M.odometry_fields(bytes(smp.payload.to_bytes()))
            with self.lock:
                self.odom[child.split("/")[0]].append((time.time(), t, x, y, th, u1, u2))

        self.subs = [self.s.declare_subscriber(control_key(run, "ready", "*"),
                                               lambda smp: self.ready.add(
                                                   str(smp.key_expr).rsplit("/", 1)[1])),
                     self.s.declare_subscriber(topic_key("/*/odom", M.ODOMETRY), on_odom)]

    def wait_ready(self, names: list[str], proc: subprocess.Popen[str]) -> None:
        t0 = time.time()
        while not set(names) <= self.ready:
            assert proc.poll() is None, proc.communicate()
            assert time.time() - t0 < 120, "no ready message"
            time.sleep(0.05)

    def put(self, key: str, raw: bytes) -> None:
        self.s.put(key, raw)

    def twist(self, name: str, u1: float, u2: float, times: int = 1, every: float = 0.1
              ) -> None:
        for _ in range(times):
            self.put(topic_key(f"/{name}/cmd_vel", M.TWIST), M.twist_bytes(u1, u2))
            time.sleep(every)

    def rows(self, name: str, since: float) -> np.ndarray:
        with self.lock:
            return np.array([r for r in self.odom[name] if r[0] >= since]).reshape(-1, 7)

    def close(self) -> None:
        for sb in self.subs:
            sb.undeclare()
        self.s.close()
        self.router.close()


def _garbage(sup: _Supervisor, names: list[str]) -> None:
    """Malformed payloads on the start key, each robot's cmd_vel and mission."""
    sup.put(control_key(sup.run, "start"), b"not json")
    sup.put(control_key(sup.run, "start"), b'{"epoch": NaN}')
    for nm in names:
        sup.put(topic_key(f"/{nm}/cmd_vel", M.TWIST), b"\x00\x01\x00\x00junk")
        sup.put(topic_key(f"/{nm}/mission", M.MISSION), b"\x00\x01\x00\x00\xff\xff")
    time.sleep(0.3)


def _check_stderr(err: str, counts: dict[str, int]) -> None:
    """No traceback; each kind's events in a few lines (one per burst) whose counts add
    up to the report's."""
    import re

    assert "Traceback" not in err, err
    for kind, n in counts.items():
        lines = [ln for ln in err.splitlines() if f": {kind}: " in ln]
        assert 1 <= len(lines) <= 3, (kind, err)
        said = 0
        for ln in lines:
            m = re.search(r"\(and (\d+) more since the last line\)$", ln)
            k = re.match(rf".*: {kind}: (\d+) more \(the last: ", ln)
            said += int(k.group(1)) if k else 1 + (int(m.group(1)) if m else 0)
        assert said == n, (kind, n, lines)


def test_robot_refuses_nan_clamps_and_survives_garbage(tmp_path: Path) -> None:
    p = _file(tmp_path, ONE)
    run = "nanrobot"
    sup = _Supervisor(run, ["robot_0"])
    proc = subprocess.Popen(_cli("robot", "--name", "robot_0", p, "--port",
                                 str(sup.ep.port), "--run", run, "--timeout", "60", "--json"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t_nan = t_good = t_over = t_inf = math.inf
    try:
        sup.wait_ready(["robot_0"], proc)
        _garbage(sup, ["robot_0"])
        assert proc.poll() is None  # the bad start is not taken: still waiting
        sup.put(control_key(run, "start"), json.dumps({"epoch": time.time() + 0.2}).encode())
        time.sleep(0.4)
        t_nan = time.time()
        sup.twist("robot_0", math.nan, 0.1, times=5)
        t_good = time.time()
        sup.twist("robot_0", 0.2, 0.1, times=6)
        t_over = time.time()
        sup.twist("robot_0", 5.0, -9.0, times=6)
        t_inf = time.time()
        sup.twist("robot_0", math.inf, 0.0, times=2, every=0.05)
        t_end = time.time()
        time.sleep(0.2)
        sup.put(control_key(run, "end"), b"1")
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        rows = {k: sup.rows("robot_0", v) for k, v in
                (("nan", t_nan), ("good", t_good), ("over", t_over), ("inf", t_inf))}
        sup.close()
    assert proc.returncode == 0, err
    rep = json.loads(out.strip().splitlines()[-1])
    assert rep["ended_by"] == "end" and all(math.isfinite(v) for v in rep["final"])
    # the NaN commands change nothing: still at the start pose, not moving
    nan = rows["nan"][rows["nan"][:, 0] < t_good]
    assert len(nan) > 5 and np.all(np.isfinite(nan)) and np.all(nan[:, 2:7] == 0.0)
    # then the good command is obeyed, the over-limit one held as the limits
    good = rows["good"][rows["good"][:, 0] < t_over]
    assert np.any((good[:, 5] == 0.2) & (good[:, 6] == 0.1))
    over = rows["over"][rows["over"][:, 0] < t_inf]
    assert np.any((over[:, 5] == 0.5) & (over[:, 6] == -1.65))
    assert not np.any(np.abs(rows["nan"][:, 5]) > 0.5)
    # an infinite command after them leaves the pose finite (held, then the watchdog)
    assert np.all(np.isfinite(rows["inf"][:, 1:])) and rows["inf"][-1, 0] > t_end
    w = rep["warnings"]
    assert w["refused cmd_vel"] == 7 and w["clamped cmd_vel"] == 6
    assert w["bad cmd_vel"] == 1 and w["bad mission"] == 1 and w["bad start"] == 2
    _check_stderr(err, w)


def test_host_refuses_nan_clamps_and_survives_garbage(tmp_path: Path) -> None:
    p = _file(tmp_path, TWO + '[limits]\nu1max = 0.4\n')
    run = "nanhost"
    names = ["robot_0", "robot_1"]
    sup = _Supervisor(run, names)
    proc = subprocess.Popen(_cli("robot", "--robots", "0:2", p, "--port",
                                 str(sup.ep.port), "--run", run, "--timeout", "60", "--json"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = t1 = math.inf
    try:
        sup.wait_ready(names, proc)
        _garbage(sup, names)
        sup.put(control_key(run, "start"), json.dumps({"epoch": time.time() + 0.2}).encode())
        time.sleep(0.4)
        t0 = time.time()
        for _ in range(5):
            sup.twist("robot_0", math.nan, math.nan, every=0.0)
            sup.twist("robot_1", 3.0, 0.2)
        t1 = time.time()
        sup.twist("robot_0", 0.3, -0.2, times=5)
        t2 = time.time()
        sup.put(control_key(run, "end"), b"1")
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        r0a, r0b = sup.rows("robot_0", t0), sup.rows("robot_0", t1)
        r1 = sup.rows("robot_1", t0)
        sup.close()
    assert proc.returncode == 0, err
    rep = json.loads(out.strip().splitlines()[-1])
    assert rep["ended_by"] == "end" and np.all(np.isfinite(rep["final"]))
    r0a = r0a[r0a[:, 0] < t1]
    assert len(r0a) > 5 and np.all(r0a[:, 2:7] == 0.0)  # robot_0 ignored the NaN
    r0b = r0b[r0b[:, 0] < t2]
    assert np.any((r0b[:, 5] == 0.3) & (r0b[:, 6] == -0.2))  # and obeys after it
    r1 = r1[r1[:, 0] < t1]
    assert np.any((r1[:, 5] == 0.4) & (r1[:, 6] == 0.2))  # clamped to its u1max
    assert not np.any(r1[:, 5] > 0.4)
    w = rep["warnings"]
    assert w["refused cmd_vel"] == 5 and w["clamped cmd_vel"] == 5
    assert w["bad cmd_vel"] == 2 and w["bad mission"] == 2 and w["bad start"] == 2
    _check_stderr(err, w)


# --- no router: one line ---

def test_no_router_is_one_line(tmp_path: Path) -> None:
    from etnav.ros.security import make_security

    p = _file(tmp_path, TWO)
    sec = make_security(tmp_path / "sec", ["robot_0", "robot_1"])
    port = str(free_port())  # nothing listens there
    for argv, loc in (
            (["supervise", p], "tcp"),
            (["supervise", p, "--secure-dir", str(sec.folder)], "tls"),
            (["robot", "--name", "robot_0", p], "tcp"),
            (["robot", "--name", "robot_0", p, "--secure-dir", str(sec.folder)],
             "tls"),
            (["robot", "--robots", "0:2", p], "tcp")):
        res = runner.invoke(app, [*argv, "--port", port, "--timeout", "5"])
        assert res.exit_code == 2, (argv, res.output)
        lines = res.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: no Zenoh router answers at "
                                                       f"{loc}/127.0.0.1:{port}"), res.output
        assert f"etnav router SCENARIO --port {port}" in lines[0] and "etnav live" in lines[0]
        assert not isinstance(res.exception, Exception) or isinstance(res.exception,
                                                                      SystemExit)


# --- the options ---

@pytest.mark.parametrize("argv, option", [
    (["--timeout", "nan"], "--timeout"), (["--timeout", "-1"], "--timeout"),
    (["--timeout", "inf"], "--timeout"), (["--timeout", "0"], "--timeout"),
    (["--lost-after", "nan"], "--lost-after"), (["--lost-after", "-1"], "--lost-after"),
    (["--lost-after", "inf"], "--lost-after"),
    (["--run", "a/b"], "--run"), (["--run", ""], "--run"), (["--run", "a*"], "--run"),
])
def test_supervise_options_are_checked(tmp_path: Path, argv: list[str], option: str) -> None:
    res = runner.invoke(app, ["supervise", _file(tmp_path, TWO), "--port", "1", *argv])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {option} = "), res.output
    assert "is not allowed; expected" in lines[0]


@pytest.mark.parametrize("argv, option", [
    (["--timeout", "-5"], "--timeout"), (["--timeout", "nan"], "--timeout"),
    (["--timeout", "inf"], "--timeout"),
    (["--run", "a/b"], "--run"),
])
@pytest.mark.parametrize("who", [["--name", "robot_0"], ["--robots", "0:2"]])
def test_robot_options_are_checked(tmp_path: Path, argv: list[str], option: str,
                                   who: list[str]) -> None:
    res = runner.invoke(app, ["robot", *who, _file(tmp_path, TWO), "--port",
                              "1", *argv])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {option} = "), res.output


@pytest.mark.parametrize("value", ["nan", "-1", "0", "inf"])
def test_live_timeout_is_checked(tmp_path: Path, value: str) -> None:
    # before: nan or -1 started a router and the robots, then killed the supervisor
    res = runner.invoke(app, ["live", _file(tmp_path, TWO), "--timeout", value])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --timeout = "), res.output
    from etnav.errors import ValidationError
    from etnav.ros.live import run_live

    with pytest.raises(ValidationError, match="timeout = "):
        run_live(_file(tmp_path, TWO), 2, timeout=float(value))


def test_library_checks_the_same(tmp_path: Path) -> None:
    from etnav.errors import ValidationError
    from etnav.ros.host import run_host
    from etnav.ros.robot import run_robot
    from etnav.ros.supervisor import run_supervisor

    sc = load_scenario(_file(tmp_path, TWO))
    ep = Endpoint(1)
    for kw, field in (({"wait": math.nan}, "wait"), ({"lost_after": -1.0}, "lost_after"),
                      ({"run": "a/b"}, "run")):
        with pytest.raises(ValidationError, match=rf"^(run_supervisor: )?{field} = "):
            run_supervisor(sc, ep, **kw)
    with pytest.raises(ValidationError, match="wait = -5"):
        run_robot("robot_0", sc.x0[0], 0.2, ep, wait=-5.0)
    with pytest.raises(ValidationError, match="run = 'x/y'"):
        run_host(["robot_0", "robot_1"], sc.x0, 0.2, ep, run="x/y")
