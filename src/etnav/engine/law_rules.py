"""Compiled rules of the built-in laws beside the paper's (5): ``aicardi``,
``move-to-point`` and ``turn-then-go`` (see :mod:`etnav.laws.aicardi`,
:mod:`etnav.laws.move_to_point`, :mod:`etnav.laws.turn_then_go` for their equations,
sources and properties, and their NumPy mirrors, which the tests compare with these).

Every rule has the seam's signature (:mod:`etnav.engine.step`):
``control(lp, x, y, th, c, s, e, r2, u1max, u2max) -> (u1, u2)`` and
``W(lp, x, y, th, c, s, e, r2, u1, u2) -> float``, with the engine's exactly carried
``(c, s) = (cos th, sin th)``, heading error ``e = wrap(th - atan2(-y, -x))`` in
``[-pi, pi)`` and ``r2 = x^2 + y^2``. Each law's row is ``lp = [gain, gain, gamma]``:
the weight ``gamma`` of ``V`` is always ``lp[2]``.

They are dispatched by :func:`etnav.engine.step.builtin_control` and
:func:`etnav.engine.step.builtin_W` on the law's id and inlined there
(``inline="always"``), as the paper's law is: a real call would update the row's
reference count at every tick.
"""

from __future__ import annotations

import math

import numba as nb

from .jit import CACHE


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def clip(v: float, lim: float) -> float:
    """``v`` clipped to ``[-lim, lim]`` (``lim > 0``), as ``numpy.clip(v, -lim, lim)``."""
    if v > lim:
        return lim
    if v < -lim:
        return -lim
    return v


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def paper_W(x, y, c, s, e, r2, u1, u2, gamma):
    """``W`` (3) of the paper's ``V = x^2 + y^2 + gamma e^2`` under ``(u1, u2)``:
    ``2 u1 p + 2 gamma e (u2 - u1 q / r2)``, the same operations as
    :func:`etnav.engine.step.lyap_W` (hence the same bits)."""
    p = x * c + y * s
    q = x * s - y * c
    thd_dot = u1 * q / r2 if r2 > 0.0 else 0.0
    return 2.0 * u1 * p + 2.0 * gamma * e * (u2 - thd_dot)


# --- aicardi: lp = [ke, ka, gamma] ------------------------------------------------------


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def aicardi_control(lp, x, y, th, c, s, e, r2, u1max, u2max):
    """Aicardi et al.'s polar law, position only, saturated: with the distance
    ``rho = sqrt(r2)`` and the bearing of the waypoint seen from the robot ``a = -e``,
    ``u1 = sat(ke rho cos a)``, ``u2 = sat(ka a + ke cos a sin a)``."""
    ke = lp[0]
    a = -e
    ca = math.cos(a)
    sa = math.sin(a)
    u1 = clip(ke * math.sqrt(r2) * ca, u1max)
    u2 = clip(lp[1] * a + ke * ca * sa, u2max)
    return u1, u2


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def aicardi_W(lp, x, y, th, c, s, e, r2, u1, u2):
    """``W`` of Aicardi's ``V = (rho^2 + gamma a^2) / 2`` (``a = -e``, so ``V`` is half
    the paper's ``V`` and ``W`` half its ``W`` (3): an exact halving, so the (9)-family
    decides the same with either); ``gamma = lp[2]``."""
    return 0.5 * paper_W(x, y, c, s, e, r2, u1, u2, lp[2])


# --- move-to-point: lp = [kv, kh, gamma] ------------------------------------------------


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def move_to_point_control(lp, x, y, th, c, s, e, r2, u1max, u2max):
    """Corke's "moving to a point": ``u1 = min(kv rho, u1max)`` (never backwards),
    ``u2 = clip(kh (theta* - theta), u2max)`` with ``theta* - theta = -e``."""
    u1 = min(lp[0] * math.sqrt(r2), u1max)
    u2 = clip(-lp[1] * e, u2max)
    return u1, u2


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def move_to_point_W(lp, x, y, th, c, s, e, r2, u1, u2):
    """The paper's ``W`` (3) with ``gamma = lp[2]`` (the law has no ``V`` of its own)."""
    return paper_W(x, y, c, s, e, r2, u1, u2, lp[2])


# --- turn-then-go: lp = [e_go, kh, gamma] -----------------------------------------------


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def turn_then_go_control(lp, x, y, th, c, s, e, r2, u1max, u2max):
    """Turn in place at ``u2max`` towards the waypoint while ``|e| >= e_go``; else drive
    with ``u2 = clip(-kh e, u2max)`` at ``u1 = min(u1max, k_go rho)``, ``k_go =
    min(kh e_go, u2max) / (2 sin e_go)``: full speed but near the waypoint, where the
    cap keeps the bearing's drift from pushing ``|e|`` back over ``e_go`` (no chattering
    at the threshold; see :class:`etnav.laws.TurnThenGo`). No mode is remembered."""
    e_go = lp[0]
    if abs(e) < e_go:
        kh = lp[1]
        k_go = min(kh * e_go, u2max) / (2.0 * math.sin(e_go))
        return min(u1max, k_go * math.sqrt(r2)), clip(-kh * e, u2max)
    if e > 0.0:
        return 0.0, -u2max
    return 0.0, u2max


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def turn_then_go_W(lp, x, y, th, c, s, e, r2, u1, u2):
    """The paper's ``W`` (3) with ``gamma = lp[2]`` (the law has no ``V`` of its own)."""
    return paper_W(x, y, c, s, e, r2, u1, u2, lp[2])
