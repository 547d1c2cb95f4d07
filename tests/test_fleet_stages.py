"""Sensor, actuator and observer stages in the fleet: identity stages are the stage-free
fleet bit for bit (and compile nothing new); on a perfect network a staged fleet is
:func:`etnav.simulate` with the same stages and seed bit for bit; same seed, same bits on
any thread count and chunking; commanded bounds; TOML tables and CLI options."""

import json

import numba
import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import etnav
from etnav.cli import app
from etnav.engine import fleet_kernel as K
from etnav.errors import ConfigError, ValidationError
from etnav.fleet.missions import Mission
from etnav.fleet.network import Link, Network
from etnav.fleet.scenario import load_scenario, parse_scenario
from etnav.fleet.simulate import simulate_fleet
from etnav.stages import Actuator, Observer, Sensor

runner = CliRunner()


def _fleet(n, seed):
    rng = np.random.default_rng(seed)
    X0 = np.c_[rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), rng.uniform(-np.pi, np.pi, n)]
    W = np.c_[rng.uniform(-5, 5, n), rng.uniform(-5, 5, n)]
    return X0, W


LOSSY = Network(uplink=Link(loss=0.2, delay=0.05, jitter=0.1),
                downlink=Link(loss=0.2, delay=0.1, jitter=0.05, duplicate=0.1))

FIELDS = ("status", "T", "s", "m_s", "m_d", "updates", "keepalives", "repairs", "min_iet",
          "mean_iet", "legs_done", "watchdog_stops", "watchdog_time", "delivered", "ignored",
          "lost_down", "lost_up", "max_u1", "max_u2", "final", "leg_T", "leg_s", "leg_m_h",
          "channel", "positions", "flags")


def _same(a, b):
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        if x is None:
            assert y is None, f
        else:
            np.testing.assert_array_equal(x, y, err_msg=f)


@pytest.mark.parametrize("network", [Network(), LOSSY], ids=["perfect", "lossy"])
def test_identity_stages_are_the_stage_free_fleet(network):
    X0, W = _fleet(12, 4)
    ms = [Mission.through([w, w + 1.0], radius=0.3) for w in W]
    a = simulate_fleet(X0, ms, network=network, seed=3, record=True)
    kernel = K.kernel_for(len(X0), True)  # the loop these runs use
    n_sig = len(kernel.signatures)
    assert n_sig >= 1
    b = simulate_fleet(X0, ms, network=network, seed=3, record=True, sensor=Sensor(),
                       actuator=Actuator(), observer="none")
    _same(a, b)
    # the stage-free specialisation ran: nothing new was compiled for identity stages
    assert len(kernel.signatures) == n_sig
    assert b.u_applied_max is None and "noise_xy" not in b.inputs


STAGES = {
    "noise": dict(sensor=Sensor(noise_xy=0.03, noise_theta=0.02, bias=(0.01, -0.02, 0.01))),
    "ekf_delay_drop": dict(sensor=Sensor(noise_xy=0.02, noise_theta=0.01, p_drop=0.2),
                           actuator=Actuator(delay=0.13, disturbance=(0.05, 0.1), slip=0.9),
                           observer=Observer("ekf")),
    "predictor_delay": dict(actuator=Actuator(delay=0.3), observer=Observer("predictor")),
    "whole_tick_delay": dict(actuator=Actuator(delay=0.4, slip=(1.1, 0.95)),
                             sensor=Sensor(p_drop=0.3), observer="predictor"),
    "drop_no_observer": dict(sensor=Sensor(noise_xy=0.01, p_drop=0.25),
                             actuator=Actuator(disturbance=0.05)),
    "ekf_no_delay": dict(sensor=Sensor(noise_xy=0.05, noise_theta=0.03),
                         observer=Observer("ekf", q_v=0.05, q_w=0.05)),
}


@pytest.mark.parametrize("trigger", [etnav.EventTriggered(), etnav.Periodic(rate_hz=10.0)],
                         ids=["event", "periodic"])
