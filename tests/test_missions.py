"""Missions: validation, radii, packing, and leg semantics (pass-through vs stop)."""

import numpy as np
import pytest

import etnav
from etnav.errors import ValidationError
from etnav.fleet.missions import Mission, pack_missions
from etnav.fleet.simulate import simulate_fleet


def test_mission_validation_names_field():
    with pytest.raises(ValidationError, match="waypoints"):
        Mission([[0.0, np.nan]])
    with pytest.raises(ValidationError, match=r"waypoints\.shape"):
        Mission([[0.0, 1.0, 2.0]])
    with pytest.raises(ValidationError, match="radius"):
        Mission([[0, 0], [1, 1]], radius=[0.1, -1.0])
    with pytest.raises(ValidationError, match="last waypoint is always a stop"):
        Mission([[0, 0], [1, 1]], pass_through=[True, True])
    with pytest.raises(ValidationError, match="pass_through"):
        Mission([[0, 0], [1, 1]], pass_through=[True])


def test_radii_length_and_through():
    m = Mission.through([[3, 4], [3, 0]], radius=0.5, eps=0.05)
    assert m.pass_through.tolist() == [True, False]
    assert m.radii(0.1).tolist() == [0.5, 0.05]
    assert Mission([[3, 4]]).radii(0.2).tolist() == [0.2]
    assert m.length([0, 0, 0]) == pytest.approx(5.0 + 4.0)


def test_pack_pads_with_last_waypoint():
    ms = [Mission([[1, 1]]), Mission([[2, 2], [3, 3]], radius=0.3)]
    wp, rad, _, nwp = pack_missions(ms, np.zeros((2, 3)), np.array([0.1, 0.1]))
    assert wp.shape == (2, 2, 2) and nwp.tolist() == [1, 2]
    assert wp[0, 1].tolist() == [1, 1] and rad[1].tolist() == [0.3, 0.3]


def test_two_legs_chain_simulate_exactly():
    """A stop waypoint then the last: each leg is an independent regulation problem, so
    leg 2 equals simulate() started from where (and when) leg 1 ended."""
    x0 = np.array([[-2.0, 1.0, 0.3]])
    w = np.array([[0.0, 0.0], [1.5, 2.0]])
    fr = simulate_fleet(x0, Mission(w))
    assert fr.completed[0] and fr.legs_done[0] == 2
    r1 = etnav.simulate(x0[0] - [*w[0], 0])
    assert fr.leg_T[0, 0] == r1.T[0] and fr.leg_s[0, 0] == r1.s[0]
    # leg 2 starts from rest at the crossing; its first command comes at the next tick
    legs = fr.to_pandas("leg")
    assert legs["reached"].all() and (legs["updates"] >= 1).all()
    assert fr.leg_t0[0, 1] == fr.leg_T[0, 0]
    assert np.hypot(*(fr.final[0, :2] - w[1])) <= 0.1 + 1e-12


def test_pass_through_keeps_moving():
    """With a large pass-through radius the robot does not slow down at the corner."""
    x0 = np.array([[0.0, 0.0, 0.0]])
    wps = [[5.0, 0.0], [5.0, 5.0]]
    stop = simulate_fleet(x0, Mission(wps))
    through = simulate_fleet(x0, Mission.through(wps, radius=0.5))
    assert through.completed[0] and stop.completed[0]
    assert through.T[0] < stop.T[0] - 0.5
    assert through.leg_T[0, 0] < stop.leg_T[0, 0]
