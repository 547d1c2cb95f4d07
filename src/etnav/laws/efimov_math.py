"""The bounded, discontinuous position stabiliser (5), its Lyapunov function (3) and
the gain conditions (7), (8).

All functions are pure and batch-first: states ``X`` are ``(..., 3)`` arrays
``[x, y, theta]`` in m, m, rad; controls ``U`` are ``(..., 2)`` arrays ``[u1, u2]`` in
m/s and rad/s. Scalar parameters broadcast against the leading axes. The waypoint is
the origin (shift coordinates to regulate to another point).

The compiled engine (:mod:`etnav.engine.kernel`) evaluates the same formulas in scalar form;
the tests check the two against each other.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model.unicycle import wrap_angle

__all__ = [
    "control_law",
    "desired_heading",
    "desired_heading_rate",
    "eta_min",
    "heading_error",
    "k2_min",
    "kappa_max",
    "kappa_min",
    "lyapunov_V",
    "lyapunov_W",
    "rho",
    "saturate",
]

F = NDArray[np.float64]


def _xyth(X: ArrayLike) -> tuple[F, F, F]:
    X = np.asarray(X, dtype=np.float64)
    return X[..., 0], X[..., 1], X[..., 2]


def desired_heading(X: ArrayLike) -> F:
    """Desired heading ``theta_d = atan2(-y, -x)``: the direction from robot to waypoint.

    The paper writes ``arctan(y/x) - pi``, which points at the origin only for ``x > 0``;
    the four-quadrant form satisfies identities (2) everywhere. Shape ``(...)``, rad.
    """
    x, y, _ = _xyth(X)
    return np.arctan2(-y, -x)


def heading_error(X: ArrayLike) -> F:
    """Heading error ``e = wrap(theta - theta_d)`` in ``[-pi, pi)``. Shape ``(...)``, rad."""
    _, _, th = _xyth(X)
    return wrap_angle(th - desired_heading(X))


def desired_heading_rate(X: ArrayLike, u1: ArrayLike) -> F:
    """Time derivative (4) of ``theta_d``: ``u1 (x sin(theta) - y cos(theta)) / (x^2 + y^2)``.

    Returns 0 at the origin, where (4) is singular (it never happens while ``r > eps``).
    Shape ``(...)``, rad/s.
    """
    x, y, th = _xyth(X)
    r2 = x * x + y * y
    num = np.asarray(u1, dtype=np.float64) * (x * np.sin(th) - y * np.cos(th))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(r2 > 0.0, num / np.where(r2 > 0.0, r2, 1.0), 0.0)


def saturate(s: ArrayLike, umax: ArrayLike) -> F:
    """Saturation ``phi_i(s) = umax * clip(s, -1, 1)`` of (5)."""
    return np.asarray(umax, dtype=np.float64) * np.clip(np.asarray(s, dtype=np.float64), -1, 1)


def rho(e: ArrayLike, eta: ArrayLike) -> F:
    """Speed reduction ``rho(e) = exp(-eta e^2)`` of (5); in ``[exp(-eta pi^2), 1]``."""
    e = np.asarray(e, dtype=np.float64)
    return np.exp(-np.asarray(eta, dtype=np.float64) * e * e)


def control_law(
    X: ArrayLike,
    k1: ArrayLike,
    k2: ArrayLike,
    eta: ArrayLike,
    u1max: ArrayLike = 0.5,
    u2max: ArrayLike = 1.65,
) -> F:
    """The bounded feedback (5).

    ``u1 = -rho(e) phi_1(k1 (x cos(theta) + y sin(theta)))``,
    ``u2 = -phi_2(k2 e - dtheta_d/dt / u2max)``, with ``dtheta_d/dt`` from (4) evaluated
    with this ``u1``.

    Parameters
    ----------
    X : (..., 3) array
        State relative to the waypoint.
    k1, k2, eta : float or array
        Gains (> 0), broadcast against ``X[..., 0]``.
    u1max, u2max : float or array
        Velocity bounds, m/s and rad/s.

    Returns
    -------
    (..., 2) array
        ``[u1, u2]`` with ``|u1| <= u1max`` and ``|u2| <= u2max``.
    """
    x, y, th = _xyth(X)
    e = heading_error(X)
    u1 = -rho(e, eta) * saturate(np.asarray(k1) * (x * np.cos(th) + y * np.sin(th)), u1max)
    thd_dot = desired_heading_rate(X, u1)
    u2 = -saturate(np.asarray(k2) * e - thd_dot / np.asarray(u2max, dtype=np.float64), u2max)
    return np.stack(np.broadcast_arrays(u1, u2), axis=-1)


def lyapunov_V(X: ArrayLike, gamma: ArrayLike = 1.0) -> F:
    """Lyapunov function ``V = x^2 + y^2 + gamma e^2`` of Section III. Shape ``(...)``."""
    x, y, _ = _xyth(X)
    e = heading_error(X)
    return x * x + y * y + np.asarray(gamma, dtype=np.float64) * e * e


def lyapunov_W(X: ArrayLike, U: ArrayLike, gamma: ArrayLike = 1.0) -> F:
    """Derivative (3) of ``V`` along (1) under the control ``U`` (not necessarily (5)).

    ``W(X, U) = 2 u1 (x cos(theta) + y sin(theta)) + 2 gamma e (u2 - dtheta_d/dt)``, with
    ``dtheta_d/dt`` from (4) for this ``u1``. Shape ``(...)``, m^2/s.
    """
    x, y, th = _xyth(X)
    U = np.asarray(U, dtype=np.float64)
    u1, u2 = U[..., 0], U[..., 1]
    e = heading_error(X)
    thd_dot = desired_heading_rate(X, u1)
    return 2.0 * u1 * (x * np.cos(th) + y * np.sin(th)) + 2.0 * np.asarray(gamma) * e * (
        u2 - thd_dot
    )


# --- gain conditions -----------------------------------------------------------------


def kappa_max(k1: ArrayLike, u1max: ArrayLike = 0.5) -> F:
    """Lemma 1: ``|dtheta_d/dt| <= kappa_max |e|`` with ``kappa_max = sqrt(2) k1 u1max``."""
    return np.sqrt(2.0) * np.asarray(k1, dtype=np.float64) * np.asarray(u1max, dtype=np.float64)


def k2_min(k1: ArrayLike, u1max: ArrayLike = 0.5, u2max: ArrayLike = 1.65) -> F:
    """Condition (8): ``k2 > kappa_max / u2max = sqrt(2) k1 u1max / u2max``."""
    return kappa_max(k1, u1max) / np.asarray(u2max, dtype=np.float64)


def _k2_bar(k1: ArrayLike, k2: ArrayLike, u1max: ArrayLike, u2max: ArrayLike) -> F:
    return np.asarray(k2, dtype=np.float64) + k2_min(k1, u1max, u2max)


def eta_min(
    k1: ArrayLike, k2: ArrayLike, u1max: ArrayLike = 0.5, u2max: ArrayLike = 1.65
) -> F:
    """Condition (7) on ``eta`` (both terms of the max are kept).

    ``eta > max{exp(-1) (k1 u1max/u2max)^2, -(k2 + kappa_max/u2max)^2 ln(u2max
    (k2 + kappa_max/u2max) / kappa_max)}``. The second term is negative whenever (8)
    holds, so in practice the first one is the bound.
    """
    km = kappa_max(k1, u1max)
    kb = _k2_bar(k1, k2, u1max, u2max)
    u2 = np.asarray(u2max, dtype=np.float64)
    first = np.exp(-1.0) * (np.asarray(k1) * np.asarray(u1max) / u2) ** 2
    second = -(kb**2) * np.log(u2 * kb / km)
    return np.maximum(first, second)


def kappa_min(
    k1: ArrayLike,
    k2: ArrayLike,
    eta: ArrayLike,
    u1max: ArrayLike = 0.5,
    u2max: ArrayLike = 1.65,
) -> F:
    """Lemma 2: the bound ``kappa_min`` on ``|dtheta_d/dt|`` away from ``e = 0``.

    ``kappa_max max{exp(-1/2) / sqrt(2 eta), exp(-eta / kb^2) / kb}`` with
    ``kb = k2 + kappa_max / u2max``; (6) asks ``kappa_min < u2max``.
    """
    km = kappa_max(k1, u1max)
    kb = _k2_bar(k1, k2, u1max, u2max)
    eta = np.asarray(eta, dtype=np.float64)
    return km * np.maximum(np.exp(-0.5) / np.sqrt(2.0 * eta), np.exp(-eta / kb**2) / kb)
