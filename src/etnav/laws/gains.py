"""The gains of the paper's law (5), a frozen, validated parameter object, and the
warning about gains that void (7)-(8).

Numeric fields accept a scalar or a 1-D array (one value per run of a batch); arrays
are validated element by element and stored read-only. Derived quantities of the
paper are properties (``k2_min``, ``eta_min``...).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import Number, check_real, dataclass_eq
from ..errors import GainBoundError, GainBoundWarning
from ..model.limits import Limits
from . import efimov_math as control

__all__ = ["Gains", "resolve", "warn_gains"]

F = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Gains:
    """Gains ``k1``, ``k2``, ``eta`` of the control law (5).

    Parameters
    ----------
    k1 : float, default 2.0
        Gain of the linear-velocity saturation, 1/s (> 0).
    k2 : float, default 1.5
        Gain of the heading loop, 1/s (> 0); (8) asks ``k2 > k2_min``.
    eta : float, default 0.25
        Speed-reduction exponent of ``rho``, 1/rad^2 (> 0); (7) asks ``eta > eta_min``.

    The defaults satisfy (7) and (8) for the default :class:`Limits`. Use
    :meth:`check` to test (7)-(8) for given limits and :meth:`from_ratios` to build gains
    as multiples of the bounds, as the paper's sweeps do.
    """

    k1: Number = 2.0
    k2: Number = 1.5
    eta: Number = 0.25

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "eta"):
            v = check_real(name, getattr(self, name), low=0.0, where="Gains", allow_array=True)
            object.__setattr__(self, name, v)

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]

    def k2_min(self, limits: Limits | None = None) -> Number:
        """Bound (8) on ``k2`` for these ``k1`` and ``limits``."""
        lim = _limits(limits, "Gains.k2_min")
        return _num(control.k2_min(self.k1, lim.u1max, lim.u2max))

    def eta_min(self, limits: Limits | None = None) -> Number:
        """Bound (7) on ``eta`` for these ``k1``, ``k2`` and ``limits``."""
        lim = _limits(limits, "Gains.eta_min")
        return _num(control.eta_min(self.k1, self.k2, lim.u1max, lim.u2max))

    def kappa_max(self, limits: Limits | None = None) -> Number:
        """Lemma 1's ``kappa_max = sqrt(2) k1 u1max``."""
        lim = _limits(limits, "Gains.kappa_max")
        return _num(control.kappa_max(self.k1, lim.u1max))

    @classmethod
    def from_ratios(
        cls, k1: Number, k2_ratio: Number, eta_ratio: Number, limits: Limits | None = None
    ) -> Gains:
        """Gains ``k2 = k2_ratio k2_min(k1)`` and ``eta = eta_ratio eta_min(k1, k2)``.

        Ratios must be at least 1 (a smaller ratio violates (8) or (7): a
        :class:`ValidationError`). (7) and (8) are strict, so a ratio in
        ``[1, 1 + 1e-9)`` is nudged up to ``1 + 1e-9`` to give gains that satisfy them.
        """
        lim = _limits(limits, "Gains.from_ratios")
        k1 = check_real("k1", k1, low=0.0, where="Gains.from_ratios", allow_array=True)
        ratios = []
        for name, v in (("k2_ratio", k2_ratio), ("eta_ratio", eta_ratio)):
            r = check_real(name, v, low=1.0, low_open=False, where="Gains.from_ratios",
                           allow_array=True)
            ratios.append(np.maximum(r, 1.0 + 1e-9))  # moves only ratios in [1, 1 + 1e-9)
        k2 = ratios[0] * control.k2_min(k1, lim.u1max, lim.u2max)
        eta = ratios[1] * control.eta_min(k1, k2, lim.u1max, lim.u2max)
        return cls(k1=_num(np.asarray(k1, dtype=np.float64)), k2=_num(k2), eta=_num(eta))

    def check(self, limits: Limits | None = None, *, strict: bool = False) -> list[str]:
        """Check the stability conditions (8) and (7).

        Returns the list of violations (empty when both hold). Each violation is also
        issued as a :class:`GainBoundWarning`, or raised as :class:`GainBoundError` when
        ``strict`` is true. The message names the bound and the margin. Once checked
        against ``limits``, these gains are not warned about again by
        :func:`etnav.simulate` with equal limits.
        """
        lim = _limits(limits, "Gains.check")
        problems: list[str] = []
        k2m = np.asarray(control.k2_min(self.k1, lim.u1max, lim.u2max))
        etam = np.asarray(control.eta_min(self.k1, self.k2, lim.u1max, lim.u2max))
        k2 = np.asarray(self.k2)
        eta = np.asarray(self.eta)
        bad8 = np.atleast_1d(~(k2 > k2m))
        bad7 = np.atleast_1d(~(eta > etam))
        for i in np.flatnonzero(bad8):
            a, b = np.atleast_1d(np.broadcast_to(k2, bad8.shape))[i], np.atleast_1d(
                np.broadcast_to(k2m, bad8.shape)
            )[i]
            problems.append(
                f"condition (8) violated{_at(int(i), bad8)}: k2 = {a:.6g} must exceed "
                f"k2_min = sqrt(2) k1 u1max / u2max = {b:.6g} (margin {a - b:+.3g})"
            )
        for i in np.flatnonzero(bad7):
            a, b = np.atleast_1d(np.broadcast_to(eta, bad7.shape))[i], np.atleast_1d(
                np.broadcast_to(etam, bad7.shape)
            )[i]
            problems.append(
                f"condition (7) violated{_at(int(i), bad7)}: eta = {a:.6g} must exceed "
                f"eta_min = {b:.6g} (margin {a - b:+.3g})"
            )
        object.__setattr__(self, "_checked", lim)  # reported: simulate() stays quiet
        if problems and strict:
            first = problems[0]
            field = "k2" if "(8)" in first else "eta"
            raise GainBoundError(field, getattr(self, field), first)
        for p in problems:
            warnings.warn(p, GainBoundWarning, stacklevel=2)
        return problems

    def _checked_against(self, limits: Limits) -> bool:
        """Whether :meth:`check` already ran on these gains with limits equal to these."""
        done = getattr(self, "_checked", None)
        return done is not None and bool(done == limits)


