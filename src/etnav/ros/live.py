"""``etnav live``: a Zenoh router (in this process), the supervisor and the robots, all
on loopback; returns the supervisor's summary with the robots' figures.

The robots run in robot hosts (``etnav robot --name ... --name ...``: many robots, one
receiving Zenoh session and one tick loop per process), about :data:`ROBOTS_PER_HOST`
per host (at most 1.2 times that), dealt out by name prefix
(:func:`etnav.ros.hostkeys.host_groups`: a host then subscribes to its own robots'
commands only), so that a fleet is a few processes, not one per robot (20 processes
of one robot each starved a loaded 2-core machine: warehouse20 at x20 completed 5 to
15 of its 20 missions). With the link's security each robot has a login of its own, and each runs
in a process of its own (``etnav robot --name``).

The router is a Zenoh session in ``router`` mode listening on ``tcp/127.0.0.1:<port>``
(``zenohd`` is not on PyPI; ``eclipse-zenoh``'s Python session runs the same router
code). The supervisor (``etnav supervise``) and the robots (``etnav robot``) are
``client`` sessions connected to it; scouting is off (:func:`etnav.ros.link.session_config`).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import EtnavError
from .hostkeys import host_groups
from .link import Endpoint, free_port, session_config
from .security import Security
from .stats import Quantiles

__all__ = ["ROBOTS_PER_HOST", "run_live"]

#: About how many robots one robot host process runs in ``etnav live`` (at most 1.2
#: times that: :func:`etnav.ros.hostkeys.host_groups`).
ROBOTS_PER_HOST = 500


def _latencies(reports: list[dict[str, Any]]) -> dict[str, Any]:
    """The command latency (ms: arrival less the supervisor's put) of the robots'
    reports, their sketches (``command_latency_ms``) merged: ``{"p50", "p99", "max"}``."""
    total = Quantiles()
    for r in reports:
        total.merge(Quantiles.from_dict(r["command_latency_ms"]))
    return total.summary()


def run_live(scenario: str, n_robots: int, *, time_scale: float = 1.0, bag: Path | None = None,
             bag_split: str | None = None,
             port: int | None = None, timeout: float = 600.0,
             security: Security | None = None, network_model: bool = False,
             foxglove_port: int | None = None, cmd_vel_stamped: bool = False
             ) -> dict[str, Any]:
    """Run ``scenario`` (a built-in name or a TOML path, with ``n_robots`` robots) live.

    Starts the router here, then the robots (in about ``n_robots / ROBOTS_PER_HOST``
    robot host processes, :func:`etnav.ros.hostkeys.host_groups`; with ``security`` one
    process per robot) and the supervisor
    process (``python -m etnav``), waits for them (at most ``timeout`` wall-clock s,
    then kills them) and returns the supervisor's summary with ``watchdog_stops`` and
    the command latency of the robots filled in. With ``security`` (a folder made by
    :func:`etnav.ros.security.make_security`) the link is TLS with logins and access
    control. With ``network_model`` the scenario's network model acts on the link
    (:mod:`etnav.ros.netem`). With ``foxglove_port`` the supervisor serves the run to the
    Foxglove app (:class:`etnav.ros.view.LiveView`); with ``cmd_vel_stamped`` its
    commands are ``TwistStamped``."""
    import zenoh

    from .._validate import check_real
    from ..fleet.scenario import load_scenario
    from .scenario import check_live_scenario

    # refused here, before any process starts (each would refuse it on its own)
    check_live_scenario(load_scenario(scenario), "live")
    timeout = float(check_real("timeout", timeout, low=0.0))
    ep = Endpoint(port if port is not None else free_port(), tls=security is not None)
    run = uuid.uuid4().hex[:12]
    names = [f"robot_{i}" for i in range(n_robots)]
    router = zenoh.open(session_config("router", ep, security, robots=names))
    procs: list[subprocess.Popen[str]] = []
    try:
        common = ["--port", str(ep.port), "--time-scale", repr(float(time_scale)),
                  "--run", run, "--json"]
        if security is not None:
            common += ["--secure", "--secure-dir", str(security.folder)]
        if network_model:
            common += ["--network-model"]
        env = dict(os.environ)
        if security is None:  # robot hosts by name prefix: each takes its robots' keys only
            who = [[a for i in g for a in ("--name", f"robot_{i}")]
                   for g in host_groups(n_robots, ROBOTS_PER_HOST)]
        else:
            who = [["--name", f"robot_{i}"] for i in range(n_robots)]
        for w in who:
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "etnav", "robot", scenario, *w, *common],
                stdout=subprocess.PIPE, text=True, env=env))
        sup_cmd = [sys.executable, "-m", "etnav", "supervise", scenario, *common]
        if bag is not None:
            sup_cmd += ["--bag", str(bag)]
            if bag_split is not None:
                sup_cmd += ["--bag-split", bag_split]
        if foxglove_port is not None:
            sup_cmd += ["--foxglove", str(foxglove_port)]
        if cmd_vel_stamped:
            sup_cmd += ["--cmd-vel-stamped"]
        sup = subprocess.Popen(sup_cmd, stdout=subprocess.PIPE, text=True, env=env)
        procs.append(sup)
        t0 = time.time()
        outs = []
        interrupted = False
        for p in [sup, *procs[:-1]]:
            left = max(1.0, timeout - (time.time() - t0))
            if interrupted:  # the supervisor has ended the run: the robots end too
                left = min(left, 10.0)
            try:
                out, _ = p.communicate(timeout=left)
            except subprocess.TimeoutExpired:
                p.kill()
                out, _ = p.communicate()
            except KeyboardInterrupt:
                # Ctrl-C: the supervisor ends the run at its next tick and prints the
                # missions so far (a terminal's Ctrl-C reached it too; a signal to this
                # process alone did not)
                interrupted = True
                if p is sup:
                    try:  # a terminal's Ctrl-C reached it: it ends within a tick
                        out, _ = sup.communicate(timeout=3.0)
                    except subprocess.TimeoutExpired:  # only this process was signalled
                        sup.send_signal(signal.SIGINT)
                        try:
                            out, _ = sup.communicate(timeout=30)
                        except subprocess.TimeoutExpired:
                            sup.kill()
                            out, _ = sup.communicate()
                    outs.append((sup.returncode, out))
                continue
            outs.append((p.returncode, out))
            if p is sup and p.returncode != 0 and not interrupted:
                break  # it failed (a bad option, a port in use): the robots are stopped
        rc, out = outs[0]
        if rc != 0 and not (interrupted and rc == 130 and out.strip()):
            raise EtnavError(f"the supervisor failed (exit code {rc})")
        summary = json.loads(out.strip().splitlines()[-1])
        robots = []
        for rc_r, o in outs[1:]:
            lines = o.strip().splitlines()
            robots.append(json.loads(lines[-1]) if rc_r == 0 and lines else None)
        ok = [r for r in robots if r]
        summary["watchdog_stops"] = sum(r["watchdog_stops"] for r in ok)
        if network_model:  # per robot in a host's report, a count in a robot's
            summary["lost_reports"] = sum(int(np.sum(r["lost_reports"])) for r in ok)
        summary["live"]["stale_commands"] = sum(r["stale"] for r in ok)
        summary["live"]["command_latency_ms"] = _latencies(ok)
        summary["live"]["robots_ok"] = sum(int(r.get("robots", 1)) for r in ok)
        summary["live"]["robot_processes"] = len(robots)
        summary["live"]["secure"] = security is not None
        summary["live"]["robots_ended_by"] = sorted({r["ended_by"] for r in ok})
        summary["live"]["interrupted"] = interrupted or summary["live"].get("interrupted",
                                                                          False)
        return summary
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        router.close()
