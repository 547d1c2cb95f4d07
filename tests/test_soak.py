"""A short soak of the live link (the long one: ``benchmarks/live.py --soak``): a
supervisor streaming a split bag (``etnav supervise --bag --bag-split``) and a robot host
of 50 robots (``etnav robot --robots 0:50``) on a real router, about 1,500 reports per
second of wall time for 2 minutes. Each process's resident memory is sampled every second
and its growth after the warm-up, per report received, must stay under a stated bound
far below what a process that keeps a row per report grows by."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

#: Growth allowed after the warm-up, bytes of resident memory per report received.
#: A supervisor that kept every report for a bag grew by 172 and a host that kept a row
#: per command and a lateness per tick by 116 (docs/ros.md, 10-minute soak); what is
#: left is the allocator's noise and the bag's MCAP chunk buffer (at most 1 MiB).
BOUND_BYTES_PER_REPORT = 40.0
#: Robots, time scale, simulated s, and the warm-up in wall s: a supervisor's memory
#: rises for its first 40 s or so (Zenoh's buffers, the first parts) and then holds.
N, SCALE, T_SIM, WARMUP = 50, 6.0, 720.0, 45.0


def _scenario(n: int, t_max: float) -> str:
    lines = [f'name = "soak{n}"', f"t_max = {t_max}", "eps = 0.1", "[limits]",
             "u1max = 0.5", "u2max = 1.65", "[trigger]", 'kind = "event"', "alpha = 0.9",
             "gamma = 100.0", "rate_hz = 5.0", "[network]", "watchdog = 0.5"]
    for i in range(n):  # waypoints out of reach: every robot runs the whole time
        x, y = 3.0 * (i % 8), 3.0 * (i // 8)
        lines += ["[[robots]]", f"pose = [{x}, {y}, 0.0]",
                  f"waypoints = [[{x + 1000.0}, {y + 300.0}]]"]
    return "\n".join(lines) + "\n"


def _rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc (Linux)")
def test_memory_per_report_stays_bounded(tmp_path: Path) -> None:
    import zenoh

    from etnav.ros.link import Endpoint, free_port, session_config

    scen = tmp_path / "soak.toml"
    scen.write_text(_scenario(N, T_SIM))
    ep = Endpoint(free_port())
    router = zenoh.open(session_config("router", ep))
    common = ["--port", str(ep.port), "--time-scale", str(SCALE), "--run", "soak"]
    host = subprocess.Popen([sys.executable, "-m", "etnav", "robot", str(scen), "--robots",
                             f"0:{N}", *common, "--json"], stdout=subprocess.PIPE, text=True)
    sup = subprocess.Popen([sys.executable, "-m", "etnav", "supervise", str(scen), *common,
                            "--bag", str(tmp_path / "bag"), "--bag-split", "4MB", "--json"],
                           stdout=subprocess.PIPE, text=True)
    samples: dict[str, list[tuple[float, float]]] = {"supervisor": [], "host": []}
    try:
        t0 = time.time()
        while sup.poll() is None and time.time() - t0 < 400:
            t = time.time() - t0
            for key, p in (("supervisor", sup), ("host", host)):
                m = _rss_mb(p.pid)
                if m is not None:
                    samples[key].append((t, m))
            time.sleep(1.0)
        out, _ = sup.communicate(timeout=120)
        host.communicate(timeout=120)
    finally:
        for p in (sup, host):
            if p.poll() is None:
                p.kill()
        router.close()
    assert sup.returncode == 0 and host.returncode == 0
    s = json.loads(out.strip().splitlines()[-1])
    live = s["live"]
    rate = live["reports_received"] / s["wall_time_s"]  # reports per wall s
    assert rate > 0.8 * N * 5.0 * SCALE  # the load the bound is stated for
    assert live["bag"]["error"] is None and live["bag"]["parts"] >= 2
    for key, pts in samples.items():
        a = np.array([p for p in pts if WARMUP <= p[0] <= s["wall_time_s"] - 2.0])
        assert len(a) >= 30, (key, len(a))
        slope = np.polyfit(a[:, 0], a[:, 1], 1)[0]  # MB per wall s
        per_report = slope * 1e6 / rate
        assert per_report < BOUND_BYTES_PER_REPORT, (key, per_report, a[[0, -1], 1])
