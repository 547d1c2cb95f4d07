"""Security of the live link (issue 12, section 3): TLS with a test-made CA,
user/password logins and the router's access control. The router runs in its own
process so that its log can be read."""

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from etnav.ros import messages as M
from etnav.ros.link import Endpoint, free_port, session_config, topic_key
from etnav.ros.security import SUPERVISOR, Security, acl, make_security

ROBOTS = ["robot_0", "robot_1"]

ROUTER = """
import sys, time, zenoh
from pathlib import Path
from etnav.ros.link import Endpoint, session_config
from etnav.ros.security import Security
zenoh.init_log_from_env_or("zenoh::net::routing::interceptor::access_control=trace")
r = zenoh.open(session_config("router", Endpoint(int(sys.argv[1]), tls=True),
               Security(Path(sys.argv[2])), robots=["robot_0", "robot_1"]))
print("up", flush=True)
sys.stdin.read()
r.close()
"""


def _client(port: int, sec: Security | None, user: str | None, tls: bool = True):
    import zenoh

    ep = Endpoint(port, tls=tls)
    if sec is None:
        return zenoh.open(session_config("client", ep))
    return zenoh.open(session_config("client", ep, sec, user))


def test_acl_block() -> None:
    a = acl(ROBOTS)
    assert a["default_permission"] == "deny" and a["enabled"] is True
    r0 = {r["id"]: r for r in a["rules"] if r["id"].startswith("robot_0")}
    assert r0["robot_0-up"]["key_exprs"][0] == "0/robot_0/odom/**"
    assert r0["robot_0-up"]["messages"] == ["put"]  # a robot publishes its odom only
    assert r0["robot_0-down"]["flows"] == ["egress"]  # and receives its cmd_vel only
    assert {s["id"] for s in a["subjects"]} == {SUPERVISOR, *ROBOTS}


def test_intruder_is_refused(tmp_path: Path) -> None:
    import zenoh

    sec = make_security(tmp_path / "sec", ROBOTS)
    assert sorted(sec.names()) == sorted([SUPERVISOR, *ROBOTS])
    assert (sec.key.stat().st_mode & 0o077) == 0  # the key is private
    port = free_port()
    router = subprocess.Popen([sys.executable, "-c", ROUTER, str(port), str(sec.folder)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
    log: list[str] = []
    try:
        assert router.stdout is not None
        while not log or log[-1].strip() != "up":  # Zenoh's log goes to stdout too
            line = router.stdout.readline()
            assert line, "".join(log)
            log.append(line)
        sup = _client(port, sec, SUPERVISOR)
        r1 = _client(port, sec, "robot_1")
        r0 = _client(port, sec, "robot_0")
        got: list[bytes] = []
        key = topic_key("/robot_1/cmd_vel", M.TWIST)
        sub = r1.declare_subscriber(key, lambda s: got.append(bytes(s.payload.to_bytes())))
        time.sleep(1.0)
        good = M.serialize(M.twist(0.2, 0.1))
        evil = M.serialize(M.twist(0.5, -1.65))
        t0 = time.time()
        while not got and time.time() - t0 < 10:
            sup.put(key, good)
            time.sleep(0.2)
        for _ in range(5):
            r0.put(key, evil)  # robot_0's credentials, robot_1's cmd_vel
        time.sleep(1.0)
        assert got and set(got) == {good}
        sub.undeclare()
        for s in (sup, r0, r1):
            s.close()
        # no credentials, a wrong password, no trust in the CA, plain TCP: no session
        bad = Security(tmp_path / "bad")
        (tmp_path / "bad").mkdir()
        (tmp_path / "bad" / "ca.pem").write_text(sec.ca.read_text())
        (tmp_path / "bad" / "robot_0.pw").write_text("not-the-password\n")
        for args in ((port, sec, None), (port, bad, "robot_0"), (port, None, None),
                     (port, None, None, False)):
            with pytest.raises(zenoh.ZError):
                _client(*args)
    finally:
        out, _ = router.communicate("", timeout=30)
    err = "".join(log) + out
    # the refusal is in the router's log, naming the user and the key
    refused = [ln for ln in err.splitlines()
               if "Username(robot_0)" in ln and "unauthorized to Put (ingress)" in ln
               and "0/robot_1/cmd_vel" in ln]
    assert refused, err[-2000:]
    allowed = [ln for ln in err.splitlines()
               if "Username(supervisor)" in ln and "is authorized to Put (ingress)" in ln]
    assert allowed
    assert json.loads(json.dumps(acl(ROBOTS)))  # the block is plain JSON


def test_secure_live_run(tmp_path: Path) -> None:
    from etnav.ros.live import run_live

    p = tmp_path / "tiny.toml"
    p.write_text('name = "tiny"\n[[robots]]\npose = [0.0, 0.0, 0.0]\nwaypoints = [[1.5, 0.5]]\n'
                 '[[robots]]\npose = [0.0, 1.0, 3.0]\nwaypoints = [[1.0, 2.0]]\n')
    sec = make_security(tmp_path / "sec", ROBOTS)
    s = run_live(str(p), 2, time_scale=10.0, security=sec, timeout=240.0)
    assert s["completed"] == 2 and s["live"]["robots_ended_by"] == ["end"]
    assert s["updates"] > 0 and s["live"]["late_reports"] >= 0 and s["live"]["secure"] is True
