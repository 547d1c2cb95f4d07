"""Triggers: when the supervisor sends a new command. :mod:`~etnav.triggers.base` holds
the rule's interface (:class:`SampledTrigger`) and the engines' view of a trigger; one
module per built-in trigger, each registering itself (:mod:`etnav.registry`)."""

from .base import SampledTrigger, Trigger, make_trigger, params_matrix, rule_of, state_matrix

# each module registers its trigger: the registry lists them in this order
# isort: off
from .continuous import Continuous
from .periodic import Periodic
from .event import EventTriggered
from .self_triggered import SelfTriggered
# isort: on

#: The built-in triggers by name (the registry may hold more: :func:`etnav.registry.triggers`).
TRIGGERS: dict[str, type[Trigger]] = {
    "continuous": Continuous,
    "periodic": Periodic,
    "event": EventTriggered,
    "self": SelfTriggered,
}

__all__ = ["TRIGGERS", "Continuous", "EventTriggered", "Periodic", "SampledTrigger",
           "SelfTriggered", "Trigger", "make_trigger", "params_matrix", "rule_of", "state_matrix"]
