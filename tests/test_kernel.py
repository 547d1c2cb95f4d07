"""The compiled engine against the NumPy formulas and a pure-Python reference engine.

Tolerances (the reference is accurate to ~1e-13: exact arcs in plain floats, bisection
to the last bit, ``quad`` with ``epsrel=1e-13`` on kink-free pieces):

* status, message counts and the tick-by-tick send pattern: exactly equal;
* ``T``: 1e-9 s absolute (both locate the same root of a smooth function to ~1 ulp;
  the slack covers a badly conditioned, grazing entry);
* ``s``, ``m_s``, ``m_d`` and the final position: 1e-9 relative/absolute (sums of
  exact arc lengths; observed ~1e-15);
* ``m_h``: 1e-6 relative. The engine integrates ``|e|`` per sample with a quintic
  Hermite interpolant of ``e`` (values and rates at three nodes, error ~(step/r)^6),
  on shorter pieces close to the waypoint (path > 0.2 x distance); observed worst ~3e-7.
"""

from __future__ import annotations

import itertools
import math

import numba
import numpy as np
import pytest
import reference as ref

from etnav.engine import arcs, heading, step
from etnav.laws.efimov_math import control_law, heading_error, k2_min, lyapunov_W
from etnav.laws.gains import Gains
from etnav.model.limits import Limits
from etnav.model.unicycle import arc_step, wrap_angle
from etnav.simulate import default_t_max, simulate
from etnav.triggers import EventTriggered, Periodic

# --- scalar kernel helpers equal the NumPy array functions ----------------------------


# the compiled engine against the NumPy formulas (tolerances) and pinned cases
# (docs/developer.md, "Same bits across machines")
pytestmark = pytest.mark.numerics


def _random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    scale = 10.0 ** rng.uniform(-2, 2, n)
    return np.column_stack(
        [rng.normal(size=n) * scale, rng.normal(size=n) * scale, rng.uniform(-7, 7, n)]
    )


def test_kernel_wrap_equals_wrap_angle() -> None:
    rng = np.random.default_rng(10)
    a = np.concatenate([rng.uniform(-100, 100, 2000), [math.pi, -math.pi, 0.0, 3 * math.pi]])
    w = wrap_angle(a)
    for ai, wi in zip(a, w, strict=True):
        assert abs(arcs.wrap(ai) - wi) <= 1e-14


def test_kernel_control_and_W_equal_numpy() -> None:
    rng = np.random.default_rng(11)
    X = _random_states(rng, 2000)
    k1, k2, eta = rng.uniform(0.1, 15, 2000), rng.uniform(0.1, 10, 2000), rng.uniform(0.01, 5, 2000)
    u1max, u2max = rng.uniform(0.1, 2, 2000), rng.uniform(0.1, 3, 2000)
    gamma = rng.uniform(0.5, 20, 2000)
    U = control_law(X, k1, k2, eta, u1max, u2max)
    Ur = rng.uniform(-1, 1, (2000, 2))  # an arbitrary held control for W
    Wn = lyapunov_W(X, U, gamma)
    Wr = lyapunov_W(X, Ur, gamma)
    e = heading_error(X)
    for i in range(2000):
        x, y, th = X[i]
        c, s = math.cos(th), math.sin(th)
        p, q, r2 = x * c + y * s, x * s - y * c, x * x + y * y
        u1, u2 = step.control(p, q, e[i], r2, k1[i], k2[i], eta[i], u1max[i], u2max[i])
        assert abs(u1 - U[i, 0]) <= 1e-14 * u1max[i]
        assert abs(u2 - U[i, 1]) <= 1e-14 * u2max[i]
        w = step.lyap_W(u1, u2, p, q, e[i], r2, gamma[i])
        assert abs(w - Wn[i]) <= 1e-14 * (1 + abs(Wn[i]))
        w = step.lyap_W(Ur[i, 0], Ur[i, 1], p, q, e[i], r2, gamma[i])
        assert abs(w - Wr[i]) <= 1e-14 * (1 + abs(Wr[i]))


def test_kernel_arc_point_equals_arc_step() -> None:
    rng = np.random.default_rng(12)
    n = 2000
    X = _random_states(rng, n)
    U = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-2, 2, n)])
    U[::7, 1] = 0.0
    U[1::7, 1] = 1e-13
    tau = rng.uniform(0, 1, n)
    Y = arc_step(X, U, tau)
    for i in range(n):
        x, y, th = X[i]
        px, py, ce, se = arcs.arc_point(x, y, math.cos(th), math.sin(th), U[i, 0], U[i, 1],
                                           tau[i])
        scale = 1 + abs(x) + abs(y)
        assert abs(px - Y[i, 0]) <= 1e-14 * scale
        assert abs(py - Y[i, 1]) <= 1e-14 * scale
        assert abs(ce - math.cos(Y[i, 2])) <= 1e-14
        assert abs(se - math.sin(Y[i, 2])) <= 1e-14


