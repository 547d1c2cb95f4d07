"""Turn in place, then go: :class:`TurnThenGo`, registered as ``"turn-then-go"``, with
its NumPy mirror :func:`turn_then_go_law`. Its compiled rules are
:func:`etnav.engine.law_rules.turn_then_go_control` and ``turn_then_go_W``.
"""

from __future__ import annotations

import dataclasses
import math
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

__all__ = ["TurnThenGo", "go_gain", "turn_then_go_law"]

F = NDArray[np.float64]


def turn_then_go_law(X: ArrayLike, e_go: ArrayLike, kh: ArrayLike, u1max: ArrayLike = 0.5,
                     u2max: ArrayLike = 1.65) -> F:
    """Go (``u1 = min(u1max, k_go rho)``, ``u2 = clip(-kh e, -u2max, u2max)``) where
    ``|e| < e_go``, else turn in place (``u1 = 0``, ``u2 = -u2max sign(e)``), with
    ``k_go = min(kh e_go, u2max) / (2 sin e_go)`` (:func:`go_gain`).

    Parameters
    ----------
    X : (..., 3) array
        State relative to the waypoint, m, m, rad.
    e_go : float or array
        Heading error below which the robot drives, rad, in ``(0, pi]``.
    kh : float or array
        Heading gain while driving, 1/s (> 0).
    u1max, u2max : float or array
        Velocity bounds, m/s and rad/s.

    Returns
    -------
    (..., 2) array
        ``[u1, u2]``, ``0 <= u1 <= u1max``, ``|u2| <= u2max``.
    """
    X = np.asarray(X, dtype=np.float64)
    e = heading_error(X)
    u1max = np.asarray(u1max, dtype=np.float64)
    u2max = np.asarray(u2max, dtype=np.float64)
    kh = np.asarray(kh, dtype=np.float64)
    e_go = np.asarray(e_go, dtype=np.float64)
    go = np.abs(e) < e_go
    rho = np.sqrt(X[..., 0] ** 2 + X[..., 1] ** 2)
    u1 = np.where(go, np.minimum(u1max, go_gain(e_go, kh, u2max) * rho), 0.0)
    u2 = np.where(go, np.clip(-kh * e, -u2max, u2max), np.where(e > 0.0, -u2max, u2max))
    return np.stack(np.broadcast_arrays(u1, u2), axis=-1)


def go_gain(e_go: ArrayLike, kh: ArrayLike, u2max: ArrayLike = 1.65) -> F:
    """``k_go = min(kh e_go, u2max) / (2 sin e_go)``, 1/s: the speed cap ``u1 <= k_go rho``
    while driving, half the rate at which the bearing's drift ``u1 sin(e_go) / rho``
    would match the correction ``min(kh e_go, u2max)`` at the threshold."""
    e_go = np.asarray(e_go, dtype=np.float64)
    corr = np.minimum(np.asarray(kh, dtype=np.float64) * e_go, np.asarray(u2max, np.float64))
    return corr / (2.0 * np.sin(e_go))  # type: ignore[no-any-return]


