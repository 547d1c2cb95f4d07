"""etnav: event-triggered, bounded, global navigation of unicycle robots.

Implements the bounded discontinuous position stabiliser and the Lyapunov-based event
trigger of Efimov, Khalili and Liu, "Global event-triggered regulation of unicycle
dynamics by bounded control", with an exact sampled-data simulator.
"""

# First: Numba reads NUMBA_NUM_THREADS at import; a bad value is reported as one line.
from . import _env  # noqa: F401, I001

# the layers bottom up: the robot, the laws, the triggers (registering themselves), the
# front doors and their results, fleets, studies
from .model import Limits
from .errors import ConfigError, EtnavError, GainBoundError, GainBoundWarning, ValidationError
from .laws import Efimov, Gains, Law
from .triggers import Continuous, EventTriggered, Periodic, SampledTrigger, Trigger
from .results import SimulationResult, Status, Trajectory
from .simulate import default_t_max, initial_pose, simulate
from .fleet import (
    FleetResult,
    GilbertElliott,
    Link,
    Mission,
    MissionStatus,
    Network,
    Scenario,
    builtin_scenarios,
    load_scenario,
    simulate_fleet,
)
from ._version import __version__
from .study.reproduce import ReproduceReport, reproduce
from .study.robustness import robustness_sweep
from .study.settings import Priority, SweepSettings
from .study.sweep import SweepResult, sweep
from . import fleet, laws, model, registry, study, triggers

__all__ = [  # noqa: RUF022  (grouped by kind, sorted within each group)
    # front doors
    "builtin_scenarios",
    "default_t_max",
    "initial_pose",
    "load_scenario",
    "reproduce",
    "robustness_sweep",
    "simulate",
    "simulate_fleet",
    "sweep",
    # parameter objects
    "Continuous",
    "Efimov",
    "EventTriggered",
    "Gains",
    "GilbertElliott",
    "Law",
    "Limits",
    "Link",
    "Mission",
    "Network",
    "Periodic",
    "Priority",
    "SampledTrigger",
    "Scenario",
    "SweepSettings",
    "Trigger",
    # results
    "FleetResult",
    "MissionStatus",
    "ReproduceReport",
    "SimulationResult",
    "Status",
    "SweepResult",
    "Trajectory",
    # errors
    "ConfigError",
    "EtnavError",
    "GainBoundError",
    "GainBoundWarning",
    "ValidationError",
    # the registry of laws and triggers, the version, the subpackages (etnav.engine,
    # etnav.plots and etnav.cli are imported on demand: compiled internals, matplotlib, Typer)
    "__version__",
    "fleet",
    "laws",
    "model",
    "registry",
    "study",
    "triggers",
]

#: Names that left the top level in 0.2 (the paper's formulas, the robot's model, the
#: sweep's score) -> their module; they resolve there, with a DeprecationWarning, for one
#: release.
_MOVED = {
    **dict.fromkeys(
        ("control_law", "desired_heading", "desired_heading_rate", "eta_min", "heading_error",
         "k2_min", "kappa_max", "kappa_min", "lyapunov_V", "lyapunov_W", "rho", "saturate"),
        "etnav.laws.efimov_math"),
    **dict.fromkeys(("arc_step", "unicycle_rhs", "wrap_angle"), "etnav.model"),
    **dict.fromkeys(("pareto_front", "score"), "etnav.study.score"),
}


def __getattr__(name: str) -> object:
    # PEP 562: only called for names the module does not have
    where = _MOVED.get(name)
    if where is None:
        raise AttributeError(f"module 'etnav' has no attribute {name!r}")
    import importlib
    import warnings

    warnings.warn(f"etnav.{name} moved to {where}.{name}; the top-level alias goes in the "
                  "next release", DeprecationWarning, stacklevel=2)
    return getattr(importlib.import_module(where), name)
