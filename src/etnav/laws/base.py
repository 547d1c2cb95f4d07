"""Control laws: the seam between the observed state and the command ``(u1, u2)``.

A law is a frozen, validated parameter object (a dataclass subclass of :class:`Law`)
with

* ``control``: a compiled rule ``(lp, x, y, th, c, s, e, r2, u1max, u2max) -> (u1, u2)``
  (``numba.njit``), where ``lp`` is the run's row of :meth:`Law.params` (see
  :mod:`etnav._step` for the arguments);
* ``lyap_W``: where the law has a Lyapunov function ``V``, the compiled derivative
  ``(lp, x, y, th, c, s, e, r2, u1, u2) -> W`` of ``V`` under the command ``(u1, u2)``
  (the event trigger (9) needs it); ``None`` otherwise;
* NumPy reference mirrors :meth:`Law.mirror` (and :meth:`Law.V`, :meth:`Law.W`), which the
  tests compare with the compiled rules.

The paper's law (5) is :class:`Efimov` (registered as ``"efimov"``, the default of
:func:`etnav.simulate`): its parameters are the :class:`~etnav.Gains` and the weight
``gamma`` of its ``V = x^2 + y^2 + gamma e^2``; the bounds (7)-(8) are its checks.
Built-in laws run in the cached engine by their ``law_id``; a user law (``law_id = -1``)
runs at compiled speed through the uncached engine (compiled once per process).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import Number, check_real
from ..engine import step as _step
from ..errors import ValidationError
from ..registry import get_law, register_law
from . import efimov_math as control
from .gains import Gains, Limits, _eq

__all__ = ["Efimov", "Law", "resolve_law"]

F = NDArray[np.float64]


@nb.njit(cache=False, nogil=True, error_model="numpy")
def _no_W(lp, x, y, th, c, s, e, r2, u1, u2):  # pragma: no cover - compiled
    """``W`` of a law without a Lyapunov function (only triggers that ignore it run)."""
    return np.nan


class Law:
    """Base of control laws (see the module doc). Subclasses are frozen dataclasses."""

    name: ClassVar[str] = "law"
    #: Built-in id (:mod:`etnav._step`); ``-1``: a user law, compiled rules as arguments.
    law_id: ClassVar[int] = -1
    control: ClassVar[Any] = None
    lyap_W: ClassVar[Any] = None
    #: Names of the values :meth:`params` returns, for error messages.
    param_names: ClassVar[tuple[str, ...]] = ()

    def params(self) -> tuple[Number, ...]:
        """The row ``lp`` passed to the compiled rules (scalars or per-run arrays)."""
        return ()

    @property
    def has_W(self) -> bool:
        """Whether the law has a Lyapunov derivative ``W`` (the event trigger needs it)."""
        return type(self).lyap_W is not None

    def approach_gain(self) -> Number:
        """Rate (1/s per m/s of ``u1max``) at which the law closes in on the waypoint,
        for the default time cap and stall window of :func:`etnav.simulate` (``k1`` for
        (5)); 1 unless a law says otherwise."""
        return 1.0

    def with_v_weight(self, gamma: Number) -> Law:
        """This law with the weight ``gamma`` of its ``V`` replaced (laws without one:
        unchanged). :class:`~etnav.EventTriggered` sets it (see there)."""
        return self

    def v_weight(self) -> Number:
        """Weight of the heading term of ``V`` (scalar or per run), for the trajectory's
        plots (1 when none)."""
        return 1.0

    def likely_cause(self, row: int, u1max: float, u2max: float, h: float) -> str | None:
        """Why run ``row`` may fail to converge with these settings, in words, or None."""
        return None

    def warn(self, limits: Limits, u1max: F, u2max: F) -> None:
        """Warn about parameters that void the law's guarantees (default: nothing)."""

    # NumPy reference mirrors (batch-first, see etnav.control)
    def mirror(self, X: ArrayLike, u1max: ArrayLike = 0.5, u2max: ArrayLike = 1.65) -> F:
        """The command ``(..., 2)`` for states ``X`` ``(..., 3)``, in NumPy."""
        raise NotImplementedError(f"{type(self).__name__} has no NumPy mirror")

    def V(self, X: ArrayLike) -> F:
        """Lyapunov function ``V(X)``, in NumPy."""
        raise NotImplementedError(f"{type(self).__name__} has no Lyapunov function")

    def W(self, X: ArrayLike, U: ArrayLike) -> F:
        """Derivative of ``V`` along the motion under ``U``, in NumPy."""
        raise NotImplementedError(f"{type(self).__name__} has no Lyapunov function")

    @classmethod
    def from_params(cls, **params: Any) -> Law:
        """Build from parameters by name (the registry's constructor)."""
        return cls(**params)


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

    __eq__ = _eq  # type: ignore[assignment]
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


def resolve_law(controller: Any, gains: Gains | None, where: str = "simulate") -> Law:
    """The law to run: ``controller`` (a :class:`Law` or a registered name; default the
    paper's law) and ``gains`` (0.1.1's argument: the :class:`Efimov` law with those
    gains). Gains with another law are an error."""
    if controller is None:
        controller = "efimov"
    if isinstance(controller, str):
        controller = get_law(controller) if gains is None or controller != "efimov" \
            else Efimov(gains=_gains(gains, where))
    if not isinstance(controller, Law):
        raise ValidationError("controller", controller,
                              "an etnav law (Efimov(), ...) or a registered name", where=where)
    if gains is not None:
        if not isinstance(controller, Efimov):
            raise ValidationError("gains", gains, f"None with controller={controller.name!r} "
                                  "(gains are the efimov law's parameters)", where=where)
        if controller.gains is not gains:
            controller = dataclasses.replace(controller, gains=_gains(gains, where))
    return controller


def _gains(gains: Any, where: str) -> Gains:
    if not isinstance(gains, Gains):
        raise ValidationError("gains", gains, "an etnav.Gains", where=where)
    return gains


def law_rules(law: Law) -> tuple[Any, Any, int]:
    """``(law_u, law_w, law_id)`` for the engines: ``None, None, id`` for a built-in law,
    the compiled rules (``W``: a NaN stub when the law has none) and ``-1`` otherwise."""
    if law.law_id >= 0:
        return None, None, law.law_id
    cls = type(law)
    if cls.control is None:
        raise ValidationError("controller", law, "a law with a compiled control rule")
    return cls.control, cls.lyap_W if cls.lyap_W is not None else _no_W, -1


register_law("efimov", Efimov)