@dataclass(frozen=True, eq=False)
class TurnThenGo(Law):
    r"""Turn in place towards the waypoint, then drive.

    With ``e`` the paper's heading error and ``rho`` the distance::

        |e| >= e_go:  u1 = 0,                       u2 = -u2max sign(e)          (turn)
        |e| <  e_go:  u1 = min(u1max, k_go rho),    u2 = clip(-kh e, -u2max, u2max)  (go)

    with ``k_go = min(kh e_go, u2max) / (2 sin e_go)`` (:func:`go_gain`): the robot drives
    at ``u1max`` except within ``u1max / k_go`` of the waypoint (0.21 m with the defaults).

    **The threshold, without state.** The law is a function of the observation only (a
    remembered mode, i.e. hysteresis, would be a law state, which the seam does not
    have). Turning in place leaves the bearing of the waypoint fixed and brings ``|e|``
    below ``e_go`` within ``pi / u2max`` s. While driving, the bearing drifts:
    ``e' = u2 + (u1 / rho) sin e``. At full speed that drift beats the correction
    ``min(kh e_go, u2max)`` at ``|e| = e_go`` within ``u1max sin(e_go) / min(kh e_go,
    u2max)`` of the waypoint, and the plain law then chatters between go and turn there
    (a sliding mode in continuous time: with ``kh = 1`` the continuous engine did not
    finish six runs in two minutes, against 0.5 s with the cap). The speed cap
    ``u1 <= k_go rho`` removes it: with it ``e e' < 0`` throughout the go band when
    ``e_go / sin(e_go) < 2`` (``e_go < 1.895`` rad), so once driving the robot never turns
    in place again, and ``|e|`` decays.

    A threshold effect remains in sampled time only: a turn sample rotates by
    ``u2max h``, which jumps over the go band ``|e| < e_go`` whenever ``u2max h >= 2
    e_go`` (the robot then turns back and forth for ever); ``e_go > u2max h / 2`` avoids
    it (0.165 rad at 5 Hz with the default limits; the default is 0.35 rad).

    **Bounded**: yes. **Global** (continuous time, a short argument, not in a source): for
    ``e_go < 1.895`` rad a turn brings ``|e|`` into the go band in finite time, the band
    is then invariant and ``|e|`` decays exponentially (``e e' <= -kh (1 - e_go / (2 sin
    e_go)) e^2`` where ``u2`` is not clipped, ``<= -u2max |e| / 2`` where it is), and once
    ``cos e > 0`` ``rho' = -u1 cos e < 0`` takes the robot to the waypoint. No Lyapunov
    function of its own: the (9)-family uses the paper's ``V`` (see ``gamma``).

    Parameters
    ----------
    e_go : float or array, default 0.35
        Heading error below which the robot drives, rad, in ``(0, pi]``.
    kh : float or array, default 4.7
        Heading gain while driving, 1/s (> 0); with ``kh e_go >= u2max`` (the default)
        ``u2`` is continuous across the threshold.
    gamma : float or array, default 1.0
        Weight of the heading term of the paper's ``V = x^2 + y^2 + gamma e^2``, whose
        ``W`` (3) the event trigger uses with this law (> 0); an
        :class:`~etnav.EventTriggered` trigger sets it to its own ``gamma``.

    References
    ----------
    The usual "rotate, then translate" strategy of mobile robotics (e.g. R. Siegwart,
    I. Nourbakhsh, D. Scaramuzza, *Introduction to Autonomous Mobile Robots*, 2nd ed.,
    MIT Press 2011); the proportional correction ``kh`` and the speed cap near the
    waypoint are etnav's.
    """

    e_go: Number = 0.35
    kh: Number = 4.7
    gamma: Number = 1.0
    name: ClassVar[str] = "turn-then-go"
    law_id: ClassVar[int] = _step.TURN_THEN_GO
    control: ClassVar[Any] = _rules.turn_then_go_control
    lyap_W: ClassVar[Any] = _rules.turn_then_go_W
    own_V: ClassVar[bool] = False
    param_names: ClassVar[tuple[str, ...]] = ("e_go", "kh", "gamma")

    def __post_init__(self) -> None:
        w = "TurnThenGo"
        object.__setattr__(self, "e_go", check_real("e_go", self.e_go, low=0.0, high=math.pi,
                                                    where=w, allow_array=True))
        for f in ("kh", "gamma"):
            object.__setattr__(self, f, check_real(f, getattr(self, f), low=0.0, where=w,
                                                   allow_array=True))

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]

    def params(self) -> tuple[Number, ...]:
        return (self.e_go, self.kh, self.gamma)

    def with_v_weight(self, gamma: Number) -> TurnThenGo:
        return dataclasses.replace(self, gamma=gamma)

    def v_weight(self) -> Number:
        return self.gamma

    def likely_cause(self, row: int, u1max: float, u2max: float, h: float) -> str | None:
        e_go, kh = at_row(self.e_go, row), at_row(self.kh, row)
        if u2max * h >= 2.0 * e_go:
            return (f"a turn sample (u2max h = {u2max * h:.3g} rad) jumps over the go band "
                    f"|e| < e_go = {e_go:.3g} rad: raise e_go above u2max h / 2 or raise "
                    "rate_hz")
        if kh * h > 2.0:
            return (f"kh h = {kh * h:.3g} > 2: the heading correction overshoots each sample; "
                    "lower kh or raise rate_hz")
        return None

    def mirror(self, X: ArrayLike, u1max: ArrayLike = 0.5, u2max: ArrayLike = 1.65) -> F:
        return turn_then_go_law(X, self.e_go, self.kh, u1max, u2max)

    def V(self, X: ArrayLike) -> F:
        """The paper's ``V`` (borrowed; see the class doc)."""
        return lyapunov_V(X, self.gamma)

    def W(self, X: ArrayLike, U: ArrayLike) -> F:
        """The paper's ``W`` (3) (borrowed; see the class doc)."""
        return lyapunov_W(X, U, self.gamma)


register_law("turn-then-go", TurnThenGo)
