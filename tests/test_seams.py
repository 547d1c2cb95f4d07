"""The seams of issue 9: a control law and a stateful trigger from outside the package
(tests/toy_law.py, tests/toy_trigger.py) run in both engines at compiled speed and agree
with a slow Python loop; each law's compiled rule equals its NumPy mirror; the registry."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import reference as ref
from hypothesis import given
from hypothesis import strategies as st
from toy_law import SatP, satp_py
from toy_trigger import EveryKth

import etnav
from etnav import registry
from etnav.errors import ValidationError
from etnav.fleet.missions import Mission
from etnav.fleet.simulate import simulate_fleet
from etnav.laws import Efimov, Law
from etnav.laws.efimov_math import heading_error

# a law's NumPy mirror against the engines
# (docs/developer.md, "Same bits across machines")
pytestmark = pytest.mark.numerics


POSES = etnav.initial_pose(np.array([0.6, 1.5, 3.0, 2.0, 4.0, 1.0]),
                           np.array([0.2, -1.0, 0.5, 2.0, -0.3, 1.2]))


def slow_loop(x: float, y: float, th: float, law: Callable[..., tuple[float, float]],
              decide: Callable[[int, dict[str, Any]], bool], *, h: float = 0.2,
              eps: float = 0.1, t_max: float = 60.0) -> dict[str, Any]:
    """One sampled run in plain Python floats (exact arcs and crossing of
    tests/reference.py), with the law ``law(x, y, th, e)`` and the trigger
    ``decide(k, state)`` (``state`` a dict it may write)."""
    u1h = u2h = 0.0
    sent: list[bool] = []
    state: dict[str, Any] = {}
    s = 0.0
    k = 0
    T = 0.0
    while k * h < t_max - 1e-9 * h:
        u1n, u2n = law(x, y, th, ref.heading_error(x, y, th))
        send = k == 0 or decide(k, state)
        sent.append(send)
        if send:
            u1h, u2h = u1n, u2n
        tau = ref.first_entry(x, y, th, u1h, u2h, h, eps)
        span = h if tau is None else tau
        s += abs(u1h) * span
        x, y, th = ref.arc(x, y, th, u1h, u2h, span)
        k += 1
        if tau is not None:
            T = (k - 1) * h + tau
            break
        T = k * h
    return {"T": T, "s": s, "sent": sent, "final": (x, y, ref.wrap(th)), "updates": sum(sent)}


def _every_kth(kk: int) -> Callable[[int, dict[str, Any]], bool]:
    def decide(k: int, state: dict[str, Any]) -> bool:
        state["n"] = state.get("n", 0) + 1
        if state["n"] >= kk:
            state["n"] = 0
            return True
        return False
    return decide


def _check_against_loop(res: etnav.SimulationResult, i: int, r: dict[str, Any]) -> None:
    assert res.converged[i]
    assert res.trajectory(i).sent.tolist() == r["sent"]
    assert res.updates[i] == r["updates"]
    assert abs(res.T[i] - r["T"]) <= 1e-9
    assert abs(res.s[i] - r["s"]) <= 1e-9
    np.testing.assert_allclose(res.final[i, :2], r["final"][:2], atol=1e-9)


def test_toy_law_matches_slow_loop() -> None:
    law = SatP(kp=2.0, kh=3.0)
    res = etnav.simulate(POSES, controller=law, trigger=etnav.Periodic(), record=True)
    assert res.converged.all()
    for i in range(len(POSES)):
        r = slow_loop(*POSES[i], lambda x, y, th, e: satp_py(x, y, th, 2.0, 3.0, 0.5, 1.65, e),
                      lambda k, st_: True)
        _check_against_loop(res, i, r)
    # a different law: different runs than the paper's
    assert not np.array_equal(res.T, etnav.simulate(POSES, trigger=etnav.Periodic()).T)


def test_toy_trigger_counts_in_its_state_and_matches_slow_loop() -> None:
    res = etnav.simulate(POSES, trigger=EveryKth(k=3.0), record=True)
    assert res.trigger == "every-kth"
    g = etnav.Gains()

    def law(x: float, y: float, th: float, e: float) -> tuple[float, float]:
        return ref.control(x, y, th, g.k1, g.k2, g.eta, 0.5, 1.65)  # type: ignore[no-any-return]

    for i in range(len(POSES)):
        sent = res.trajectory(i).sent
        assert np.flatnonzero(sent).tolist() == list(range(0, len(sent), 3))
        r = slow_loop(*POSES[i], law, _every_kth(3))
        _check_against_loop(res, i, r)


def test_toy_law_and_trigger_together_with_per_run_params() -> None:
    kp = np.linspace(1.0, 3.0, len(POSES))
    res = etnav.simulate(POSES, controller=SatP(kp=kp), trigger=EveryKth(k=2.0), record=True)
    for i in range(len(POSES)):
        r = slow_loop(*POSES[i],
                      lambda x, y, th, e, i=i: satp_py(x, y, th, kp[i], 3.0, 0.5, 1.65, e),
                      _every_kth(2))
        _check_against_loop(res, i, r)


# each combination of user rules compiles the fleet kernel anew (~30 s): the default
# suite runs the toy law with the toy trigger (both seams at once), the rest are slow
@pytest.mark.parametrize("law, trigger", [
    (SatP(kp=np.linspace(1.0, 3.0, 40)), EveryKth(k=2.0, rate_hz=10.0)),
    pytest.param(SatP(), etnav.EventTriggered(alpha=0.5), marks=pytest.mark.slow),
    pytest.param(Efimov(), EveryKth(k=4.0), marks=pytest.mark.slow),
])
def test_seams_run_in_the_fleet_engine_bit_for_bit(law: Law, trigger: Any) -> None:
    rng = np.random.default_rng(5)
    n = 40
    X0 = np.c_[rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-np.pi, np.pi, n)]
    W = np.c_[rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)]
    fr = simulate_fleet(X0, [Mission(w) for w in W], controller=law, trigger=trigger)
    r = etnav.simulate(X0 - np.c_[W, np.zeros(n)], controller=law, trigger=trigger)
    ok = r.converged & fr.completed
    assert ok.sum() >= n // 2
    np.testing.assert_array_equal(fr.T[ok], r.T[ok])
    np.testing.assert_array_equal(fr.s[ok], r.s[ok])
    np.testing.assert_array_equal(fr.leg_m_h[ok, 0], r.m_h[ok])
    np.testing.assert_array_equal(fr.updates[ok], r.updates[ok])
    np.testing.assert_array_equal(fr.final[ok], (r.final + np.c_[W, np.zeros(n)])[ok])


# --- compiled rule == NumPy mirror -----------------------------------------------------

_coord = st.floats(-50, 50, allow_nan=False).filter(lambda v: abs(v) > 1e-6)
_pos = st.floats(0.05, 20.0)


@pytest.mark.parametrize("make", [
    lambda a, b, c: Efimov(gains=etnav.Gains(k1=a, k2=b, eta=c), gamma=a + b),
    lambda a, b, c: SatP(kp=a, kh=b),
])
@given(x=_coord, y=_coord, th=st.floats(-7, 7), a=_pos, b=_pos, c=_pos,
       u1max=st.floats(0.1, 2.0), u2max=st.floats(0.1, 3.0),
       u1r=st.floats(-1, 1), u2r=st.floats(-2, 2))
def test_compiled_law_equals_numpy_mirror(make: Any, x: float, y: float, th: float, a: float,
                                          b: float, c: float, u1max: float, u2max: float,
                                          u1r: float, u2r: float) -> None:
    law = make(a, b, c)
    lp = np.array([float(v) for v in law.params()])
    X = np.array([x, y, th])
    cs, sn = math.cos(th), math.sin(th)
    e = float(heading_error(X))
    r2 = x * x + y * y
    u1, u2 = type(law).control(lp, x, y, th, cs, sn, e, r2, u1max, u2max)
    U = law.mirror(X, u1max, u2max)
    assert abs(u1 - U[0]) <= 1e-13 * u1max and abs(u2 - U[1]) <= 1e-13 * u2max
    for uu in ((u1, u2), (u1r, u2r)):
        w = type(law).lyap_W(lp, x, y, th, cs, sn, e, r2, *uu)
        wm = float(law.W(X, np.array(uu)))
        assert abs(w - wm) <= 1e-12 * (1.0 + abs(wm))


# --- front doors and registry ------------------------------------------------------------


def test_registry_names_build_and_run() -> None:
    assert {"efimov", "satp"} <= set(registry.laws())
    assert {"continuous", "periodic", "event", "every-kth"} <= set(registry.triggers())
    assert registry.get_law("efimov", k1=3.0) == Efimov(gains=etnav.Gains(k1=3.0))
    assert registry.get_trigger("every-kth", k=2.0) == EveryKth(k=2.0)
    a = etnav.simulate(POSES, controller="satp", trigger="every-kth")
    b = etnav.simulate(POSES, controller=SatP(), trigger=EveryKth())
    np.testing.assert_array_equal(a.T, b.T)
    np.testing.assert_array_equal(a.updates, b.updates)
    with pytest.raises(ValidationError, match="one of"):
        registry.get_law("nope")
    with pytest.raises(ValidationError, match="not yet registered"):
        registry.register_law("satp", Efimov)
    with pytest.raises(ValidationError, match="parameters"):
        registry.get_trigger("event", beta=1.0)
    registry.register_law("satp", SatP)  # the same again: a no-op


def test_gains_mean_the_paper_law_bit_for_bit() -> None:
    g = etnav.Gains(k1=3.0, k2=2.5, eta=0.6)
    for trig in (etnav.EventTriggered(alpha=0.5, gamma=2.0), etnav.Periodic(), "event"):
        a = etnav.simulate(POSES, gains=g, trigger=trig)
        b = etnav.simulate(POSES, controller=Efimov(gains=g), trigger=trig)
        c = etnav.simulate(POSES, controller="efimov", gains=g, trigger=trig)
        for r in (b, c):
            np.testing.assert_array_equal(a.T, r.T)
            np.testing.assert_array_equal(a.m_h, r.m_h)
            np.testing.assert_array_equal(a.updates, r.updates)
    with pytest.raises(ValidationError, match="gains"):
        etnav.simulate(POSES, controller=SatP(), gains=g)


def test_event_trigger_gamma_sets_the_law_v_weight() -> None:
    # Efimov.gamma is the weight of V; EventTriggered(gamma=...) replaces it (0.1.1's API)
    a = etnav.simulate(POSES, controller=Efimov(gamma=5.0), trigger=EveryKth(k=1.0),
                       record=True)
    assert a.trajectory(0).gamma == 5.0
    b = etnav.simulate(POSES, controller=Efimov(gamma=5.0),
                       trigger=etnav.EventTriggered(gamma=3.0), record=True)
    c = etnav.simulate(POSES, trigger=etnav.EventTriggered(gamma=3.0), record=True)
    assert b.trajectory(0).gamma == 3.0
    np.testing.assert_array_equal(b.T, c.T)
    d = etnav.simulate(POSES[:2], trigger=etnav.EventTriggered(gamma=np.array([2.0, 3.0])),
                       record=True)
    assert [d.trajectory(i).gamma for i in range(2)] == [2.0, 3.0]


def test_continuous_runs_a_user_law() -> None:
    r = etnav.simulate(POSES[:2], controller=SatP(), trigger=etnav.Continuous())
    assert r.converged.all()
    p = etnav.simulate(POSES[:2], controller=SatP(), trigger=etnav.Periodic(rate_hz=50.0))
    np.testing.assert_allclose(r.T, p.T, rtol=0.05)


def test_law_without_W_refuses_a_trigger_that_needs_it() -> None:
    @dataclasses.dataclass(frozen=True)
    class NoW(SatP):
        lyap_W = None  # type: ignore[assignment]

    assert etnav.simulate(POSES[:1], controller=NoW(), trigger=etnav.Periodic()).converged[0]
    with pytest.raises(ValidationError, match="no Lyapunov function"):
        etnav.simulate(POSES[:1], controller=NoW(), trigger=etnav.EventTriggered())
