"""etnav: event-triggered, bounded, global navigation of unicycle robots.

Implements the bounded discontinuous position stabiliser and the Lyapunov-based event
trigger of Efimov, Khalili and Liu, "Global event-triggered regulation of unicycle
dynamics by bounded control", with an exact sampled-data simulator.
"""

# First: Numba reads NUMBA_NUM_THREADS at import; a bad value is reported as one line.
from . import _env  # noqa: F401, I001

# private names: the public namespace (``dir(etnav)``) is the API of ``__all__`` only
import importlib as _importlib
import sys as _sys
import types as _types

from ._version import __version__
from .errors import ConfigError, EtnavError, GainBoundError, GainBoundWarning, ValidationError

# Everything else loads on first use (PEP 562 ``__getattr__`` below), so that ``import
# etnav`` and ``etnav --help`` do not pay for Numba, SciPy and pandas: public name ->
# the module that defines it (the layers bottom up: the robot, the laws, the triggers,
# the front doors and their results, fleets, studies).
_LAZY = {
    "Limits": "etnav.model",
    **dict.fromkeys(("Efimov", "Gains", "Law"), "etnav.laws"),
    **dict.fromkeys(("Continuous", "EventTriggered", "Periodic", "SampledTrigger", "Trigger"),
                    "etnav.triggers"),
    **dict.fromkeys(("SimulationResult", "Status", "Trajectory"), "etnav.results"),
    **dict.fromkeys(("default_t_max", "initial_pose", "simulate"), "etnav.simulate"),
    **dict.fromkeys(("FleetResult", "GilbertElliott", "Link", "Mission", "MissionStatus",
                     "Network", "Scenario", "builtin_scenarios", "load_scenario",
                     "simulate_fleet"), "etnav.fleet"),
    **dict.fromkeys(("ReproduceReport", "reproduce"), "etnav.study.reproduce"),
    "robustness_sweep": "etnav.study.robustness",
    **dict.fromkeys(("Priority", "SweepSettings"), "etnav.study.settings"),
    **dict.fromkeys(("SweepResult", "sweep"), "etnav.study.sweep"),
}
#: Subpackages and modules reachable as attributes (``etnav.fleet``), imported on demand.
_SUBMODULES = ("fleet", "laws", "model", "registry", "study", "triggers")
#: Subpackages outside ``__all__`` (compiled internals, Matplotlib, Typer: ``from etnav
#: import *`` must not load them), imported on demand too and listed by ``dir(etnav)``.
_ON_DEMAND = ("cli", "engine", "plots")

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
    # PEP 562: only called for names the module does not have (yet)
    home = _LAZY.get(name)
    if home is not None:
        value = getattr(_importlib.import_module(home), name)
        globals()[name] = value  # once: later look-ups are plain attributes
        return value
    if name in _SUBMODULES or name in _ON_DEMAND:
        return _importlib.import_module(f"{__name__}.{name}")
    where = _MOVED.get(name)
    if where is None:
        raise AttributeError(f"module 'etnav' has no attribute {name!r}")
    import warnings

    warnings.warn(f"etnav.{name} moved to {where}.{name}; the top-level alias goes in the "
                  "next release", DeprecationWarning, stacklevel=2)
    return getattr(_importlib.import_module(where), name)


def __dir__() -> list[str]:
    # the API, not whatever was imported: submodules that Python binds here when they
    # load (``etnav.errors``, ``etnav.results``...) stay reachable but unlisted
    return sorted({n for n in globals() if n.startswith("_")} | set(__all__)
                  | set(_ON_DEMAND))


class _Package(_types.ModuleType):
    """The module type of ``etnav``: ``etnav.simulate`` stays the function.

    Importing the submodule :mod:`etnav.simulate` makes Python set the package's
    attribute ``simulate`` to that module; eager imports used to bind the function over
    it right after, and this keeps it so now that the function loads on demand.
    """

    def __setattr__(self, name: str, value: object) -> None:
        if name == "simulate" and isinstance(value, _types.ModuleType):
            value = value.simulate  # type: ignore[attr-defined]
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Package