def test_small_angle_series_match_libm() -> None:
    """The series that replace libm for small angles are within an ulp of it, and call
    libm itself beyond ``SMALL_ANGLE``."""
    rng = np.random.default_rng(20)
    lim = arcs.SMALL_ANGLE
    a = np.concatenate([rng.uniform(-lim, lim, 200_000), 10.0 ** rng.uniform(-300, -1, 1000),
                        [0.0, -0.0, lim, -lim, np.nextafter(lim, 1.0), 0.5, -3.0, 40.0]])
    for v in a:
        sa, ca = arcs.sincos_small(v)
        assert abs(sa - math.sin(v)) <= np.spacing(abs(math.sin(v))) or sa == math.sin(v)
        assert abs(ca - math.cos(v)) <= np.spacing(1.0)
        at = arcs.atan_small(v)
        assert abs(at - math.atan(v)) <= np.spacing(abs(math.atan(v))) or at == math.atan(v)
    for v in (0.5, -3.0, 40.0, np.nextafter(lim, 1.0)):  # beyond the series: libm's bits
        assert arcs.sincos_small(v) == (math.sin(v), math.cos(v))
        assert arcs.atan_small(v) == math.atan(v)


def test_sample_heading_end_state_is_the_state_function() -> None:
    """The engine carries ``(cos th, sin th)`` and ``e`` from sample to sample instead of
    recomputing them from ``(x, y, th)``; over many samples, far from the waypoint and
    close to it, they stay equal to what the state gives, to round-off."""
    rng = np.random.default_rng(21)
    worst_cs = worst_e = 0.0
    for _ in range(40):
        r = 10.0 ** rng.uniform(-1, 1.5)
        phi, th = rng.uniform(-math.pi, math.pi, 2)
        x, y = r * math.cos(phi), r * math.sin(phi)
        c, s = math.cos(th), math.sin(th)
        e = arcs.wrap(th - math.atan2(-y, -x))
        u1, u2 = rng.uniform(-0.5, 0.5), rng.uniform(-1.65, 1.65)
        for _k in range(500):
            q, r2 = x * s - y * c, x * x + y * y
            if r2 < 1e-4:
                break
            _, e, x, y, th, c, s = heading.sample_heading(x, y, th, c, s, q, r2, e, u1, u2, 0.2)
            worst_cs = max(worst_cs, abs(c - math.cos(th)), abs(s - math.sin(th)))
            d = e - (th - math.atan2(-y, -x))
            worst_e = max(worst_e, abs(d - 2.0 * math.pi * round(d / (2.0 * math.pi))))
    assert worst_cs < 1e-13
    assert worst_e < 1e-12


# --- pieces of the engine -----------------------------------------------------------------


def test_first_entry_matches_reference_scan() -> None:
    """The kernel's entry search finds the same first entry as dense scanning."""
    rng = np.random.default_rng(13)
    eps, h = 0.1, 0.2
    hits = 0
    for _ in range(400):
        u1 = rng.uniform(-0.5, 0.5)
        u2 = rng.choice([0.0, rng.uniform(-3, 3), rng.uniform(-20, 20)])
        r = rng.uniform(eps, eps + abs(u1) * h)
        phi, th = rng.uniform(-math.pi, math.pi, 2)
        x, y = r * math.cos(phi), r * math.sin(phi)
        got = arcs.first_entry(x, y, math.cos(th), math.sin(th), u1, u2, h, eps * eps)
        want = ref.first_entry(x, y, th, u1, u2, h, eps)
        if want is None:
            assert got == -1.0, (x, y, th, u1, u2)
        else:
            hits += 1
            assert got == pytest.approx(want, abs=1e-12), (x, y, th, u1, u2)
            px, py, _ = ref.arc(x, y, th, u1, u2, got)
            assert math.hypot(px, py) <= eps * (1 + 1e-15)
    assert hits > 50  # the sample exercises both outcomes


