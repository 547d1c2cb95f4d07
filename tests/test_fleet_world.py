"""Scenarios with a world: ``[map]``, ``[[obstacles]]``, planned ``goals``, footprints,
and the checks that refuse a half-valid scenario with one line naming the robot, the
point and the obstacle (exit code 2 on the command line)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import shapely
from typer.testing import CliRunner

from etnav.cli import app
from etnav.errors import ConfigError
from etnav.fleet.scenario import load_scenario

DOOR = """
name = "door"
eps = 0.1
[map]
bounds = [0.0, 0.0, 10.0, 6.0]
{map_extra}
[[obstacles]]
kind = "box"
name = "wall south"
min = [4.9, 0.0]
max = [5.1, 2.2]
[[obstacles]]
kind = "box"
name = "wall north"
min = [4.9, 3.8]
max = [5.1, 6.0]
"""


def _scenario(tmp: Path, robots: str, map_extra: str = "") -> Path:
    p = tmp / "door.toml"
    p.write_text(DOOR.format(map_extra=map_extra) + robots)
    return p


ROBOTS = """
[[robots]]
pose = [1.0, 1.0, 0.0]
goals = [[9.0, 1.0]]
[[robots]]
pose = [9.0, 5.0, 3.14]
goals = [[1.0, 5.0], [1.0, 3.0]]
"""


def test_goals_are_planned_through_the_door_and_completed(tmp_path: Path) -> None:
    sc = load_scenario(_scenario(tmp_path, ROBOTS))
    assert sc.world is not None and sc.world.footprint.tolist() == [0.25, 0.25]
    walls = shapely.union_all([o.geometry for o in sc.world.obstacles])
    for i, m in enumerate(sc.missions):
        pts = np.vstack([sc.x0[i, :2], m.waypoints])
        for a, b in itertools.pairwise(pts):  # the planned legs keep the footprint
            assert shapely.distance(walls, shapely.LineString([a, b])) >= 0.25
        assert m.pass_through[-1] == np.False_ and m.pass_through[:-1].all()
    assert sc.missions[1].waypoints[-1].tolist() == [1.0, 3.0]
    r = sc.run()
    assert r.completed.all()


@pytest.mark.parametrize("robots, field, words", [
    ("[[robots]]\npose = [5.0, 1.0, 0.0]\nwaypoints = [[8.0, 1.0]]\n",
     "robots[0].pose", ["wall south", "radius = 0.25"]),
    ("[[robots]]\npose = [1.0, 1.0, 0.0]\nwaypoints = [[3.0, 1.0], [5.0, 5.0]]\n",
     "robots[0].waypoints[1]", ["wall north"]),
    ("[[robots]]\npose = [1.0, 1.0, 0.0]\nwaypoints = [[12.0, 1.0]]\n",
     "robots[0].waypoints[0]", ["on the map"]),
    ("[[robots]]\npose = [1.0, 1.0, 0.0]\ngoals = [[5.0, 5.5]]\n",
     "robots[0].goals[0]", ["wall north"]),
    ("[[robots]]\npose = [1.0, 1.0, 0.0]\ngoals = [[3.0, 1.0]]\n"
     "[[robots]]\npose = [1.3, 1.0, 0.0]\ngoals = [[3.0, 3.0]]\n",
     "robots[1].pose", ["robots[0]", "footprints"]),
    ("[[robots]]\npose = [1.0, 1.0, 0.0]\ngoals = [[3.0, 1.0]]\nwaypoints = [[2.0, 2.0]]\n",
     "robots[0].goals", ["without waypoints"]),
    ("[[robots]]\npose = [1.0, 1.0, 0.0]\ngoals = [[3.0, 1.0]]\nfootprint = -1\n",
     "robots[0].footprint", ["> 0"]),
])
def test_a_bad_robot_is_refused(tmp_path: Path, robots: str, field: str,
                                words: list[str]) -> None:
    p = _scenario(tmp_path, robots)
    with pytest.raises(ConfigError) as e:
        load_scenario(p)
    assert e.value.field == field, str(e.value)
    for w in words:
        assert w in str(e.value), (w, str(e.value))
    res = CliRunner().invoke(app, ["fleet", str(p), "--json", "--no-compare"])
    assert res.exit_code == 2 and res.output.startswith("error:"), res.output
    assert res.output.count("\n") == 1  # one line, no other robot run


def test_an_unreachable_goal_behind_a_closed_wall(tmp_path: Path) -> None:
    closed = DOOR.format(map_extra="").replace("max = [5.1, 2.2]", "max = [5.1, 3.9]")
    p = tmp_path / "closed.toml"
    p.write_text(closed + "[[robots]]\npose = [1.0, 1.0, 0.0]\ngoals = [[9.0, 1.0]]\n")
    with pytest.raises(ConfigError, match="reachable") as e:
        load_scenario(p)
    assert e.value.field == "robots[0].goals[0]"
    p.write_text(closed + "[[robots]]\npose = [1.0, 1.0, 0.0]\nwaypoints = [[9.0, 1.0]]\n")
    with pytest.raises(ConfigError, match="reachable") as e:
        load_scenario(p)
    assert e.value.field == "robots[0].waypoints[0]"


@pytest.mark.parametrize("extra, field", [
    ("resolution = 0", "map.resolution"),
    ("radius = -0.1", "map.radius"),
    ("corridor = nan", "map.corridor"),
    ("wall = 1", "map.wall"),
    ("file = 3", "map.file"),
])
def test_bad_map_tables(tmp_path: Path, extra: str, field: str) -> None:
    with pytest.raises(ConfigError) as e:
        load_scenario(_scenario(tmp_path, ROBOTS, extra))
    assert e.value.field == field


def test_goals_need_a_world_and_a_map_file_works(tmp_path: Path) -> None:
    p = tmp_path / "plain.toml"
    p.write_text("[[robots]]\npose = [0.0, 0.0, 0.0]\ngoals = [[3.0, 1.0]]\n")
    with pytest.raises(ConfigError, match=r"\[map\]"):
        load_scenario(p)
    p.write_text('[map]\nfile = "warehouse"\n[[robots]]\npose = [0.0, 0.0, 0.0]\n'
                 "goals = [[17.0, 10.0]]\n")
    sc = load_scenario(p)
    assert sc.world is not None and sc.world.grid.resolution == 0.05
    assert sc.missions[0].waypoints[-1].tolist() == [17.0, 10.0]


@pytest.mark.parametrize("name", ["swap16", "swap64", "corridor", "clutter"])
def test_builtin_world_scenarios_plan_clear_paths(name: str) -> None:
    import itertools

    sc = load_scenario(name)
    assert sc.world is not None and (sc.world.footprint == 0.25).all()
    if name.startswith("swap"):  # every goal is the antipode of its start
        assert all(np.allclose(m.waypoints[-1], -sc.x0[i, :2])
                   for i, m in enumerate(sc.missions))
        return
    union = shapely.union_all([o.geometry for o in sc.world.obstacles])
    for i, m in enumerate(sc.missions):
        pts = np.vstack([sc.x0[i, :2], m.waypoints])
        gaps = [shapely.distance(union, shapely.LineString([a, b]))
                for a, b in itertools.pairwise(pts)]
        assert min(gaps) >= 0.25, (name, i, min(gaps))


def test_paths_figure_draws_the_map_footprints_and_collisions() -> None:
    import matplotlib.pyplot as plt

    from etnav.plots.fleet import plot_paths

    sc = load_scenario("corridor")
    r = sc.run(record=True, avoidance=False)  # without avoidance, robots collide
    assert len(r.contacts.pairs) > 0
    fig = plot_paths(r, world=sc.world)
    ax = fig.axes[0]
    assert len(ax.images) == 1  # the map under the paths
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"collision ({len(r.contacts.pairs)} pairs)" in labels
    assert sum(1 for p in ax.patches if p.get_radius() == 0.25) == len(sc.x0)
    plt.close(fig)


def test_map_option_checks_a_plain_scenario_on_a_map(tmp_path: Path) -> None:
    p = tmp_path / "plain.toml"
    p.write_text("[[robots]]\npose = [0.0, 0.0, 0.0]\nwaypoints = [[6.0, 3.0]]\n")
    assert load_scenario(p).world is None
    with pytest.raises(ConfigError, match=r"radius = 0\.25") as e:
        load_scenario(p, map_file="warehouse")  # (6, 3) is inside rack 2
    assert e.value.field == "robots[0].waypoints[0]"
    res = CliRunner().invoke(app, ["fleet", str(p), "--map", "warehouse", "--json"])
    assert res.exit_code == 2 and "robots[0].waypoints[0]" in res.output
    p.write_text("[[robots]]\npose = [0.0, 0.0, 0.0]\nwaypoints = [[5.0, 3.0]]\n")
    res = CliRunner().invoke(app, ["fleet", str(p), "--map", "warehouse", "--json",
                                   "--no-compare"])
    assert res.exit_code == 0, res.output
    assert '"contacts"' in res.output


def test_bag_of_a_world_scenario_has_the_map_and_the_plans(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    from etnav.ros.bag import write_fleet_bag

    sc = load_scenario("corridor")
    r = sc.run(record=True)
    write_fleet_bag(tmp_path / "bag", r, scenario=sc.name, world=sc.world)
    with AnyReader([tmp_path / "bag"]) as rd:
        by_topic = {c.topic: c for c in rd.connections}
        assert by_topic["/map"].msgtype == "nav_msgs/msg/OccupancyGrid"
        (c, _, raw), = rd.messages(connections=[by_topic["/map"]])
        m = rd.deserialize(raw, c.msgtype)
        grid = np.asarray(m.data).reshape(m.info.height, m.info.width)
        assert np.array_equal(grid, sc.world.grid.state)  # row 0 at the origin, as ROS
        assert m.info.origin.position.x == sc.world.grid.origin[0]
        (c, _, raw), = rd.messages(connections=[by_topic["/robot_3/plan"]])
        poses = rd.deserialize(raw, c.msgtype).poses
        got = [[p.pose.position.x, p.pose.position.y] for p in poses]
        assert np.allclose(got, np.vstack([sc.x0[3, :2], sc.missions[3].waypoints]))
        # the obstacles as line strips (the door's two walls), read with mcap's decoder too
        (c, _, raw), = rd.messages(connections=[by_topic["/obstacles"]])
        markers = rd.deserialize(raw, c.msgtype).markers
    assert by_topic["/obstacles"].msgtype == "visualization_msgs/msg/MarkerArray"
    assert [mk.ns for mk in markers] == [o.name for o in sc.world.obstacles]
    for mk, o in zip(markers, sc.world.obstacles, strict=True):
        pts = np.array([[p.x, p.y] for p in mk.points])
        assert mk.type == 4 and np.allclose(pts, np.asarray(o.geometry.exterior.coords))
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    mcap = next((tmp_path / "bag").glob("*.mcap"))
    with mcap.open("rb") as f:
        got = [m.decoded_message for m in make_reader(
            f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=["/obstacles"])]
    assert len(got) == 1 and len(got[0].markers) == len(sc.world.obstacles)
