"""The fleet's serial loop (small fleets) and its parallel loop give the same bits."""

from __future__ import annotations

import numpy as np
import pytest

from etnav.engine import fleet_kernel as K
from etnav.fleet import Mission, simulate_fleet
from etnav.fleet.network import Link, Network
from etnav.fleet.scenario import load_scenario

FIELDS = ("T", "s", "updates", "keepalives", "repairs", "final", "status", "delivered",
          "lost_down", "lost_up", "dropped", "channel")


def _run(monkeypatch, serial_max, network, n):
    monkeypatch.setattr(K, "SERIAL_MAX", serial_max)
    sc = load_scenario("warehouse20")
    return simulate_fleet(sc.x0[:n], sc.missions[:n], limits=sc.limits, gains=sc.gains,
                          trigger=sc.trigger, network=network, eps=sc.eps, t_max=sc.t_max,
                          seed=7, record=True)


@pytest.mark.parametrize("network", [
    Network(),  # unlimited capacity: one parallel loop per chunk
    Network(downlink=Link(loss=0.2, delay=0.3), capacity=6),  # finite capacity: per tick
    None,  # the scenario's own lossy network
], ids=["perfect", "capacity", "scenario"])
def test_serial_and_parallel_loops_give_the_same_bits(monkeypatch, network):
    sc = load_scenario("warehouse20")
    net = sc.network if network is None else network
    n = 20
    a = _run(monkeypatch, 10**6, net, n)  # serial
    b = _run(monkeypatch, 0, net, n)  # parallel
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.commands, b.commands)
    assert int(a.updates.sum()) > n  # the runs did something


def test_the_loop_follows_the_fleet_size():
    assert K.kernel_for(1, True) is K.advance_serial
    assert K.kernel_for(K.SERIAL_MAX, True) is K.advance_serial
    assert K.kernel_for(K.SERIAL_MAX + 1, True) is K.advance
    assert K.kernel_for(3, False) is K.advance_serial_uncached
    assert K.kernel_for(K.SERIAL_MAX + 1, False) is K.advance_uncached


def test_a_small_fleet_runs_the_serial_loop(monkeypatch):
    calls = []
    real = K.advance_serial

    def spy(*a):
        calls.append(a[6])  # k_start
        return real(*a)

    monkeypatch.setattr(K, "advance_serial", spy)
    simulate_fleet(np.array([[1.0, 1.0, 0.0], [-1.0, 0.5, 1.0]]),
                   [Mission([[0.0, 0.0]]), Mission([[0.5, 0.5]])])
    assert calls and calls[0] == 0
