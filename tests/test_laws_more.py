"""The built-in laws beside (5): ``aicardi``, ``move-to-point``, ``turn-then-go``.

Each compiled rule (called through the engine's dispatch by id) equals its NumPy
mirror; the bounds hold; ``aicardi`` follows its closed-form solution and its ``V``
decreases; ``W`` is the time derivative of ``V`` along exact arcs; every law converges
from the paper's conditions in both engines; the fleet engine on a perfect network gives
``simulate``'s bits; scenarios and the CLI pick the laws by name.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

import etnav
from etnav import registry
from etnav.cli import main
from etnav.engine import step
from etnav.errors import ValidationError
from etnav.fleet.missions import Mission
from etnav.fleet.scenario import parse_scenario
from etnav.fleet.simulate import simulate_fleet
from etnav.laws import Aicardi, Law, MoveToPoint, TurnThenGo
from etnav.laws.efimov_math import heading_error, lyapunov_V
from etnav.laws.turn_then_go import go_gain
from etnav.model.unicycle import arc_step

# the laws' NumPy mirrors against the engines
# (docs/developer.md, "Same bits across machines")
pytestmark = pytest.mark.numerics


@numba.njit
def _dispatch(law_id, lp, x, y, th, e, u1max, u2max, u1r, u2r):  # pragma: no cover
    """The engine's path: builtin_control and builtin_W by id, as step.decision calls them."""
    c, s = math.cos(th), math.sin(th)
    r2 = x * x + y * y
    u1, u2 = step.builtin_control(law_id, lp, x, y, th, c, s, e, r2, u1max, u2max)
    w_own = step.builtin_W(law_id, lp, x, y, th, c, s, e, r2, u1, u2)
    w_any = step.builtin_W(law_id, lp, x, y, th, c, s, e, r2, u1r, u2r)
    return u1, u2, w_own, w_any


def _make(name: str, a: float, b: float, g: float) -> Law:
    if name == "aicardi":
        return Aicardi(ke=a, ka=b, gamma=g)
    if name == "move-to-point":
        return MoveToPoint(kv=a, kh=b, gamma=g)
    return TurnThenGo(e_go=min(a, math.pi), kh=b, gamma=g)


NAMES = ["aicardi", "move-to-point", "turn-then-go"]
_coord = st.floats(-30, 30, allow_nan=False).filter(lambda v: abs(v) > 1e-6)
_pos = st.floats(0.05, 10.0)


# --- compiled == NumPy mirror, bounds ----------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
@given(x=_coord, y=_coord, th=st.floats(-7, 7), a=_pos, b=_pos, g=_pos,
       u1max=st.floats(0.1, 2.0), u2max=st.floats(0.1, 3.0),
       u1r=st.floats(-2, 2), u2r=st.floats(-3, 3))
def test_compiled_rule_equals_numpy_mirror_and_is_bounded(
        name: str, x: float, y: float, th: float, a: float, b: float, g: float, u1max: float,
        u2max: float, u1r: float, u2r: float) -> None:
    law = _make(name, a, b, g)
    lp = np.array([float(v) for v in law.params()])
    X = np.array([x, y, th])
    e = float(heading_error(X))
    u1, u2, w_own, w_any = _dispatch(law.law_id, lp, x, y, th, e, u1max, u2max, u1r, u2r)
    U = law.mirror(X, u1max, u2max)
    assert abs(u1 - U[0]) <= 1e-13 * u1max and abs(u2 - U[1]) <= 1e-13 * u2max
    assert abs(u1) <= u1max and abs(u2) <= u2max
    if name != "aicardi":  # no reversing
        assert u1 >= 0.0
    # the class's rules are the dispatched ones
    assert type(law).control(lp, x, y, th, math.cos(th), math.sin(th), e, x * x + y * y,
                             u1max, u2max) == (u1, u2)
    for w, uu in ((w_own, (u1, u2)), (w_any, (u1r, u2r))):
        wm = float(law.W(X, np.array(uu)))
        assert abs(w - wm) <= 1e-12 * (1.0 + abs(wm))


@given(x=_coord, y=_coord, th=st.floats(-7, 7), g=_pos, u1=st.floats(-2, 2),
       u2=st.floats(-3, 3))
