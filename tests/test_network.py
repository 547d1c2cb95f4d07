"""Network settings and their effect: loss rates, Gilbert-Elliott bursts, the watchdog on
a cut link, keepalives, capacity (queue / drop), duplication."""

import numpy as np
import pytest

import etnav
from etnav.errors import ValidationError
from etnav.fleet.missions import Mission
from etnav.fleet.network import GilbertElliott, Link, Network
from etnav.fleet.simulate import simulate_fleet


def test_validation_names_field_and_range():
    with pytest.raises(ValidationError, match=r"loss = 1\.5"):
        Link(loss=1.5)
    with pytest.raises(ValidationError, match="delay"):
        Link(delay=-0.1)
    with pytest.raises(ValidationError, match="policy"):
        Network(policy="fifo")
    with pytest.raises(ValidationError, match="capacity"):
        Network(capacity=0)
    with pytest.raises(ValidationError, match="watchdog"):
        Network(watchdog=0.0)
    with pytest.raises(ValidationError, match=r"uplink\.duplicate"):
        Network(uplink=Link(duplicate=0.1))
    with pytest.raises(ValidationError, match=r"outages\[0\]"):
        Network(outages=((0, 1.0),))
    with pytest.raises(ValidationError, match="mean_burst"):
        GilbertElliott.from_rate(0.3, 0.5)


def test_gilbert_elliott_from_rate_closed_form():
    ge = GilbertElliott.from_rate(0.3, 4.0)
    assert ge.loss_rate == pytest.approx(0.3)
    assert ge.mean_burst == pytest.approx(4.0)
    assert ge.p_bg == 0.25 and ge.p_gb == pytest.approx(0.3 * 0.25 / 0.7)


def test_keepalive_period_default():
    assert Network().keepalive_period(0.2) == 2          # 0.4 s < 0.5 s
    assert Network(watchdog=0.4).keepalive_period(0.2) == 1
    assert Network(downlink=Link(jitter=0.15)).keepalive_period(0.2) == 1
    assert Network(keepalive=False).keepalive_period(0.2) == 0
    assert Network(keepalive_ticks=3).keepalive_period(0.2) == 3


def _line(n=40, d=20.0):
    """Robots on long straight runs (no arrival inside the test horizon)."""
    x0 = np.c_[np.zeros(n), np.arange(n) * 3.0, np.zeros(n)]
    return x0, [Mission([d, 3.0 * i]) for i in range(n)]


def test_independent_and_bursty_loss_rates():
    x0, ms = _line(200)
    per = etnav.Periodic()
    for net, rate in [(Network(downlink=Link(loss=0.2), keepalive=False, repair=False), 0.2),
                      (Network(downlink=Link(burst=GilbertElliott.from_rate(0.3, 4.0)),
                               keepalive=False, repair=False), 0.3)]:
        fr = simulate_fleet(x0, ms, trigger=per, network=net, t_max=20.0, seed=3)
        frac = fr.lost_down.sum() / fr.n_messages.sum()
        assert frac == pytest.approx(rate, abs=0.02)
    # bursts: the loss of consecutive commands is correlated (mean burst 4 ticks)
    ge = Network(downlink=Link(burst=GilbertElliott.from_rate(0.3, 4.0)), keepalive=False,
                 repair=False)
    ind = Network(downlink=Link(loss=0.3), keepalive=False, repair=False)
    a = simulate_fleet(x0, ms, trigger=per, network=ge, t_max=20.0, seed=4)
    b = simulate_fleet(x0, ms, trigger=per, network=ind, t_max=20.0, seed=4)
    # a 5 Hz stream trips the 0.5 s watchdog after 2 losses in a row; the stop lasts until
    # the next delivery: 0.1 + 0.2 (1 / 0.7 - 1) = 0.19 s when independent, but
    # 0.1 + 0.2 (1 / p_bg - 1) = 0.7 s inside a burst (p_bg = 1/4)
    mean_a = a.watchdog_time.sum() / a.watchdog_stops.sum()
    mean_b = b.watchdog_time.sum() / b.watchdog_stops.sum()
    assert mean_b == pytest.approx(0.1 + 0.2 * (1 / 0.7 - 1), rel=0.1)
    assert mean_a == pytest.approx(0.1 + 0.2 * 3, rel=0.15)