@pytest.mark.parametrize("case", sorted(STAGES))
def test_perfect_network_staged_fleet_equals_simulate_bit_for_bit(case, trigger):
    n = 30
    X0, W = _fleet(n, 5)
    kw = STAGES[case]
    fr = simulate_fleet(X0, [Mission(w) for w in W], trigger=trigger, seed=17, **kw)
    r = etnav.simulate(X0 - np.c_[W, np.zeros(n)], trigger=trigger, seed=17, **kw)
    # (the time limits differ: simulate's cap and stall rule, the fleet's mission limit)
    conv = r.status == 0
    assert conv.sum() >= n - 2
    np.testing.assert_array_equal(fr.status[conv], r.status[conv])
    for a, b in [(fr.T, r.T), (fr.s, r.s), (fr.leg_m_h[:, 0], r.m_h), (fr.min_iet, r.min_iet),
                 (fr.final, r.final + np.c_[W, np.zeros(n)])]:
        np.testing.assert_array_equal(a[conv], b[conv])
    np.testing.assert_array_equal(fr.updates[conv], r.updates[conv])
    if r.u_applied_max is None:
        assert fr.u_applied_max is None
    else:
        np.testing.assert_array_equal(fr.u_applied_max[conv], r.u_applied_max[conv])
    # the stages did something: another seed gives other paths where they draw noise
    if case != "predictor_delay":
        other = simulate_fleet(X0, [Mission(w) for w in W], trigger=trigger, seed=18, **kw)
        assert not np.array_equal(other.s, fr.s)


@pytest.mark.parametrize("capacity", [None, 4])
def test_same_seed_same_bits_on_threads_and_chunking(capacity):
    X0, W = _fleet(16, 6)
    ms = [Mission.through([w, w + 1.5], radius=0.3) for w in W]
    kw = dict(network=LOSSY.with_(capacity=capacity), seed=21,
              sensor=Sensor(noise_xy=0.03, p_drop=0.1),
              actuator=Actuator(delay=0.17, disturbance=0.05), observer="ekf", record=True)
    old = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = simulate_fleet(X0, ms, **kw)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = simulate_fleet(X0, ms, chunk_ticks=7, **kw)
        c = simulate_fleet(X0, ms, chunk_ticks=1000, **kw)
    finally:
        numba.set_num_threads(old)
    _same(a, b)
    _same(a, c)
    np.testing.assert_array_equal(a.u_applied_max, b.u_applied_max)
    d = simulate_fleet(X0, ms, **{**kw, "seed": 22})
    assert not np.array_equal(a.s, d.s)


def test_commanded_bounds_hold_under_every_stage():
    X0, W = _fleet(20, 7)
    lim = etnav.Limits(u1max=0.8, u2max=1.2)
    fr = simulate_fleet(X0, [Mission(w) for w in W], limits=lim, network=LOSSY, seed=2,
                        record=True, sensor=Sensor(noise_xy=0.1, noise_theta=0.1, p_drop=0.3),
                        actuator=Actuator(delay=0.25, disturbance=(0.2, 0.3), slip=(1.5, 1.4)),
                        observer="ekf")
    cmd = fr.commands[np.isfinite(fr.commands)].reshape(-1)
    assert cmd.size > 0
    u = np.nan_to_num(fr.commands)
    assert np.abs(u[..., 0]).max() <= 0.8 and np.abs(u[..., 1]).max() <= 1.2
    assert fr.max_u1.max() <= 0.8 and fr.max_u2.max() <= 1.2
    # the applied velocities do exceed them (slip 1.5, disturbance): the stage acts
    assert fr.u_applied_max[:, 0].max() > 0.8
    assert (fr.u_applied_max[:, 0] <= 1.5 * 0.8 + 0.2).all()
    assert (fr.u_applied_max[:, 1] <= 1.4 * 1.2 + 0.3).all()


