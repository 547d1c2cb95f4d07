"""The public API: etnav's top level is the front doors, parameter objects, results,
errors, the registry and the subpackages; the paper's formulas and the robot's model live
in their modules, and their old top-level names warn for one release."""

from __future__ import annotations

import importlib
import subprocess
import sys
import warnings

import pytest

import etnav

PUBLIC = {
    # front doors
    "builtin_scenarios", "default_t_max", "initial_pose", "load_scenario", "reproduce",
    "robustness_sweep", "simulate", "simulate_fleet", "sweep",
    # parameter objects
    "Continuous", "Efimov", "EventTriggered", "Gains", "GilbertElliott", "Law", "Limits",
    "Link", "Mission", "Network", "Periodic", "Priority", "SampledTrigger", "Scenario",
    "SweepSettings", "Trigger",
    # results
    "FleetResult", "MissionStatus", "ReproduceReport", "SimulationResult", "Status",
    "SweepResult", "Trajectory",
    # errors
    "ConfigError", "EtnavError", "GainBoundError", "GainBoundWarning", "ValidationError",
    # registry, version, subpackages
    "__version__", "fleet", "laws", "model", "registry", "study", "triggers",
}

MOVED = {
    **dict.fromkeys(
        ["control_law", "desired_heading", "desired_heading_rate", "eta_min", "heading_error",
         "k2_min", "kappa_max", "kappa_min", "lyapunov_V", "lyapunov_W", "rho", "saturate"],
        "etnav.laws.efimov_math"),
    **dict.fromkeys(["arc_step", "unicycle_rhs", "wrap_angle"], "etnav.model"),
    **dict.fromkeys(["pareto_front", "score"], "etnav.study.score"),
}


def test_all_is_exactly_the_public_api() -> None:
    assert len(etnav.__all__) == len(set(etnav.__all__))
    assert set(etnav.__all__) == PUBLIC
    assert not set(etnav.__all__) & set(MOVED)
    listed = set(dir(etnav))
    assert PUBLIC <= listed
    assert not set(MOVED) & listed  # the old names are aliases, not attributes
    for name in etnav.__all__:
        getattr(etnav, name)  # every listed name resolves (without a warning: see filters)


@pytest.mark.parametrize("name", sorted(MOVED))
def test_moved_name_warns_and_is_the_same_object(name: str) -> None:
    home = importlib.import_module(MOVED[name])
    with pytest.warns(DeprecationWarning, match=rf"etnav\.{name} moved to {MOVED[name]}\."):
        obj = getattr(etnav, name)
    assert obj is getattr(home, name)
    assert name in home.__all__


def test_from_import_of_a_moved_name_warns_and_unknown_names_raise() -> None:
    with pytest.warns(DeprecationWarning, match="moved to etnav.laws.efimov_math"):
        from etnav import control_law
    assert control_law is importlib.import_module("etnav.laws.efimov_math").control_law
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        etnav.no_such_name  # noqa: B018
    with pytest.raises(ImportError):
        from etnav import no_such_name  # noqa: F401


def test_star_import_and_public_names_do_not_warn() -> None:
    # `from etnav import *` takes __all__ only; no moved name is touched
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ns: dict[str, object] = {}
        exec("from etnav import *", ns)
    assert PUBLIC - {"__version__"} <= set(ns)


def test_import_etnav_leaves_plots_and_cli_unloaded() -> None:
    # the top level must stay cheap: matplotlib and Typer load on demand
    code = ("import sys, etnav; print(sorted(m for m in ('matplotlib', 'typer', 'etnav.plots', "
            "'etnav.cli') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


#: Subpackages outside ``__all__`` that ``etnav.NAME`` imports on demand (compiled
#: internals, Matplotlib, Typer) and ``dir(etnav)`` lists (docs/developer.md).
ON_DEMAND = {"cli", "engine", "plots"}


def test_dir_is_the_api_only() -> None:
    # a submodule binds itself on the package when imported: still no public name
    importlib.import_module("etnav.results")
    importlib.import_module("etnav.config")
    public = {n for n in dir(etnav) if not n.startswith("_")}
    assert public <= set(etnav.__all__) | ON_DEMAND
    assert PUBLIC - {"__version__"} | ON_DEMAND <= public
    for name in ("importlib", "sys", "types"):  # the package's own imports are private
        assert not hasattr(etnav, name)


def test_on_demand_subpackages_resolve_as_attributes() -> None:
    code = ("import sys, etnav; print('etnav.cli' in sys.modules, etnav.cli.__name__, "
            "etnav.cli is sys.modules['etnav.cli'])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "etnav.cli", "True"]
    for name in ON_DEMAND:
        assert getattr(etnav, name) is importlib.import_module(f"etnav.{name}")
