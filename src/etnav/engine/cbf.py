"""The safety filter's compiled parts: the exact solution of a two-variable QP, and the
control-barrier-function rows of a unicycle.

The QP (per robot and sample)::

    minimise (u1 - r1)^2 + w (u2 - r2)^2   subject to   A u <= b,  |u1| <= u1max,
                                                          |u2| <= u2max

has at most a few rows. Its optimum lies where the fewest constraints are active: the
reference itself, the projection (in the ``w``-weighted norm) onto one constraint's line,
or the meeting point of two lines. :func:`qp2` tries them all and keeps the feasible
candidate of least cost: exact, branch-light, and checked against a general QP solver
(Clarabel through qpsolvers) in ``tests/test_cbf.py``. When no candidate is feasible
(the robot is already inside a safety margin that its box cannot leave) it returns the
command that violates the rows least in the worst case among the candidates, with
``ok = False``.

The rows (:func:`unicycle_rows`) are the barrier certificates of the Robotarium's
unicycles (Wilson et al., "The Robotarium: Globally impactful opportunities,
challenges, and lessons learned in remote-access, distributed control of multirobot
systems", IEEE Control Systems Magazine 40(1), 2020; ``rps.utilities.barrier_certificates``,
``create_unicycle_barrier_certificate``): a point ``l`` ahead of the axle,
``p = [x + l cos(theta), y + l sin(theta)]``, moves as ``dp/dt = T(theta) u`` with
``T = [[cos, -l sin], [sin, l cos]]``, a single integrator; for a neighbour's point
``q`` at safe distance ``D``, ``h = |p - q|^2 - D^2`` and the row
``-2 (p - q)^T T u <= (gamma / 2) h`` (each robot takes half: both filter); for an
obstacle's nearest point ``c`` at distance ``D``, ``-2 (p - c)^T T u <= gamma h``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .jit import CACHE

#: Relative tolerance of the feasibility test of a candidate.
FEAS_TOL = 1e-9


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def qp2(r1, r2, w, A, b, m, u1max, u2max):  # pragma: no cover - compiled
    """The QP of the module doc for the first ``m`` rows of ``A`` (K, 2), ``b`` (K,);
    returns ``(u1, u2, ok)``. The box is added here as four rows."""
    sw = math.sqrt(w)
    G = np.empty((1, m + 4, 2))
    h = np.empty((1, m + 4))
    for k in range(m):
        G[0, k, 0] = A[k, 0]
        G[0, k, 1] = A[k, 1] / sw
        h[0, k] = b[k]
    return qp2_rows(r1, r2, sw, G, h, 0, m, u1max, u2max)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def qp2_rows(r1, r2, sw, G, h, i, m, u1max, u2max):  # pragma: no cover - compiled
    """:func:`qp2` on rows already scaled (``G[i, k] = (a_k1, a_k2 / sqrt(w))``,
    ``h[i, k] = b_k`` for ``k < m``) in the scratch rows ``i`` of ``G`` (N, >= m + 4, 2),
    ``h`` (N, >= m + 4), which get the box in rows ``m .. m + 3`` (the rows are then
    normalised and compacted in place: scratch); ``sw = sqrt(w)``.
    Allocates nothing (the fleet engine calls it per robot and sample)."""
    # rows in the scaled variables v = (u1, sqrt(w) u2): the cost becomes |v - r|^2
    M = m + 4
    G[i, m, 0], G[i, m, 1], h[i, m] = 1.0, 0.0, u1max
    G[i, m + 1, 0], G[i, m + 1, 1], h[i, m + 1] = -1.0, 0.0, u1max
    G[i, m + 2, 0], G[i, m + 2, 1], h[i, m + 2] = 0.0, 1.0 / sw, u2max
    G[i, m + 3, 0], G[i, m + 3, 1], h[i, m + 3] = 0.0, -1.0 / sw, u2max
    # each row normalised (|G_k| = 1: a candidate's violation is G_k v - h_k), and the
    # rows that the box implies dropped: they cannot be active, so the optimum is the
    # same, and the candidates (pairs of rows: cubic in the rows) are far fewer. Far
    # from every neighbour, only the box is left.
    lim1 = u1max
    lim2 = u2max * sw
    k = 0
    for p in range(M):
        n = math.hypot(G[i, p, 0], G[i, p, 1])
        if n == 0.0:  # a zero row constrains nothing that a candidate can change
            continue
        g1 = G[i, p, 0] / n
        g2 = G[i, p, 1] / n
        hh = h[i, p] / n
        if p < m and hh > (abs(g1) * lim1 + abs(g2) * lim2) * (1.0 + 1e-9) + 1e-12:
            continue
        G[i, k, 0] = g1
        G[i, k, 1] = g2
        h[i, k] = hh
        k += 1
    M = k
    q1 = r1
    q2 = r2 * sw
    scale = 1.0 + abs(q1) + abs(q2) + u1max + u2max * sw
    best = np.inf
    b1 = 0.0
    b2 = 0.0
    fb = np.inf  # the least worst violation, for an infeasible QP
    f1 = 0.0
    f2 = 0.0
    # candidates: the reference (i = j = -1), one line (j = -1), two lines
    for p in range(-1, M):
        for q in range(p, M):
            if p == -1 and q != -1:
                break
            if p == -1:
                v1, v2 = q1, q2
            elif q == p:  # the projection onto the line (a unit normal)
                t = G[i, p, 0] * q1 + G[i, p, 1] * q2 - h[i, p]
                v1, v2 = q1 - t * G[i, p, 0], q2 - t * G[i, p, 1]
            else:
                det = G[i, p, 0] * G[i, q, 1] - G[i, p, 1] * G[i, q, 0]
                if abs(det) <= 1e-14 * (abs(G[i, p, 0]) + abs(G[i, p, 1])) * (
                        abs(G[i, q, 0]) + abs(G[i, q, 1])):
                    continue
                v1 = (h[i, p] * G[i, q, 1] - G[i, p, 1] * h[i, q]) / det
                v2 = (G[i, p, 0] * h[i, q] - h[i, p] * G[i, q, 0]) / det
            viol = -np.inf
            for k in range(M):
                x = G[i, k, 0] * v1 + G[i, k, 1] * v2 - h[i, k]
                if x > viol:
                    viol = x
            c = (v1 - q1) ** 2 + (v2 - q2) ** 2
            if viol <= FEAS_TOL * scale:
                if p == -1:  # the reference is feasible: nothing costs less
                    return q1, q2 / sw, True
                if c < best:
                    best, b1, b2 = c, v1, v2
            elif viol < fb:
                fb, f1, f2 = viol, v1, v2
    if best < np.inf:
        return b1, b2 / sw, True
    # infeasible: the least-violating candidate, clipped into the box
    return (min(max(f1, -u1max), u1max), min(max(f2 / sw, -u2max), u2max), False)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def unicycle_rows(x, y, th, l, others, D, share, gamma, A, b, start):  # pragma: no cover
    """Write the barrier rows of a unicycle at ``(x, y, th)`` with look-ahead ``l`` (m)
    against ``others`` (K, 2): points it must keep at distances ``D`` (K,) (m), each
    row's right side times ``share`` (0.5 for a robot that filters too, 1 for an
    obstacle), into ``A[start:]``, ``b[start:]``; returns the next free row."""
    c = math.cos(th)
    s = math.sin(th)
    px = x + l * c
    py = y + l * s
    k = start
    for j in range(others.shape[0]):
        dx = px - others[j, 0]
        dy = py - others[j, 1]
        hh = dx * dx + dy * dy - D[j] * D[j]
        # -2 d^T T u <= share gamma h, with T = [[c, -l s], [s, l c]]
        A[k, 0] = -2.0 * (dx * c + dy * s)
        A[k, 1] = -2.0 * l * (-dx * s + dy * c)
        b[k] = share[j] * gamma * hh
        k += 1
    return k
