"""The polar-coordinate Lyapunov law of Aicardi, Casalino, Bicchi and Balestrino (1995,
the paper's ref. [5]) for position only, saturated at the limits: :class:`Aicardi`,
registered as ``"aicardi"``, with its NumPy mirrors :func:`aicardi_law`,
:func:`aicardi_V`, :func:`aicardi_W`. Its compiled rules are
:func:`etnav.engine.law_rules.aicardi_control` and ``aicardi_W``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import Number, check_real, dataclass_eq
from ..engine import law_rules as _rules
from ..engine import step as _step
from ..registry import register_law
from .base import Law, at_row
from .efimov_math import heading_error, lyapunov_V, lyapunov_W

__all__ = ["Aicardi", "aicardi_V", "aicardi_W", "aicardi_law"]

F = NDArray[np.float64]


def _polar(X: ArrayLike) -> tuple[F, F]:
    """Distance ``rho`` (m) and bearing of the waypoint from the robot's heading
    ``a = -e`` (rad, in ``(-pi, pi]``) of states ``X`` (..., 3)."""
    X = np.asarray(X, dtype=np.float64)
    return np.sqrt(X[..., 0] ** 2 + X[..., 1] ** 2), -heading_error(X)


def aicardi_law(X: ArrayLike, ke: ArrayLike, ka: ArrayLike, u1max: ArrayLike = 0.5,
                u2max: ArrayLike = 1.65) -> F:
    """The saturated law: ``u1 = clip(ke rho cos a, u1max)``,
    ``u2 = clip(ka a + ke cos a sin a, u2max)``.

    Parameters
    ----------
    X : (..., 3) array
        State relative to the waypoint, m, m, rad.
    ke, ka : float or array
        Gains, 1/s (> 0), broadcast against ``X[..., 0]``.
    u1max, u2max : float or array
        Velocity bounds, m/s and rad/s.

    Returns
    -------
    (..., 2) array
        ``[u1, u2]``, m/s and rad/s.
    """
    rho, a = _polar(X)
    ke = np.asarray(ke, dtype=np.float64)
    ca, sa = np.cos(a), np.sin(a)
    u1max = np.asarray(u1max, dtype=np.float64)
    u2max = np.asarray(u2max, dtype=np.float64)
    u1 = np.clip(ke * rho * ca, -u1max, u1max)
    u2 = np.clip(np.asarray(ka, dtype=np.float64) * a + ke * ca * sa, -u2max, u2max)
    return np.stack(np.broadcast_arrays(u1, u2), axis=-1)


def aicardi_V(X: ArrayLike, gamma: ArrayLike = 1.0) -> F:
    """``V = (rho^2 + gamma a^2) / 2``, half the paper's ``V`` (``a^2 = e^2``). Shape ``(...)``."""
    return 0.5 * lyapunov_V(X, gamma)


def aicardi_W(X: ArrayLike, U: ArrayLike, gamma: ArrayLike = 1.0) -> F:
    """Derivative of :func:`aicardi_V` along (1) under ``U``: half the paper's ``W`` (3).
    Under the unsaturated law it is ``-ke rho^2 cos^2 a - gamma ka a^2``. Shape ``(...)``."""
    return 0.5 * lyapunov_W(X, U, gamma)


