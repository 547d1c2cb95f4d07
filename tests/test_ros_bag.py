"""ROS 2 bags (issue 12, section 1), read back with two independent readers:
``rosbags``' AnyReader and ``mcap`` + ``mcap-ros2-support``'s decoder."""

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import etnav
from etnav.cli import app
from etnav.errors import ValidationError
from etnav.fleet import Mission, simulate_fleet
from etnav.fleet.result import TickFlag
from etnav.ros.bag import write_fleet_bag, write_run_bag

# poses read back against the runs (yaw within a tolerance)
# (docs/developer.md, "Same bits across machines")
pytestmark = pytest.mark.numerics


runner = CliRunner()


def read_anyreader(path: Path) -> dict[str, list[tuple[int, object]]]:
    """topic -> [(bag timestamp ns, message)] with rosbags' AnyReader."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, object]]] = defaultdict(list)
    with AnyReader([path]) as reader:
        for conn, ts, raw in reader.messages():
            out[conn.topic].append((ts, reader.deserialize(raw, conn.msgtype)))
    return out


def read_mcap(path: Path) -> dict[str, list[tuple[int, object, str]]]:
    """topic -> [(log time ns, message, schema name)] with mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (f,) = sorted(path.glob("*.mcap"))
    out: dict[str, list[tuple[int, object, str]]] = defaultdict(list)
    with f.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages():
            out[channel.topic].append((message.log_time, msg, schema.name))
    return out


def stamp_s(msg: object) -> float:
    st = msg.header.stamp  # type: ignore[attr-defined]
    return st.sec + st.nanosec * 1e-9


def yaw(q: object) -> float:
    return 2.0 * np.arctan2(q.z, q.w)  # type: ignore[attr-defined]


def wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def test_run_bag_counts_and_values(tmp_path: Path) -> None:
    res = etnav.simulate([2.0, -0.5, 2.0], record=True)
    tr = res.trajectory(0)
    bag = write_run_bag(tmp_path / "run", res)
    assert (bag / "metadata.yaml").is_file() and len(list(bag.glob("*.mcap"))) == 1
    a, m = read_anyreader(bag), read_mcap(bag)
    assert set(a) == set(m) == {"/robot/cmd_vel", "/robot/odom", "/robot/goal",
                                "/diagnostics", "/tf", "/clock"}
    # counts: one cmd_vel per command sent, one odom per recorded state
    assert len(a["/robot/cmd_vel"]) == len(m["/robot/cmd_vel"]) == int(res.updates[0])
    assert len(a["/robot/odom"]) == len(m["/robot/odom"]) == int(res.n_ticks[0]) + 1
    assert len(a["/robot/goal"]) == 1
    sent_t = tr.t[:-1][tr.sent]
    for rows in (a["/robot/cmd_vel"], m["/robot/cmd_vel"]):
        u = np.array([[r[1].linear.x, r[1].angular.z] for r in rows])
        np.testing.assert_array_equal(u, tr.U[tr.sent])  # float64 in CDR: same bits
        np.testing.assert_allclose([r[0] * 1e-9 for r in rows], sent_t, atol=1e-9)
        assert all(r[1].linear.y == r[1].linear.z == r[1].angular.x == 0.0 for r in rows)
    for rows in (a["/robot/odom"], m["/robot/odom"]):
        pos = np.array([[r[1].pose.pose.position.x, r[1].pose.pose.position.y] for r in rows])
        np.testing.assert_array_equal(pos, tr.X[:, :2])
        th = np.array([yaw(r[1].pose.pose.orientation) for r in rows])
        np.testing.assert_allclose(wrap(th - tr.X[:, 2]), 0.0, atol=1e-12)
        np.testing.assert_allclose([stamp_s(r[1]) for r in rows], tr.t, atol=1e-9)
        assert [r[0] for r in rows] == [round(t * 1e9) for t in tr.t]  # log time = stamp
        v = np.array([[r[1].twist.twist.linear.x, r[1].twist.twist.angular.z] for r in rows])
        np.testing.assert_array_equal(v[:-1], tr.U)
        assert rows[0][1].child_frame_id == "robot/base_link"
    schemas = {r[2] for rows in m.values() for r in rows}
    assert schemas == {"geometry_msgs/msg/Twist", "nav_msgs/msg/Odometry",
                       "geometry_msgs/msg/PoseStamped", "diagnostic_msgs/msg/DiagnosticArray",
                       "tf2_msgs/msg/TFMessage", "rosgraph_msgs/msg/Clock"}
    # diagnostics: every simulated second and at the end, whose status says converged
    d = a["/diagnostics"]
    assert len(d) == len(np.arange(0, len(tr.t), 5)) + (0 if (len(tr.t) - 1) % 5 == 0 else 1)
    last = d[-1][1].status[0]
    assert last.level == 0 and last.message.startswith("converged") and last.name == "robot"