def _limits(limits: Any, where: str) -> Limits:
    if limits is None:
        return Limits()
    if not isinstance(limits, Limits):
        from ..errors import ValidationError

        raise ValidationError("limits", limits, "an etnav.Limits or None", where=where)
    return limits


def _at(i: int, mask: np.ndarray) -> str:
    return f" at index {i}" if mask.size > 1 else ""


def _num(a: Any) -> Number:
    a = np.asarray(a, dtype=np.float64)
    return float(a) if a.ndim == 0 else a


def resolve(gains: Gains | None, limits: Limits | None) -> tuple[Gains, Limits]:
    """The defaults for ``None``, and a clear error for anything but the right objects."""
    from ..errors import ValidationError

    gains = Gains() if gains is None else gains
    limits = Limits() if limits is None else limits
    if not isinstance(gains, Gains):
        raise ValidationError("gains", gains, "an etnav.Gains")
    if not isinstance(limits, Limits):
        raise ValidationError("limits", limits, "an etnav.Limits")
    return gains, limits


def warn_gains(gains: Gains, limits: Limits, k1: F, k2: F, eta: F, u1max: F,
                u2max: F) -> None:
    """One :class:`GainBoundWarning` for the runs whose gains violate (8) or (7), unless
    ``gains.check(limits)`` already reported them (the CLI does, in its own words)."""
    if gains._checked_against(limits):
        return
    with np.errstate(all="ignore"):
        k2m = control.k2_min(k1, u1max, u2max)
        etam = control.eta_min(k1, k2, u1max, u2max)
    bad8 = ~(k2 > k2m)
    bad7 = ~(eta > etam)
    if not (bad8.any() or bad7.any()):
        return
    n = len(k1)
    parts = []
    for bad, cond, name, val, bound, bound_name in (
        (bad8, 8, "k2", k2, k2m, "k2_min = sqrt(2) k1 u1max / u2max"),
        (bad7, 7, "eta", eta, etam, "eta_min"),
    ):
        if bad.any():
            i = int(np.argmax(bad))
            where = "" if n == 1 else f" in {int(bad.sum())} of {n} runs (first at index {i})"
            parts.append(f"condition ({cond}) violated{where}: {name} = {val[i]:.6g} must "
                         f"exceed {bound_name} = {bound[i]:.6g}")
    warnings.warn("; ".join(parts) + "; convergence is not guaranteed by Theorem 1",
                  GainBoundWarning, stacklevel=3)