def test_cut_link_stops_within_watchdog_and_resumes():
    x0 = np.array([[0.0, 0.0, 0.0], [0.0, 5.0, 0.0]])
    ms = [Mission([30.0, 0.0]), Mission([30.0, 5.0])]
    cut, back = 2.0, 4.0
    net = Network(outages=((0, cut, back),))
    fr = simulate_fleet(x0, ms, network=net, trigger=etnav.EventTriggered(), record=True)
    t = fr.times
    p = fr.positions[0]
    # the last command got through at t < cut; the robot is still from cut + watchdog on
    still = (t >= cut + 0.5) & (t <= back)
    assert still.sum() >= 8
    assert np.ptp(p[still, 0]) == 0.0 and np.ptp(p[still, 1]) == 0.0
    assert fr.watchdog_stops[0] == 1 and fr.watchdog_stops[1] == 0
    assert 0.5 < fr.watchdog_time[0] <= back - cut + 1e-9
    # it resumes and completes; the other robot never noticed
    assert fr.completed.all() and p[-1, 0] > 29.0
    assert (fr.max_u1 <= 0.5).all() and (fr.max_u2 <= 1.65).all()


def test_no_watchdog_stop_on_a_perfect_network():
    x0, ms = _line(30)
    fr = simulate_fleet(x0, ms, trigger=etnav.EventTriggered(alpha=0.3))
    assert fr.keepalives.sum() > 0 and fr.watchdog_stops.sum() == 0
    off = simulate_fleet(x0, ms, trigger=etnav.EventTriggered(alpha=0.3),
                         network=Network(keepalive=False))
    assert off.watchdog_stops.sum() > 0  # silences longer than 0.5 s do trip it


def test_capacity_queue_and_drop_accounting():
    x0, ms = _line(30)
    per = etnav.Periodic()
    q = simulate_fleet(x0, ms, trigger=per, network=Network(capacity=20, queue_limit=10**4),
                       t_max=10.0)
    d = simulate_fleet(x0, ms, trigger=per, network=Network(capacity=20, policy="drop"),
                       t_max=10.0)
    assert q.channel[:, 1].max() == 20 and d.channel[:, 1].max() == 20
    assert q.channel[:, 2].max() > 0 and q.dropped.sum() == 0
    assert d.dropped.sum() == d.channel[:, 3].sum() > 0 and d.channel[:, 2].max() == 0
    # every offered command is sent or dropped (drop) / sent, dropped or still queued
    assert d.channel[:, 0].sum() == d.channel[:, 1].sum() + d.channel[:, 3].sum()
    qlen = np.concatenate([[0], q.channel[:, 2]])
    np.testing.assert_array_equal(np.diff(qlen),
                                  q.channel[:, 0] - q.channel[:, 1] - q.channel[:, 3])
    # rotation: no robot is starved under drop
    assert (d.delivered > 0).all()


def test_duplicates_delivered_twice_without_changing_motion():
    x0, ms = _line(20)
    a = simulate_fleet(x0, ms, t_max=10.0)
    b = simulate_fleet(x0, ms, t_max=10.0, network=Network(downlink=Link(duplicate=0.5)),
                       seed=2)
    np.testing.assert_array_equal(a.final, b.final)  # zero delay: same command, same time
    assert b.delivered.sum() > 1.3 * a.delivered.sum()


def test_record_flags_name_the_engine_bits():
    # the named kinds and bits are the engine's (the record is read back by the plots)
    from etnav.engine import fleet_state as S
    from etnav.fleet import MessageKind, TickFlag
    assert [int(m) for m in MessageKind] == [S.MSG_COMMAND, S.MSG_KEEPALIVE, S.MSG_REPAIR]
    assert [int(f) for f in TickFlag] == [S.FLAG_WATCHDOG, S.FLAG_SENT, S.FLAG_RETIRED] == [1, 2, 4]
    x0 = np.array([[0.0, 0.0, 0.0], [0.0, 5.0, 0.0]])
    ms = [Mission([30.0, 0.0]), Mission([30.0, 5.0])]
    fr = simulate_fleet(x0, ms, network=Network(outages=((0, 2.0, 4.0),)),
                        trigger=etnav.EventTriggered(), record=True)
    assert fr.flags is not None
    fl, t = fr.flags, fr.times
    # one downlink message at most per robot and tick, each one flagged
    assert ((fl & TickFlag.SENT) != 0).sum(axis=1).tolist() == fr.n_messages.tolist()
    # the watchdog's stop, on the cut robot only, about as long as it was counted
    stopped = (fl & TickFlag.WATCHDOG) != 0
    assert not stopped[1].any() and stopped[0].any()
    assert stopped[0].sum() * fr.h == pytest.approx(fr.watchdog_time[0], abs=2 * fr.h)
    assert ((t[stopped[0]] > 2.0) & (t[stopped[0]] <= 4.0 + fr.h)).all()
    # retired from the end of the mission on, never before; retired robots send nothing
    for i in range(2):
        ret = (fl[i] & TickFlag.RETIRED) != 0
        assert ret[-1] and not ret[t < fr.T[i]].any()
        assert np.all(ret[np.argmax(ret):]) and not (fl[i][ret] & TickFlag.SENT).any()
