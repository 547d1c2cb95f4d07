"""What the live link takes from a fleet scenario: the robots' names, the law, the tick,
each robot's lifetime, and the check that the scenario asks for nothing the live link
does not model.

The live link moves each robot on its true pose with the exact commanded velocities and
reports that pose; it has no sensor, actuator or observer stage (:mod:`etnav.stages`).
A scenario whose ``[sensor]``, ``[actuator]`` or ``[observer]`` table is not the identity
is refused (:func:`check_live_scenario`) by ``etnav live``, ``etnav supervise`` and
``etnav robot``, rather than run as if the table were not there.
"""

from __future__ import annotations

import numpy as np

from ..errors import ValidationError
from ..fleet.scenario import Scenario
from ..laws import Efimov
from ..laws.base import Law
from ..laws.resolve import resolve_law
from ..model.limits import Limits
from ..simulate import default_t_max

__all__ = ["check_live_scenario", "robot_lifetimes", "robot_limits", "robot_names",
           "scenario_law"]


def robot_names(sc: Scenario) -> list[str]:
    """The scenario's robot names: ``robot_<i>``."""
    return [f"robot_{i}" for i in range(sc.n_robots)]


def scenario_law(sc: Scenario) -> Law:
    """The scenario's law, with the trigger's weight of ``V`` (as :func:`simulate_fleet`)."""
    law = sc.controller
    if law is None or isinstance(law, Efimov):
        law = resolve_law(law, sc.gains, "supervise")
    vw = sc.trigger.v_weight()
    return law.with_v_weight(vw) if vw is not None else law


def check_live_scenario(sc: Scenario, where: str) -> None:
    """Raise a :class:`~etnav.errors.ValidationError` naming the first of the scenario's
    ``[sensor]``, ``[actuator]``, ``[observer]`` tables that is not the identity: the live
    link does not model these stages yet (``etnav fleet`` does)."""
    for table in ("sensor", "actuator", "observer"):
        stage = getattr(sc, table)
        if not stage.is_identity:
            raise ValidationError(
                f"[{table}]", stage, f"no [{table}] table (the identity): the live link "
                f"does not model the {table} stage yet; run the scenario with etnav fleet, "
                f"or remove the table", where=where)


def robot_lifetimes(sc: Scenario) -> np.ndarray:
    """Simulated s after which each robot process ends by itself if no end message
    came: 1.5 times the scenario's time limit (its default one without ``t_max``) plus
    5 s, shape ``(N,)``."""
    if sc.t_max is not None:
        life = np.broadcast_to(np.asarray(sc.t_max, float), (sc.n_robots,))
    else:
        lengths = np.array([m.length(sc.x0[i]) for i, m in enumerate(sc.missions)])
        u1 = np.broadcast_to(np.asarray(sc.limits.u1max, float), (sc.n_robots,))
        life = np.asarray(default_t_max(lengths, u1), float)
    return 1.5 * np.asarray(life, float) + 5.0


def robot_limits(sc: Scenario, robots: list[int]) -> Limits:
    """The velocity bounds of the scenario's robots ``robots`` (indices), the ones a live
    robot clamps its commands to: scalars for one robot, one per robot for several."""
    u1 = np.broadcast_to(np.asarray(sc.limits.u1max, float), (sc.n_robots,))[robots]
    u2 = np.broadcast_to(np.asarray(sc.limits.u2max, float), (sc.n_robots,))[robots]
    if len(robots) == 1:
        return Limits(float(u1[0]), float(u2[0]))
    return Limits(u1, u2)
