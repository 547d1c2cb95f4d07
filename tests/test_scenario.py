"""Scenario files: the shipped ones load; bad files name the file, the field and what is
allowed."""

import numpy as np
import pytest

from etnav.errors import ConfigError
from etnav.fleet.scenario import builtin_scenarios, load_scenario

GOOD = """
name = "tiny"
seed = 3
[trigger]
kind = "event"
alpha = 0.5
[network]
capacity = 4
[network.downlink]
delay = 0.05
[network.downlink.burst]
loss_rate = 0.1
mean_burst = 2.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[3.0, 0.0], [3.0, 3.0]]
radius = [0.5, 0.1]
pass_through = [true, false]
[[robots]]
pose = [0.0, 2.0, 1.0]
waypoints = [[2.0, 2.0]]
"""


def test_builtin_scenarios_load():
    assert {"warehouse20", "scale1000"} <= set(builtin_scenarios())
    w = load_scenario("warehouse20")
    s = load_scenario("scale1000")
    assert w.n_robots == 20 and s.n_robots == 1000
    lengths = np.array([m.length(s.x0[i]) for i, m in enumerate(s.missions)])
    assert np.allclose(lengths[0], lengths)  # same loop for every robot
    assert 25.0 < lengths[0] < 35.0          # about 60 s at 0.5 m/s


def test_good_file_round_trip(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(GOOD)
    sc = load_scenario(p)
    assert sc.name == "tiny" and sc.n_robots == 2 and sc.seed == 3
    assert sc.network.capacity == 4 and sc.network.downlink.burst.loss_rate == pytest.approx(0.1)
    assert sc.missions[0].pass_through.tolist() == [True, False]
    r = sc.run()
    assert r.completed.all()


@pytest.mark.parametrize("change, field, allowed", [
    (("alpha = 0.5", "alpha = 1.5"), "alpha", "(0, 1]"),
    (("capacity = 4", "capacity = 0"), "capacity", ">= 1"),
    (("delay = 0.05", "delay = -1"), "network.downlink.delay", "[0, inf)"),
    (("loss_rate = 0.1", "loss_rate = 1.2"), "loss_rate", "[0, 1)"),
    (('kind = "event"', 'kind = "sometimes"'), "trigger.kind", "'periodic' or 'event'"),
    (("pose = [0.0, 2.0, 1.0]", "pose = [0.0, 2.0]"), "robots[1].pose", "[x, y, theta]"),
    (("waypoints = [[2.0, 2.0]]", "waypoints = [[2.0, 2.0, 1.0]]"), "waypoints.shape",
     "(M, 2)"),
    (("seed = 3", "seed = 3\ncolour = 1"), "colour", "one of"),
    (("[network]", "[network]\nwatchdg = 1.0"), "network.watchdg", "one of"),
    (("pass_through = [true, false]", "pass_through = [true, true]"), "pass_through[1]",
     "last waypoint is always a stop"),
])
def test_bad_files_name_file_field_and_allowed(tmp_path, change, field, allowed):
    p = tmp_path / "bad.toml"
    p.write_text(GOOD.replace(*change, 1))
    with pytest.raises(ConfigError) as ei:
        load_scenario(p)
    msg = str(ei.value)
    assert str(p) in msg and field in msg and allowed in msg


def test_missing_and_malformed(tmp_path):
    with pytest.raises(ConfigError, match="built-in scenario"):
        load_scenario("no-such-scenario")
    p = tmp_path / "broken.toml"
    p.write_text("name = ")
    with pytest.raises(ConfigError, match="valid TOML"):
        load_scenario(p)
    p.write_text('name = "x"\n')
    with pytest.raises(ConfigError, match=r"exactly one of \[\[robots\]\]"):
        load_scenario(p)
