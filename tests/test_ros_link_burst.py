"""A tick's burst of reports through a real Zenoh router: the live link's sessions
(:func:`etnav.ros.link.session_config`) give their data queue room for it, where
Zenoh's default (2 batches of 64 KiB) dropped reports whenever the sending thread was
not scheduled within a millisecond (docs/performance.md, "The start tick and the hosts'
wake-ups")."""

from __future__ import annotations

import time

import pytest

zenoh = pytest.importorskip("zenoh")

from etnav.ros.link import (  # noqa: E402
    TX_DATA_BATCHES,
    Endpoint,
    free_port,
    open_clients,
    session_config,
)


def test_the_sessions_give_the_data_queue_room_for_a_burst() -> None:
    for mode in ("router", "client"):
        c = session_config(mode, Endpoint(7447))
        assert int(c.get_json("transport/link/tx/queue/size/data")) == TX_DATA_BATCHES
    # more than a robot host's burst at each tick: 556 reports of about 760 bytes
    assert TX_DATA_BATCHES * 65535 > 2 * 556 * 760


def test_two_hosts_bursts_of_reports_all_arrive() -> None:
    ep = Endpoint(free_port())
    router = zenoh.open(session_config("router", ep))
    try:
        rx, _ = open_clients(ep)
        hosts = [open_clients(ep) for _ in range(2)]
        got = []
        sub = rx.declare_subscriber("0/*/odom/**", zenoh.handlers.FifoChannel(1 << 16))
        pubs = [[tx.declare_publisher(f"0/robot_{h}_{i}/odom/nav_msgs::msg::dds_::Odometry_")
                 for i in range(556)] for h, (_, tx) in enumerate(hosts)]
        time.sleep(1.0)  # the routes in place
        payload = bytes(760)
        rounds = 5
        for _ in range(rounds):  # each round: both hosts put their robots' reports at once
            for ps in pubs:
                for p in ps:
                    p.put(payload)
            time.sleep(0.2)
        deadline = time.time() + 10.0
        while len(got) < rounds * 2 * 556 and time.time() < deadline:
            while (smp := sub.try_recv()) is not None:
                got.append(smp)
            time.sleep(0.01)
        assert len(got) == rounds * 2 * 556
        for rx_, tx_ in hosts:
            tx_.close()
            rx_.close()
        rx.close()
    finally:
        router.close()