@pytest.mark.parametrize("seed", range(3))
def test_abs_quad_integral_exact_for_quadratics(seed: int) -> None:
    """``int |q|`` of the quadratic through three nodes, kinks included, to 1e-12.

    Reference: the interpolating polynomial (NumPy), its real roots in (0, 1) and its
    antiderivative on each sign-definite piece.
    """
    from numpy.polynomial import Polynomial

    rng = np.random.default_rng(100 + seed)
    V = np.vander([0.0, 0.5, 1.0], 3, increasing=True)
    for _ in range(200):
        nodes = rng.uniform(-1.5, 1.5, 3) * rng.choice([1.0, 1e-3])
        tau = rng.uniform(0.01, 1.0)
        P = Polynomial(np.linalg.solve(V, nodes))
        F = P.integ()
        cuts = sorted(r.real for r in np.atleast_1d(P.roots())
                      if abs(r.imag) < 1e-12 and 0 < r.real < 1)
        edges = [0.0, *cuts, 1.0]
        want = tau * sum(abs(F(b) - F(a)) for a, b in itertools.pairwise(edges))
        got = heading.abs_quad_integral(*nodes, tau)
        assert got == pytest.approx(want, rel=1e-12, abs=1e-16), (nodes.tolist(), tau)


# --- the whole engine against the reference engine ------------------------------------


def _poses(seed: int, n: int, dmax: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.1 + 1e-6, dmax, n)
    phi = rng.uniform(-math.pi, math.pi, n)
    th = rng.uniform(-math.pi, math.pi, n)
    th[:3] = [-math.pi, 0.0, math.pi / 2]
    return np.column_stack([d * np.cos(phi), d * np.sin(phi), th])


CASES = {
    "periodic": (Periodic(), ref.decide_periodic),
    "event-1": (EventTriggered(alpha=1.0), ref.event_rule(1.0)),
    "event-0.5": (EventTriggered(alpha=0.5), ref.event_rule(0.5)),
    "event-0.1-gamma5-10hz": (EventTriggered(alpha=0.1, gamma=5.0, rate_hz=10.0),
                              ref.event_rule(0.1)),
}


def _compare_runs(name: str, stop: str, seed: int, n: int, dmax: float, check_mh: bool,
                  random_gains: bool = False):
    trigger, decide = CASES[name]
    X = _poses(seed, n, dmax)
    rng = np.random.default_rng(seed + 1000)
    limits = Limits()
    h = 1.0 / float(trigger.rate_hz)
    if random_gains:
        # Section V's ranges, restricted to well-conditioned runs: k1 <= 6 and
        # k2 u2max h <= 1.2. With a stiffer heading loop (k2 u2max h near or above 2, or
        # a held u2 over several samples when alpha < 1) the sampled heading chatters
        # around e = 0 and 1-ulp differences grow by |1 - k2 u2max h| per sample, so
        # two correct engines drift apart and no fixed tolerance would be honest (seen
        # with alpha = 0.5 and k1 ~ 5: T differs by 1e-7, the send pattern after ~250
        # ticks). So random gains are compared with triggers that re-send every tick.
        k1 = rng.uniform(1, 6, n)
        cap = 1.2 / (k2_min(k1, limits.u1max, limits.u2max) * limits.u2max * h)
        gains = Gains.from_ratios(k1, rng.uniform(1, np.minimum(3, cap)),
                                  rng.uniform(1, 2, n), limits)
    else:
        gains = Gains()
    tmax = default_t_max(np.hypot(X[:, 0], X[:, 1]), 0.5)
    res = simulate(X, gains=gains, limits=limits, trigger=trigger, stop=stop, t_max=tmax,
                   record=True)
    gamma = float(getattr(trigger, "gamma", 1.0))
    worst_mh = 0.0
    for i in range(n):
        g = {k: float(np.broadcast_to(getattr(gains, k), (n,))[i]) for k in ("k1", "k2", "eta")}
        r = ref.simulate_reference(*X[i], **g, h=h, t_max=float(tmax[i]), gamma=gamma,
                                   decide=decide, stop=stop)
        where = f"run {i}: x0 = {X[i].tolist()}, gains = {g}"
        assert bool(res.converged[i]) == r.converged, where
        tr = res.trajectory(i)
        if tr.sent.tolist() != r.sent:
            k = next(j for j, (a, b) in enumerate(zip(tr.sent, r.sent, strict=False)) if a != b)
            raise AssertionError(f"{where}: send pattern differs first at tick {k}")
        assert int(res.updates[i]) == r.updates, where
        assert tr.event_times.tolist() == pytest.approx(r.send_times, abs=1e-12), where
        err = {
            "T": abs(res.T[i] - r.T),
            "s": abs(res.s[i] - r.s) / max(r.s, 1e-300),
            "m_s": abs(res.m_s[i] - r.m_s) / r.m_s,
            "m_d": abs(res.m_d[i] - r.m_d) / r.m_d,
            "x": abs(res.final[i, 0] - r.final[0]),
            "y": abs(res.final[i, 1] - r.final[1]),
            "theta": abs(math.remainder(res.final[i, 2] - r.final[2], 2 * math.pi)),
        }
        bad = {k: v for k, v in err.items() if not v <= 1e-9}
        assert not bad, f"{where}: errors above 1e-9: {bad}"
        worst_mh = max(worst_mh, abs(res.m_h[i] - r.m_h) / abs(r.m_h))
    if check_mh:
        assert worst_mh <= 1e-6, f"m_h relative error {worst_mh:.3g} > 1e-6"
    return worst_mh


