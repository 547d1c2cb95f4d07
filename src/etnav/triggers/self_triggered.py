"""The self-triggered supervisor: (9) evaluated on a prediction, not on state reports."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from ..engine import step
from ..registry import register_trigger
from .event import EventTriggered

__all__ = ["SelfTriggered"]


@dataclass(frozen=True, eq=False)
class SelfTriggered(EventTriggered):
    """Self-triggered sample-and-hold built on the event trigger (9)-(10).

    At each send the supervisor takes a state report, sends the fresh command and predicts
    the motion under it on the exact arc, tick by tick, with the law's ``W``; it schedules
    the next send at the first tick where (9) would fire (with the same ``tie`` reading)
    and asks for no state report in between (:mod:`etnav.engine.selftrig`). With a perfect
    model (no stages) it sends exactly the event trigger's commands at the same ticks,
    bit for bit, and needs one state report per command
    (:attr:`etnav.SimulationResult.reports`) instead of one per tick. With a noisy sensor,
    disturbances or a delay its prediction is open loop between sends.

    Parameters are those of :class:`~etnav.EventTriggered`.
    """

    name: ClassVar[str] = "self"
    decide: ClassVar[Any] = step.decide_self
    #: ``state[0]``: the time of the next scheduled send (s).
    state_size: ClassVar[int] = 1
    reports_every_tick: ClassVar[bool] = False


register_trigger("self", SelfTriggered)
