"""Onboard collision avoidance in the fleet engine: collisions counted independently from
the recorded trajectories, the spatial hash against a brute-force neighbour search, the
same bits whatever the chunking and the thread count, and the checks of its settings."""

from __future__ import annotations

import dataclasses
import json

import numba
import numpy as np
import pytest
from typer.testing import CliRunner

from etnav import Network
from etnav.cli import app
from etnav.errors import ConfigError, ValidationError
from etnav.fleet.scenario import load_scenario, parse_scenario
from etnav.fleet.simulate import simulate_fleet
from etnav.stages import Sensor
from etnav.world import contacts
from etnav.world.avoidance import SafetyFilter


def _run(name: str, avoid: SafetyFilter | None, **kw: object):  # type: ignore[no-untyped-def]
    sc = load_scenario(name)
    w = sc.world
    args = dict(limits=sc.limits, trigger=sc.trigger, network=sc.network, eps=sc.eps,
                t_max=sc.t_max, seed=sc.seed, record=True, avoidance=avoid,
                footprint=w.footprint, grid=w.grid)
    args.update(kw)
    return sc, simulate_fleet(sc.x0, sc.missions, **args)


@pytest.fixture(scope="module")
def swap16():  # type: ignore[no-untyped-def]
    return _run("swap16", SafetyFilter())


def test_swap16_collides_without_the_filter_and_not_with_it(swap16) -> None:  # type: ignore[no-untyped-def]
    sc, r = swap16
    _, r0 = _run("swap16", None)
    fp = sc.world.footprint
    assert len(contacts(r0.positions, fp).pairs) > 0  # the swap does collide
    c = contacts(r.positions, fp)  # independent of the engine: from the exported poses
    assert len(c.pairs) == 0 and np.nanmin(c.min_gap) > 0.0
    assert r.completed.all()
    a = r.avoidance
    assert a.deadlocks.sum() >= 0 and not a.unresolved.any()
    assert (a.active_s > 0).all() and a.infeasible.sum() == 0
    # the filter bends paths: the supervisor answers with more commands
    assert r.n_messages.sum() > r0.n_messages.sum()


def test_min_separation_matches_a_brute_force_search(swap16) -> None:  # type: ignore[no-untyped-def]
    """The engine's per-robot smallest centre distance (spatial hash, sensed within
    ``sense_radius`` of the look-ahead points) equals an all-pairs search over the
    recorded poses of the ticks at which each robot moved."""
    _, r = swap16
    p = r.avoidance.params
    P = r.positions
    look = P[:, :, :2] + p.lookahead * np.stack([np.cos(P[:, :, 2]), np.sin(P[:, :, 2])], -1)
    n = len(r)
    for i in range(n):
        last = int(np.ceil(r.T[i] / r.h - 1e-9))  # the sample in which it arrived
        best = np.inf
        for k in range(last):
            for j in range(n):
                if j != i and np.hypot(*(look[i, k] - look[j, k])) <= p.sense_radius:
                    best = min(best, float(np.hypot(*(P[i, k, :2] - P[j, k, :2]))))
        assert r.avoidance.min_separation[i] == pytest.approx(best, rel=1e-12, abs=1e-12)


