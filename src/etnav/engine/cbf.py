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
def _worst(A, b, m, u1, u2):  # pragma: no cover - compiled
    """Largest violation ``a_k . u - b_k`` over the first ``m`` rows (scaled by |a_k|)."""
    worst = -np.inf
    for k in range(m):
        n = math.hypot(A[k, 0], A[k, 1])
        v = (A[k, 0] * u1 + A[k, 1] * u2 - b[k]) / (n if n > 0.0 else 1.0)
        if v > worst:
            worst = v
    return worst


@nb.njit(cache=CACHE, nogil=True, error_model="numpy")
def qp2(r1, r2, w, A, b, m, u1max, u2max):  # pragma: no cover - compiled
    """The QP of the module doc for the first ``m`` rows of ``A`` (K, 2), ``b`` (K,);
    returns ``(u1, u2, ok)``. The box is added here as four rows."""
    # rows in the scaled variables v = (u1, sqrt(w) u2): the cost becomes |v - r|^2
    sw = math.sqrt(w)
    M = m + 4
    G = np.empty((M, 2))
    h = np.empty(M)
    for k in range(m):
        G[k, 0] = A[k, 0]
        G[k, 1] = A[k, 1] / sw
        h[k] = b[k]
    G[m, 0], G[m, 1], h[m] = 1.0, 0.0, u1max
    G[m + 1, 0], G[m + 1, 1], h[m + 1] = -1.0, 0.0, u1max
    G[m + 2, 0], G[m + 2, 1], h[m + 2] = 0.0, 1.0 / sw, u2max
    G[m + 3, 0], G[m + 3, 1], h[m + 3] = 0.0, -1.0 / sw, u2max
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
    for i in range(-1, M):
        for j in range(i, M):
            if i == -1 and j != -1:
                break
            if i == -1:
                v1, v2 = q1, q2
            elif j == i:
                nn = G[i, 0] * G[i, 0] + G[i, 1] * G[i, 1]
                if nn == 0.0:
                    continue
                t = (G[i, 0] * q1 + G[i, 1] * q2 - h[i]) / nn
                v1, v2 = q1 - t * G[i, 0], q2 - t * G[i, 1]
            else:
                det = G[i, 0] * G[j, 1] - G[i, 1] * G[j, 0]
                if abs(det) <= 1e-14 * (abs(G[i, 0]) + abs(G[i, 1])) * (
                        abs(G[j, 0]) + abs(G[j, 1])):
                    continue
                v1 = (h[i] * G[j, 1] - G[i, 1] * h[j]) / det
                v2 = (G[i, 0] * h[j] - h[i] * G[j, 0]) / det
            viol = -np.inf
            for k in range(M):
                n = math.hypot(G[k, 0], G[k, 1])
                if n == 0.0:
                    continue
                x = (G[k, 0] * v1 + G[k, 1] * v2 - h[k]) / n
                if x > viol:
                    viol = x
            c = (v1 - q1) ** 2 + (v2 - q2) ** 2
            if viol <= FEAS_TOL * scale:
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