def test_lossy_noisy_fleet_completes_its_missions():
    X0, W = _fleet(10, 8)
    # a pass-through, a stop and the last waypoint
    ms = [Mission([w, w + np.array([1.5, -1.0]), w + 2.0], [0.4, 0.3, 0.15],
                  [True, False, False]) for w in W]
    net = Network(uplink=Link(loss=0.3, delay=0.1), downlink=Link(loss=0.3, delay=0.05),
                  predict=True)
    for obs in ("none", "predictor", "ekf"):
        fr = simulate_fleet(X0, ms, network=net, seed=9, observer=obs,
                            sensor=Sensor(noise_xy=0.02, noise_theta=0.01, p_drop=0.1),
                            actuator=Actuator(delay=0.1, disturbance=0.02))
        assert fr.completed.all(), (obs, fr.messages)
        assert (fr.legs_done == 3).all()
        assert fr.lost_up.sum() > 0 and fr.lost_down.sum() > 0
        assert fr.inputs["observer"][0] == obs and fr.inputs["noise_xy"][0] == 0.02


def test_python_errors_name_the_field():
    X0, W = _fleet(2, 1)
    with pytest.raises(ValidationError, match="sensor"):
        simulate_fleet(X0, [Mission(w) for w in W], sensor=0.1)
    with pytest.raises(ValidationError, match="observer"):
        simulate_fleet(X0, [Mission(w) for w in W], observer="kalman")
    with pytest.raises(ValidationError, match="seed"):
        simulate_fleet(X0, [Mission(w) for w in W], seed=2**60, sensor=Sensor(noise_xy=0.1))
    # the stage-free fleet keeps its 64-bit seeds
    simulate_fleet(X0[:1], Mission(W[0]), seed=2**60, t_max=0.5)


TINY = """
name = "tiny"
seed = 4
[network.uplink]
loss = 0.1
[network.downlink]
loss = 0.1
delay = 0.05
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 0.0], [2.0, 2.0]]
radius = [0.5, 0.1]
pass_through = [true, false]
[[robots]]
pose = [0.0, 2.0, 1.0]
waypoints = [[2.0, 3.0]]
"""

TABLES = """
[sensor]
noise_xy = 0.02
p_drop = 0.1
bias = [0.0, 0.01, 0.0]
[actuator]
delay = 0.1
slip = [0.9, 1.0]
[observer]
kind = "ekf"
q_v = 0.05
"""


def test_toml_tables_round_trip_and_run(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY + TABLES)
    sc = load_scenario(p)
    assert sc.sensor == Sensor(noise_xy=0.02, p_drop=0.1, bias=(0.0, 0.01, 0.0))
    assert sc.actuator == Actuator(delay=0.1, slip=(0.9, 1.0))
    assert sc.observer == Observer("ekf", q_v=0.05)
    a = sc.run(record=True)
    b = simulate_fleet(sc.x0, sc.missions, network=sc.network, seed=4, record=True,
                       sensor=sc.sensor, actuator=sc.actuator, observer=sc.observer)
    _same(a, b)
    assert a.completed.all()
    # run(...) overrides a table; without the tables the scenario is stage-free
    c = sc.run(sensor=Sensor(), actuator=Actuator(), observer="none", record=True)
    _same(c, load_scenario_text(tmp_path, TINY).run(record=True))


def load_scenario_text(tmp_path, text):
    p = tmp_path / "plain.toml"
    p.write_text(text)
    return load_scenario(p)


@pytest.mark.parametrize(("table", "field", "value"), [
    ("[sensor]\nnoise_xy = -0.1", "sensor.noise_xy", "-0.1"),
    ("[sensor]\np_drop = 1.0", "sensor.p_drop", "1.0"),
    ("[sensor]\nnoise = 0.1", "sensor.noise", "0.1"),
    ("[actuator]\nslip = 0", "actuator.slip[0]", "0"),
    ("[actuator]\ndelay = -1", "actuator.delay", "-1"),
    ("[actuator]\nlag = 1", "actuator.lag", "1"),
    ('[observer]\nkind = "kalman"', "observer.kind", "kalman"),
    ("[observer]\nq_v = -1", "observer.q_v", "-1"),
    ('sensor = "noisy"', "sensor", "noisy"),
])
def test_toml_errors_name_table_field_value(table, field, value):
    import tomllib

    # a table goes after the robots, a top-level key before every table
    text = TINY + "\n" + table if table.startswith("[") else table + "\n" + TINY
    data = tomllib.loads(text)
    with pytest.raises(ConfigError) as ei:
        parse_scenario(data, where="x.toml")
    msg = str(ei.value)
    assert ei.value.field == field, msg
    assert value in msg and "x.toml" in msg


