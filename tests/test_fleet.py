"""Fleet engine: bit-equality with simulate() on a perfect network, determinism,
statuses, per-leg metrics and the shipped scenarios under 30 % bursty loss."""

import numpy as np
import pytest

import etnav
from etnav.errors import ValidationError
from etnav.fleet.missions import Mission
from etnav.fleet.network import Link, Network
from etnav.fleet.scenario import load_scenario
from etnav.fleet.simulate import MissionStatus, simulate_fleet


def _random_fleet(n, seed):
    rng = np.random.default_rng(seed)
    X0 = np.c_[rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(-np.pi, np.pi, n)]
    W = np.c_[rng.uniform(-5, 5, n), rng.uniform(-5, 5, n)]
    return X0, W


@pytest.mark.parametrize("trigger", [etnav.EventTriggered(), etnav.Periodic(),
                                     etnav.EventTriggered(alpha=0.4, gamma=3.0, rate_hz=10.0)])
def test_perfect_network_equals_simulate_bit_for_bit(trigger):
    X0, W = _random_fleet(60, 3)
    X0[0] = [W[0, 0] + 0.05, W[0, 1], 1.0]  # starts inside eps: T = 0, no message
    gains = etnav.Gains(k1=np.linspace(1.0, 3.0, 60), k2=np.linspace(1.5, 3.0, 60))
    fr = simulate_fleet(X0, [Mission(w) for w in W], trigger=trigger, gains=gains)
    rel = X0 - np.c_[W, np.zeros(60)]
    r = etnav.simulate(rel, trigger=trigger, gains=gains)
    assert (fr.status == r.status).all()
    for a, b in [(fr.T, r.T), (fr.s, r.s), (fr.m_s, r.m_s), (fr.leg_m_d[:, 0], r.m_d),
                 (fr.leg_m_h[:, 0], r.m_h), (fr.min_iet, r.min_iet), (fr.mean_iet, r.mean_iet),
                 (fr.final, r.final + np.c_[W, np.zeros(60)])]:
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fr.updates, r.updates)
    assert fr.T[0] == 0.0 and fr.updates[0] == 0
    # keepalives are their own column and changed nothing above
    if trigger.name == "event":
        assert fr.keepalives.sum() > 0
    assert (fr.lost_down == 0).all() and (fr.watchdog_stops == 0).all()
    assert (fr.repairs == 0).all()


def test_time_limit_equals_simulate():
    X0, W = _random_fleet(5, 4)
    fr = simulate_fleet(X0, [Mission(w) for w in W], t_max=1.3)
    r = etnav.simulate(X0 - np.c_[W, np.zeros(5)], t_max=1.3)
    assert (fr.status == MissionStatus.TIME_LIMIT).all()
    np.testing.assert_array_equal(fr.T, r.T)
    np.testing.assert_array_equal(fr.s, r.s)
    assert all("time limit" in m for m in fr.messages)


def test_invalid_robot_is_marked_not_dropped():
    X0 = np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    fr = simulate_fleet(X0, Mission([2.0, 0.0]))
    assert fr.status.tolist() == [MissionStatus.COMPLETED, MissionStatus.INVALID_INPUT]
    assert "invalid input" in fr.messages[1] and np.isnan(fr.T[1])
    assert len(fr.to_pandas()) == 2


def test_messages_read_like_a_list():
    """``messages`` is formatted on access; it must still behave as a list of str."""
    X0, W = _random_fleet(5, 8)
    X0[1, 0] = np.nan
    fr = simulate_fleet(X0, [Mission(w) for w in W], t_max=[60, 60, 60, 60, 0.3])
    as_list = list(fr.messages)
    assert len(fr.messages) == 5 and all(isinstance(m, str) and m for m in as_list)
    assert fr.messages[-1] == as_list[4] and fr.messages[1:3] == as_list[1:3]
    assert fr.messages == as_list and fr.messages != as_list[::-1]
    assert as_list[0].startswith("completed") and "time limit" in as_list[4]
    assert "invalid input" in as_list[1]
    with pytest.raises(IndexError):
        fr.messages[5]
    assert fr.to_pandas()["message"].tolist() == as_list


