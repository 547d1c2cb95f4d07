"""The front door :func:`etnav.simulate`: convergence, stopping, limits, metrics, input.

Closed forms used: a robot facing the goal drives straight (``s = d - eps``, ``m_d = 1``;
``T`` from the one-dimensional recurrence of the saturated law); a robot perpendicular to
the goal direction has ``u1 = 0`` and turns in place (heading integral of a wrapped
linear function).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from test_triggers import EveryNth

from etnav import (
    Continuous,
    EventTriggered,
    Gains,
    Limits,
    Periodic,
    Status,
    ValidationError,
    initial_pose,
    simulate,
)
from etnav.simulate import default_t_max

EPS_M = 0.1

# --- global convergence -----------------------------------------------------------------


def _random_poses(seed: int, n: int) -> np.ndarray:
    """Distances log-uniform from just above eps to 1 km, any direction and heading
    error; the first rows have e = -pi exactly (the discontinuity of (5))."""
    rng = np.random.default_rng(seed)
    d = EPS_M * (1 + 1e-9) * (1e4 ** rng.uniform(0, 1, n))
    d[:4] = [EPS_M * (1 + 1e-9), 1000.0, 1.0, 37.0]
    phi = rng.uniform(-math.pi, math.pi, n)
    e = rng.uniform(-math.pi, math.pi, n)
    e[:4] = -math.pi
    x, y = d * np.cos(phi), d * np.sin(phi)
    th = np.arctan2(-y, -x) + e
    X = np.column_stack([x, y, th])
    X[4:8] = initial_pose([2.0, 500.0, 0.3, 1000.0], -math.pi)  # exactly e = -pi
    return X


def _assert_all_converged(res, eps: float = EPS_M) -> None:
    bad = np.flatnonzero(res.status != Status.CONVERGED)
    assert bad.size == 0, [(int(i), res.x0[i].tolist(), res.messages[i]) for i in bad[:5]]
    r = np.hypot(res.final[:, 0], res.final[:, 1])
    assert np.all(r <= eps + 1e-12), float(r.max() - eps)
    assert np.all(np.isfinite(res.T)) and np.all(res.T > 0)


SAMPLED = {
    "periodic": Periodic(),
    "event": EventTriggered(),
    "event-0.3-g10": EventTriggered(alpha=0.3, gamma=10.0),
}


@pytest.mark.parametrize("name", list(SAMPLED))
def test_global_convergence_sampled(name: str) -> None:
    X = _random_poses(0, 1000)
    for stop in ("crossing", "tick"):
        res = simulate(X, trigger=SAMPLED[name], stop=stop)
        _assert_all_converged(res)
        assert not np.any(res.T > default_t_max(np.hypot(X[:, 0], X[:, 1]), 0.5))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("name", list(SAMPLED))
def test_global_convergence_sampled_slow(name: str, seed: int) -> None:
    X = _random_poses(100 + seed, 4000)
    _assert_all_converged(simulate(X, trigger=SAMPLED[name]))


def test_global_convergence_continuous() -> None:
    X = _random_poses(1, 12)
    _assert_all_converged(simulate(X, trigger=Continuous()))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(12))
def test_global_convergence_continuous_slow(seed: int) -> None:
    X = _random_poses(200 + seed, 15)
    _assert_all_converged(simulate(X, trigger=Continuous()))


def test_convergence_with_gains_from_ratios() -> None:
    """Theorem 1 for many gain sets of Section V's ranges (k1 in [1, 15], k2/k2_min in
    (1, 3], eta/eta_min in (1, 2]), periodic 5 Hz."""
    rng = np.random.default_rng(4)
    n = 600
    X = _random_poses(2, n)
    g = Gains.from_ratios(rng.uniform(1, 15, n), rng.uniform(1, 3, n), rng.uniform(1, 2, n))
    _assert_all_converged(simulate(X, gains=g, trigger=Periodic()))


# --- stopping ---------------------------------------------------------------------------


@pytest.mark.parametrize("trigger", [Periodic(), EventTriggered(alpha=0.5)],
                         ids=["periodic", "event"])
def test_crossing_time_is_exact(trigger) -> None:
    X = _random_poses(3, 300)
    res = simulate(X, trigger=trigger, stop="crossing")
    r = np.hypot(res.final[:, 0], res.final[:, 1])
    # the end state is on the circle, up to the rounding of the root
    np.testing.assert_allclose(r, EPS_M, atol=1e-12)
    # and the end time is inside the last sample, generally not at a tick
    h = 0.2
    assert np.all(res.T > (res.n_ticks - 1) * h - 1e-12)
    assert np.all(res.T <= res.n_ticks * h + 1e-12)
    assert np.mean(np.abs(res.T / h - np.round(res.T / h)) > 1e-6) > 0.9


def _pass_through_setup():
    """Straight pass at distance 0.09 m, u1 = 0.5 m/s, over one 0.2 s sample.

    k1 = 1e3 saturates u1, eta = 1e-12 makes rho = 1, u2max = 1e-12 m/s makes the arc
    straight to 1e-13 m. The robot starts at (-0.054, 0.09) heading +x: outside the
    circle (r = 0.1050), passes x = 0 at 0.09 m from the goal and ends the sample at
    (0.046, 0.09), outside again (r = 0.1011).
    """
    x0 = np.array([-0.054, 0.09, 0.0])
    gains = Gains(k1=1e3, k2=1.0, eta=1e-12)
    limits = Limits(u1max=0.5, u2max=1e-12)
    return x0, gains, limits


def test_crossing_catches_arc_that_enters_and_leaves_within_one_sample() -> None:
    x0, gains, limits = _pass_through_setup()
    assert math.hypot(0.054, 0.09) > EPS_M and math.hypot(0.046, 0.09) > EPS_M
    res = simulate(x0, gains=gains, limits=limits, trigger=Periodic(), record=True)
    assert res.status[0] == Status.CONVERGED
    # entry where x = -sqrt(eps^2 - 0.09^2), reached at 0.5 m/s
    t_entry = (0.054 - math.sqrt(EPS_M**2 - 0.09**2)) / 0.5
    assert res.T[0] == pytest.approx(t_entry, abs=1e-12)
    assert math.hypot(*res.final[0, :2]) == pytest.approx(EPS_M, abs=1e-12)
    assert res.n_ticks[0] == 1 and res.updates[0] == 1
    assert res.s[0] == pytest.approx(0.5 * t_entry, abs=1e-12)
    # the tick rule misses this pass: at t = 0.2 the robot is outside again
    res_t = simulate(x0, gains=gains, limits=limits, trigger=Periodic(), stop="tick",
                     t_max=1.0)
    assert not (res_t.converged[0] and res_t.T[0] <= 0.2 + 1e-12)


def test_stop_tick_ends_at_a_tick() -> None:
    X = _random_poses(5, 300)
    for trigger in (Periodic(), EventTriggered(), Periodic(rate_hz=7.0)):
        res = simulate(X, trigger=trigger, stop="tick", record=True)
        _assert_all_converged(res)
        h = 1.0 / float(trigger.rate_hz)
        np.testing.assert_array_equal(res.T, res.n_ticks * h)
        for i in range(0, 300, 37):
            tr = res.trajectory(i)
            r = np.hypot(tr.X[:, 0], tr.X[:, 1])
            assert r[-1] <= EPS_M and np.all(r[:-1] > EPS_M)  # the first tick inside


def test_tick_stop_ends_no_earlier_than_crossing() -> None:
    X = _random_poses(6, 200)
    c = simulate(X, trigger=Periodic(), stop="crossing")
    t = simulate(X, trigger=Periodic(), stop="tick")
    assert np.all(t.T >= c.T - 1e-12)
    # on the same trajectory up to the crossing: the tick run ends in the same sample
    # or (after a dip through the circle within a sample) later
    assert np.mean(t.n_ticks == c.n_ticks) > 0.9


@pytest.mark.parametrize(
    "trigger", [Periodic(), EventTriggered(), Continuous()], ids=["periodic", "event", "cont"]
)
def test_start_inside_eps(trigger) -> None:
    X = np.array([[0.0, 0.0, 1.0], [0.05, -0.03, -2.0], [-0.1, 0.0, 0.3], [0.06, 0.08, 0.0]])
    res = simulate(X, trigger=trigger, record=True)  # last two: exactly on the circle
    np.testing.assert_array_equal(res.status, Status.CONVERGED)
    np.testing.assert_array_equal(res.T, 0.0)
    np.testing.assert_array_equal(res.updates, 0)
    np.testing.assert_array_equal(res.s, 0.0)
    np.testing.assert_array_equal(res.final, X)


# --- time limit and messages ------------------------------------------------------------


@pytest.mark.parametrize(
    "trigger", [Periodic(), EventTriggered(), Continuous()], ids=["periodic", "event", "cont"]
)
def test_tiny_time_limit(trigger) -> None:
    X = initial_pose([2.0, 5.0], [0.5, 3.0])
    res = simulate(X, trigger=trigger, t_max=0.5)
    np.testing.assert_array_equal(res.status, Status.TIME_LIMIT)
    for m in res.messages:
        assert "time limit" in m and "t_max = 0.5" in m
    assert np.all(res.T <= 0.5 + 0.2 + 1e-12) and np.all(res.T >= 0.5 - 1e-9)
    assert np.all(np.hypot(res.final[:, 0], res.final[:, 1]) > EPS_M)
    assert not res.converged.any()


def test_every_status_has_a_message() -> None:
    for s in Status:
        assert isinstance(s.message, str) and len(s.message) > 10
    X = np.array([[-5.0, 0.0, 0.0], [0.01, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    res = simulate(X, t_max=np.array([1.0, 1.0, 1.0]))
    assert [Status(int(s)) for s in res.status] == [
        Status.TIME_LIMIT, Status.CONVERGED, Status.INVALID_INPUT]
    assert all(isinstance(m, str) and m for m in res.messages)
    assert res.messages[1] == Status.CONVERGED.message
    df = res.to_pandas()
    assert df["status"].tolist() == ["time_limit", "converged", "invalid_input"]
    assert res.summary(0)["message"] == res.messages[0]


# --- metrics on closed forms ------------------------------------------------------------


def _straight_T(d: float, k1: float, u1max: float, eps: float, h: float, event: bool) -> float:
    """End time of a straight run under sample-and-hold of u1 = u1max min(1, k1 r).

    Periodic: a new u1 at every tick. Event (9) with alpha = 1 on the line (e = 0,
    p = -r): W = 2 u1 p, so it re-sends iff u1_held <= u1_fresh, i.e. only while u1 is
    saturated; once k1 r < 1 the larger held speed is kept to the end.
    """
    r, t, u = d, 0.0, None
    while True:
        fresh = u1max * min(1.0, k1 * r)
        if u is None or not event or u <= fresh:
            u = fresh
        if r - u * h <= eps:
            return t + (r - eps) / u
        r -= u * h
        t += h


@pytest.mark.parametrize("d", [0.15, 0.5, 2.0, 5.0, 123.4])
def test_metrics_straight_run_sampled(d: float) -> None:
    """Facing the goal (e = 0): the robot drives straight. s = d - eps, m_d = 1, T from
    the recurrence, and m_h is 0/0: it is reported as NaN (heading error never nonzero)."""
    for trig in (Periodic(), EventTriggered()):
        res = simulate(initial_pose(d, 0.0), trigger=trig, record=True)
        assert res.status[0] == Status.CONVERGED
        assert res.s[0] == pytest.approx(d - EPS_M, rel=1e-12)
        assert res.m_d[0] == pytest.approx(1.0, rel=1e-12)
        assert math.isnan(res.m_h[0])
        T = _straight_T(d, 2.0, 0.5, EPS_M, 0.2, event=trig.name == "event")
        assert res.T[0] == pytest.approx(T, rel=1e-12)
        assert res.m_s[0] == pytest.approx((d - EPS_M) / (T * 0.5), rel=1e-12)
        np.testing.assert_allclose(res.final[0], [-EPS_M, 0.0, 0.0], atol=1e-12)


def test_metrics_straight_run_at_full_speed() -> None:
    """k1 = 1e3 keeps u1 saturated down to r = 1 mm < eps: m_s = m_d = 1 exactly."""
    res = simulate(initial_pose([0.7, 3.0], 0.0), gains=Gains(k1=1e3, k2=1e3, eta=1.0),
                   trigger=Periodic())
    np.testing.assert_allclose(res.T, (np.array([0.7, 3.0]) - EPS_M) / 0.5, rtol=1e-12)
    np.testing.assert_allclose(res.m_s, 1.0, rtol=1e-12)
    np.testing.assert_allclose(res.m_d, 1.0, rtol=1e-12)


@pytest.mark.parametrize("d", [0.3, 2.0, 40.0])
def test_metrics_straight_run_continuous(d: float) -> None:
    """Continuous law facing the goal: r' = -u1max min(1, k1 r), so
    T = (d - 1/k1)/u1max + ln(1/(k1 eps))/(k1 u1max) for d > 1/k1."""
    k1, u1max = 2.0, 0.5
    res = simulate(initial_pose(d, 0.0), trigger=Continuous())
    if d > 1 / k1:
        T = (d - 1 / k1) / u1max + math.log(1 / (k1 * EPS_M)) / (k1 * u1max)
    else:
        T = math.log(d / EPS_M) / (k1 * u1max)
    assert res.T[0] == pytest.approx(T, rel=1e-8)
    assert res.s[0] == pytest.approx(d - EPS_M, rel=1e-8)
    assert res.m_d[0] == pytest.approx(1.0, rel=1e-8)
    assert math.isnan(res.m_h[0])


def NeverResend() -> EveryNth:
    """Sends the first command only (a user trigger that waits 1e9 ticks)."""
    return EveryNth(n=1e9)


def _rotation_integral(a: float, e0: float, t: float) -> float:
    """int_0^t |wrap(e0 - a s)| ds for a > 0, exactly.

    ``|wrap(u)|`` is linear in u between consecutive multiples of pi (its zeros and the
    wrap points), so the trapezoid rule on the pieces between those kinks is exact.
    """
    m_hi = math.floor(e0 / math.pi)
    m_lo = math.ceil((e0 - a * t) / math.pi)
    kinks = [(e0 - m * math.pi) / a for m in range(m_hi, m_lo - 1, -1)]
    edges = [0.0, *(k for k in kinks if 0.0 < k < t), t]

    def f(s: float) -> float:
        u = e0 - a * s
        return abs(u - 2 * math.pi * math.floor((u + math.pi) / (2 * math.pi)))

    return sum(0.5 * (f(s0) + f(s1)) * (s1 - s0) for s0, s1 in itertools.pairwise(edges))


def test_metrics_rotation_in_place() -> None:
    """At (0, -1) heading 0 the goal is straight to the left: p = 0 exactly, so u1 = 0
    and u2 = -u2max sat(k2 (-pi/2)) = +u2max. Holding that command, the robot turns in
    place: s = 0, m_s = 0, m_d = 0/0 (NaN), and m_h has a closed form (its |e| goes
    through e = 0 and the wrap at e = pi)."""
    t_max = 3.0
    res = simulate([0.0, -1.0, 0.0], trigger=NeverResend(), t_max=t_max, record=True)
    assert res.status[0] == Status.TIME_LIMIT
    assert res.updates[0] == 1 and res.n_ticks[0] == 15
    assert res.T[0] == pytest.approx(t_max, abs=1e-12)
    assert res.s[0] == 0.0 and res.m_s[0] == 0.0
    assert math.isnan(res.m_d[0])
    np.testing.assert_array_equal(res.final[0, :2], [0.0, -1.0])
    a = 1.65
    assert res.final[0, 2] == pytest.approx(a * t_max - 2 * math.pi, abs=1e-12)
    # |wrap(-pi/2 + a t)| = |wrap(pi/2 - a t)| almost everywhere
    want = _rotation_integral(a, math.pi / 2, t_max) / (math.pi / 2)
    assert res.m_h[0] == pytest.approx(want, rel=1e-7)


def test_rotation_integral_helper() -> None:
    # the helper itself: one full turn of |e| from pi/2 with rate a takes 2pi/a and
    # integrates to pi^2/a (|e| sweeps every value in [0, pi] twice per turn)
    a = 1.3
    assert _rotation_integral(a, math.pi / 2, 2 * math.pi / a) == pytest.approx(
        math.pi**2 / a, rel=1e-12)


def test_tf_and_iet_consistent() -> None:
    res = simulate(initial_pose([0.5, 2.0, 5.0], [0.3, 2.0, 3.0]), trigger=EventTriggered())
    np.testing.assert_allclose(res.tf, res.updates / res.T, rtol=1e-15)
    assert np.all(res.min_iet >= 0.2 - 1e-12)
    assert np.all(res.mean_iet >= res.min_iet - 1e-12)
    per = simulate(initial_pose([0.5, 2.0, 5.0], [0.3, 2.0, 3.0]), trigger=Periodic())
    np.testing.assert_allclose(per.min_iet, 0.2, rtol=1e-12)
    np.testing.assert_allclose(per.mean_iet, 0.2, rtol=1e-12)


# --- bad input ----------------------------------------------------------------------------


def _msg_names(exc: pytest.ExceptionInfo, *parts: str) -> None:
    text = str(exc.value)
    for p in parts:
        assert p in text, (p, text)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("col", [0, 1, 2])
def test_nonfinite_state_single_run_raises(bad: float, col: int) -> None:
    x0 = [1.0, 2.0, 0.5]
    x0[col] = bad
    with pytest.raises(ValidationError) as exc:
        simulate(x0)
    assert exc.value.field == "x0"
    _msg_names(exc, "x0", "finite")


def test_nonfinite_state_batch_marks_only_that_row() -> None:
    X = initial_pose([1.0, 2.0, 3.0, 4.0], [0.1, 0.2, 0.3, 0.4])
    X[1, 0] = np.nan
    X[3, 2] = np.inf
    res = simulate(X)
    assert [Status(int(s)) for s in res.status] == [
        Status.CONVERGED, Status.INVALID_INPUT, Status.CONVERGED, Status.INVALID_INPUT]
    assert "x0[1]" in res.messages[1] and "finite" in res.messages[1]
    assert "x0[3]" in res.messages[3]
    for f in ("T", "s", "m_s", "m_d", "m_h"):
        assert np.isnan(getattr(res, f)[[1, 3]]).all()
    good = simulate(X[[0, 2]])
    np.testing.assert_array_equal(res.T[[0, 2]], good.T)
    np.testing.assert_array_equal(res.final[[0, 2]], good.final)
    with pytest.raises(ValidationError):
        simulate(X, throw=True)


@pytest.mark.parametrize(
    ("x0", "field"),
    [([1.0, 2.0], "x0.shape"), (np.zeros((4, 2)), "x0.shape"), (np.zeros((2, 2, 3)), "x0.shape"),
     ([[1.0, 2.0, 3.0], [1.0, 2.0]], "x0"), ("abc", "x0")],
)
def test_bad_state_shapes(x0, field: str) -> None:
    with pytest.raises(ValidationError) as exc:
        simulate(x0)
    assert exc.value.field == field
    _msg_names(exc, field, "(N, 3)")


@pytest.mark.parametrize("value", [0.0, -0.1, np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("name", ["eps", "t_max"])
def test_bad_eps_and_t_max(name: str, value: float) -> None:
    with pytest.raises(ValidationError) as exc:
        simulate([1.0, 0.0, 0.0], **{name: value})
    assert exc.value.field == name
    _msg_names(exc, name, repr(value), "(0, inf)")
    # an array with one bad entry names the index
    with pytest.raises(ValidationError) as exc:
        simulate(np.ones((3, 3)), **{name: np.array([1.0, value, 1.0])})
    assert exc.value.field == f"{name}[1]"


@pytest.mark.parametrize("stop", ["cross", "Tick", "", None, 1])
def test_bad_stop(stop) -> None:
    with pytest.raises(ValidationError) as exc:
        simulate([1.0, 0.0, 0.0], stop=stop)
    assert exc.value.field == "stop"
    _msg_names(exc, "stop", "'crossing'", "'tick'")


def test_bad_object_arguments() -> None:
    with pytest.raises(ValidationError, match="gains"):
        simulate([1.0, 0.0, 0.0], gains={"k1": 2.0})
    with pytest.raises(ValidationError, match="limits"):
        simulate([1.0, 0.0, 0.0], limits=(0.5, 1.65))
    with pytest.raises(ValidationError, match="trigger"):
        simulate([1.0, 0.0, 0.0], trigger=("event",))  # a name is a registry name now
    with pytest.raises(ValidationError, match="trigger"):
        simulate([1.0, 0.0, 0.0], trigger="sometimes")
    with pytest.raises(ValidationError, match="controller"):
        simulate([1.0, 0.0, 0.0], controller=object())


@pytest.mark.parametrize("name", ["u1max", "k1", "eps", "t_max", "rate_hz"])
def test_per_run_array_of_wrong_length(name: str) -> None:
    X = np.ones((5, 3))
    arr = np.array([1.0, 2.0, 3.0])
    kw: dict = {}
    if name == "u1max":
        kw["limits"] = Limits(u1max=arr)
    elif name == "k1":
        kw["gains"] = Gains(k1=arr)
    elif name == "rate_hz":
        kw["trigger"] = Periodic(rate_hz=arr)
    else:
        kw[name] = arr
    with pytest.raises(ValidationError) as exc:
        simulate(X, **kw)
    assert exc.value.field == f"{name}.shape"
    _msg_names(exc, "(5,)")