def test_cli_fleet_takes_the_stage_options(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY + TABLES)
    res = runner.invoke(app, ["fleet", str(p), "--json", "--quiet", "--no-compare",
                              "--noise-xy", "0.03", "--observer", "predictor",
                              "--disturbance", "0.02,0.04"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout.strip().splitlines()[-1])
    st = s["stages"]
    # the options replace single fields of the tables; the rest of each table stays
    assert st["sensor"]["noise_xy"] == 0.03 and st["sensor"]["p_drop"] == 0.1
    assert st["actuator"]["disturbance"] == [0.02, 0.04] and st["actuator"]["delay"] == 0.1
    assert st["observer"] == "predictor"
    assert s["completed"] == 2
    sc = load_scenario(p)
    r = sc.run(sensor=Sensor(noise_xy=0.03, p_drop=0.1, bias=(0.0, 0.01, 0.0)),
               actuator=Actuator(delay=0.1, slip=(0.9, 1.0), disturbance=(0.02, 0.04)),
               observer="predictor")
    assert s["messages"] == int(r.n_messages.sum())
    assert s["u1_applied_max"] == float(r.u_applied_max[:, 0].max())


@pytest.mark.parametrize(("args", "needle"), [
    (["--noise-xy", "-1"], "--noise-xy"),
    (["--p-drop", "1.5"], "--p-drop"),
    (["--observer", "kalman"], "--observer"),
    (["--disturbance", "1,2,3"], "--disturbance"),
    (["--slip", "0"], "--slip"),
    (["--delay", "-0.1"], "--delay"),
])
def test_cli_fleet_bad_stage_options_exit_2(tmp_path, args, needle):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    res = runner.invoke(app, ["fleet", str(p), "--json", "--quiet", *args])
    assert res.exit_code == 2, res.output
    err = res.stderr.strip()
    assert err.startswith("error: ") and needle in err and len(err.splitlines()) == 1


def test_robustness_key_covers_the_stages(tmp_path):
    import dataclasses

    from etnav.study import robustness as rb

    sc = load_scenario_text(tmp_path, TINY)
    key = rb.cell_key(sc, sc.trigger, sc.network, loss=0.1, delay=0.0, mean_burst=4.0)
    same = dataclasses.replace(sc, sensor=Sensor(), observer=Observer("none"))
    assert rb.cell_key(same, sc.trigger, sc.network, loss=0.1, delay=0.0,
                       mean_burst=4.0) == key
    for ch in (dict(sensor=Sensor(noise_xy=0.01)), dict(actuator=Actuator(delay=0.1)),
               dict(observer=Observer("ekf"))):
        other = dataclasses.replace(sc, **ch)
        assert rb.cell_key(other, sc.trigger, sc.network, loss=0.1, delay=0.0,
                           mean_burst=4.0) != key


def test_cli_out_keeps_the_tables_and_the_options(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY + TABLES)
    out = tmp_path / "out"
    res = runner.invoke(app, ["fleet", str(p), "--quiet", "--no-compare", "--no-animation",
                              "--out", str(out), "--slip", "0.95"])
    assert res.exit_code == 0, res.output
    copy = load_scenario(out / "tiny_scenario.toml")
    sc = load_scenario(p)
    assert (copy.sensor, copy.actuator, copy.observer) == (sc.sensor, sc.actuator,
                                                           sc.observer)
    rerun = json.loads((out / "manifest.json").read_text())["rerun"]
    assert rerun[-2:] == ["--slip", "0.95"]
    robots = pd.read_parquet(out / "tiny_event_robots.parquet")
    assert (robots["slip_u1"] == 0.95).all() and (robots["observer"] == "ekf").all()
