"""etnav: event-triggered, bounded, global navigation of unicycle robots.

Implements the bounded discontinuous position stabiliser and the Lyapunov-based event
trigger of Efimov, Khalili and Liu, "Global event-triggered regulation of unicycle
dynamics by bounded control", with an exact sampled-data simulator.
"""

# First: Numba reads NUMBA_NUM_THREADS at import; a bad value is reported as one line.
from . import _env  # noqa: F401, I001

# the layers bottom up: the robot, the laws (the paper's formulas among them), the
# triggers (registering themselves), the front doors and their results, fleets, studies
from .model import Limits, arc_step, unicycle_rhs, wrap_angle
from .errors import ConfigError, EtnavError, GainBoundError, GainBoundWarning, ValidationError
from .laws import Efimov, Gains, Law
from .laws.efimov_math import (
    control_law,
    desired_heading,
    desired_heading_rate,
    eta_min,
    heading_error,
    k2_min,
    kappa_max,
    kappa_min,
    lyapunov_V,
    lyapunov_W,
    rho,
    saturate,
)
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
from .study.score import pareto_front, score
from .study.settings import Priority, SweepSettings
from .study.sweep import SweepResult, sweep

__all__ = [
    "ConfigError",
    "Continuous",
    "Efimov",
    "EtnavError",
    "EventTriggered",
    "FleetResult",
    "GainBoundError",
    "GainBoundWarning",
    "Gains",
    "GilbertElliott",
    "Law",
    "Limits",
    "Link",
    "Mission",
    "MissionStatus",
    "Network",
    "Periodic",
    "Priority",
    "ReproduceReport",
    "SampledTrigger",
    "Scenario",
    "SimulationResult",
    "Status",
    "SweepResult",
    "SweepSettings",
    "Trajectory",
    "Trigger",
    "ValidationError",
    "__version__",
    "arc_step",
    "builtin_scenarios",
    "control_law",
    "default_t_max",
    "desired_heading",
    "desired_heading_rate",
    "eta_min",
    "heading_error",
    "initial_pose",
    "k2_min",
    "kappa_max",
    "kappa_min",
    "load_scenario",
    "lyapunov_V",
    "lyapunov_W",
    "pareto_front",
    "reproduce",
    "rho",
    "robustness_sweep",
    "saturate",
    "score",
    "simulate",
    "simulate_fleet",
    "sweep",
    "unicycle_rhs",
    "wrap_angle",
]