@pytest.mark.parametrize("stop", ["crossing", "tick"])
@pytest.mark.parametrize("name", list(CASES))
def test_engine_matches_reference(name: str, stop: str) -> None:
    _compare_runs(name, stop, seed=1, n=25, dmax=4.0, check_mh=False)


def test_engine_matches_reference_per_run_gains() -> None:
    _compare_runs("event-1", "crossing", seed=2, n=25, dmax=4.0, check_mh=False,
                  random_gains=True)


@pytest.mark.parametrize("name", list(CASES))
def test_engine_heading_integral_matches_reference(name: str) -> None:
    """m_h (the integral of |e| along the exact arcs) to 1e-6 relative."""
    _compare_runs(name, "crossing", seed=3, n=25, dmax=4.0, check_mh=True)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("stop", ["crossing", "tick"])
@pytest.mark.parametrize("name", list(CASES))
def test_engine_matches_reference_slow(name: str, stop: str, seed: int) -> None:
    # random gains only where every tick re-sends: with alpha < 1 a held u2 over several
    # samples makes the heading chatter (see _compare_runs), even at moderate gains
    _compare_runs(name, stop, seed=50 + seed, n=40, dmax=20.0, check_mh=True,
                  random_gains=seed % 2 == 1 and name in ("periodic", "event-1"))


# --- batch == loop of single runs; determinism ------------------------------------------

FIELDS = ("status", "T", "s", "m_s", "m_d", "m_h", "updates", "tf", "min_iet", "mean_iet",
          "final", "n_ticks")


def _same_bits(a, b) -> None:
    for f in FIELDS:
        x, y = np.asarray(getattr(a, f)), np.asarray(getattr(b, f))
        assert x.dtype == y.dtype and x.shape == y.shape, f
        assert x.tobytes() == y.tobytes(), f
    assert a.messages == b.messages


@pytest.mark.parametrize("trigger", [Periodic(), EventTriggered(alpha=0.7, gamma=3.0)],
                         ids=["periodic", "event"])
def test_batch_equals_loop_of_single_runs(trigger) -> None:
    X = _poses(7, 40, 30.0)
    batch = simulate(X, trigger=trigger)
    for i in range(len(X)):
        one = simulate(X[i], trigger=trigger)
        for f in FIELDS:
            a = np.asarray(getattr(batch, f))[i]
            b = np.asarray(getattr(one, f))[0]
            assert a.tobytes() == b.tobytes(), (i, f)
        assert batch.messages[i] == one.messages[0]


def test_per_run_parameters_equal_separate_runs() -> None:
    """Per-run gain, limit, eps and trigger arrays give the same bits as scalar runs."""
    X = _poses(8, 6, 5.0)
    k1 = np.array([1.0, 2.0, 3.0, 5.0, 8.0, 12.0])
    lim = Limits(u1max=np.linspace(0.3, 0.8, 6), u2max=np.linspace(1.0, 2.0, 6))
    g = Gains.from_ratios(k1, np.linspace(1.1, 3, 6), np.linspace(1.1, 2, 6), lim)
    trig = EventTriggered(alpha=np.linspace(0.2, 1.0, 6), gamma=np.linspace(1, 20, 6),
                          rate_hz=np.array([5.0, 5.0, 10.0, 2.0, 5.0, 7.0]))
    eps = np.linspace(0.05, 0.2, 6)
    batch = simulate(X, gains=g, limits=lim, trigger=trig, eps=eps)
    for i in range(6):
        one = simulate(
            X[i], gains=Gains(float(g.k1[i]), float(g.k2[i]), float(g.eta[i])),
            limits=Limits(float(lim.u1max[i]), float(lim.u2max[i])),
            trigger=EventTriggered(alpha=float(trig.alpha[i]), gamma=float(trig.gamma[i]),
                                   rate_hz=float(trig.rate_hz[i])),
            eps=float(eps[i]),
        )
        for f in FIELDS:
            assert np.asarray(getattr(batch, f))[i].tobytes() == np.asarray(
                getattr(one, f))[0].tobytes(), (i, f)


def test_deterministic_across_runs_and_thread_counts() -> None:
    X = _poses(9, 300, 50.0)
    trig = EventTriggered(alpha=0.8)
    a = simulate(X, trigger=trig)
    b = simulate(X, trigger=trig)
    _same_bits(a, b)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        c = simulate(X, trigger=trig)
    finally:
        numba.set_num_threads(before)
    _same_bits(a, c)
    assert numba.get_num_threads() == before
