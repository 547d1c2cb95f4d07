"""The triggers beyond periodic and (9): ``relative`` (Tabuada), ``dynamic`` (Girard) and
the ``deadband`` wrapper; the event trigger's ``tie`` from the CLI, CSV and TOML.

Each compiled rule is checked against a slow pure-Python closed loop (the exact arcs and
crossing of tests/reference.py, the trigger written from its formula), on several poses;
then the limits that define them (deadband 0 is its inner trigger, sigma -> 0 sends at
every tick, theta -> inf is strict (9)), their names in every front door, the fleet engine
bit for bit, and their validation."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import reference as ref
from hypothesis import given, settings
from hypothesis import strategies as st
from toy_trigger import EveryKth

import etnav
from etnav import registry
from etnav.cli import main
from etnav.engine import trigger_rules
from etnav.errors import ValidationError
from etnav.fleet.missions import Mission
from etnav.fleet.scenario import load_scenario
from etnav.fleet.simulate import simulate_fleet
from etnav.laws import Efimov
from etnav.triggers import Deadband, Dynamic, Relative, make_trigger, params_matrix

H = 0.2
GAINS = (2.0, 1.5, 0.25)  # k1, k2, eta: etnav.Gains()
#: small initial heading errors: the robot drives off at once (the position-only relative
#: trigger needs motion to see anything)
POSES_AHEAD = etnav.initial_pose(np.array([0.6, 2.0, 5.0, 3.0]),
                                 np.array([0.2, -0.5, 0.3, -0.1]))
POSES = etnav.initial_pose(np.array([0.6, 1.5, 3.0, 2.0, 4.0, 1.0]),
                           np.array([0.2, -1.0, 0.5, 2.0, -0.3, 1.2]))
#: the paper's 54 conditions (0.5, 2, 5 m x 5..175 deg)
PAPER = etnav.initial_pose(np.repeat([0.5, 2.0, 5.0], 18),
                           np.tile(np.radians(np.arange(5.0, 180.0, 10.0)), 3))

Rule = Callable[..., bool]


def slow_loop(x: float, y: float, th: float, decide: Rule, *, gamma: float = 1.0,
              h: float = H, eps: float = 0.1, t_max: float = 60.0) -> dict[str, Any]:
    """One sampled run of (1), (5) in plain Python floats; ``decide(t, t_last, x, y, th,
    xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn, state)`` with ``state`` a dict it may write.
    The first tick sends without asking, as in the engines."""
    k1, k2, eta = GAINS
    u1h = u2h = 0.0
    xl = yl = thl = t_last = math.nan
    sent: list[bool] = []
    state: dict[str, Any] = {}
    s = 0.0
    k = 0
    T = 0.0
    while k * h < t_max - 1e-9 * h:
        t = k * h
        u1n, u2n = ref.control(x, y, th, k1, k2, eta, 0.5, 1.65)
        if k == 0:
            send = True
        else:
            Wh = ref.lyap_W(x, y, th, u1h, u2h, gamma)
            Wn = ref.lyap_W(x, y, th, u1n, u2n, gamma)
            send = bool(decide(t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn,
                               state))
        sent.append(send)
        if send:
            u1h, u2h, xl, yl, thl, t_last = u1n, u2n, x, y, th, t
        tau = ref.first_entry(x, y, th, u1h, u2h, h, eps)
        span = h if tau is None else tau
        s += abs(u1h) * span
        x, y, th = ref.arc(x, y, th, u1h, u2h, span)
        k += 1
        if tau is not None:
            T = (k - 1) * h + tau
            break
        T = k * h
    return {"T": T, "s": s, "sent": sent, "final": (x, y), "converged": tau is not None}


# --- the rules, from their formulas -------------------------------------------------------


def relative_py(sigma: float, w: float = 0.0) -> Rule:
    def decide(t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn, state):
        err = math.hypot(x - xl, y - yl, math.sqrt(w) * ref.wrap(th - thl))
        return err >= sigma * math.hypot(x, y)
    return decide


def event_py(alpha: float, tie: str = "send") -> Rule:
    def decide(t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn, state):
        return Wh > alpha * Wn if tie == "hold" else Wh >= alpha * Wn
    return decide


def dynamic_py(alpha: float, lam: float, theta: float, eta0: float) -> Rule:
    """Girard's rule as docs/triggers.md states it: test ``eta + theta g < 0``, then
    integrate ``eta' = -lam eta + g`` exactly over the coming sample with the margin ``g``
    of the command applied over it, clamped at 0."""
    decay = math.exp(-lam * H)

    def decide(t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn, state):
        eta = state.get("eta", eta0)
        g = alpha * Wn - Wh
        send = eta + theta * g < 0.0
        if send:
            g = alpha * Wn - Wn  # the fresh command is now the held one
        state["eta"] = max(0.0, decay * eta + (1.0 - decay) / lam * g)
        return send
    return decide


def deadband_py(inner: Rule, du1: float, du2: float) -> Rule:
    def decide(t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn, state):
        send = inner(t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn, state)
        return send and not (abs(u1n - u1h) <= du1 and abs(u2n - u2h) <= du2)
    return decide


def every_kth_py(kk: int) -> Rule:
    def decide(t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn, state):
        state["n"] = state.get("n", 0) + 1
        if state["n"] >= kk:
            state["n"] = 0
            return True
        return False
    return decide


def check_against_loop(trigger: Any, rule: Callable[[], Rule], poses: np.ndarray,
                       gamma: float = 1.0) -> etnav.SimulationResult:
    res = etnav.simulate(poses, controller=Efimov(gamma=gamma), trigger=trigger, record=True)
    for i in range(len(poses)):
        r = slow_loop(*poses[i], rule(), gamma=gamma)
        assert res.converged[i] == r["converged"]
        assert res.trajectory(i).sent.tolist() == r["sent"], i
        assert res.updates[i] == sum(r["sent"])
        assert abs(res.T[i] - r["T"]) <= 1e-9
        assert abs(res.s[i] - r["s"]) <= 1e-9
        np.testing.assert_allclose(res.final[i, :2], r["final"], atol=1e-9)
    return res


# --- relative --------------------------------------------------------------------------


@pytest.mark.parametrize("sigma", [0.05, 0.1])
def test_relative_position_part_matches_slow_loop(sigma: float) -> None:
    res = check_against_loop(Relative(sigma=sigma), lambda: relative_py(sigma), POSES_AHEAD)
    assert res.converged.all()
    assert res.updates.sum() < res.n_ticks.sum()  # it does save messages


def test_relative_with_heading_weight_matches_slow_loop() -> None:
    res = check_against_loop(Relative(sigma=0.2, heading_weight=1.0),
                             lambda: relative_py(0.2, 1.0), POSES)
    assert res.converged.all()


def test_relative_sigma_to_zero_sends_every_tick() -> None:
    res = etnav.simulate(POSES, trigger=Relative(sigma=1e-6, heading_weight=1.0))
    np.testing.assert_array_equal(res.updates, res.n_ticks)
    per = etnav.simulate(POSES, trigger=etnav.Periodic())  # and so it is the periodic loop
    np.testing.assert_array_equal(res.T, per.T)
    np.testing.assert_array_equal(res.final, per.final)
    more = etnav.simulate(POSES, trigger=Relative(sigma=0.5, heading_weight=1.0))
    assert (more.updates < res.updates).all()


def test_relative_position_only_cannot_see_a_turn_in_place() -> None:
    # at 90 deg the law turns on the spot (u1 ~ 0): the position never moves, the rule
    # never fires, and the run stalls on its first command (docs/triggers.md)
    res = etnav.simulate(etnav.initial_pose(2.0, math.pi / 2), trigger=Relative(sigma=0.1))
    assert res.status[0] == etnav.Status.STALLED and res.updates[0] == 1
    ok = etnav.simulate(etnav.initial_pose(2.0, math.pi / 2),
                        trigger=Relative(sigma=0.1, heading_weight=1.0))
    assert ok.converged[0] and ok.updates[0] > 1


# --- dynamic ---------------------------------------------------------------------------


@pytest.mark.parametrize("alpha, lam, theta, eta0", [
    (0.8, 2.0, 0.5, 0.1),
    (1.0, 1.0, 1.0, 0.0),
    (0.5, 5.0, 0.01, 0.3),  # theta < (exp(lam h) - 1) / lam: the clamp at 0 acts
])
def test_dynamic_matches_slow_loop(alpha: float, lam: float, theta: float, eta0: float) -> None:
    trig = Dynamic(alpha=alpha, lam=lam, theta=theta, eta0=eta0)
    res = check_against_loop(trig, lambda: dynamic_py(alpha, lam, theta, eta0), POSES,
                             gamma=2.0)
    assert res.converged.all()


@pytest.mark.parametrize("alpha", [0.3, 0.7, 1.0])
def test_dynamic_theta_to_infinity_is_strict_9(alpha: float) -> None:
    for eta0 in (0.0, 5.0):
        dyn = etnav.simulate(PAPER, trigger=Dynamic(alpha=alpha, theta=1e300, eta0=eta0),
                             record=True)
        ev = etnav.simulate(PAPER, trigger=etnav.EventTriggered(alpha=alpha, tie="hold"),
                            record=True)
        np.testing.assert_array_equal(dyn.updates, ev.updates)
        np.testing.assert_array_equal(dyn.T, ev.T)
        for i in range(len(PAPER)):
            assert np.array_equal(dyn.trajectory(i).sent, ev.trajectory(i).sent)


@settings(max_examples=300, deadline=None)
@given(st.floats(0.01, 1.0), st.floats(0.01, 50.0), st.floats(1e-3, 1e3),
       st.floats(0.0, 10.0), st.floats(-20.0, 0.0), st.floats(-20.0, 20.0))
def test_dynamic_never_fires_where_strict_9_holds(alpha, lam, theta, eta, Wn, Wh) -> None:
    """One tick of the compiled rule: it fires only where strict (9) fires (``g < 0``),
    and ``eta`` stays >= 0."""
    tp = params_matrix(Dynamic(alpha=alpha, lam=lam, theta=theta), 1)[0]
    ts = np.array([eta])
    send = trigger_rules.decide_dynamic(tp, ts, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0,
                                        0.1, 0.1, 0.2, 0.2, Wh, Wn)
    g = alpha * Wn - Wh
    if g >= 0.0:
        assert not send
    assert send == (eta + theta * g < 0.0)
    assert ts[0] >= 0.0
    a = math.exp(-lam * H)
    gh = (alpha - 1.0) * Wn if send else g
    assert ts[0] == pytest.approx(max(0.0, a * eta + (1.0 - a) / lam * gh), rel=1e-12,
                                  abs=1e-300)


def test_dynamic_diverges_from_strict_9_only_by_holding() -> None:
    """From the same start both runs are the same up to the first tick where they differ;
    there the event trigger sends and the dynamic one holds, never the other way."""
    for kw in ({}, {"lam": 0.2, "theta": 5.0}, {"eta0": 1.0}):
        dyn = etnav.simulate(PAPER, trigger=Dynamic(alpha=0.7, **kw), record=True)
        ev = etnav.simulate(PAPER, trigger=etnav.EventTriggered(alpha=0.7, tie="hold"),
                            record=True)
        assert dyn.converged.all() and ev.converged.all()
        n_diff = 0
        for i in range(len(PAPER)):
            a, b = dyn.trajectory(i).sent, ev.trajectory(i).sent
            m = min(len(a), len(b))
            d = np.flatnonzero(a[:m] != b[:m])
            if d.size:
                n_diff += 1
                assert b[d[0]] and not a[d[0]]
        assert n_diff > 0  # the rule does change something


# --- deadband --------------------------------------------------------------------------


@pytest.mark.parametrize("inner", [etnav.EventTriggered(), etnav.EventTriggered(tie="hold"),
                                   etnav.EventTriggered(alpha=0.6, gamma=3.0),
                                   etnav.Periodic(rate_hz=2.0), Dynamic(alpha=0.8)])
def test_deadband_zero_is_its_inner_trigger(inner: Any) -> None:
    a = etnav.simulate(PAPER, trigger=Deadband(inner=inner, du1=0.0, du2=0.0), record=True)
    b = etnav.simulate(PAPER, trigger=inner, record=True)
    for x, y in ((a.T, b.T), (a.s, b.s), (a.final, b.final), (a.updates, b.updates),
                 (a.m_h, b.m_h)):
        np.testing.assert_array_equal(x, y)
    assert a.trigger == "deadband"


@pytest.mark.parametrize("inner, rule, saves", [
    # (9) with alpha < 1 re-sends only on large changes: the band changes nothing here
    (etnav.EventTriggered(alpha=0.95, tie="hold"), lambda: event_py(0.95, "hold"), False),
    (etnav.EventTriggered(), lambda: event_py(1.0), True),
    (etnav.Periodic(), lambda: (lambda *a: True), True),
    (Relative(sigma=0.2, heading_weight=1.0), lambda: relative_py(0.2, 1.0), True),
    (Dynamic(lam=2.0), lambda: dynamic_py(1.0, 2.0, 1.0, 0.0), True),
])
def test_deadband_matches_slow_loop(inner: Any, rule: Callable[[], Rule], saves: bool) -> None:
    du1, du2 = 2e-3, 2e-2
    res = check_against_loop(Deadband(inner=inner, du1=du1, du2=du2),
                             lambda: deadband_py(rule(), du1, du2), POSES)
    plain = etnav.simulate(POSES, trigger=inner)
    assert (res.updates.sum() < plain.updates.sum()) == saves


def test_deadband_suppresses_every_change_within_the_band() -> None:
    # |du1| <= 2 u1max and |du2| <= 2 u2max always: everything after the first send goes
    res = etnav.simulate(POSES, trigger=Deadband(inner=etnav.Periodic(), du1=1.0, du2=3.3),
                         t_max=5.0, record=True)
    assert (res.updates == 1).all()
    # and each send that goes through changes the command by more than the band
    res = etnav.simulate(POSES, trigger=Deadband(inner=etnav.Periodic(), du1=0.01, du2=0.1),
                         record=True)
    for i in range(len(POSES)):
        tr = res.trajectory(i)
        U = tr.U[tr.sent]
        jump = np.abs(np.diff(U, axis=0))
        assert ((jump[:, 0] > 0.01) | (jump[:, 1] > 0.1)).all()


def test_deadband_around_a_user_rule() -> None:
    """A user inner rule runs through the compiled wrapper (its state row included)."""
    res = check_against_loop(Deadband(inner=EveryKth(k=2.0), du1=2e-3, du2=2e-2),
                             lambda: deadband_py(every_kth_py(2), 2e-3, 2e-2), POSES[:3])
    assert res.trigger == "deadband"


def test_deadband_by_name_reaches_the_inner_parameters() -> None:
    d = registry.get_trigger("deadband", inner="event", alpha=0.5, tie="hold", gamma=2.0,
                             du1=1e-3)
    assert d == Deadband(inner=etnav.EventTriggered(alpha=0.5, tie="hold", gamma=2.0),
                         du1=1e-3)
    assert d.rate_hz == 5.0 and d.v_weight() == 2.0 and d.needs_W
    assert Deadband(inner="relative").inner == Relative()
    assert not Deadband(inner="relative").needs_W
    assert make_trigger("deadband", inner="dynamic", lam=2.0, sigma=None) == \
        Deadband(inner=Dynamic(lam=2.0))
    assert Deadband(inner=Dynamic()).state_size == 1
    for bad, field in (({"inner": "periodic", "alpha": 0.5}, "alpha"),
                       ({"inner": "deadband"}, "inner"), ({"inner": "nope"}, "inner"),
                       ({"inner": etnav.Periodic(), "rate_hz": 2.0}, "rate_hz")):
        with pytest.raises(ValidationError) as e:
            registry.get_trigger("deadband", **bad)
        assert e.value.field == field
    with pytest.raises(ValidationError) as e:
        Deadband(inner=Deadband())
    assert e.value.field == "inner"


# --- every front door -------------------------------------------------------------------


@pytest.mark.parametrize("name, cls", [("relative", Relative), ("dynamic", Dynamic),
                                       ("deadband", Deadband)])
def test_by_name_in_python(name: str, cls: type) -> None:
    assert name in registry.triggers()
    a = etnav.simulate(POSES_AHEAD, trigger=name)
    b = etnav.simulate(POSES_AHEAD, trigger=cls())
    assert a.trigger == name
    np.testing.assert_array_equal(a.T, b.T)
    np.testing.assert_array_equal(a.updates, b.updates)


@pytest.mark.parametrize("trigger", [
    Relative(sigma=0.2, heading_weight=1.0),
    Dynamic(alpha=0.8, lam=2.0, theta=0.5, eta0=0.2),
    Deadband(inner=etnav.EventTriggered(alpha=0.9, tie="hold"), du1=1e-3, du2=1e-2),
    Deadband(inner=Dynamic(), du1=1e-4),
])
def test_fleet_on_a_perfect_network_equals_simulate_bit_for_bit(trigger: Any) -> None:
    rng = np.random.default_rng(11)
    n = 30
    X0 = np.c_[rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(-np.pi, np.pi, n)]
    W = np.c_[rng.uniform(-4, 4, n), rng.uniform(-4, 4, n)]
    fr = simulate_fleet(X0, [Mission(w) for w in W], trigger=trigger)
    r = etnav.simulate(X0 - np.c_[W, np.zeros(n)], trigger=trigger)
    assert (fr.status == r.status).all() and r.converged.sum() >= n // 2
    for a, b in ((fr.T, r.T), (fr.s, r.s), (fr.leg_m_h[:, 0], r.m_h), (fr.updates, r.updates),
                 (fr.final, r.final + np.c_[W, np.zeros(n)])):
        np.testing.assert_array_equal(a, b)


def _cli(argv: list[str], capsys: Any) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out, err = capsys.readouterr()
    return int(exc.value.code or 0), out, err


def test_cli_tie_option(capsys: Any) -> None:
    x0 = etnav.initial_pose(5.0, math.radians(45.0))
    for tie in ("send", "hold"):
        code, out, err = _cli(["simulate", "--distance", "5", "--heading", "45", "--json",
                               "--tie", tie], capsys)
        assert code == 0, err
        ref_ = etnav.simulate(x0, trigger=etnav.EventTriggered(tie=tie))
        assert json.loads(out)["updates"] == ref_.updates[0]
    assert etnav.simulate(x0, trigger=etnav.EventTriggered(tie="hold")).updates[0] < \
        etnav.simulate(x0).updates[0]
    for argv, named in ((["--tie", "hold", "--trigger", "periodic"], "--tie"),
                        (["--tie", "hold", "--trigger", "relative"], "--tie"),
                        (["--tie", "sometimes"], "--tie"),
                        (["--trigger", "deadband", "--tparam", "inner=periodic", "--tie",
                          "hold"], "tie")):
        code, out, err = _cli(["simulate", "--json", *argv], capsys)
        assert code == 2 and f"{named} = " in err, err


def test_cli_new_triggers_by_name(capsys: Any) -> None:
    x0 = etnav.initial_pose(2.0, math.radians(30.0))
    cases = [
        (["--trigger", "relative", "--tparam", "sigma=0.2,heading_weight=1"],
         Relative(sigma=0.2, heading_weight=1.0)),
        (["--trigger", "dynamic", "--alpha", "0.8", "--tparam", "lam=2", "--tparam",
          "theta=0.5"], Dynamic(alpha=0.8, lam=2.0, theta=0.5)),
        (["--trigger", "deadband", "--tparam", "inner=event,du1=1e-3", "--tie", "hold",
          "--alpha", "0.9", "--gamma", "2"],
         Deadband(inner=etnav.EventTriggered(alpha=0.9, gamma=2.0, tie="hold"), du1=1e-3)),
        (["--trigger", "deadband", "--tparam", "inner=relative,sigma=0.3,heading_weight=1"],
         Deadband(inner=Relative(sigma=0.3, heading_weight=1.0))),
    ]
    for argv, trig in cases:
        code, out, err = _cli(["simulate", "--distance", "2", "--heading", "30", "--json",
                               *argv], capsys)
        assert code == 0, err
        got = json.loads(out)
        r = etnav.simulate(x0, trigger=trig)
        assert got["trigger"] == trig.name
        assert got["updates"] == r.updates[0] and got["T"] == r.T[0]


def test_cli_cases_tie_and_inner_columns(tmp_path: Any, capsys: Any) -> None:
    p = tmp_path / "cases.csv"
    p.write_text("distance,heading,trigger,tie,inner,du1,alpha\n"
                 "5,45,event,hold,,,\n"
                 "5,45,event,send,,,0.9\n"
                 "5,45,deadband,hold,event,0.001,\n"
                 "5,45,periodic,hold,,,\n")
    code, out, _ = _cli(["simulate", "--cases", str(p)], capsys)
    rows = [json.loads(line) for line in out.splitlines()]
    x0 = etnav.initial_pose(5.0, math.radians(45.0))
    want = [etnav.EventTriggered(tie="hold"), etnav.EventTriggered(alpha=0.9),
            Deadband(inner=etnav.EventTriggered(tie="hold"), du1=1e-3)]
    for row, trig in zip(rows, want, strict=False):
        assert row["updates"] == etnav.simulate(x0, trigger=trig).updates[0]
    assert code == 1 and rows[3]["status"] == "invalid_input" and "tie" in rows[3]["message"]


def test_scenario_trigger_tables(tmp_path: Any) -> None:
    base = """
