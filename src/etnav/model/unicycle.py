"""Unicycle kinematics (1) and its exact propagation under a held control.

States are ``(..., 3)`` arrays ``[x, y, theta]`` (m, m, rad) and controls ``(..., 2)``
arrays ``[u1, u2]`` (m/s, rad/s). Every function broadcasts over leading axes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["arc_step", "unicycle_rhs", "wrap_angle"]

_TWO_PI = 2.0 * np.pi
_INV_TWO_PI = 1.0 / _TWO_PI
_WRAP_BIG = 1048576.0  # = etnav.engine.arcs.WRAP_BIG (not imported: no Numba at this level)


def wrap_angle(a: ArrayLike) -> NDArray[np.float64]:
    """Wrap angles into ``[-pi, pi)``.

    The formula ``a - 2 pi floor((a + pi) (1 / (2 pi)))`` (the same steps as the compiled
    engine's, which agrees bit for bit) is deterministic on the boundary: ``pi`` maps to
    ``-pi`` (the paper's convention ``theta in [-pi, pi)``). Every finite angle lands in
    ``[-pi, pi)``: magnitudes above ``2**20`` are first reduced exactly by ``fmod`` (the
    product form loses the period there), and a result that round-off leaves on the
    wrong side of the boundary is moved by one period.
    """
    a = np.asarray(a, dtype=np.float64)
    big = np.abs(a) > _WRAP_BIG
    if big.any():
        a = np.where(big, np.fmod(a, _TWO_PI), a)
    w = a - _TWO_PI * np.floor((a + np.pi) * _INV_TWO_PI)
    w = np.where(w >= np.pi, w - _TWO_PI, np.where(w < -np.pi, w + _TWO_PI, w))
    return w[()] if w.ndim == 0 else w  # a NumPy scalar for a scalar, as before


def unicycle_rhs(X: ArrayLike, U: ArrayLike) -> NDArray[np.float64]:
    """Right-hand side of the unicycle model (1).

    Parameters
    ----------
    X : (..., 3) array
        State ``[x, y, theta]``.
    U : (..., 2) array
        Control ``[u1, u2]``.

    Returns
    -------
    (..., 3) array
        ``[u1 cos(theta), u1 sin(theta), u2]``.
    """
    X = np.asarray(X, dtype=np.float64)
    U = np.asarray(U, dtype=np.float64)
    th = X[..., 2]
    u1, u2 = U[..., 0], U[..., 1]
    return np.stack([u1 * np.cos(th), u1 * np.sin(th), np.broadcast_to(u2, th.shape)], axis=-1)


def arc_step(X: ArrayLike, U: ArrayLike, h: ArrayLike) -> NDArray[np.float64]:
    """Exact solution of (1) after time ``h`` under a constant control.

    Under a held ``(u1, u2)`` the robot moves on a circular arc (a straight line when
    ``u2 = 0``). The half-angle form with ``b = u2 h / 2``,

    ``dx = u1 h sinc(b) cos(theta + b)``, ``dy = u1 h sinc(b) sin(theta + b)``,

    has no branch at ``u2 = 0`` and keeps full precision as ``u2 -> 0`` (the textbook
    ``(u1/u2)(sin(theta + u2 h) - sin(theta))`` loses about half the digits there).

    Parameters
    ----------
    X : (..., 3) array
        Initial state.
    U : (..., 2) array
        Held control.
    h : float or (...) array
        Elapsed time, s (any sign).

    Returns
    -------
    (..., 3) array
        State after ``h``, heading wrapped into ``[-pi, pi)``.
    """
    X = np.asarray(X, dtype=np.float64)
    U = np.asarray(U, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    x, y, th = X[..., 0], X[..., 1], X[..., 2]
    u1, u2 = U[..., 0], U[..., 1]
    b = 0.5 * u2 * h
    # np.sinc is sin(pi z)/(pi z); it handles z = 0 exactly.
    L = u1 * h * np.sinc(b / np.pi)
    return np.stack(
        [x + L * np.cos(th + b), y + L * np.sin(th + b), wrap_angle(th + u2 * h)], axis=-1
    )
