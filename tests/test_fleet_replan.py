"""The supervisor's replanning of stuck robots (etnav.fleet.replan): a robot whose
pass-through waypoint another robot parks on never gets there without it and completes
with it; the insertion keeps every robot's world pose; replans are messages; the result
does not depend on the chunking; bad settings are named."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from etnav import Mission, Network
from etnav.engine import fleet_state as S
from etnav.errors import ValidationError
from etnav.fleet.network import Link
from etnav.fleet.replan import _insert
from etnav.fleet.scenario import load_scenario
from etnav.fleet.simulate import simulate_fleet
from etnav.world import contacts, empty_grid
from etnav.world.avoidance import SafetyFilter

# robot 0 drives west to east through (5, 3), a pass-through waypoint, to (9, 3); robot 1
# starts on (5, 3) with its only waypoint under it: it is done at once and stays parked
X0 = np.array([[1.0, 3.0, 0.0], [5.0, 3.0, math.pi / 2]])
MISSIONS = [Mission([[5.0, 3.0], [9.0, 3.0]], pass_through=[True, False]),
            Mission([[5.0, 3.0]])]


def _run(window: float, **kw: object):  # type: ignore[no-untyped-def]
    args: dict[str, object] = dict(avoidance=SafetyFilter(replan_window=window),
                                   grid=empty_grid((0.0, 0.0, 10.0, 6.0), 0.05),
                                   footprint=0.25, record=True, t_max=120.0)
    args.update(kw)
    return simulate_fleet(X0, MISSIONS, **args)


@pytest.fixture(scope="module")
def runs():  # type: ignore[no-untyped-def]
    return _run(0.0), _run(5.0)


def test_a_parked_robot_on_a_waypoint_blocks_it_without_replanning(runs) -> None:  # type: ignore[no-untyped-def]
    off, on = runs
    assert not off.completed[0] and off.completed[1]
    assert off.avoidance.replans.sum() == 0
    assert on.completed.all()
    assert on.avoidance.replans[0] >= 1 and on.avoidance.replans[1] == 0


def test_the_replan_goes_around_and_keeps_the_robots_apart(runs) -> None:  # type: ignore[no-untyped-def]
    _, on = runs
    # the occupied waypoint was replaced by a way around robot 1: none of robot 0's
    # waypoints after the replan lies within robot 1's footprint
    wp = on.waypoints[0, : on.n_waypoints[0]]
    assert (np.hypot(*(wp - [5.0, 3.0]).T) > 0.5).all()
    np.testing.assert_allclose(wp[-1], [9.0, 3.0])
    ct = contacts(on.positions, 0.25)  # independent of the filter's own bookkeeping
    assert len(ct.pairs) == 0
    gap = np.hypot(*(on.positions[0, :, :2] - on.positions[1, :, :2]).T)
    assert np.nanmin(gap) >= 0.5


def test_replans_are_messages(runs) -> None:  # type: ignore[no-untyped-def]
    _, on = runs
    base = on.updates + on.keepalives + on.repairs
    np.testing.assert_array_equal(on.n_messages, base + on.avoidance.replans)
    df = on.to_pandas()
    assert df["replans"].tolist() == on.avoidance.replans.tolist()
    s = on.summary()
    assert s["avoidance"]["replans"] == int(on.avoidance.replans.sum())
    assert s["messages"] == int(on.n_messages.sum())


def test_the_result_does_not_depend_on_the_chunking(runs) -> None:  # type: ignore[no-untyped-def]
    _, on = runs
    other = _run(5.0, chunk_ticks=7)
    np.testing.assert_array_equal(other.positions, on.positions)
    np.testing.assert_array_equal(other.n_messages, on.n_messages)
    np.testing.assert_array_equal(other.waypoints, on.waypoints)


def test_lost_replans_are_sent_again_and_counted() -> None:
    # every replan message lost: the supervisor keeps resending, the robot never gets it
    net = Network(downlink=Link(loss=1.0))
    r = _run(5.0, network=net, t_max=30.0)
    assert not r.completed[0]
    assert r.avoidance.replans[0] >= 2  # one per check after the first window
    assert r.n_waypoints[0] == 2  # nothing inserted


def _arrays(n_legs: int = 3):  # type: ignore[no-untyped-def]
    n = 2
    wp = np.zeros((n, n_legs, 2))
    wp[0] = [[2.0, 0.0], [4.0, 0.0], [6.0, 0.0]][:n_legs]
    wp[1] = wp[0] + [0.0, 5.0]
    a = {"wp": wp, "rad": np.full((n, n_legs), 0.1), "pthru": np.ones((n, n_legs), np.int8),
         "ins": np.zeros((n, n_legs), np.bool_),
         "nwp": np.full(n, n_legs, np.int64), "leg_f": np.zeros((n, n_legs, S.NLF)),
         "leg_i": np.ones((n, n_legs, S.NLI), np.int64), "sch_rec": None,
         "rs_f": np.zeros((n, S.NRF)), "rs_i": np.zeros((n, S.NRI), np.int64),
         "sp_f": np.zeros((n, S.NSF)), "sp_i": np.zeros((n, S.NSI), np.int64),
         "rep_f": np.zeros((n, 2, S.NPF)), "rep_i": np.zeros((n, 2, S.NPI), np.int64),
         "inbox_i": np.zeros((n, 4, S.NII), np.int64), "queue_i": np.zeros((1, S.NMI), np.int64)}
    a["rs_i"][:, S.RLEG] = 1
    a["rs_f"][:, [S.RX, S.RY, S.RTH]] = [-1.5, 0.3, 0.2]  # 0.5 m past wp 0, towards wp 1
    a["sp_i"][:, S.SLEG] = a["sp_i"][:, S.SLEGEVAL] = 1
    a["sp_f"][:, [S.SX, S.SY, S.STH]] = [-1.6, 0.2, 0.1]
    a["rep_i"][:, 0, S.PUSED] = 1
    a["rep_i"][:, 0, S.PLEG] = 1
    a["rep_f"][:, 0, [S.PX, S.PY, S.PTH]] = [-1.4, 0.3, 0.2]
    a["inbox_i"][:, :, S.ILEG] = 1
    return a


@pytest.mark.parametrize("drop", [0, 1])
def test_insertion_keeps_world_poses_and_the_route(drop: int) -> None:
    a = _arrays()
    before = {k: a[k].copy() for k in ("wp", "rs_f", "sp_f", "rep_f")}
    pts = np.array([[3.0, 1.0], [3.5, 1.2], [4.2, 1.0]])
    _insert(a, 0, 1, pts, drop, 0.1)
    route = np.vstack([before["wp"][0, :1], pts, before["wp"][0, 1 + drop:]])
    assert a["nwp"][0] == len(route)
    np.testing.assert_array_equal(a["wp"][0, : len(route)], route)
    assert a["pthru"][0, 1:4].tolist() == [1, 1, 1]
    # the robot's, the report's and the supervisor's world positions are unchanged
    old_t, new_t = before["wp"][0, 1], a["wp"][0, 1]
    for key, (x, y) in (("rs_f", (S.RX, S.RY)), ("sp_f", (S.SX, S.SY))):
        np.testing.assert_allclose(a[key][0, [x, y]] + new_t, before[key][0, [x, y]] + old_t)
    np.testing.assert_allclose(a["rep_f"][0, 0, [S.PX, S.PY]] + new_t,
                               before["rep_f"][0, 0, [S.PX, S.PY]] + old_t)
    # the heading error is the one towards the new waypoint
    x, y, th = a["rs_f"][0, [S.RX, S.RY, S.RTH]]
    e = (th - math.atan2(-y, -x) + math.pi) % (2 * math.pi) - math.pi
    assert a["rs_f"][0, S.RE] == pytest.approx(e)
    # the next report forces a command; the old leg's commands on their way are dropped
    assert a["sp_i"][0, S.SLEGEVAL] != a["sp_i"][0, S.SLEG]
    assert (a["inbox_i"][0, :, S.ILEG] == -1).all()
    # the legs not started have no books; robot 1 is untouched
    assert (a["leg_i"][0, 2:] == 0).all() and (a["leg_i"][0, 1] == 1).all()
    np.testing.assert_array_equal(a["wp"][1, :3], before["wp"][1])
    np.testing.assert_array_equal(a["rs_f"][1], before["rs_f"][1])


def test_the_replan_window_is_checked() -> None:
    for bad in (-1.0, math.nan, math.inf, "5"):
        with pytest.raises(ValidationError, match="replan_window"):
            SafetyFilter(replan_window=bad)  # type: ignore[arg-type]
    assert SafetyFilter(replan_window=0.0).replan_window == 0.0


def test_replanning_frees_robots_in_the_corridor_over_seeds() -> None:
    # corridor under 10 % bursty loss, seeds 0-9: robots wait behind parked ones or at
    # the door without replanning; with it fewer are left, and none collides
    sc = load_scenario("corridor")
    net = Network.lossy(0.1, 0.05)
    off_f = dataclasses.replace(sc.avoidance, replan_window=0.0)
    left = {"off": 0, "on": 0}
    for seed in range(10):
        off = sc.run(avoidance=off_f, network=net, seed=seed)
        on = sc.run(network=net, seed=seed, record=True)
        assert on.avoidance.params.replan_window > 0
        left["off"] += int((~off.completed).sum())
        left["on"] += int((~on.completed).sum())
        assert len(on.contacts.pairs) == 0 and on.contacts.obstacle_contacts == 0
        assert off.avoidance.replans.sum() == 0
    assert left["on"] < left["off"]