def _perfect_fleet():
    # one waypoint per robot on a perfect network: the fleet equals etnav.simulate of
    # every robot (docs/fleet.md), an independent reference for the recorded commands
    x0 = np.array([[0.0, 0.0, 0.3], [1.0, 2.0, -1.0], [-1.0, 0.5, 2.5]])
    wps = np.array([[2.0, 0.5], [3.0, 3.0], [-2.5, -1.0]])
    missions = [Mission([w]) for w in wps]
    res = simulate_fleet(x0, missions, record=True)
    return x0, wps, res


def test_fleet_bag_matches_single_robot_runs(tmp_path: Path) -> None:
    x0, wps, res = _perfect_fleet()
    assert res.completed.all() and int(res.repairs.sum()) == 0
    bag = write_fleet_bag(tmp_path / "fleet", res, scenario="three")
    a, m = read_anyreader(bag), read_mcap(bag)
    for i in range(3):
        ref = etnav.simulate(x0[i] - [wps[i, 0], wps[i, 1], 0.0], stop="crossing",
                             record=True).trajectory(0)
        assert int(res.updates[i]) == int(ref.sent.sum())
        for rows in (a[f"/robot_{i}/cmd_vel"], m[f"/robot_{i}/cmd_vel"]):
            # trigger updates and keepalives (which re-send the held command)
            assert len(rows) == int(res.n_messages[i]) == int(ref.sent.sum() +
                                                              res.keepalives[i])
            ks = np.array([round(r[0] * 1e-9 / res.h) for r in rows])
            assert set(np.flatnonzero(ref.sent)) <= set(ks.tolist())
            u = np.array([[r[1].linear.x, r[1].angular.z] for r in rows])
            np.testing.assert_array_equal(u, ref.U[ks])  # the command held over tick k
        for rows in (a[f"/robot_{i}/odom"], m[f"/robot_{i}/odom"]):
            assert len(rows) == res.positions.shape[1]  # every tick of the fleet run
            k = len(ref.U)  # ticks of the robot's own run (its mission ends after them)
            pos = np.array([[r[1].pose.pose.position.x, r[1].pose.pose.position.y]
                            for r in rows])
            np.testing.assert_allclose(pos[:k], ref.X[:k, :2] + wps[i], atol=1e-12)
            v = np.array([[r[1].twist.twist.linear.x, r[1].twist.twist.angular.z]
                          for r in rows])
            # held at tick j: the command of tick j - 1 (delivered at once, applied next)
            np.testing.assert_array_equal(v[1:k], ref.U[: k - 1])
        (g,) = a[f"/robot_{i}/goal"]
        assert (g[1].pose.position.x, g[1].pose.position.y) == tuple(wps[i]) and g[0] == 0
    final = a["/diagnostics"][-1][1]
    assert [s.name for s in final.status] == ["robot_0", "robot_1", "robot_2"]
    assert all(s.message.startswith("completed") for s in final.status)
    # /waypoints: per robot its route (start, waypoints) and its waypoints, both readers
    for rows in (a["/waypoints"], m["/waypoints"]):
        ((ts, msg, *_),) = rows
        assert ts == 0 and len(msg.markers) == 6
        for i in range(3):
            line, dots = msg.markers[2 * i], msg.markers[2 * i + 1]
            assert line.ns == dots.ns == f"robot_{i}" and (line.id, dots.id) == (0, 1)
            assert (line.type, dots.type) == (4, 7)  # LINE_STRIP, SPHERE_LIST
            route = np.vstack([x0[i, :2], wps[i]])
            np.testing.assert_array_equal([[q.x, q.y] for q in line.points], route)
            np.testing.assert_array_equal([[q.x, q.y] for q in dots.points], route[1:])
            assert dots.scale.x == dots.scale.y == 0.2 and line.scale.y == 0.0


