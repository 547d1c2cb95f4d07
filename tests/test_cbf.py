"""The safety filter: the exact two-variable QP against a general QP solver (Clarabel
through qpsolvers) on random instances, the barrier rows against a finite difference of
``h``, and a closed-loop swap on a circle that collides without the filter and not with
it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from qpsolvers import solve_qp

from etnav.engine.cbf import qp2, unicycle_rows
from etnav.errors import ValidationError
from etnav.laws.efimov_math import control_law
from etnav.world import contacts
from etnav.world.avoidance import SafetyFilter, filter_commands


def _reference(r: np.ndarray, w: float, A: np.ndarray, b: np.ndarray, u1max: float,
               u2max: float) -> np.ndarray | None:
    P = np.diag([2.0, 2.0 * w])
    q = np.array([-2.0 * r[0], -2.0 * w * r[1]])
    lb, ub = np.array([-u1max, -u2max]), np.array([u1max, u2max])
    return solve_qp(P, q, A if len(A) else None, b if len(b) else None, lb=lb, ub=ub,
                    solver="clarabel")


@pytest.mark.filterwarnings("ignore::UserWarning")  # qpsolvers: sparse conversion, status
def test_exact_qp_matches_clarabel_on_random_instances() -> None:
    rng = np.random.default_rng(11)
    checked = infeasible = 0
    for _ in range(400):
        m = int(rng.integers(0, 6))
        A = rng.normal(size=(m, 2))
        b = rng.normal(size=m) * rng.uniform(0.1, 1.5)
        r = rng.normal(size=2) * 1.5
        w = float(rng.uniform(0.02, 2.0))
        u1max, u2max = 0.5, 1.65
        u1, u2, ok = qp2(r[0], r[1], w, A if m else np.zeros((1, 2)), b if m else np.zeros(1),
                         m, u1max, u2max)
        ref = _reference(r, w, A, b, u1max, u2max)
        if ref is None:  # Clarabel finds no feasible point
            infeasible += 1
            assert not ok
            continue
        assert ok
        cost = (u1 - r[0]) ** 2 + w * (u2 - r[1]) ** 2
        ref_cost = (ref[0] - r[0]) ** 2 + w * (ref[1] - r[1]) ** 2
        assert cost <= ref_cost + 1e-6  # optimal
        assert np.all(A @ np.array([u1, u2]) <= b + 1e-7)  # and feasible
        assert abs(u1) <= u1max + 1e-12 and abs(u2) <= u2max + 1e-12
        assert np.allclose([u1, u2], ref, atol=1e-4)  # the optimum is unique
        checked += 1
    assert checked > 250 and infeasible > 5  # both kinds were exercised


def test_a_feasible_reference_is_returned_unchanged() -> None:
    A = np.array([[1.0, 0.0]])
    u1, u2, ok = qp2(0.2, -0.3, 0.1, A, np.array([1.0]), 1, 0.5, 1.65)
    assert ok and (u1, u2) == (0.2, -0.3)


def test_barrier_row_is_the_derivative_of_h() -> None:
    rng = np.random.default_rng(2)
    for _ in range(50):
        x, y, th = rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-math.pi, math.pi)
        q = rng.uniform(-2, 2, (1, 2))
        u = rng.uniform(-0.5, 0.5, 2)
        l, D = 0.05, 0.6
        A, b = np.zeros((1, 2)), np.zeros(1)
        unicycle_rows(x, y, th, l, q, np.array([D]), np.array([1.0]), 1.0, A, b, 0)

        def h(t: float, x: float = x, y: float = y, th: float = th, u: np.ndarray = u,
              q: np.ndarray = q, l: float = l, D: float = D) -> float:
            # along the motion under u (exact to first order in t, all the derivative needs)
            tt = th + u[1] * t
            xs = x + u[0] * t * math.cos(th + 0.5 * u[1] * t)
            ys = y + u[0] * t * math.sin(th + 0.5 * u[1] * t)
            px, py = xs + l * math.cos(tt), ys + l * math.sin(tt)
            return (px - q[0, 0]) ** 2 + (py - q[0, 1]) ** 2 - D * D

        dt = 1e-6
        dh = (h(dt) - h(-dt)) / (2 * dt)
        assert -A[0] @ u == pytest.approx(dh, rel=1e-5, abs=1e-8)  # row: -dh/dt <= g h
        assert b[0] == pytest.approx(h(0.0))


def _swap(n: int, avoid: bool, steps: int = 900, dt: float = 0.05) -> np.ndarray:
    """Robots on a circle of radius 3 m swap to the antipodes under law (5) (continuous
    feedback, exact arcs at 20 Hz), filtered or not; returns the poses (N, steps, 3)."""
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    X = np.c_[3 * np.cos(a), 3 * np.sin(a), a + np.pi]
    goal = -X[:, :2]
    out = np.empty((n, steps, 3))
    for k in range(steps):
        out[:, k] = X
        rel = np.c_[X[:, :2] - goal, X[:, 2]]
        u = np.asarray(control_law(rel, 2.0, 1.5, 0.25, 0.5, 1.65))
        if avoid:
            u, _, _ = filter_commands(X, u, 0.25, 0.5, 1.65, SafetyFilter())
        X = X.copy()
        X[:, 0] += u[:, 0] * dt * np.cos(X[:, 2] + 0.5 * u[:, 1] * dt)
        X[:, 1] += u[:, 0] * dt * np.sin(X[:, 2] + 0.5 * u[:, 1] * dt)
        X[:, 2] += u[:, 1] * dt
    return out


def test_swap_collides_without_the_filter_and_not_with_it() -> None:
    free = contacts(_swap(6, False), 0.25)
    assert len(free.pairs) > 0
    safe = contacts(_swap(6, True), 0.25)
    assert len(safe.pairs) == 0
    assert np.nanmin(safe.min_gap) > -1e-3


@pytest.mark.parametrize("field, value", [("margin", -0.1), ("sense_radius", 0.0),
                                          ("gamma", float("nan")), ("lookahead", -1.0),
                                          ("turn_weight", float("inf"))])
def test_bad_filter_parameters_name_the_field(field: str, value: float) -> None:
    with pytest.raises(ValidationError, match=field):
        SafetyFilter(**{field: value})