def test_chunking_and_threads_do_not_change_the_bits() -> None:
    # 64 robots run the serial loop, 65 the parallel one: swap64 plus a parked robot
    sc = load_scenario("swap64")
    x0 = np.vstack([sc.x0, [[0.0, 5.5, 0.0]]])
    from etnav import Mission

    missions = [*sc.missions, Mission([[0.0, 5.5]])]
    kw = dict(limits=sc.limits, trigger=sc.trigger, eps=sc.eps, t_max=30.0, seed=1,
              avoidance=SafetyFilter(), footprint=0.25, grid=sc.world.grid)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        a = simulate_fleet(x0, missions, **kw, chunk_ticks=7)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        b = simulate_fleet(x0, missions, **kw)
    finally:
        numba.set_num_threads(before)
    for f in ("final", "T", "updates", "s"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    for f in ("active_s", "min_separation", "deadlocks"):
        np.testing.assert_array_equal(getattr(a.avoidance, f), getattr(b.avoidance, f))


@pytest.mark.parametrize("name", ["swap64", "warehouse20", "corridor", "clutter",
                                  "clutter@loss", "swap16@loss"])
def test_world_scenarios_complete_without_collisions(name: str) -> None:
    """Every robot completes, no two footprints overlap and none reaches a blocked cell
    (counted from the exported poses, independently of the engine), no deadlock is left
    unresolved, the robots end on distinct spots at least two footprints apart; with
    10 % bursty loss both ways where the name says so."""
    base, _, loss = name.partition("@")
    net = Network.lossy(0.1, 0.05) if loss else None
    sc = load_scenario(base)
    r = sc.run(record=True, avoidance=True, network=net)
    w = sc.world
    c = contacts(r.positions, w.footprint, w.grid)
    assert r.completed.all(), r.status
    assert len(c.pairs) == 0 and np.nanmin(c.min_gap) > 0.0
    assert c.obstacle_contacts == 0
    assert not r.avoidance.unresolved.any()
    fin = r.final[:, :2]
    d = np.hypot(*(fin[:, None] - fin[None]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    assert d.min() >= 2 * w.footprint.max()
    assert np.isfinite(r.avoidance.min_obstacle).all() or base.startswith("swap")


@pytest.mark.parametrize(("field", "value"), [
    ("margin", -0.1), ("margin", float("nan")), ("sense_radius", 0.0),
    ("gamma", float("inf")), ("neighbours", 0), ("neighbours", 2.0),
    ("detour_angle", 2.0), ("right_hand_range", -1.0), ("deadlock_window", 0.0)])
def test_bad_filter_settings_name_the_field(field: str, value: object) -> None:
    with pytest.raises(ValidationError, match=field):
        SafetyFilter(**{field: value})  # type: ignore[arg-type]


def test_avoidance_with_stages_keeps_the_fleet_apart() -> None:
    """The filter on the staged robot: swap16 with position noise on the reports, an
    input delay and a slipping, disturbed actuator still ends with every robot home and
    no two footprints overlapping; without the filter the same staged fleet collides."""
    from etnav.stages import Actuator

    sc = load_scenario("swap16")
    stages = dict(sensor=Sensor(noise_xy=0.02), seed=3,
                  actuator=Actuator(delay=0.05, slip=(0.95, 1.0), disturbance=(0.0, 0.02)))
    on = sc.run(record=True, **stages)
    off = sc.run(record=True, avoidance=False, **stages)
    assert on.contacts is not None and off.contacts is not None
    assert (on.status == 0).all() and len(on.contacts.pairs) == 0
    assert len(off.contacts.pairs) > 0
    assert on.avoidance.active_s.sum() > 0


def test_avoidance_refuses_bad_footprints() -> None:
    from etnav import Mission

    m = [Mission([[1.0, 0.0]])]
    with pytest.raises(ValidationError, match="footprint"):
        simulate_fleet([[0.0, 0.0, 0.0]], m, avoidance=SafetyFilter(), footprint=-0.2)
    with pytest.raises(ValidationError, match="avoidance"):
        simulate_fleet([[0.0, 0.0, 0.0]], m, avoidance=0.3)  # type: ignore[arg-type]


def _doc(extra: str) -> dict:  # type: ignore[type-arg]
    import tomllib

    return tomllib.loads(
        'name = "t"\n[[robots]]\npose = [0.0, 0.0, 0.0]\nwaypoints = [[2.0, 0.0]]\n' + extra)


def test_scenario_avoidance_table() -> None:
    sc = parse_scenario(_doc("[avoidance]\nmargin = 0.1\nsense_radius = 3.0\n"), where="t.toml")
    assert sc.avoidance == SafetyFilter(margin=0.1, sense_radius=3.0)
    assert parse_scenario(_doc("[avoidance]\nenabled = false\n"), where="t.toml").avoidance is None
    with pytest.raises(ConfigError, match=r"\[avoidance\]\.margn"):
        parse_scenario(_doc("[avoidance]\nmargn = 0.1\n"), where="t.toml")
    with pytest.raises(ConfigError, match=r"avoidance\.enabled"):
        parse_scenario(_doc("[avoidance]\nenabled = 1\n"), where="t.toml")
    with pytest.raises(ConfigError, match="margin"):
        parse_scenario(_doc("[avoidance]\nmargin = -1.0\n"), where="t.toml")
    # a run with the scenario's filter, and the same run with it off
    on = sc.run()
    assert on.avoidance is not None and sc.run(avoidance=False).avoidance is None


def test_warehouse20_final_spots_are_distinct() -> None:
    sc = load_scenario("warehouse20")
    assert sc.world is not None and sc.world.grid.blocked().sum() > 10_000  # the shelves
    last = np.array([m.waypoints[-1] for m in sc.missions])
    d = np.hypot(*(last[:, None] - last[None]).transpose(2, 0, 1))
    assert np.min(d[~np.eye(len(last), dtype=bool)]) >= 2 * 0.25 + 0.3  # 0.9 m apart


runner = CliRunner()


def test_cli_avoid_options() -> None:
    res = runner.invoke(app, ["fleet", "swap16", "--avoid", "--margin", "0.1", "--json",
                              "--no-compare", "-q"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.output.strip().splitlines()[-1])
    assert s["avoidance"]["margin_m"] == 0.1 and s["contacts"]["collisions"] == 0
    assert s["completed"] == 16
    for argv, word in ((["--no-avoid", "--margin", "0.1"], "--margin"),
                       (["--margin", "-1"], "--margin"),
                       (["--sense-radius", "nan"], "--sense-radius")):
        bad = runner.invoke(app, ["fleet", "swap16", *argv, "--no-compare", "-q"])
        assert bad.exit_code == 2 and word in bad.output, bad.output


def test_loss_does_not_break_the_filter() -> None:
    sc, r = _run("swap16", SafetyFilter(), network=Network.lossy(0.1, 0.05))
    assert len(contacts(r.positions, sc.world.footprint).pairs) == 0
    assert dataclasses.is_dataclass(r.avoidance)


@pytest.mark.parametrize("name", ["corridor", "warehouse20"])
def test_safety_holds_over_seeds_and_loss_and_stuck_robots_are_counted(name: str) -> None:
    """Safety does not depend on the draws: over three network seeds, with the scenario's
    network and with 10 % bursty loss, no two footprints overlap (at the ticks, and
    between them by the certified bound) and no robot reaches a blocked cell (from the
    exported poses). Liveness does (the deadlock rules are
    heuristics; docs/world.md, "Over seeds"): most complete, and an unresolved deadlock
    is always a mission that did not."""
    sc = load_scenario(name)
    w = sc.world
    done = total = 0
    for net in (None, Network.lossy(0.1, 0.05)):
        for seed in (0, 1, 2):
            r = sc.run(record=True, avoidance=True, network=net, seed=seed)
            c = contacts(r.positions, w.footprint, w.grid, step=r.travelled[:, 1:])
            assert len(c.pairs) == 0 and c.obstacle_contacts == 0, (seed, net)
            # and between the ticks: certified from the arcs the robots drove
            assert len(c.unverified) == 0, (seed, net)
            assert np.nanmin(c.min_gap_between) > 0, (seed, net)
            # a deadlock still open at the end is a mission that did not complete
            assert not (r.avoidance.unresolved & r.completed).any(), (seed, net)
            done += int(r.completed.sum())
            total += len(r)
    assert done >= 0.85 * total, (done, total)


def test_neighbours_are_sensed_with_the_sensor_noise() -> None:
    # robot 0 senses robot 1 1 m ahead, tick after tick: the sensed point is the
    # snapshot's plus N(0, noise_xy^2) per axis, independent across axes and ticks
    from etnav.engine import fleet_avoid as FA
    from etnav.engine import fleet_state as FST
    from etnav.fleet.avoid import avoid_arrays

    x0 = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, np.pi]])
    sig = 0.05

    def sensed(noise: float, ticks: int) -> np.ndarray:
        avd = avoid_arrays(SafetyFilter(), np.full(2, 0.25), None, 0.2, x0, noise_xy=noise,
                           seed=7)
        rs_f = np.zeros((2, FST.NRF))
        rs_i = np.zeros((2, FST.NRI), np.int64)
        rs_i[:, FST.RSTATUS] = FST.RUNNING
        rs_f[:, [FST.RX, FST.RY, FST.RTH]] = x0
        FA.snapshot(2, rs_f, rs_i, np.zeros((2, 1, 2)), avd)
        out = np.empty((ticks, 2))
        for k in range(ticks):
            FA.filtered(0, k, True, 0.0, 0.0, 1.0, 0.0, 0.5, 0.0, 0.5, 2.0, 5.0, 0.0, 0.0,
                        0.0, avd)
            out[k] = avd[17][0, 0] - avd[3][1, [FA.S_PX, FA.S_PY]]
        return out

    d = sensed(sig, 4000)
    assert (np.abs(d.mean(axis=0)) < 4 * sig / np.sqrt(len(d))).all()
    np.testing.assert_allclose(d.std(axis=0), sig, rtol=0.05)
    assert abs(np.corrcoef(d.T)[0, 1]) < 0.06
    assert abs(np.corrcoef(d[:-1, 0], d[1:, 0])[0, 1]) < 0.06
    np.testing.assert_array_equal(sensed(sig, 50), d[:50])  # counter-based: same draws
    assert (sensed(0.0, 20) == 0.0).all()  # no noise: the snapshot exactly


def test_noisy_neighbour_sensing_keeps_swap16_apart() -> None:
    sc = load_scenario("swap16")
    r = sc.run(avoidance=True, sensor=Sensor(noise_xy=0.01), record=True)
    assert r.completed.all()
    assert len(r.contacts.pairs) == 0


def test_the_maps_obstacle_field_is_computed_once_per_map() -> None:
    # the nearest blocked cell of every cell: a pure function of the map, kept with it
    from etnav.fleet.avoid import avoid_arrays

    sc = load_scenario("corridor")
    g = sc.world.grid
    x0 = np.asarray(sc.x0)
    a = avoid_arrays(SafetyFilter(), np.full(len(x0), 0.25), g, 0.2, x0)
    b = avoid_arrays(SafetyFilter(), np.full(len(x0), 0.25), g, 0.2, x0)
    assert a[7] is b[7] and a[8] is b[8]
    from etnav.world.avoidance import nearest_blocked

    p, d = nearest_blocked(g, border=True)
    np.testing.assert_array_equal(a[7], np.nan_to_num(p))
    np.testing.assert_array_equal(a[8], d)