def test_aicardi_W_is_exactly_half_the_paper_W(x: float, y: float, th: float, g: float,
                                               u1: float, u2: float) -> None:
    # the event trigger compares W(held) with alpha W(fresh): an exact halving decides
    # the same, so aicardi's own V and the paper's V give the same sends
    e = float(heading_error(np.array([x, y, th])))
    lp_a = np.array([1.0, 1.0, g])
    lp_e = np.array([2.0, 1.5, 0.25, g])
    wa = _dispatch(step.AICARDI, lp_a, x, y, th, e, 0.5, 1.65, u1, u2)[3]
    we = _dispatch(step.EFIMOV, lp_e, x, y, th, e, 0.5, 1.65, u1, u2)[3]
    assert wa == 0.5 * we
    for law_id in (step.MOVE_TO_POINT, step.TURN_THEN_GO):  # the paper's W itself
        assert _dispatch(law_id, lp_a, x, y, th, e, 0.5, 1.65, u1, u2)[3] == we


@pytest.mark.parametrize("name", NAMES)
@given(r=st.floats(0.5, 5.0), phi=st.floats(-math.pi, math.pi), th=st.floats(-3.1, 3.1),
       u1=st.floats(-1, 1), u2=st.floats(-2, 2))
def test_W_is_the_time_derivative_of_V_along_exact_arcs(name: str, r: float, phi: float,
                                                        th: float, u1: float, u2: float) -> None:
    law = _make(name, 1.0, 1.5, 2.0)
    X = np.array([r * math.cos(phi), r * math.sin(phi), th])
    if abs(float(heading_error(X))) > 3.0:  # V has a kink where e wraps at +-pi
        return
    U = np.array([u1, u2])
    d = 1e-5
    Xp, Xm = arc_step(X, U, d), arc_step(X, U, -d)
    fd = (law.V(Xp) - law.V(Xm)) / (2 * d)
    assert abs(float(law.W(X, U)) - fd) <= 1e-6 * (1.0 + abs(fd))


# --- aicardi's closed form and Lyapunov decrease ----------------------------------------


@settings(max_examples=15, deadline=None)
@given(r0=st.floats(0.5, 2.4), a0=st.floats(-3.1, 3.1))
def test_aicardi_unsaturated_follows_its_closed_form_and_V_decreases(r0: float,
                                                                     a0: float) -> None:
    # ke r0 <= u1max and ka pi + ke / 2 <= u2max: the limits never bind, so
    # a(t) = a0 exp(-ka t) and ln(r0 / rho(t)) = ke int_0^t cos^2 a
    ke, ka = 0.2, 0.4
    law = Aicardi(ke=ke, ka=ka)
    X0 = etnav.initial_pose(r0, -a0)  # at (-r0, 0): theta_d = 0, e = theta = -a
    r = etnav.simulate(X0, controller=law, trigger=etnav.Continuous(), record=True)
    assert r.converged[0]
    tr = r.trajectory(0)
    a = -heading_error(tr.X)
    np.testing.assert_allclose(a, a0 * np.exp(-ka * tr.t), rtol=0, atol=1e-7)
    T = float(r.T[0])
    integral = quad(lambda t: math.cos(a0 * math.exp(-ka * t)) ** 2, 0.0, T,
                    epsabs=1e-12)[0]
    assert abs(math.log(r0 / 0.1) - ke * integral) <= 1e-6
    V = law.V(tr.X)
    assert (np.diff(V)[np.diff(tr.t) > 0] < 0).all()  # (the end point is recorded twice)
    Wn = law.W(tr.X, law.mirror(tr.X))
    rho = np.hypot(tr.X[:, 0], tr.X[:, 1])
    np.testing.assert_allclose(Wn, -ke * rho**2 * np.cos(a) ** 2 - ka * a**2, rtol=1e-12,
                               atol=1e-14)


@settings(max_examples=10, deadline=None)
@given(r0=st.floats(0.3, 6.0), a0=st.floats(-3.1, 3.1), ke=st.floats(0.2, 3.0),
       ka=st.floats(0.2, 3.0))
def test_aicardi_saturated_distance_never_increases(r0: float, a0: float, ke: float,
                                                    ka: float) -> None:
    # rho' = -|u1| |cos a| <= 0 whatever the limits do (V itself may grow then)
    r = etnav.simulate(etnav.initial_pose(r0, a0), controller=Aicardi(ke=ke, ka=ka),
                       trigger=etnav.Continuous(), record=True)
    rho = np.hypot(*r.trajectory(0).X[:, :2].T)
    assert (np.diff(rho) <= 1e-12 * rho[:-1]).all()
    assert r.converged[0]


# --- convergence -----------------------------------------------------------------------

_D, _A = np.meshgrid([0.5, 2.0, 5.0], np.deg2rad(np.arange(5.0, 180.0, 10.0)))
#: the paper's 54 conditions, mirrored (negative heading errors), and two exact U-turns
POSES = np.r_[etnav.initial_pose(_D.ravel(), _A.ravel()),
              etnav.initial_pose(_D.ravel(), -_A.ravel()),
              etnav.initial_pose(np.array([1.0, 3.0]), np.array([math.pi, -math.pi]))]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("trigger", [etnav.Periodic(), etnav.EventTriggered(),
                                     etnav.EventTriggered(tie="hold", alpha=0.5),
                                     etnav.Periodic(rate_hz=2.0)], ids=str)