def test_only_enabled_network_features_draw_numbers():
    """Draw slots of features that are off are not drawn (their neutral value is used);
    the others get consecutive columns."""
    from etnav.engine import fleet_state as K
    from etnav.engine.fleet_network import draw_map
    from etnav.fleet.network import GilbertElliott

    assert (draw_map(Link(), Link()) == -1).all()
    m = draw_map(Link(jitter=0.01), Link(duplicate=0.1))
    on = {K.D_UJIT: 0, K.D_DDUP: 1}
    assert all(m[j] == on.get(j, -1) for j in range(K.ND))
    full = Link(jitter=0.01, loss=0.1, burst=GilbertElliott(p_gb=0.1, p_bg=0.5),
                duplicate=0.1, reorder=0.1)
    assert sorted(draw_map(full, full)) == list(range(K.ND))
    # a neutral value leaves the message untouched: never lost, no jitter, no duplicate
    assert K.NEUTRAL[K.D_DLOSS] == 1.0 and K.NEUTRAL[K.D_DJIT] == 0.0
    assert K.NEUTRAL[K.D_DDUP] == 1.0 and K.NEUTRAL[K.D_UREO] == 1.0


def test_same_seed_same_bits_other_seed_differs():
    X0, W = _random_fleet(30, 5)
    ms = [Mission(w) for w in W]
    net = Network.lossy(0.2, 0.05, jitter=0.03)
    a = simulate_fleet(X0, ms, network=net, seed=11)
    b = simulate_fleet(X0, ms, network=net, seed=11, chunk_ticks=7)
    c = simulate_fleet(X0, ms, network=net, seed=12)
    np.testing.assert_array_equal(a.T, b.T)
    np.testing.assert_array_equal(a.final, b.final)
    np.testing.assert_array_equal(a.lost_down, b.lost_down)
    assert not np.array_equal(a.T, c.T)


def test_messages_count_and_to_pandas():
    X0, W = _random_fleet(8, 6)
    fr = simulate_fleet(X0, [Mission.through([w, w + 1.0], radius=0.4) for w in W],
                        network=Network.lossy(0.1, 0.05))
    df = fr.to_pandas()
    assert (df["messages"] == df["updates"] + df["keepalives"] + df["repairs"]).all()
    legs = fr.to_pandas("leg")
    assert len(legs) == 16
    per_robot = legs.groupby("robot")[["updates", "keepalives", "repairs"]].sum().sum(axis=1)
    np.testing.assert_array_equal(per_robot.to_numpy(), df["messages"].to_numpy())
    # total path is the sum of the legs; T the end of the last leg
    np.testing.assert_allclose(legs.groupby("robot")["s"].sum().to_numpy(), fr.s, rtol=1e-12)
    done = fr.completed
    # leg_T = t1 - t0, so t0 + leg_T is t1 up to one rounding
    np.testing.assert_allclose((fr.leg_t0 + fr.leg_T)[done, 1], fr.T[done], rtol=4e-16, atol=0)
    with pytest.raises(ValidationError):
        fr.to_pandas("tick")


def test_bad_arguments_raise_named_errors():
    x0 = np.zeros((2, 3))
    with pytest.raises(ValidationError, match="missions"):
        simulate_fleet(x0, [Mission([1, 1])])
    with pytest.raises(ValidationError, match="trigger"):
        simulate_fleet(x0, Mission([1, 1]), trigger=etnav.Continuous())
    with pytest.raises(ValidationError, match="rate_hz"):
        simulate_fleet(x0, Mission([1, 1]), trigger=etnav.Periodic(rate_hz=[5.0, 10.0]))
    with pytest.raises(ValidationError, match="seed"):
        simulate_fleet(x0, Mission([1, 1]), seed=-1)


@pytest.mark.parametrize("name", ["warehouse20", "scale1000"])
def test_shipped_scenarios_30pct_bursty_loss_100ms(name):
    """Every robot completes, or its status says why; nothing is silently missing."""
    sc = load_scenario(name)
    net = Network.lossy(0.3, 0.1).with_(capacity=sc.network.capacity)
    fr = sc.run(network=net)
    assert len(fr) == sc.n_robots
    for st, msg in zip(fr.status, fr.messages, strict=True):
        assert st in (MissionStatus.COMPLETED, MissionStatus.TIME_LIMIT)
        assert msg.startswith("completed") or "time limit" in msg
    assert fr.completed.all()
    assert fr.lost_down.sum() > 0 and fr.watchdog_stops.sum() > 0
    lim = sc.limits
    assert (fr.max_u1 <= lim.u1max).all() and (fr.max_u2 <= lim.u2max).all()
    assert np.isfinite(fr.T).all()


def test_link_delay_shifts_but_converges():
    """A pure fixed delay (no loss): same missions completed, commands arrive late."""
    X0, W = _random_fleet(10, 8)
    ms = [Mission(w) for w in W]
    a = simulate_fleet(X0, ms)
    b = simulate_fleet(X0, ms, network=Network(downlink=Link(delay=0.1),
                                               uplink=Link(delay=0.1)))
    assert b.completed.all()
    assert not np.array_equal(a.T, b.T)
    assert (b.lost_down == 0).all()
