"""Onboard collision avoidance in the single-robot engine (``simulate(world=...,
avoidance=...)``): the fleet's filter through the same seam, checked against the fleet
engine itself (robots too far apart to sense each other, on a perfect network: the two
engines give the same bits), for safety against the map, and for bad input."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import etnav
from etnav.errors import ValidationError
from etnav.fleet import Mission, Network, simulate_fleet
from etnav.stages import Actuator, Observer, Sensor
from etnav.world import SafetyFilter
from etnav.world.obstacles import empty_grid, obstacle, rasterize

N = 6
OX = np.arange(N) * 12.0  # 12 m apart: beyond any sensing radius used here
R_OBS = 0.5


def _world():
    """Each robot drives 5 m along x past a disc just beside its straight line."""
    obs = [obstacle({"kind": "circle", "center": [float(x) + 2.5, 0.45 + 0.05 * i],
                     "radius": R_OBS}, i) for i, x in enumerate(OX)]
    g = rasterize(empty_grid((-2.0, -4.0, 12.0 * N, 4.0), 0.05), obs)
    X0 = np.column_stack([OX, np.linspace(-0.2, 0.2, N), np.linspace(-0.3, 0.3, N)])
    W = np.column_stack([OX + 5.0, np.zeros(N)])
    centres = np.column_stack([OX + 2.5, 0.45 + 0.05 * np.arange(N)])
    return g, X0, W, centres


STAGES = {
    "none": {},
    "ekf_delay_drop": dict(sensor=Sensor(noise_xy=0.02, noise_theta=0.01, p_drop=0.2),
                           actuator=Actuator(delay=0.13, disturbance=(0.05, 0.1), slip=0.9),
                           observer=Observer("ekf")),
    "whole_tick_delay": dict(actuator=Actuator(delay=0.4, slip=(1.1, 0.95)),
                             sensor=Sensor(p_drop=0.3), observer="predictor"),
    "noise_only": dict(sensor=Sensor(noise_xy=0.03, noise_theta=0.02)),
}


@pytest.mark.parametrize("trigger", [etnav.EventTriggered(), etnav.Periodic(rate_hz=10.0)],
                         ids=["event", "periodic"])
@pytest.mark.parametrize("case", sorted(STAGES))
def test_single_robot_filter_equals_the_fleets_bit_for_bit(case, trigger):
    g, X0, W, _ = _world()
    p = SafetyFilter()
    kw = STAGES[case]
    fr = simulate_fleet(X0, [Mission(w) for w in W], trigger=trigger, seed=5, avoidance=p,
                        grid=g, footprint=0.25, network=Network(), **kw)
    r = etnav.simulate(X0, goal=W, trigger=trigger, seed=5, world=g, avoidance=p,
                       radius=0.25, **kw)
    assert (r.status == 0).all() and (fr.status == 0).all()
    for a, b in [(fr.T, r.T), (fr.s, r.s), (fr.final, r.final), (fr.min_iet, r.min_iet)]:
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(fr.updates, r.updates)
    fa, ra = fr.avoidance, r.avoidance
    for f in ("active_s", "min_obstacle", "deadlocks", "infeasible", "unresolved"):
        np.testing.assert_array_equal(getattr(fa, f), getattr(ra, f))
    # the filter acted on every robot, and not one of them sensed another
    assert (ra.active_s > 0).all() and np.isinf(ra.min_separation).all()


def test_the_filter_keeps_the_robot_off_the_obstacle_that_it_would_hit():
    g, X0, W, c = _world()
    p = SafetyFilter()
    free = etnav.simulate(X0, goal=W, record=True)
    safe = etnav.simulate(X0, goal=W, world=g, avoidance=p, radius=0.25, record=True)
    assert (safe.status == 0).all()
    for i in range(N):
        d_free = np.hypot(*(free.trajectory(i).X[:, :2] - c[i]).T) - R_OBS
        d_safe = np.hypot(*(safe.trajectory(i).X[:, :2] - c[i]).T) - R_OBS
        assert d_free.min() < 0.25  # without the filter the footprint hits the disc
        # with it, every tick keeps the footprint and most of the margin (the disc is
        # rasterised at 5 cm: the filter sees the blocked cells' centres, less a diagonal)
        assert d_safe.min() > 0.25 + p.margin - 0.05
    # the detour costs time and, through the trigger, messages
    assert (safe.T > free.T).all() and safe.updates.sum() > free.updates.sum()
    # a stage-free run with the filter applied other commands than it held
    with pytest.raises(ValidationError, match="onboard filter"):
        safe.trajectory(0).dense()


def test_without_avoidance_the_engine_is_unchanged():
    _, X0, W, _ = _world()
    a = etnav.simulate(X0, goal=W)
    b = etnav.simulate(X0, goal=W, radius=0.3)  # radius alone: no filter
    for f in ("T", "s", "m_h", "final", "updates"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert a.avoidance is None


@pytest.mark.parametrize(("kw", "needle"), [
    (dict(avoidance=SafetyFilter()), "world"),
    (dict(world="map.yaml", avoidance=SafetyFilter()), "OccupancyGrid"),
    (dict(world=True), "SafetyFilter"),
    (dict(radius=0.0), "radius"),
    (dict(radius=float("nan")), "radius"),
    (dict(trigger=etnav.Continuous()), "sampled trigger"),
])
def test_bad_avoidance_input_names_the_field(kw, needle):
    g, X0, W, _ = _world()
    kw = dict(kw)
    if kw.get("world") is True:
        kw["world"] = g
    elif "radius" in kw or "trigger" in kw:
        kw.update(world=g, avoidance=SafetyFilter())
    with pytest.raises(ValidationError, match=needle):
        etnav.simulate(X0, goal=W, **kw)


def test_a_start_on_an_obstacle_is_refused_naming_the_run():
    g, X0, W, c = _world()
    X0 = X0.copy()
    X0[3, :2] = c[3]
    with pytest.raises(ValidationError, match=r"x0\[3\].*radius = 0.25 m"):
        etnav.simulate(X0, goal=W, world=g, avoidance=SafetyFilter())


def test_one_rate_for_every_run():
    g, X0, W, _ = _world()
    with pytest.raises(ValidationError, match="one rate"):
        etnav.simulate(X0, goal=W, world=g, avoidance=SafetyFilter(),
                       trigger=etnav.Periodic(rate_hz=np.linspace(5, 10, N)))


def test_an_obstacle_across_the_way_stalls_with_a_message_that_says_why():
    """A filter is not a planner: a disc straight across the way can hold the robot up;
    the run then says that the filter did and points to the planner."""
    g = rasterize(empty_grid((-6.0, -4.0, 2.0, 4.0), 0.05),
                  [obstacle({"kind": "circle", "center": [-2.5, 0.1], "radius": 0.6})])
    r = etnav.simulate([-5.0, 0.3, 0.2], world=g, avoidance=SafetyFilter())
    assert r.status[0] == etnav.Status.STALLED
    assert "onboard filter held up the robot" in r.messages[0]
    assert "plan_path" in r.messages[0] and r.avoidance.deadlocks[0] > 0


@settings(max_examples=30, deadline=None, derandomize=True)
@given(cy=st.floats(-0.8, 0.8), rad=st.floats(0.2, 0.7), th0=st.floats(-1.0, 1.0),
       margin=st.floats(0.02, 0.15))
def test_no_tick_brings_the_footprint_onto_a_disc(cy, rad, th0, margin):
    """Random discs across or beside the way, random headings and margins: at every tick
    the footprint keeps ``margin`` from the disc, less the map's cell diagonal (the
    filter sees the blocked cells' centres) and 2 cm for the sampled barrier."""
    res = 0.05
    g = rasterize(empty_grid((-1.0, -3.0, 7.0, 3.0), res),
                  [obstacle({"kind": "circle", "center": [2.5, cy], "radius": rad})])
    p = SafetyFilter(margin=margin)
    r = etnav.simulate([0.0, 0.0, th0], goal=[5.0, 0.0], world=g, avoidance=p, radius=0.25,
                       record=True, t_max=60.0)
    X = r.trajectory(0).X
    gap = np.hypot(X[:, 0] - 2.5, X[:, 1] - cy) - rad - 0.25
    assert gap.min() >= margin - res * np.sqrt(2.0) - 0.02
    assert r.avoidance.min_obstacle[0] >= 0.25 + margin - res * np.sqrt(2.0) - 0.02
