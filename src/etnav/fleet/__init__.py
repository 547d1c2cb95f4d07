"""Fleets: many robots, a supervisor and a lossy network (:func:`simulate_fleet`), their
missions, the network model and the TOML scenarios (shipped ones in ``scenarios/``)."""

from .missions import Mission
from .network import GilbertElliott, Link, Network
from .result import MessageKind, TickFlag
from .scenario import Scenario, builtin_scenarios, load_scenario
from .simulate import FleetResult, MissionStatus, simulate_fleet

__all__ = ["FleetResult", "GilbertElliott", "Link", "MessageKind", "Mission", "MissionStatus",
           "Network", "Scenario", "TickFlag", "builtin_scenarios", "load_scenario",
           "simulate_fleet"]