def test_each_law_converges_from_every_condition_sampled(name: str, trigger: Any) -> None:
    r = etnav.simulate(POSES, controller=name, trigger=trigger)
    assert r.controller == name
    bad = np.flatnonzero(~r.converged)
    if name == "turn-then-go" and trigger.rate_hz == 2.0:
        # the one failure: at 2 Hz a turn sample (0.825 rad) is wider than the go band
        # (2 e_go = 0.7 rad); every failed run stalls and says so
        assert bad.size > 0
        assert all(r.status[i] == etnav.Status.STALLED and "jumps over the go band"
                   in r.messages[i] for i in bad)
        return
    assert bad.size == 0, [r.messages[i] for i in bad[:3]]
    assert (r.updates >= 1).all() and np.isfinite(r.T).all()


@pytest.mark.parametrize("name", NAMES)
def test_each_law_converges_in_the_continuous_engine(name: str) -> None:
    X = POSES[::4]
    r = etnav.simulate(X, controller=name, trigger=etnav.Continuous())
    assert r.converged.all(), [m for m in r.messages if not m.startswith("converged")]
    # a fast sampled run approaches the continuous one
    p = etnav.simulate(X, controller=name, trigger=etnav.Periodic(rate_hz=100.0))
    np.testing.assert_allclose(p.T, r.T, rtol=0.02, atol=0.02)


def test_move_to_point_without_reversing_is_global_from_random_poses() -> None:
    # kh > kv and kv < u2max (the docstring's argument): from any pose, forwards only
    rng = np.random.default_rng(11)
    n = 400
    r0 = rng.uniform(0.2, 8.0, n)
    phi = rng.uniform(-math.pi, math.pi, n)
    X = np.c_[r0 * np.cos(phi), r0 * np.sin(phi), rng.uniform(-math.pi, math.pi, n)]
    res = etnav.simulate(X, controller=MoveToPoint(), trigger=etnav.Periodic(rate_hz=20.0),
                         record=True)
    assert res.converged.all()
    assert all((res.trajectory(i).U[:, 0] >= 0).all() for i in range(0, n, 37))


def test_turn_then_go_never_turns_in_place_again_once_driving() -> None:
    # the speed cap k_go rho keeps |e| decreasing in the go band (no chattering)
    X = POSES[::3]
    res = etnav.simulate(X, controller=TurnThenGo(), trigger=etnav.Periodic(rate_hz=50.0),
                         record=True)
    assert res.converged.all()
    for i in range(len(X)):
        go = res.trajectory(i).U[:, 0] > 0
        first = int(np.argmax(go))
        assert go[first:].all()
    assert go_gain(0.35, 4.7) == pytest.approx(1.645 / (2 * math.sin(0.35)))


def test_turn_then_go_skipping_the_go_band_stalls_with_its_likely_cause() -> None:
    # 1 Hz: a turn sample (1.65 rad) is wider than the go band (0.7 rad)
    r = etnav.simulate(etnav.initial_pose(2.0, 0.5), controller="turn-then-go",
                       trigger=etnav.Periodic(rate_hz=1.0))
    assert r.status[0] == etnav.Status.STALLED
    assert "jumps over the go band" in r.messages[0]
    ok = etnav.simulate(etnav.initial_pose(2.0, 0.5), controller=TurnThenGo(e_go=0.9),
                        trigger=etnav.Periodic(rate_hz=1.0))
    assert ok.converged[0]


# --- fleet, scenario, event trigger's gamma ----------------------------------------------


@pytest.mark.parametrize("law", [Aicardi(ke=np.linspace(0.5, 2.0, 40)), MoveToPoint(),
                                 TurnThenGo(e_go=np.linspace(0.2, 1.0, 40))], ids=str)
def test_fleet_on_a_perfect_network_equals_simulate_bit_for_bit(law: Law) -> None:
    rng = np.random.default_rng(5)
    n = 40
    X0 = np.c_[rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-np.pi, np.pi, n)]
    W = np.c_[rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)]
    trig = etnav.EventTriggered(alpha=0.7)
    fr = simulate_fleet(X0, [Mission(w) for w in W], controller=law, trigger=trig)
    r = etnav.simulate(X0 - np.c_[W, np.zeros(n)], controller=law, trigger=trig)
    assert r.converged.all() and fr.completed.all()
    np.testing.assert_array_equal(fr.T, r.T)
    np.testing.assert_array_equal(fr.s, r.s)
    np.testing.assert_array_equal(fr.leg_m_h[:, 0], r.m_h)
    np.testing.assert_array_equal(fr.updates, r.updates)
    np.testing.assert_array_equal(fr.final, r.final + np.c_[W, np.zeros(n)])