def test_fleet_bag_lossy_counts(tmp_path: Path) -> None:
    sc = etnav.fleet.load_scenario("warehouse20")
    res = sc.run(record=True)
    bag = write_fleet_bag(tmp_path / "w", res)
    a = read_anyreader(bag)
    sent = (res.flags & TickFlag.SENT) != 0
    for i in range(len(res)):
        rows = a[f"/robot_{i}/cmd_vel"]
        assert len(rows) == int(res.n_messages[i]) == int(sent[i].sum())
        u = np.array([[r[1].linear.x, r[1].angular.z] for r in rows])
        np.testing.assert_array_equal(u, res.commands[i][sent[i]])
        assert np.all(np.abs(u[:, 0]) <= 0.5) and np.all(np.abs(u[:, 1]) <= 1.65)
        assert len(a[f"/robot_{i}/goal"]) == int(res.n_waypoints[i])  # all legs run
        assert len(a[f"/robot_{i}/odom"]) == res.positions.shape[1]
    # bag timestamps are in time order
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:
        ts = [t for _, t, _ in r.messages()]
    assert ts == sorted(ts) and ts[0] == 0


def test_bag_refuses_an_existing_folder(tmp_path: Path) -> None:
    res = etnav.simulate([1.0, 0.0, 0.0], record=True)
    with pytest.raises(ValidationError, match="does not exist yet"):
        write_run_bag(tmp_path, res)
    cont = etnav.simulate([1.0, 0.0, 0.0], trigger="continuous", record=True)
    with pytest.raises(ValidationError, match="sampled trigger"):
        write_run_bag(tmp_path / "c", cont)
    assert not (tmp_path / "c").exists()


def test_cli_bags(tmp_path: Path) -> None:
    r = runner.invoke(app, ["simulate", "--json", "--bag", str(tmp_path / "s")])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert len(read_mcap(tmp_path / "s")["/robot/cmd_vel"]) == s["updates"]
    r = runner.invoke(app, ["simulate", "--bag", str(tmp_path)])
    assert r.exit_code == 2 and "--bag" in r.output
    toml = tmp_path / "tiny.toml"
    toml.write_text('name = "tiny"\n[[robots]]\npose = [0.0, 0.0, 0.0]\n'
                    'waypoints = [[2.0, 0.0], [2.0, 2.0]]\n')
    r = runner.invoke(app, ["fleet", str(toml), "--json", "--quiet", "--no-compare",
                            "--bag", str(tmp_path / "f")])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout.strip().splitlines()[-1])
    a = read_anyreader(tmp_path / "f")
    assert len(a["/robot_0/cmd_vel"]) == s["messages"]
    assert len(a["/robot_0/goal"]) == 2


