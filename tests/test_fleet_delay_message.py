"""A robot stuck by the network delay: its status names the cause and the remedy (the
supervisor's prediction) instead of "raise t_max"."""

from __future__ import annotations

import dataclasses

import etnav
from etnav.fleet.network import Link, Network


def test_a_robot_stuck_by_delay_is_told_to_use_the_predictor() -> None:
    sc = etnav.load_scenario("warehouse20")
    slow = Network(downlink=Link(delay=0.6), uplink=Link(delay=0.3))
    sc = dataclasses.replace(sc, t_max=40.0)
    res = sc.run(network=slow)
    stuck = [m for m in res.messages if not m.startswith("completed")]
    assert stuck, "expected robots stuck by a 0.9 s loop delay within 40 s"
    for m in stuck:
        assert "network delay" in m and "predict=True" in m and "raise t_max" not in m
    # with the prediction the remedy is taken: no such advice
    pred = sc.run(network=dataclasses.replace(slow, predict=True))
    assert all("network delay" not in m for m in pred.messages)