name = "t"
{trigger}
[[robots]]
pose = [0.0, 0.0, 0.5]
waypoints = [[3.0, 1.0]]
[[robots]]
pose = [1.0, 2.0, -2.0]
waypoints = [[-2.0, 0.0]]
"""
    cases = [
        ('[trigger]\nkind = "event"\ntie = "hold"\nalpha = 0.9',
         etnav.EventTriggered(alpha=0.9, tie="hold")),
        ('[trigger]\nkind = "deadband"\ninner = "event"\ntie = "hold"\ndu1 = 1e-3',
         Deadband(inner=etnav.EventTriggered(tie="hold"), du1=1e-3)),
        ('[trigger]\nkind = "relative"\nsigma = 0.2\nheading_weight = 1.0',
         Relative(sigma=0.2, heading_weight=1.0)),
        ('[trigger]\nkind = "dynamic"\nalpha = 0.8\nlam = [1.0, 2.0]\neta0 = 0.5',
         Dynamic(alpha=0.8, lam=np.array([1.0, 2.0]), eta0=0.5)),
    ]
    for i, (table, trig) in enumerate(cases):
        p = tmp_path / f"s{i}.toml"
        p.write_text(base.format(trigger=table))
        sc = load_scenario(p)
        assert sc.trigger == trig
        fr = sc.run()
        r = simulate_fleet(sc.x0, sc.missions, trigger=trig)
        np.testing.assert_array_equal(fr.updates, r.updates)
    p = tmp_path / "bad.toml"
    p.write_text(base.format(trigger='[trigger]\nkind = "deadband"\ninner = "periodic"\n'
                                     'alpha = 0.5'))
    with pytest.raises(ValidationError, match="alpha"):
        load_scenario(p)


# --- validation -----------------------------------------------------------------------


@pytest.mark.parametrize("cls, field, bad", [
    (Relative, "sigma", 0.0), (Relative, "sigma", -1.0), (Relative, "sigma", math.inf),
    (Relative, "heading_weight", -0.1), (Relative, "rate_hz", 0.0),
    (Dynamic, "alpha", 0.0), (Dynamic, "alpha", 1.5), (Dynamic, "lam", 0.0),
    (Dynamic, "theta", 0.0), (Dynamic, "theta", math.inf), (Dynamic, "eta0", -1e-9),
    (Dynamic, "rate_hz", -5.0), (Dynamic, "lam", "fast"),
    (Deadband, "du1", -1e-3), (Deadband, "du2", math.nan), (Deadband, "inner", 3.0),
    (Deadband, "inner", etnav.Continuous()),
])
def test_bad_parameters_name_the_field(cls: type, field: str, bad: Any) -> None:
    with pytest.raises(ValidationError) as e:
        cls(**{field: bad})
    assert e.value.field == field
    assert cls.__name__ in str(e.value)


def test_dynamic_per_run_lengths_must_agree() -> None:
    with pytest.raises(ValidationError) as e:
        etnav.simulate(np.tile([2.0, 0.0, 1.0], (2, 1)),
                       trigger=Dynamic(lam=np.ones(3), rate_hz=np.array([5.0, 10.0])))
    assert e.value.field == "lam.shape"
    with pytest.raises(ValidationError) as e:
        etnav.simulate(np.tile([2.0, 0.0, 1.0], (2, 1)), trigger=Dynamic(lam=np.ones(3)))
    assert e.value.field.startswith("lam")
