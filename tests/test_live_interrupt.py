"""Ctrl-C on ``etnav live``: the partial summary (missions so far), then exit 130 (real
router, supervisor and robot processes; SIGINT to the process group, as a terminal's
Ctrl-C sends it)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

LONG = """
name = "long_live"
[trigger]
kind = "event"
alpha = 0.9
gamma = 100.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[1.0, 0.0], [30.0, 0.0]]
radius = [0.3, 0.1]
pass_through = [true, false]
[[robots]]
pose = [0.0, 2.0, 0.0]
waypoints = [[30.0, 2.0]]
"""


def test_ctrl_c_prints_the_missions_so_far_and_exits_130(tmp_path: Path) -> None:
    p = tmp_path / "long.toml"
    p.write_text(LONG)
    proc = subprocess.Popen([sys.executable, "-m", "etnav", "live", str(p), "--json",
                             "--time-scale", "2", "--timeout", "120"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    time.sleep(15)  # start-up (imports, sessions) and a few simulated seconds
    assert proc.poll() is None, proc.communicate()
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 130, err[-2000:]
    s = json.loads(out.strip().splitlines()[-1])
    assert s["live"]["interrupted"] is True
    assert s["robots"] == 2 and s["completed"] == 0  # 30 m at 0.5 m/s: not yet
    assert s["updates"] > 0  # the run had started: missions so far, not nothing
    assert "interrupted" in err
