"""When the planner sends a new control: continuous, periodic and event-triggered.

A sampled trigger is checked at the ticks ``t_k = k / rate_hz``. At each tick after the
first, the engine computes the fresh control ``U(t) = U(X(t))`` of (5) and the Lyapunov
derivatives ``W_held = W(X, U(t_k))`` and ``W_now = W(X, U(t))`` of (3), then calls the
trigger's compiled ``decide`` function:

``decide(p, t, t_last, u1_held, u2_held, u1_now, u2_now, W_held, W_now) -> bool``

where ``p`` is the float64 array returned by :meth:`SampledTrigger.params` and
``t_last`` the time of the last message. Returning true sends ``U(t)`` (one message).
The first tick always sends. To add a trigger, subclass :class:`SampledTrigger`, give it
a ``numba.njit`` ``decide`` and a ``params`` method (see ``docs/user-guide.md``); the
engine then runs it at full compiled speed.

Messages are counted the same way for every trigger: the initial command and every
re-send count, the final zero command at the ``eps`` circle does not.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from . import _kernel
from ._validate import Number, check_real
from .errors import ValidationError
from .params import _eq

__all__ = ["Continuous", "EventTriggered", "Periodic", "SampledTrigger", "Trigger"]


class Trigger:
    """Base of all triggers (a marker class with a ``name``)."""

    name: ClassVar[str] = "trigger"


@dataclass(frozen=True, eq=False)
class Continuous(Trigger):
    """Ideal continuous feedback: ``U(t) = U(X(t))`` at every instant (``solve_ivp``)."""

    name: ClassVar[str] = "continuous"
    __eq__ = _eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]


class SampledTrigger(Trigger):
    """Base of triggers checked at a fixed rate. Subclasses are frozen dataclasses with a
    ``rate_hz`` field, a compiled ``decide`` rule and a ``params`` method."""

    rate_hz: Number
    decide: ClassVar[Any]
    #: Names of the values :meth:`params` returns, for error messages (``p0, p1...``
    #: when empty).
    param_names: ClassVar[tuple[str, ...]] = ()

    @property
    def gamma_value(self) -> Number:
        """Weight ``gamma`` of the heading term of ``V`` used to compute ``W``."""
        return getattr(self, "gamma", 1.0)

    def params(self) -> tuple[Number, ...]:
        """Values passed to ``decide`` as the array ``p`` (scalars or per-run arrays)."""
        return ()

    def _check_rate(self, where: str) -> None:
        object.__setattr__(
            self, "rate_hz", check_real("rate_hz", self.rate_hz, low=0.0, where=where,
                                        allow_array=True)
        )


@dataclass(frozen=True, eq=False)
class Periodic(SampledTrigger):
    """Periodic sample-and-hold: a new control at every tick.

    Parameters
    ----------
    rate_hz : float, default 5.0
        Tick rate, Hz (> 0). The paper's controller runs at 5 Hz.
    """

    rate_hz: Number = 5.0
    name: ClassVar[str] = "periodic"
    decide: ClassVar[Any] = _kernel.decide_periodic

    def __post_init__(self) -> None:
        self._check_rate("Periodic")

    __eq__ = _eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class EventTriggered(SampledTrigger):
    """The event trigger (9)-(10), checked at ``rate_hz``.

    A new control is sent when ``W(X, U(t_k)) >= alpha W(X, U(t))``: the decay of ``V``
    under the held control has fallen below the fraction ``alpha`` of the nominal decay.

    Parameters
    ----------
    alpha : float, default 1.0
        Admissible decay fraction, in (0, 1]; larger is stricter (more messages).
    gamma : float, default 1.0
        Weight of the heading term in ``V = x^2 + y^2 + gamma e^2`` (> 0).
    rate_hz : float, default 5.0
        Rate at which (9) is checked, Hz (> 0).
    """

    alpha: Number = 1.0
    gamma: Number = 1.0
    rate_hz: Number = 5.0
    name: ClassVar[str] = "event"
    decide: ClassVar[Any] = _kernel.decide_event
    param_names: ClassVar[tuple[str, ...]] = ("alpha",)

    def __post_init__(self) -> None:
        w = "EventTriggered"
        object.__setattr__(
            self, "alpha", check_real("alpha", self.alpha, low=0.0, high=1.0, where=w,
                                      allow_array=True)
        )
        object.__setattr__(
            self, "gamma", check_real("gamma", self.gamma, low=0.0, where=w, allow_array=True)
        )
        self._check_rate(w)

    def params(self) -> tuple[Number, ...]:
        return (self.alpha,)

    __eq__ = _eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]


TRIGGERS: dict[str, type[Trigger]] = {
    "continuous": Continuous,
    "periodic": Periodic,
    "event": EventTriggered,
}


def make_trigger(name: str, **kwargs: Any) -> Trigger:
    """Build a built-in trigger by name (``continuous``, ``periodic``, ``event``),
    ignoring keyword values that are ``None``; unknown names are errors."""
    from ._validate import check_choice

    check_choice("trigger", name, tuple(TRIGGERS))
    cls = TRIGGERS[name]
    fields = {"continuous": (), "periodic": ("rate_hz",), "event": ("alpha", "gamma", "rate_hz")}
    use = {k: v for k, v in kwargs.items() if v is not None and k in fields[name]}
    return cls(**use)


def params_matrix(trigger: SampledTrigger, n: int) -> np.ndarray:
    """Stack ``trigger.params()`` into a C-contiguous (n, P) float64 array (P >= 1).

    Each value must be a scalar or have one entry per run (or exactly one); otherwise a
    :class:`ValidationError` names the field, the length given and the length needed.
    """
    from ._validate import per_run

    names = tuple(getattr(trigger, "param_names", ()))
    where = type(trigger).__name__
    vals = []
    for j, v in enumerate(trigger.params()):
        field = names[j] if j < len(names) else f"params()[{j}]"
        try:
            vals.append(per_run(field, v, n))
        except ValidationError as exc:
            raise ValidationError(exc.field, exc.value, exc.allowed, where=where) from None
        except (TypeError, ValueError):
            raise ValidationError(field, v, "a number or an array of numbers",
                                  where=where) from None
    if not vals:
        return np.zeros((n, 1))
    return np.ascontiguousarray(np.stack(vals, axis=1))
