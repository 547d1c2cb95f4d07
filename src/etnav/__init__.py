"""etnav: event-triggered, bounded, global navigation of unicycle robots.

Implements the bounded discontinuous position stabiliser and the Lyapunov-based event
trigger of Efimov, Khalili and Liu, "Global event-triggered regulation of unicycle
dynamics by bounded control", with an exact sampled-data simulator.
"""

from .control import (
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
from .dynamics import arc_step, unicycle_rhs, wrap_angle
from .errors import ConfigError, EtnavError, GainBoundError, GainBoundWarning, ValidationError
from .params import Gains, Limits
from .simulate import SimulationResult, Status, Trajectory, default_t_max, initial_pose, simulate
from .triggers import Continuous, EventTriggered, Periodic, SampledTrigger, Trigger

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "Continuous",
    "EtnavError",
    "EventTriggered",
    "GainBoundError",
    "GainBoundWarning",
    "Gains",
    "Limits",
    "Periodic",
    "SampledTrigger",
    "SimulationResult",
    "Status",
    "Trajectory",
    "Trigger",
    "ValidationError",
    "__version__",
    "arc_step",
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
    "lyapunov_V",
    "lyapunov_W",
    "rho",
    "saturate",
    "simulate",
    "unicycle_rhs",
    "wrap_angle",
]
