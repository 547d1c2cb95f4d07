"""Unicycle kinematics (1): wrap, right-hand side and the exact arc propagation.

References: a tight-tolerance ODE solution (DOP853, rtol 1e-12) and a 40-digit mpmath
evaluation of the textbook arc formula.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from etnav.model.unicycle import arc_step, unicycle_rhs, wrap_angle

# the NumPy model's values pinned against its formulas
# (docs/developer.md, "Same bits across machines")
pytestmark = pytest.mark.numerics


finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
angle = st.floats(-50.0, 50.0, allow_nan=False)


def _ang_diff(a: float, b: float) -> float:
    """Distance between two angles on the circle."""
    d = (a - b) % (2 * math.pi)
    return min(d, 2 * math.pi - d)


# --- wrap_angle -----------------------------------------------------------------------


@given(angle)
def test_wrap_range_and_congruence(a: float) -> None:
    w = float(wrap_angle(a))
    assert -math.pi <= w < math.pi
    # same angle on the circle (to the rounding of a at |a| <= 50)
    assert _ang_diff(w, a) < 1e-13


def test_wrap_boundary_is_deterministic() -> None:
    # the paper's convention theta in [-pi, pi): pi goes to -pi, -pi stays
    assert float(wrap_angle(math.pi)) == -math.pi
    assert float(wrap_angle(-math.pi)) == -math.pi
    assert float(wrap_angle(3 * math.pi)) == -math.pi
    assert float(wrap_angle(0.0)) == 0.0
    w = wrap_angle(np.array([[0.5, 7.0], [-7.0, 2 * math.pi]]))
    assert w.shape == (2, 2)
    np.testing.assert_allclose(w, [[0.5, 7.0 - 2 * math.pi], [-7.0 + 2 * math.pi, 0.0]],
                               atol=1e-15)


# --- unicycle_rhs ---------------------------------------------------------------------


def test_rhs_formula_and_broadcast() -> None:
    rng = np.random.default_rng(1)
    X = rng.normal(size=(4, 5, 3))
    U = rng.normal(size=(4, 5, 2))
    f = unicycle_rhs(X, U)
    assert f.shape == (4, 5, 3)
    np.testing.assert_array_equal(f[..., 0], U[..., 0] * np.cos(X[..., 2]))
    np.testing.assert_array_equal(f[..., 1], U[..., 0] * np.sin(X[..., 2]))
    np.testing.assert_array_equal(f[..., 2], U[..., 1])
    # one control for many states
    f1 = unicycle_rhs(X, np.array([0.3, -0.2]))
    assert f1.shape == (4, 5, 3)
    np.testing.assert_array_equal(f1[..., 2], -0.2)


# --- arc_step against an ODE solution -------------------------------------------------

ODE_CASES = [
    # (u1, u2, h)
    (0.5, 1.65, 0.2),
    (0.5, -1.65, 0.2),
    (-0.4, 0.7, 0.2),  # negative u1 (reversing)
    (0.5, 0.0, 0.2),  # straight line
    (-0.5, 0.0, 3.0),
    (0.5, 1e-12, 0.2),  # tiny u2
    (0.3, -1e-12, 7.0),
    (0.5, 1e-6, 10.0),
    (0.5, 1.65, 40.0),  # large h: many full turns
    (-0.25, -0.9, 25.0),
    (0.0, 1.0, 2.0),  # rotation in place
    (0.5, 0.3, -1.5),  # backwards in time
]


@pytest.mark.parametrize(("u1", "u2", "h"), ODE_CASES)
def test_arc_step_matches_ode(u1: float, u2: float, h: float) -> None:
    rng = np.random.default_rng(abs(hash((u1, u2, h))) % 2**32)
    for _ in range(4):
        X0 = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-math.pi, math.pi)])
        sol = solve_ivp(
            lambda t, z: [u1 * math.cos(z[2]), u1 * math.sin(z[2]), u2],
            (0.0, h), X0, method="DOP853", rtol=1e-12, atol=1e-13,
        )
        assert sol.success
        ref = sol.y[:, -1]
        got = arc_step(X0, [u1, u2], h)
        assert abs(got[0] - ref[0]) < 1e-9
        assert abs(got[1] - ref[1]) < 1e-9
        assert _ang_diff(got[2], ref[2]) < 1e-9
        assert -math.pi <= got[2] < math.pi


def test_arc_step_broadcasts_over_leading_axes() -> None:
    rng = np.random.default_rng(2)
    X = rng.normal(size=(3, 4, 3))
    U = rng.normal(size=(3, 4, 2))
    h = rng.uniform(0, 1, size=(3, 4))
    out = arc_step(X, U, h)
    assert out.shape == (3, 4, 3)
    for i in range(3):
        for j in range(4):
            np.testing.assert_array_equal(out[i, j], arc_step(X[i, j], U[i, j], h[i, j]))


# --- the half-angle form near u2 = 0 against 40 digits ---------------------------------


def _mp_arc(x: float, y: float, th: float, u1: float, u2: float, h: float):
    """Textbook arc ``(u1/u2)(sin(th + u2 h) - sin th)`` in extended precision.

    The working precision is 40 digits plus the digits lost to cancellation
    (``-log10 |u2 h|``), so at least 40 significant digits survive.
    """
    if u2 == 0.0:
        with mpmath.workdps(40):
            L = mpmath.mpf(u1) * h
            return (float(x + L * mpmath.cos(th)), float(y + L * mpmath.sin(th)))
    lost = max(0, int(-math.log10(abs(u2 * h))) + 5)
    with mpmath.workdps(40 + lost):
        X, Y, TH = mpmath.mpf(x), mpmath.mpf(y), mpmath.mpf(th)
        U1, U2, H = mpmath.mpf(u1), mpmath.mpf(u2), mpmath.mpf(h)
        dx = U1 / U2 * (mpmath.sin(TH + U2 * H) - mpmath.sin(TH))
        dy = -U1 / U2 * (mpmath.cos(TH + U2 * H) - mpmath.cos(TH))
        return float(X + dx), float(Y + dy)


@pytest.mark.parametrize(
    "u2", [0.0, 1e-300, -1e-15, 1e-12, -1e-9, 3e-7, 1e-5, -1e-3, 0.1, 1.65]
)
def test_half_angle_form_against_mpmath(u2: float) -> None:
    rng = np.random.default_rng(7)
    for _ in range(5):
        x, y = rng.uniform(-2, 2, size=2)
        th = rng.uniform(-math.pi, math.pi)
        u1 = rng.uniform(-0.5, 0.5)
        h = rng.uniform(0.01, 2.0)
        rx, ry = _mp_arc(x, y, th, u1, u2, h)
        got = arc_step([x, y, th], [u1, u2], h)
        # a few ulps of the coordinates (|x| <= 3): far below what the textbook float
        # formula achieves at tiny u2 (it loses ~ eps / |u2 h| relative)
        tol = 8 * np.spacing(3.0)
        assert abs(got[0] - rx) <= tol, (x, y, th, u1, u2, h)
        assert abs(got[1] - ry) <= tol, (x, y, th, u1, u2, h)


# --- algebraic properties (Hypothesis) -------------------------------------------------

small = st.floats(-3.0, 3.0, allow_nan=False)
u1s = st.floats(-0.5, 0.5, allow_nan=False)
u2s = st.one_of(st.floats(-2.0, 2.0, allow_nan=False), st.sampled_from([0.0, 1e-12, -1e-12]))
hs = st.floats(0.0, 5.0, allow_nan=False)


@given(small, small, angle, u1s, u2s, hs, hs)
def test_arc_step_semigroup(x, y, th, u1, u2, h1, h2) -> None:
    """Going h1 then h2 under the same control is going h1 + h2."""
    U = [u1, u2]
    a = arc_step(arc_step([x, y, th], U, h1), U, h2)
    b = arc_step([x, y, th], U, h1 + h2)
    assert abs(a[0] - b[0]) < 1e-12 and abs(a[1] - b[1]) < 1e-12
    assert _ang_diff(a[2], b[2]) < 1e-12


@given(small, small, angle, u1s, u2s, hs)
def test_arc_step_reversible_and_speed(x, y, th, u1, u2, h) -> None:
    """Running back for h returns to the start; the chord is at most |u1| h long."""
    X1 = arc_step([x, y, th], [u1, u2], h)
    X0 = arc_step(X1, [u1, u2], -h)
    assert abs(X0[0] - x) < 1e-12 and abs(X0[1] - y) < 1e-12
    assert _ang_diff(X0[2], th) < 1e-12
    chord = math.hypot(X1[0] - x, X1[1] - y)
    assert chord <= abs(u1) * h * (1 + 1e-12) + 1e-15