def test_scenario_with_an_aicardi_controller_runs_in_the_fleet() -> None:
    data = {"name": "aicardi3", "controller": {"kind": "aicardi", "ke": 0.5, "ka": 1.5},
            "trigger": {"kind": "event", "alpha": 0.8},
            "robots": [{"pose": [0.0, 0.0, 0.0], "waypoints": [[2.0, 1.0], [0.0, 3.0]]},
                       {"pose": [4.0, 0.0, 3.0], "waypoints": [[1.0, -1.0]]},
                       {"pose": [-1.0, 2.0, -1.0], "waypoints": [[-3.0, -2.0]]}]}
    sc = parse_scenario(data)
    assert sc.controller == Aicardi(ke=0.5, ka=1.5)
    fr = sc.run()
    assert fr.completed.all()
    # a one-leg robot: the same bits as simulate() from the relative pose
    r = etnav.simulate(np.array([3.0, 1.0, 3.0]), controller=Aicardi(ke=0.5, ka=1.5),
                       trigger=etnav.EventTriggered(alpha=0.8))
    assert fr.T[1] == r.T[0] and fr.updates[1] == r.updates[0]
    with pytest.raises(ValidationError, match="ke"):
        parse_scenario({**data, "controller": {"kind": "aicardi", "ke": -1.0}})


@pytest.mark.parametrize("name", NAMES)
def test_event_trigger_gamma_sets_the_v_weight(name: str) -> None:
    X = POSES[:6]
    a = etnav.simulate(X, controller=name, trigger=etnav.EventTriggered(gamma=3.0),
                       record=True)
    assert a.trajectory(0).gamma == 3.0
    law = registry.get_law(name, gamma=3.0)
    b = etnav.simulate(X, controller=law, trigger=etnav.Periodic(), record=True)
    assert b.trajectory(0).gamma == 3.0
    assert law.has_W and law.own_V == (name == "aicardi")
    # the borrowed V is the paper's; aicardi's own is half of it (a^2 = e^2)
    np.testing.assert_array_equal(law.V(X), (0.5 if law.own_V else 1.0) * lyapunov_V(X, 3.0))


# --- parameters, registry, CLI ---------------------------------------------------------


@pytest.mark.parametrize("cls, field, bad", [
    (Aicardi, "ke", 0.0), (Aicardi, "ka", -1.0), (Aicardi, "gamma", math.inf),
    (MoveToPoint, "kv", math.nan), (MoveToPoint, "kh", 0.0),
    (TurnThenGo, "e_go", 0.0), (TurnThenGo, "e_go", 3.2), (TurnThenGo, "kh", -2.0),
])
def test_parameters_are_validated(cls: type, field: str, bad: float) -> None:
    with pytest.raises(ValidationError, match=field) as exc:
        cls(**{field: bad})
    assert exc.value.field == field
    assert TurnThenGo(e_go=math.pi).e_go == math.pi  # (0, pi]: pi itself is allowed


def test_registry_names_and_parameters() -> None:
    assert {"efimov", "aicardi", "move-to-point", "turn-then-go"} <= set(registry.laws())
    assert registry.law_parameters("aicardi") == ("ke", "ka", "gamma")
    assert registry.law_parameters("move-to-point") == ("kv", "kh", "gamma")
    assert registry.law_parameters("turn-then-go") == ("e_go", "kh", "gamma")
    assert registry.get_law("move-to-point", kv=1.5, kh=2.0) == MoveToPoint(kv=1.5, kh=2.0)
    with pytest.raises(ValidationError, match="parameters"):
        registry.get_law("aicardi", kv=1.0)


def test_cli_simulate_runs_aicardi_with_its_parameters(capsys: Any) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--controller", "aicardi", "--param", "ke=0.5", "--param",
              "ka=1.5", "--distance", "2", "--heading", "90", "--json"])
    out, err = capsys.readouterr()
    assert exc.value.code == 0, err
    got = json.loads(out)
    ref = etnav.simulate(etnav.initial_pose(2.0, math.pi / 2), controller=Aicardi(0.5, 1.5))
    assert got["controller"] == "aicardi" and got["converged"] is True
    assert got["T"] == ref.T[0] and got["updates"] == ref.updates[0]
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--controller", "turn-then-go", "--param", "e_go=4"])
    assert exc.value.code == 2
    assert "e_go" in capsys.readouterr().err
