"""The paper's law (5) as an etnav law: :class:`Efimov`, the bounded, discontinuous
stabiliser with its :class:`~etnav.Gains` and the weight ``gamma`` of its
``V = x^2 + y^2 + gamma e^2``; its compiled rules are the built-ins of
:mod:`etnav.engine.step`, its NumPy mirrors the formulas of :mod:`etnav.laws.efimov_math`
(the paper's (2)-(8)). Registered as ``"efimov"``, the default law.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import Number, check_real, dataclass_eq
from ..engine import step as _step
from ..errors import ValidationError
from ..registry import register_law
from . import efimov_math as control
from .base import Law
from .gains import Gains

__all__ = ["Efimov", "efimov_cause"]

F = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Efimov(Law):
    """The bounded, discontinuous stabiliser (5) of the paper, with ``V`` of Section III.

    Parameters
    ----------
    gains : Gains, default Gains()
        ``k1``, ``k2``, ``eta``; (7)-(8) are checked by :meth:`Gains.check` and warned
        about by :func:`etnav.simulate`.
    gamma : float, default 1.0
        Weight of the heading term of ``V = x^2 + y^2 + gamma e^2`` (> 0), used by ``W``
        (3). An :class:`~etnav.EventTriggered` trigger sets it to its own ``gamma``
        (0.1.1's place for it, which the sweeps and the CLI use).
    """

    gains: Gains = field(default_factory=Gains)
    gamma: Number = 1.0
    name: ClassVar[str] = "efimov"
    law_id: ClassVar[int] = _step.EFIMOV
    control: ClassVar[Any] = _step.efimov_control
    lyap_W: ClassVar[Any] = _step.efimov_W
    param_names: ClassVar[tuple[str, ...]] = ("k1", "k2", "eta", "gamma")

    def __post_init__(self) -> None:
        if not isinstance(self.gains, Gains):
            raise ValidationError("gains", self.gains, "an etnav.Gains", where="Efimov")
        object.__setattr__(self, "gamma", check_real("gamma", self.gamma, low=0.0,
                                                      where="Efimov", allow_array=True))

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def from_params(cls, **params: Any) -> Efimov:
        """``Efimov(Gains(k1, k2, eta), gamma)`` from any of those names (None: default)."""
        params = {k: v for k, v in params.items() if v is not None}
        gamma = params.pop("gamma", 1.0)
        return cls(gains=Gains(**params), gamma=gamma)

    def params(self) -> tuple[Number, ...]:
        g = self.gains
        return (g.k1, g.k2, g.eta, self.gamma)

    def approach_gain(self) -> Number:
        return self.gains.k1

    def with_v_weight(self, gamma: Number) -> Efimov:
        return dataclasses.replace(self, gamma=gamma)

    def v_weight(self) -> Number:
        return self.gamma

    def likely_cause(self, row: int, u1max: float, u2max: float, h: float) -> str | None:
        g = self.gains
        k1, k2, eta = (_at(v, row) for v in (g.k1, g.k2, g.eta))
        return efimov_cause(k1, k2, eta, u1max, u2max, h)

    def mirror(self, X: ArrayLike, u1max: ArrayLike = 0.5, u2max: ArrayLike = 1.65) -> F:
        g = self.gains
        return control.control_law(X, g.k1, g.k2, g.eta, u1max, u2max)

    def V(self, X: ArrayLike) -> F:
        return control.lyapunov_V(X, self.gamma)

    def W(self, X: ArrayLike, U: ArrayLike) -> F:
        return control.lyapunov_W(X, U, self.gamma)


def _at(v: Number, row: int) -> float:
    """Run ``row``'s value of a scalar-or-per-run field."""
    a = np.asarray(v, dtype=np.float64)
    return float(a if a.ndim == 0 else a[row])


def efimov_cause(k1: float, k2: float, eta: float, u1max: float, u2max: float,
                 h: float) -> str | None:
    """Why a sampled run of (5) may fail to converge, in words (in order of likelihood),
    or None: the gains violate (7)-(8), or one sample of the held control overshoots."""
    if not (k2 > control.k2_min(k1, u1max, u2max)) or not (
            eta > control.eta_min(k1, k2, u1max, u2max)):
        return "the gains violate (7) or (8) (see Gains.check)"
    # one sample of the held control overshoots: the linear zone of u1 (k1 u1max h),
    # the heading loop (k2 h) or a turn of more than a radian per sample
    if k1 * u1max * h > 1.0 or k2 * h > 2.0 or u2max * h > 1.0:
        return (
            f"rate_hz = {1 / h:.4g} Hz is too low for the gains (k1 u1max h = "
            f"{k1 * u1max * h:.3g}, k2 h = {k2 * h:.3g}, u2max h = {u2max * h:.3g} rad per "
            "sample; about 1 or less works): raise rate_hz or lower the gains"
        )
    return None


register_law("efimov", Efimov)
