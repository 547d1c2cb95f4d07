"""Girard's dynamic trigger built on (9): an internal variable ``eta`` integrates the
margin of (9) and lets the held command run while the accumulated margin lasts."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._validate import Number, check_real, dataclass_eq
from ..engine import trigger_rules
from ..errors import ValidationError
from ..registry import register_trigger
from .base import SampledTrigger

__all__ = ["Dynamic"]


@dataclass(frozen=True, eq=False)
class Dynamic(SampledTrigger):
    """Dynamic event trigger (Girard, IEEE TAC 2015, the paper's ref. [18]) on (9).

    With the static margin of (9), ``g = alpha W(X, U(t)) - W(X, U(t_k))`` (``g >= 0``:
    (9) does not fire), an internal variable ``eta >= 0`` follows
    ``eta' = -lam eta + g`` and a new control is sent at the first tick where
    ``eta + theta g < 0`` (strictly: a tie keeps the held command, as in Girard's rule).

    Sampled form: at each checked tick ``t`` the rule evaluates ``g``, decides, and then
    advances ``eta`` over the coming sample of length ``h = 1 / rate_hz`` with ``g`` held
    at its value for the command that will be applied (after a send the held command is
    the fresh one, so ``g = (alpha - 1) W(X, U(t)) >= 0``), by the exact solution
    ``eta <- exp(-lam h) eta + (1 - exp(-lam h)) g / lam``, clamped at 0 (which acts only
    when ``theta < (exp(lam h) - 1) / lam``). ``eta`` is not reset at sends. The sample
    after a forced send (the first tick of a run or of a fleet leg, where no rule is
    asked) adds nothing to ``eta``.

    Because ``eta >= 0``, a tick where strict (9) (``tie="hold"``) does not fire does not
    fire here either; as ``theta -> inf`` the rule becomes strict (9).

    Parameters
    ----------
    alpha : float, default 1.0
        Admissible decay fraction of (9), in (0, 1].
    lam : float, default 1.0
        Decay rate of ``eta``, 1/s, in (0, inf).
    theta : float, default 1.0
        Weight of the static margin in the test, s, in (0, inf); large ``theta`` is
        close to (9).
    eta0 : float, default 0.0
        Initial value of ``eta`` (units of ``W`` times s), in [0, inf).
    rate_hz : float, default 5.0
        Rate at which the rule is checked, Hz (> 0).

    The weight ``gamma`` of ``V`` is the law's (:attr:`etnav.laws.Efimov.gamma`); unlike
    :class:`etnav.EventTriggered`, this trigger does not carry one.
    """

    alpha: Number = 1.0
    lam: Number = 1.0
    theta: Number = 1.0
    eta0: Number = 0.0
    rate_hz: Number = 5.0
    name: ClassVar[str] = "dynamic"
    decide: ClassVar[Any] = trigger_rules.decide_dynamic
    # the row is [alpha, theta, exp(-lam h), (1 - exp(-lam h)) / lam]
    param_names: ClassVar[tuple[str, ...]] = ("alpha", "theta", "lam", "lam")
    state_size: ClassVar[int] = 1

    def __post_init__(self) -> None:
        w = "Dynamic"
        for f, lo, lo_open, hi in (("alpha", 0.0, True, 1.0), ("lam", 0.0, True, None),
                                   ("theta", 0.0, True, None), ("eta0", 0.0, False, None)):
            object.__setattr__(self, f, check_real(f, getattr(self, f), low=lo, high=hi,
                                                   low_open=lo_open, where=w,
                                                   allow_array=True))
        self._check_rate(w)

    def params(self) -> tuple[Number, ...]:
        lam = np.asarray(self.lam, dtype=np.float64)
        h = 1.0 / np.asarray(self.rate_hz, dtype=np.float64)
        if lam.ndim and h.ndim and lam.shape != h.shape:
            raise ValidationError("lam.shape", lam.shape, f"the shape of rate_hz {h.shape} "
                                  "(or a scalar)", where="Dynamic")
        decay = np.exp(-lam * h)
        gain = -np.expm1(-lam * h) / lam  # (1 - exp(-lam h)) / lam, exact for small lam h
        return (self.alpha, self.theta, decay, gain)

    def state(self) -> tuple[Number, ...]:
        return (self.eta0,)

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]


register_trigger("dynamic", Dynamic)