@pytest.mark.parametrize("observer", ["ekf", "none"])
def test_run_bag_with_stages_has_the_estimate_and_its_covariance(tmp_path: Path,
                                                                 observer: str) -> None:
    """With a noisy sensor, ``/robot/odometry/filtered`` carries the observer's estimate at
    every tick with its covariance at (x, y, yaw) of the 6 x 6 matrix: the EKF's own, or
    the sensor's noise with no observer; read back by both readers, the same float64
    bits. ``/robot/odom`` keeps the true pose with zero covariance."""
    from etnav.stages import Observer, Sensor

    res = etnav.simulate([2.0, -0.5, 2.0], sensor=Sensor(noise_xy=0.03, noise_theta=0.02),
                         observer=Observer(kind=observer), record=True, seed=11)
    tr = res.trajectory(0)
    assert tr.estimate is not None and tr.covariance is not None
    bag = write_run_bag(tmp_path / "run", res)
    a, m = read_anyreader(bag), read_mcap(bag)
    ix = [0, 1, 5]
    for rows in (a["/robot/odometry/filtered"], m["/robot/odometry/filtered"]):
        msgs = [r[1] for r in rows]
        assert len(msgs) == len(tr.estimate) == int(res.n_ticks[0])
        np.testing.assert_allclose([stamp_s(q) for q in msgs], tr.t[:-1], rtol=0, atol=1e-9)
        xy = np.array([[q.pose.pose.position.x, q.pose.pose.position.y] for q in msgs])
        np.testing.assert_array_equal(xy, tr.estimate[:, :2])
        np.testing.assert_allclose(wrap([yaw(q.pose.pose.orientation) for q in msgs]
                                        - tr.estimate[:, 2]), 0.0, atol=1e-12)
        cov = np.array([np.asarray(q.pose.covariance, dtype=float).reshape(6, 6)
                        for q in msgs])
        np.testing.assert_array_equal(cov[:, ix][:, :, ix], tr.covariance)
        rest = cov.copy()
        rest[:, np.ix_(ix, ix)[0], np.ix_(ix, ix)[1]] = 0.0
        assert not rest.any()
        assert not np.array([np.asarray(q.twist.covariance) for q in msgs]).any()
        assert all(q.child_frame_id == "robot/base_link" for q in msgs)
    # the estimate is not the truth, and its covariance is the stage's
    assert np.abs(tr.estimate[:, :2] - tr.X[:-1, :2]).max() > 1e-3
    if observer == "none":
        np.testing.assert_array_equal(tr.covariance[:, [0, 1, 2], [0, 1, 2]],
                                      np.tile([0.03 ** 2, 0.03 ** 2, 0.02 ** 2],
                                              (len(tr.covariance), 1)))
    else:  # the EKF's covariance falls below the sensor's as measurements accumulate
        assert tr.covariance[-1, 0, 0] < 0.5 * 0.03 ** 2
    for rows in (a["/robot/odom"],):
        assert not np.array([np.asarray(r[1].pose.covariance) for r in rows]).any()


@pytest.mark.parametrize("observer", ["ekf", "none"])
def test_fleet_bag_with_stages_has_the_supervisors_estimates(tmp_path: Path,
                                                             observer: str) -> None:
    """A fleet with a noisy sensor: ``/<robot>/odometry/filtered`` at every tick the
    supervisor evaluated the robot (a new report), with the estimate the law and the
    trigger used (world frame) and its covariance (the EKF's, or the sensor's noise),
    read back by both readers; a fleet without stages records none."""
    from etnav.fleet.scenario import load_scenario
    from etnav.stages import Sensor

    sc = load_scenario("warehouse20_open")
    res = sc.run(record=True, sensor=Sensor(noise_xy=0.05, noise_theta=0.02),
                 observer=observer)
    E, P = res.estimates, res.estimate_cov
    assert E is not None and P is not None and E.shape == res.positions.shape
    bag = write_fleet_bag(tmp_path / "f", res)
    a, m = read_anyreader(bag), read_mcap(bag)
    ix = [0, 1, 5]
    for i in (0, 7):
        have = np.isfinite(E[i]).all(axis=1)
        assert 0.3 < have.mean() < 1.0  # ticks with a new report only (a lossy uplink)
        for rows in (a[f"/robot_{i}/odometry/filtered"], m[f"/robot_{i}/odometry/filtered"]):
            msgs = [r[1] for r in rows]
            assert len(msgs) == int(have.sum())
            np.testing.assert_allclose([stamp_s(q) for q in msgs], res.times[have],
                                       rtol=0, atol=1e-9)
            xy = np.array([[q.pose.pose.position.x, q.pose.pose.position.y] for q in msgs])
            np.testing.assert_array_equal(xy, E[i, have, :2])
            cov = np.array([np.asarray(q.pose.covariance, dtype=float).reshape(6, 6)
                            for q in msgs])
            np.testing.assert_array_equal(cov[:, ix][:, :, ix], P[i, have])
        # the supervisor's estimate is near the truth (noise, and the motion during the
        # report's way up), not equal to it
        err = np.hypot(*(E[i, have, :2] - res.positions[i, have, :2]).T)
        assert 1e-4 < np.median(err) < 0.2
    d = P[np.isfinite(E).all(axis=-1)]
    if observer == "none":
        np.testing.assert_array_equal(d[:, [0, 1, 2], [0, 1, 2]],
                                      np.tile([0.05 ** 2, 0.05 ** 2, 0.02 ** 2], (len(d), 1)))
    else:  # the EKF's own: below the sensor's once measurements accumulate
        assert np.median(d[:, 0, 0]) < 0.5 * 0.05 ** 2
    assert sc.run(record=True).estimates is None