@dataclass(frozen=True, eq=False)
class Aicardi(Law):
    r"""Aicardi et al.'s polar-coordinate Lyapunov law, position only, saturated.

    With ``rho = sqrt(x^2 + y^2)`` the distance to the waypoint and ``a = -e`` the
    bearing of the waypoint seen from the robot's heading (``e`` the paper's heading
    error; ``a`` in ``(-pi, pi]``)::

        u1 = clip(ke rho cos a, -u1max, u1max)
        u2 = clip(ka a + ke cos a sin a, -u2max, u2max)

    Along (1), ``rho' = -u1 cos a`` and ``a' = u1 sin a / rho - u2``; without the
    clipping ``a' = -ka a`` exactly, ``rho' = -ke rho cos^2 a``, and
    ``V = (rho^2 + gamma a^2) / 2`` has ``V' = -ke rho^2 cos^2 a - gamma ka a^2 < 0``
    away from the waypoint: the unsaturated law is globally asymptotically stable
    (Aicardi et al. 1995, their ``V`` with ``lambda = 1`` and ``h = 0``; ``a`` never
    reaches ``+-pi`` since ``|a|`` decreases). The law reverses (``u1 < 0``) while
    ``|a| > pi / 2``.

    **Bounded**: yes, by the clipping. **Proven global**: without the clipping, or
    while the limits do not bind (``ke rho <= u1max`` and ``ka pi + ke / 2 <= u2max``).
    With binding limits ``rho`` still never increases (``rho' = -|u1| |cos a|``) but the
    cancellation in ``a'`` is lost and ``V`` may grow; convergence is then not proven
    here, only checked on the test poses (``tests/test_laws_more.py``).

    Parameters
    ----------
    ke : float or array, default 1.0
        Distance gain, 1/s (> 0): ``rho`` decays like ``exp(-ke t)`` near the waypoint.
    ka : float or array, default 1.5
        Bearing gain, 1/s (> 0): ``a`` decays like ``exp(-ka t)``.
    gamma : float or array, default 1.0
        Weight of ``a^2`` in ``V`` (> 0); an :class:`~etnav.EventTriggered` trigger sets
        it to its own ``gamma``. ``V`` is then half the paper's
        ``x^2 + y^2 + gamma e^2``, so the event trigger (9) decides exactly as with the
        paper's ``V``.

    References
    ----------
    M. Aicardi, G. Casalino, A. Bicchi, A. Balestrino, "Closed loop steering of
    unicycle-like vehicles via Lyapunov techniques", IEEE Robotics & Automation
    Magazine 2(1), 1995.
    """

    ke: Number = 1.0
    ka: Number = 1.5
    gamma: Number = 1.0
    name: ClassVar[str] = "aicardi"
    law_id: ClassVar[int] = _step.AICARDI
    control: ClassVar[Any] = _rules.aicardi_control
    lyap_W: ClassVar[Any] = _rules.aicardi_W
    param_names: ClassVar[tuple[str, ...]] = ("ke", "ka", "gamma")

    def __post_init__(self) -> None:
        for f in self.param_names:
            object.__setattr__(self, f, check_real(f, getattr(self, f), low=0.0,
                                                   where="Aicardi", allow_array=True))

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]

    def params(self) -> tuple[Number, ...]:
        return (self.ke, self.ka, self.gamma)

    def approach_gain(self) -> Number:
        """``ke``: near the waypoint ``rho`` decays like ``exp(-ke t)`` whatever ``u1max``
        (the time cap and stall window then read ``ke u1max``, a longer margin for
        ``u1max < 1`` m/s)."""
        return self.ke

    def with_v_weight(self, gamma: Number) -> Aicardi:
        return dataclasses.replace(self, gamma=gamma)

    def v_weight(self) -> Number:
        return self.gamma

    def likely_cause(self, row: int, u1max: float, u2max: float, h: float) -> str | None:
        ke, ka = at_row(self.ke, row), at_row(self.ka, row)
        if ke * h > 1.0 or ka * h > 2.0 or u2max * h > 1.0:
            return (f"rate_hz = {1 / h:.4g} Hz is too low for the gains (ke h = {ke * h:.3g}, "
                    f"ka h = {ka * h:.3g}, u2max h = {u2max * h:.3g} rad per sample; about "
                    "1 or less works): raise rate_hz or lower ke, ka")
        return None

    def mirror(self, X: ArrayLike, u1max: ArrayLike = 0.5, u2max: ArrayLike = 1.65) -> F:
        return aicardi_law(X, self.ke, self.ka, u1max, u2max)

    def V(self, X: ArrayLike) -> F:
        return aicardi_V(X, self.gamma)

    def W(self, X: ArrayLike, U: ArrayLike) -> F:
        return aicardi_W(X, U, self.gamma)


register_law("aicardi", Aicardi)
