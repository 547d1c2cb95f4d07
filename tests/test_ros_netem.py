"""The fleet's network model on the live link (etnav.ros.netem): the fates drawn for the
live link are the simulated fleet's own (same Philox draws, same burst chain), checked
against the compiled fleet's loss counts; the delay line puts messages in time order."""

import threading
import time
from pathlib import Path

import numpy as np

from etnav.engine import fleet_state as S
from etnav.fleet import GilbertElliott, Link, Mission, Network, simulate_fleet
from etnav.ros.netem import DelayLine, LinkModel
from etnav.triggers import Periodic

KMAX = 150
NET = Network(
    uplink=Link(delay=0.02, jitter=0.05, loss=0.05, reorder=0.1, reorder_delay=0.3,
                burst=GilbertElliott.from_rate(0.1, 3.0)),
    downlink=Link(delay=0.03, jitter=0.04, loss=0.05, duplicate=0.1, reorder=0.05,
                  burst=GilbertElliott.from_rate(0.15, 4.0)),
    keepalive=False, repair=False, outages=((2, 4.0, 9.0),))


def test_live_fates_are_the_simulated_fleets() -> None:
    n, seed, h = 6, 1234, 0.2
    x0 = np.column_stack([np.arange(n) * 3.0, np.zeros(n), np.full(n, 0.3)])
    ms = [Mission([[1000.0 + 3 * i, 500.0]]) for i in range(n)]
    fr = simulate_fleet(x0, ms, trigger=Periodic(rate_hz=1 / h), network=NET, seed=seed,
                        t_max=KMAX * h, record=True)
    assert (fr.status == S.TIME_LIMIT).all()
    sent = (fr.flags & int(S.FLAG_SENT)) != 0
    for i in range(n):
        lm = LinkModel(NET, seed, i, h)
        rep = [lm.report(k) for k in range(KMAX)]
        assert sum(d is None for d in rep) == fr.lost_up[i]
        cmds = [lm.command(int(k)) for k in np.flatnonzero(sent[i])]
        assert sum(len(c) == 0 for c in cmds) == fr.lost_down[i]
        # delays within the link's bounds; duplicates only where drawn
        ds = [d for d in rep if d is not None]
        assert all(0.02 <= d <= NET.uplink.max_delay for d in ds)
        assert all(len(c) <= 2 for c in cmds) and any(len(c) == 2 for c in cmds)
        # the outage cuts robot 2 both ways
        if i == 2:
            assert all(rep[k] is None for k in range(20, 45))
        # due(k): the newest report that has arrived by t_k
        for k in range(1, KMAX):
            j = lm.due(k)
            if j is not None:
                assert j * h + rep[j] <= k * h + 1e-9
                assert all(rep[m] is None or m * h + rep[m] > k * h for m in range(j + 1, k + 1))
    assert fr.lost_up.sum() > 0 and fr.lost_down.sum() > 0


def test_delay_line_orders_by_time() -> None:
    dl = DelayLine()
    got: list[int] = []
    lock = threading.Lock()
    t0 = time.time()
    for v, d in ((1, 0.15), (2, 0.05), (3, 0.10), (4, -1.0)):
        dl.submit(t0 + d, lambda v=v: (lock.acquire(), got.append(v), lock.release()))
    time.sleep(0.3)
    dl.close()
    assert got == [4, 2, 3, 1]


def test_live_link_with_the_network_model_matches_the_simulated_fleet(tmp_path) -> None:
    """Four robots of warehouse20 with its Wi-Fi-like network (20 +- 20 ms, 2 % + 5 %
    bursty loss both ways, duplicates, reordering), live at x5 with the network model,
    against ``etnav fleet`` on the same scenario and seed.

    Tolerance 8 % on messages per robot per second, 15 % on the mean mission time: the
    live supervisor sees a waypoint's circle at the ticks and the robot acts on a
    command at its real arrival (model delay plus loopback latency), so a mission ends
    up to a tick later and trajectories drift apart after the first differing decision;
    measured +1.9 % and +0.8 % at x5 on this 2-core machine. The same scenario on a
    perfect network is 12 % faster (mean mission 65.9 s against 74.6 s), outside the
    band: the check sees whether the model acts at all."""
    from etnav.fleet import load_scenario
    from etnav.ros.live import run_live

    src = (Path(__file__).parents[1] / "src/etnav/fleet/scenarios/warehouse20.toml").read_text()
    head, *robots = src.split("[[robots]]")
    p = tmp_path / "warehouse4.toml"
    p.write_text(head.replace('name = "warehouse20"', 'name = "warehouse4"')
                 + "".join("[[robots]]" + r for r in robots[:4]))
    sc = load_scenario(str(p))
    assert not sc.network.perfect_links
    # the live link's robots have no onboard filter: neither has the reference
    sim = sc.run(avoidance=False).summary()
    perfect = sc.run(network=Network(watchdog=sc.network.watchdog), avoidance=False).summary()
    live = run_live(str(p), 4, time_scale=5.0, timeout=400.0, network_model=True)
    assert live["live"]["network_model"] is True
    assert live["completed"] == sim["completed"] == 4
    assert abs(live["messages_per_robot_s"] / sim["messages_per_robot_s"] - 1) < 0.08
    # mission time is wall-clock bound: a loaded CI machine makes the live robots late
    # (+8.6 % seen once), so the band is wider and the model's effect is checked as
    # "closer to the modelled network than to a perfect one"
    assert abs(live["mean_mission_s"] / sim["mean_mission_s"] - 1) < 0.15
    assert abs(perfect["mean_mission_s"] / sim["mean_mission_s"] - 1) > 0.08
    assert (abs(live["mean_mission_s"] - sim["mean_mission_s"])
            < abs(live["mean_mission_s"] - perfect["mean_mission_s"]))
    # commands lost: the same share of the messages as in the simulation (+- 3 points)
    assert live["lost_commands"] > 0 and live["lost_reports"] > 0
    assert abs(live["lost_commands"] / live["messages"]
               - sim["lost_commands"] / sim["messages"]) < 0.03
