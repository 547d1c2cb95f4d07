"""The bounded law (5), identities (2), Lyapunov decay (3) and Lemmas 1-2 (Hypothesis).

The properties are the paper's claims; they are checked on the NumPy functions of
:mod:`etnav.laws.efimov_math` and, for the bounds, on the compiled scalar ``step.control``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from etnav.engine import arcs, step
from etnav.laws.efimov_math import (
    control_law,
    desired_heading,
    desired_heading_rate,
    eta_min,
    heading_error,
    k2_min,
    kappa_max,
    kappa_min,
    lyapunov_V,
    lyapunov_W,
    rho,
    saturate,
)
from etnav.laws.gains import Gains
from etnav.model.limits import Limits

# the NumPy mirrors of (5) against math and pinned values
# (docs/developer.md, "Same bits across machines")
pytestmark = pytest.mark.numerics


EPS = np.finfo(float).eps

coord = st.one_of(
    st.floats(-1e6, 1e6, allow_nan=False),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 5e-324]),
)
heading = st.floats(-1e3, 1e3, allow_nan=False)
pos = st.floats(1e-6, 1e6, allow_nan=False, exclude_min=False)


def _pose(r: float, phi: float, e: float) -> np.ndarray:
    """State at distance r in direction phi from the waypoint with heading error e."""
    x, y = r * math.cos(phi), r * math.sin(phi)
    return np.array([x, y, math.atan2(-y, -x) + e])


# --- bounds -----------------------------------------------------------------------------


@given(coord, coord, heading, pos, pos, pos, pos, pos)
def test_control_is_bounded(x, y, th, k1, k2, eta, u1max, u2max) -> None:
    U = control_law([x, y, th], k1, k2, eta, u1max, u2max)
    assert np.all(np.isfinite(U))
    assert abs(U[0]) <= u1max
    assert abs(U[1]) <= u2max
    # the compiled scalar law obeys the same bounds
    c, s = math.cos(th), math.sin(th)
    e = arcs.wrap(th - math.atan2(-y, -x))
    u1, u2 = step.control(x * c + y * s, x * s - y * c, e, x * x + y * y,
                             k1, k2, eta, u1max, u2max)
    assert abs(u1) <= u1max and abs(u2) <= u2max


def test_control_bounds_attained_and_zero_at_goal() -> None:
    # far away and facing away (e = -pi after the wrap): the robot backs up at the
    # speed reduced by rho(pi) and turns at the full rate
    U = control_law([10.0, 0.0, 0.0], 2.0, 1.5, 0.25, 0.5, 1.65)
    assert U[1] == pytest.approx(1.65, rel=1e-15)  # u2 = -phi2(k2 * (-pi)) = +u2max
    assert U[0] == pytest.approx(-0.5 * math.exp(-0.25 * math.pi**2), rel=1e-15)
    # facing the goal far away: full speed, no turn
    U = control_law([-10.0, 0.0, 0.0], 2.0, 1.5, 0.25, 0.5, 1.65)
    assert U.tolist() == [0.5, 0.0]
    # at the waypoint itself the law is defined (theta_d_dot guarded) and u1 = 0
    U = control_law([0.0, 0.0, 1.0], 2.0, 1.5, 0.25, 0.5, 1.65)
    assert U[0] == 0.0 and np.isfinite(U[1])


def test_control_law_batch_and_per_run_gains() -> None:
    rng = np.random.default_rng(3)
    X = rng.normal(size=(6, 3)) * 3
    k1 = rng.uniform(0.5, 5, 6)
    U = control_law(X, k1, 1.5, 0.25, 0.5, 1.65)
    assert U.shape == (6, 2)
    for i in range(6):
        np.testing.assert_array_equal(U[i], control_law(X[i], k1[i], 1.5, 0.25, 0.5, 1.65))
    assert control_law(X.reshape(2, 3, 3), 2.0, 1.5, 0.25).shape == (2, 3, 2)


def test_saturate_and_rho() -> None:
    s = np.array([-5.0, -1.0, -0.3, 0.0, 0.7, 1.0, 9.0])
    np.testing.assert_array_equal(saturate(s, 2.0), [-2.0, -2.0, -0.6, 0.0, 1.4, 2.0, 2.0])
    e = np.linspace(-math.pi, math.pi, 11)
    r = rho(e, 0.3)
    np.testing.assert_allclose(r, np.exp(-0.3 * e**2), rtol=1e-15)
    assert np.all(r <= 1.0) and np.all(r >= math.exp(-0.3 * math.pi**2) * (1 - 1e-15))


# --- identities (2) in all four quadrants ---------------------------------------------

quadrant = st.sampled_from([(1, 1), (1, -1), (-1, 1), (-1, -1)])
mag = st.floats(1e-150, 1e150, allow_nan=False)


@given(quadrant, mag, mag)
def test_identities_2(quad, ax, ay) -> None:
    x, y = quad[0] * ax, quad[1] * ay
    r = math.hypot(x, y)
    assume(math.isfinite(r) and r > 0)
    td = float(desired_heading([x, y, 0.0]))
    assert abs(x * math.cos(td) + y * math.sin(td) + r) <= 4 * EPS * r
    assert abs(x * math.sin(td) - y * math.cos(td)) <= 4 * EPS * r


@pytest.mark.parametrize(
    ("x", "y", "expected"),
    [(-1.0, 0.0, 0.0), (1.0, 0.0, -math.pi), (0.0, 1.0, -math.pi / 2), (0.0, -1.0, math.pi / 2),
     (1.0, 1.0, -3 * math.pi / 4), (-1.0, -1.0, math.pi / 4)],
)
def test_desired_heading_points_at_goal(x, y, expected) -> None:
    td = float(desired_heading([x, y, 0.3]))
    assert abs(math.remainder(td - expected, 2 * math.pi)) < 1e-15
    # a robot at (x, y) heading theta_d moves towards the origin
    assert x * math.cos(td) + y * math.sin(td) < 0


@given(coord, coord, heading)
def test_heading_error_wrapped(x, y, th) -> None:
    e = float(heading_error([x, y, th]))
    assert -math.pi <= e < math.pi
    d = th - float(desired_heading([x, y, th])) - e
    assert abs(math.remainder(d, 2 * math.pi)) < 1e-12


# --- Lyapunov: V, W and the decay W(X, U(X)) < 0 ---------------------------------------


def test_lyapunov_V_formula() -> None:
    X = np.array([[3.0, -4.0, 0.0], [-1.0, 0.0, 0.5]])
    e = heading_error(X)
    np.testing.assert_allclose(lyapunov_V(X, 2.0), [25.0 + 2 * e[0] ** 2, 1.0 + 0.5],
                               rtol=1e-15)


@given(
    st.floats(1e-3, 1e3), st.floats(-math.pi, math.pi), st.floats(-5.0, 5.0),
    st.floats(-0.5, 0.5), st.floats(-2.0, 2.0), st.floats(0.1, 10.0),
)
def test_W_matches_time_derivative_of_V(r, phi, e, u1, u2, gamma) -> None:
    """W(X, U) of (3) is dV/dt along (1) for any held U (central difference)."""
    X = _pose(r, phi, e)
    ew = float(heading_error(X))
    assume(abs(abs(ew) - math.pi) > 1e-3)  # V is not differentiable at |e| = pi
    from etnav.model.unicycle import arc_step

    h = 1e-5 * min(1.0, r)
    Vp = lyapunov_V(arc_step(X, [u1, u2], h), gamma)
    Vm = lyapunov_V(arc_step(X, [u1, u2], -h), gamma)
    W = float(lyapunov_W(X, [u1, u2], gamma))
    dV = (Vp - Vm) / (2 * h)
    scale = abs(u1) * r + gamma * (abs(u2) + abs(u1) / r) + 1.0
    roundoff = 8 * EPS * float(Vp + Vm) / h  # cancellation in the difference quotient
    assert abs(dV - W) <= 1e-5 * scale + roundoff


ratio = st.floats(1.0, 5.0, exclude_min=True)
lim = st.floats(0.05, 5.0)
err = st.one_of(
    st.floats(1e-6, math.pi) | st.floats(-math.pi, -1e-6),
    st.sampled_from([-math.pi, math.pi / 2, -math.pi / 2, 1e-6, -1e-6]),
)


@given(
    st.floats(1e-3, 1e3), st.floats(-math.pi, math.pi), err,
    st.floats(0.05, 20.0), ratio, ratio, lim, lim, st.floats(0.05, 20.0),
)
def test_W_negative_under_conditions_7_8(r, phi, e, k1, k2r, etar, u1max, u2max, gamma) -> None:
    """Theorem 1: W(X, U(X)) < 0 whenever r > 0 and e != 0, if (7)-(8) hold.

    Region: 1e-3 <= r <= 1e3 m, 1e-6 <= |e| <= pi (so that W does not underflow),
    gains from ratios in (1, 5] of the bounds, limits in [0.05, 5], gamma in [0.05, 20].
    """
    limits = Limits(u1max, u2max)
    g = Gains.from_ratios(k1, k2r, etar, limits)
    assert not g.check(limits)
    X = _pose(r, phi, e)
    assume(float(heading_error(X)) != 0.0)
    U = control_law(X, g.k1, g.k2, g.eta, u1max, u2max)
    W = float(lyapunov_W(X, U, gamma))
    assert W < 0.0, (X.tolist(), U.tolist(), W)


# --- Lemmas 1 and 2 -------------------------------------------------------------------


@given(coord, coord, heading, pos, pos, pos, pos, pos)
def test_lemma_1(x, y, th, k1, k2, eta, u1max, u2max) -> None:
    """|dtheta_d/dt| <= kappa_max |e| everywhere, for any gains (no condition needed).

    The slack 1e-14 in |e| covers the rounding of e and of x sin(th) - y cos(th).
    """
    X = np.array([x, y, th])
    u1 = control_law(X, k1, k2, eta, u1max, u2max)[0]
    thd = abs(float(desired_heading_rate(X, u1)))
    e = abs(float(heading_error(X)))
    assert thd <= float(kappa_max(k1, u1max)) * (e + 1e-14)


@given(
    st.floats(1e-3, 1e3), st.floats(-math.pi, math.pi), st.floats(0.0, 1.0),
    st.floats(0.05, 20.0), ratio, ratio, lim, lim,
)
def test_lemma_2(r, phi, frac, k1, k2r, etar, u1max, u2max) -> None:
    """|dtheta_d/dt| <= kappa_min < u2max for |e| >= 1/(k2 + kappa_max/u2max) under (7)."""
    limits = Limits(u1max, u2max)
    g = Gains.from_ratios(k1, k2r, etar, limits)
    km = float(kappa_max(g.k1, u1max))
    kb = g.k2 + km / u2max
    e0 = 1.0 / kb
    assume(e0 < math.pi)
    e = e0 + frac * (math.pi - e0)
    for sign in (1.0, -1.0):
        X = _pose(r, phi, sign * e)
        u1 = control_law(X, g.k1, g.k2, g.eta, u1max, u2max)[0]
        thd = abs(float(desired_heading_rate(X, u1)))
        kmin = float(kappa_min(g.k1, g.k2, g.eta, u1max, u2max))
        assert thd <= kmin * (1 + 1e-12)
        assert kmin < u2max


# --- gain bounds: the paper's formulas written out ------------------------------------


@given(st.floats(0.01, 50.0), st.floats(0.01, 50.0), st.floats(0.01, 50.0), lim, lim)
def test_gain_bound_formulas(k1, k2, eta, u1max, u2max) -> None:
    km = math.sqrt(2) * k1 * u1max
    assert float(kappa_max(k1, u1max)) == pytest.approx(km, rel=1e-14)
    assert float(k2_min(k1, u1max, u2max)) == pytest.approx(km / u2max, rel=1e-14)
    kb = k2 + km / u2max
    first = math.exp(-1) * (k1 * u1max / u2max) ** 2
    second = -(kb**2) * math.log(u2max * kb / km)
    assert float(eta_min(k1, k2, u1max, u2max)) == pytest.approx(max(first, second), rel=1e-12)
    kmin = km * max(math.exp(-0.5) / math.sqrt(2 * eta), math.exp(-eta / kb**2) / kb)
    assert float(kappa_min(k1, k2, eta, u1max, u2max)) == pytest.approx(kmin, rel=1e-12)
    if k2 > km / u2max:
        # reading-the-paper: the second term of (7) is negative whenever (8) holds
        assert second < 0


def test_gain_bounds_broadcast() -> None:
    k1 = np.array([1.0, 2.0, 4.0])
    assert k2_min(k1).shape == (3,)
    np.testing.assert_allclose(k2_min(k1), math.sqrt(2) * k1 * 0.5 / 1.65, rtol=1e-15)
    assert eta_min(k1, 3.0).shape == (3,)
