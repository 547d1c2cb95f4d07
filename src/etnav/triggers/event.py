"""The paper's event trigger (9)-(10): send when the decay of ``V`` under the held command
falls below the fraction ``alpha`` of the nominal decay."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from .._validate import Number, check_choice, check_real, dataclass_eq
from ..engine import step
from ..registry import register_trigger
from .base import SampledTrigger

__all__ = ["TIES", "EventTriggered"]

#: Readings of a tie in (9): ``"send"`` (``>=``, as printed) and ``"hold"`` (``>``).
TIES = ("send", "hold")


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
        Weight of the heading term in ``V = x^2 + y^2 + gamma e^2`` (> 0). ``gamma`` is
        a parameter of the law's ``V`` (:attr:`etnav.laws.Efimov.gamma`); it stays here
        for 0.1.1's API, the sweeps and the CLI, and replaces the law's own weight
        (laws without one ignore it).
    rate_hz : float, default 5.0
        Rate at which (9) is checked, Hz (> 0).
    tie : {"send", "hold"}, default "send"
        What an exact tie ``W(X, U(t_k)) == alpha W(X, U(t))`` does. ``"send"`` is (9) as
        printed (``>=``): the fresh command is sent. ``"hold"`` is the strict reading
        (``>``): the held command is kept. With ``alpha = 1`` a fresh command that differs
        from the held one only by round-off gives such ties at most ticks, so the two
        readings send very different numbers of messages (``docs/triggers.md``).
    """

    alpha: Number = 1.0
    gamma: Number = 1.0
    rate_hz: Number = 5.0
    tie: str = "send"
    name: ClassVar[str] = "event"
    decide: ClassVar[Any] = step.decide_event
    param_names: ClassVar[tuple[str, ...]] = ("alpha", "tie")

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
        object.__setattr__(self, "tie", check_choice("tie", self.tie, TIES, where=w))

    def params(self) -> tuple[Number, ...]:
        return (self.alpha, float(TIES.index(self.tie)))

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]


register_trigger("event", EventTriggered)
