"""The textbook "moving to a point" law of Corke's *Robotics, Vision and Control*, with
the speed bounded and no reversing: :class:`MoveToPoint`, registered as
``"move-to-point"``, with its NumPy mirror :func:`move_to_point_law`. Its compiled rules
are :func:`etnav.engine.law_rules.move_to_point_control` and ``move_to_point_W``.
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

__all__ = ["MoveToPoint", "move_to_point_law"]

F = NDArray[np.float64]


def move_to_point_law(X: ArrayLike, kv: ArrayLike, kh: ArrayLike, u1max: ArrayLike = 0.5,
                      u2max: ArrayLike = 1.65) -> F:
    """``u1 = min(kv rho, u1max)``, ``u2 = clip(kh (theta* - theta), -u2max, u2max)``.

    ``theta* - theta`` is taken as ``-e`` (``e`` the paper's heading error), in
    ``(-pi, pi]``; it differs from ``wrap(theta* - theta)`` only at exactly ``-pi``.

    Parameters
    ----------
    X : (..., 3) array
        State relative to the waypoint, m, m, rad.
    kv : float or array
        Speed gain, 1/s (> 0).
    kh : float or array
        Heading gain, 1/s (> 0).
    u1max, u2max : float or array
        Velocity bounds, m/s and rad/s.

    Returns
    -------
    (..., 2) array
        ``[u1, u2]`` with ``0 <= u1 <= u1max`` and ``|u2| <= u2max``.
    """
    X = np.asarray(X, dtype=np.float64)
    rho = np.sqrt(X[..., 0] ** 2 + X[..., 1] ** 2)
    u1 = np.minimum(np.asarray(kv, dtype=np.float64) * rho, np.asarray(u1max, np.float64))
    u2max = np.asarray(u2max, dtype=np.float64)
    u2 = np.clip(-np.asarray(kh, dtype=np.float64) * heading_error(X), -u2max, u2max)
    return np.stack(np.broadcast_arrays(u1, u2), axis=-1)


@dataclass(frozen=True, eq=False)
class MoveToPoint(Law):
    r"""Corke's "moving to a point", bounded, forwards only.

    With ``rho = sqrt(x^2 + y^2)`` and ``theta* = atan2(-y, -x)`` the direction of the
    waypoint::

        u1 = min(kv rho, u1max)
        u2 = clip(kh wrap(theta* - theta), -u2max, u2max)    (wrap(theta* - theta) = -e)

    **Bounded**: yes (``0 <= u1 <= u1max``). **Global**: Corke gives no proof; a short
    one holds when ``kh > kv`` and ``kv < u2max``. Along (1) the heading error obeys
    ``e' = u2 + (u1 / rho) sin e`` with ``0 < u1 / rho <= kv``, so
    ``e e' <= -(kh - kv) e^2`` where ``u2`` is not clipped and
    ``e e' <= -|e| (u2max - kv)`` where it is: ``|e|`` decreases to 0 (never reaching
    ``pi``), after which ``rho' = -u1 cos e < 0`` takes the robot to the waypoint, from any
    pose, without reversing. With ``kh <= kv`` the heading loop is unstable at ``e = 0``
    near the waypoint (``e' ~ (kv - kh) e``): the robot spirals in, off its bearing. The
    law has no Lyapunov function of its own: the (9)-family uses the paper's ``V`` (see
    ``gamma``), which it does not promise to decrease.

    Parameters
    ----------
    kv : float or array, default 1.0
        Speed gain, 1/s (> 0): ``rho`` decays like ``exp(-kv t)`` within
        ``u1max / kv`` of the waypoint.
    kh : float or array, default 4.0
        Heading gain, 1/s (> 0).
    gamma : float or array, default 1.0
        Weight of the heading term of the paper's ``V = x^2 + y^2 + gamma e^2``, whose
        ``W`` (3) the event trigger uses with this law (> 0); an
        :class:`~etnav.EventTriggered` trigger sets it to its own ``gamma``.

    References
    ----------
    P. Corke, *Robotics, Vision and Control*, Springer, section "Moving to a point"
    (4.1.1 in the 2nd edition).
    """

    kv: Number = 1.0
    kh: Number = 4.0
    gamma: Number = 1.0
    name: ClassVar[str] = "move-to-point"
    law_id: ClassVar[int] = _step.MOVE_TO_POINT
    control: ClassVar[Any] = _rules.move_to_point_control
    lyap_W: ClassVar[Any] = _rules.move_to_point_W
    own_V: ClassVar[bool] = False
    param_names: ClassVar[tuple[str, ...]] = ("kv", "kh", "gamma")

    def __post_init__(self) -> None:
        for f in self.param_names:
            object.__setattr__(self, f, check_real(f, getattr(self, f), low=0.0,
                                                   where="MoveToPoint", allow_array=True))

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]

    def params(self) -> tuple[Number, ...]:
        return (self.kv, self.kh, self.gamma)

    def approach_gain(self) -> Number:
        """``kv``: near the waypoint ``rho`` decays like ``exp(-kv t)`` whatever ``u1max``
        (the time cap and stall window then read ``kv u1max``, a longer margin for
        ``u1max < 1`` m/s)."""
        return self.kv

    def with_v_weight(self, gamma: Number) -> MoveToPoint:
        return dataclasses.replace(self, gamma=gamma)

    def v_weight(self) -> Number:
        return self.gamma

    def likely_cause(self, row: int, u1max: float, u2max: float, h: float) -> str | None:
        kv, kh = at_row(self.kv, row), at_row(self.kh, row)
        if not (kh > kv) or not (kv < u2max):
            return (f"kh = {kh:.4g} <= kv = {kv:.4g} or kv >= u2max = {u2max:.4g}: the "
                    "heading loop does not dominate the bearing's drift (kh > kv and "
                    "kv < u2max make the law global)")
        if kv * h > 1.0 or kh * h > 2.0 or u2max * h > 1.0:
            return (f"rate_hz = {1 / h:.4g} Hz is too low for the gains (kv h = {kv * h:.3g}, "
                    f"kh h = {kh * h:.3g}, u2max h = {u2max * h:.3g} rad per sample; about "
                    "1 or less works): raise rate_hz or lower kv, kh")
        return None

    def mirror(self, X: ArrayLike, u1max: ArrayLike = 0.5, u2max: ArrayLike = 1.65) -> F:
        return move_to_point_law(X, self.kv, self.kh, u1max, u2max)

    def V(self, X: ArrayLike) -> F:
        """The paper's ``V`` (borrowed; see the class doc)."""
        return lyapunov_V(X, self.gamma)

    def W(self, X: ArrayLike, U: ArrayLike) -> F:
        """The paper's ``W`` (3) (borrowed; see the class doc)."""
        return lyapunov_W(X, U, self.gamma)


register_law("move-to-point", MoveToPoint)
