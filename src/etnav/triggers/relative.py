"""Tabuada's relative threshold: send when the position has moved, since the last send,
by a fraction ``sigma`` of its distance to the waypoint."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from .._validate import Number, check_real, dataclass_eq
from ..engine import trigger_rules
from ..registry import register_trigger
from .base import SampledTrigger

__all__ = ["Relative"]


@dataclass(frozen=True, eq=False)
class Relative(SampledTrigger):
    """Relative-threshold trigger (Tabuada, IEEE TAC 2007), checked at ``rate_hz``.

    A new control is sent when ``|X(t) - X(t_k)| >= sigma |p(t)|``, where ``p = (x, y)``
    is the position relative to the waypoint, ``t_k`` the last send and the error norm is
    ``|X(t) - X(t_k)|^2 = |p(t) - p(t_k)|^2 + heading_weight wrap(theta(t) -
    theta(t_k))^2`` (Euclidean). The default ``heading_weight = 0`` is the position part
    alone: it cannot see a turn in place, so a robot whose held command
    turns it on the spot (or on a circle smaller than ``sigma |p|``) keeps that command
    for ever and the run stalls (``docs/triggers.md``); a positive weight re-sends once the
    heading has turned by ``sigma |p| / sqrt(heading_weight)``. It needs no Lyapunov
    function, so it runs with every law.

    Parameters
    ----------
    sigma : float, default 0.1
        Relative threshold, dimensionless, in (0, inf). Smaller is stricter (more
        messages); as ``sigma -> 0`` every tick at which the state has moved at all
        sends. On a straight approach the distance to the waypoint shrinks by at
        least the factor ``1 / (1 + sigma)`` from one send to the next.
    heading_weight : float, default 0.0
        Weight of the heading change in the error norm, m^2/rad^2, in [0, inf).
    rate_hz : float, default 5.0
        Rate at which the threshold is checked, Hz (> 0).
    """

    sigma: Number = 0.1
    heading_weight: Number = 0.0
    rate_hz: Number = 5.0
    name: ClassVar[str] = "relative"
    decide: ClassVar[Any] = trigger_rules.decide_relative
    param_names: ClassVar[tuple[str, ...]] = ("sigma", "heading_weight")
    needs_W: ClassVar[bool] = False

    def __post_init__(self) -> None:
        w = "Relative"
        object.__setattr__(self, "sigma", check_real("sigma", self.sigma, low=0.0, where=w,
                                                     allow_array=True))
        object.__setattr__(self, "heading_weight", check_real(
            "heading_weight", self.heading_weight, low=0.0, low_open=False, where=w,
            allow_array=True))
        self._check_rate(w)

    def params(self) -> tuple[Number, ...]:
        return (self.sigma, self.heading_weight)

    __eq__ = dataclass_eq  # type: ignore[assignment]
    __hash__ = None  # type: ignore[assignment]


register_trigger("relative", Relative)
