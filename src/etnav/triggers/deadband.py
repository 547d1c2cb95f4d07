"""A deadband around any sampled trigger: its sends are suppressed while the fresh command
is within ``(du1, du2)`` of the held one."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numba as nb

from .._validate import Number, check_real, same
from ..engine import step, trigger_rules
from ..errors import ValidationError
from ..registry import get_trigger, register_trigger, trigger_parameters, triggers
from .base import SampledTrigger, rule_of
from .event import EventTriggered

__all__ = ["Deadband"]


@functools.cache
def _wrapped(inner: Any) -> Any:
    """A compiled 16-argument rule: the user rule ``inner``, vetoed inside the deadband
    (built once per rule and process; built-in inner rules never come here)."""

    @nb.njit(nogil=True, error_model="numpy")
    def rule(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
        send = inner(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn)
        return send and not trigger_rules.within_deadband(tp, u1h, u2h, u1n, u2n)

    return rule


@dataclass(frozen=True, eq=False)
class Deadband(SampledTrigger):
    """A wrapper: the ``inner`` trigger's sends are suppressed while the fresh command
    ``U(t)`` is within ``|u1(t) - u1(t_k)| <= du1`` and ``|u2(t) - u2(t_k)| <= du2`` of
    the held one ``U(t_k)`` (both components).

    The inner rule is asked at every tick, sees every tick in its own state row and is not
    told of a veto (a stateful inner rule, e.g. a counter, counts a vetoed send as sent).
    The wrapper's rate, state, need of ``W`` and ``gamma`` are the inner trigger's. With
    ``du1 = du2 = 0`` only exact repeats of the held command are suppressed: the motion
    is the inner trigger's, bit for bit, whenever the inner rule does not read the last
    send's time or observation (``event``, ``periodic``, ``dynamic``).

    Parameters
    ----------
    inner : SampledTrigger or str, default EventTriggered()
        The wrapped trigger, or a registered name (built with its defaults). Not a
        ``Deadband``.
    du1 : float, default 1e-6
        Deadband of the linear speed, m/s, in [0, inf).
    du2 : float, default 1e-6
        Deadband of the turn rate, rad/s, in [0, inf).

    By name (:func:`etnav.registry.get_trigger`, ``etnav simulate --trigger deadband``, a
    scenario's ``[trigger]`` table) the inner trigger's parameters come alongside:
    ``get_trigger("deadband", inner="event", alpha=0.5, tie="hold", du1=1e-3)``
    (:meth:`from_params`).
    """

    inner: SampledTrigger = field(default_factory=EventTriggered)
    du1: Number = 1e-6
    du2: Number = 1e-6
    name: ClassVar[str] = "deadband"
    decide: ClassVar[Any] = None  # the engines' rule comes from engine_rule()

    def __post_init__(self) -> None:
        w = "Deadband"
        inner = self.inner
        if isinstance(inner, str):
            inner = _inner_by_name(inner, {})
        if (isinstance(inner, Deadband) or not isinstance(inner, SampledTrigger)
                or not getattr(inner, "reports_every_tick", True)):
            raise ValidationError("inner", inner, "a sampled trigger other than a deadband or "
                                  "the self-triggered rule "
                                  "(EventTriggered(), Periodic(), ... or a registered name)",
                                  where=w)
        object.__setattr__(self, "inner", inner)
        for f in ("du1", "du2"):
            object.__setattr__(self, f, check_real(f, getattr(self, f), low=0.0,
                                                   low_open=False, where=w, allow_array=True))

    @classmethod
    def from_params(cls, inner: SampledTrigger | str = "event", du1: Number = 1e-6,
                    du2: Number = 1e-6, **params: Any) -> Deadband:
        """Build from names: ``inner`` a registered name (or a trigger), ``params`` the
        inner trigger's parameters (only with a name)."""
        if params:
            if not isinstance(inner, str):
                raise ValidationError(sorted(params)[0], params[sorted(params)[0]],
                                      "inner trigger parameters only with inner given by "
                                      "name (inner is a trigger object)", where="Deadband")
            inner = _inner_by_name(inner, params)
        elif isinstance(inner, str):
            inner = _inner_by_name(inner, {})
        return cls(inner=inner, du1=du1, du2=du2)

    @classmethod
    def parameter_names(cls) -> tuple[str, ...]:
        """``inner, du1, du2``, then the parameters of every registered sampled trigger
        that can be wrapped (any of them can be the inner one)."""
        names = ["inner", "du1", "du2"]
        for n, f in triggers().items():
            if _wrappable(f):
                names += [p for p in trigger_parameters(n) if p not in names]
        return tuple(names)

    @property
    def rate_hz(self) -> Number:  # type: ignore[override]
        """The inner trigger's rate, Hz."""
        return self.inner.rate_hz

    @property
    def needs_W(self) -> bool:  # type: ignore[override]
        return bool(self.inner.needs_W)

    @property
    def state_size(self) -> int:  # type: ignore[override]
        return int(getattr(self.inner, "state_size", 0))

    @property
    def param_names(self) -> tuple[str, ...]:  # type: ignore[override]
        own = tuple(getattr(self.inner, "param_names", ()))
        k = len(tuple(self.inner.params()))
        own = (own + tuple(f"inner params()[{j}]" for j in range(len(own), k)))[:k]
        return (*own, "inner", "du1", "du2")

    @property
    def gamma_value(self) -> Number:
        return self.inner.gamma_value

    def v_weight(self) -> Number | None:
        return self.inner.v_weight()

    def state(self) -> tuple[Number, ...]:
        return tuple(self.inner.state())

    def params(self) -> tuple[Number, ...]:
        """The inner trigger's row, then ``[inner id, du1, du2]`` (the inner rule reads
        its row from the front; ``-1`` for a user rule)."""
        _, kind = rule_of(self.inner)
        return (*self.inner.params(), float(kind), self.du1, self.du2)

    def engine_rule(self) -> tuple[Any, int]:
        """``(None, DEADBAND)`` around a built-in inner rule (cached kernels), else a
        compiled wrapper of the user's rule (see :func:`etnav.triggers.base.rule_of`)."""
        rule, kind = rule_of(self.inner)
        if kind >= 0:
            return None, step.DEADBAND
        return _wrapped(rule), -1

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return bool(self.inner == other.inner and same(self.du1, other.du1)  # type: ignore[attr-defined]
                    and same(self.du2, other.du2))  # type: ignore[attr-defined]

    __hash__ = None  # type: ignore[assignment]


def _wrappable(factory: Any) -> bool:
    return (isinstance(factory, type) and issubclass(factory, SampledTrigger)
            and not issubclass(factory, Deadband))


def _inner_by_name(name: str, params: dict[str, Any]) -> SampledTrigger:
    """The registered sampled trigger ``name`` built with ``params``; a parameter it does
    not have is an error naming it."""
    table = triggers()
    ok = [n for n in table if _wrappable(table[n])]
    if name not in ok:
        raise ValidationError("inner", name, "a registered sampled trigger other than "
                              "deadband: " + ", ".join(ok), where="Deadband")
    allowed = trigger_parameters(name)
    for k, v in params.items():
        if k not in allowed:
            raise ValidationError(k, v, f"a parameter of the inner trigger {name!r}: "
                                  f"{', '.join(allowed) or 'it has none'}", where="Deadband")
    return get_trigger(name, **params)  # type: ignore[no-any-return]


register_trigger("deadband", Deadband)
