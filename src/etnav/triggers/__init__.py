"""Triggers: when the supervisor sends a new command (continuous, periodic, the event
trigger (9)); see :mod:`etnav.triggers.base` for the rule's interface."""

from .base import (
    TRIGGERS,
    Continuous,
    EventTriggered,
    Periodic,
    SampledTrigger,
    Trigger,
    make_trigger,
    params_matrix,
    rule_of,
    state_matrix,
)

__all__ = ["TRIGGERS", "Continuous", "EventTriggered", "Periodic", "SampledTrigger", "Trigger",
           "make_trigger", "params_matrix", "rule_of", "state_matrix"]
