"""When the planner sends a new control: continuous, periodic and event-triggered.

A sampled trigger is checked at the ticks ``t_k = k / rate_hz``. At each tick after the
first, the engine computes the fresh command ``U(t)`` of the control law (:mod:`etnav.laws`;
(5) by default) and the law's Lyapunov derivatives ``W_held = W(X, U(t_k))`` and
``W_now = W(X, U(t))`` ((3) for (5)), then calls the trigger's compiled ``decide``:

``decide(p, state, t, t_last, x, y, th, x_last, y_last, th_last, u1_held, u2_held,
u1_now, u2_now, W_held, W_now) -> bool``

where ``p`` is the run's row of :meth:`SampledTrigger.params`, ``state`` the run's
writable float64 row of ``state_size`` values (initial values :meth:`SampledTrigger.state`,
kept from tick to tick: a counter, Girard's internal variable, a next send time...),
``t_last`` the time of the last message, ``(x, y, th)`` the observation now and
``(x_last, y_last, th_last)`` at the last message, whose command is the held one.
Returning true sends ``U(t)`` (one message). The first tick always sends (without a
call). To add a trigger, subclass :class:`SampledTrigger`, give it a ``numba.njit``
``decide`` and a ``params`` method (see ``docs/user-guide.md``) and register it
(:func:`etnav.registry.register_trigger`); the engine then runs it at full compiled
speed. 0.1.1's 9-argument rules ``decide(p, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn)``
still work (wrapped by :func:`rule_of`).

Messages are counted the same way for every trigger: the initial command and every
re-send count, the final zero command at the ``eps`` circle does not.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any, ClassVar

import numba as nb
import numpy as np

from .. import registry
from .._validate import Number, check_real
from ..engine import kernel as _kernel
from ..errors import ValidationError
from ..registry import get_trigger

__all__ = ["MAX_RATE_HZ", "SampledTrigger", "Trigger", "make_trigger", "params_matrix", "rule_of",
           "state_matrix"]


#: Fastest tick rate, Hz: ten times the fastest robot control loops (about 1 kHz); the
#: paper's runs tick at 5 Hz. A faster rate would only make a run slower to simulate.
MAX_RATE_HZ = 1e4


class Trigger:
    """Base of all triggers (a marker class with a ``name``)."""

    name: ClassVar[str] = "trigger"


registry.BASES["trigger"] = Trigger  # what a registered trigger's factory must build


class SampledTrigger(Trigger):
    """Base of triggers checked at a fixed rate. Subclasses are frozen dataclasses with a
    ``rate_hz`` field, a compiled ``decide`` rule and a ``params`` method."""

    rate_hz: Number
    decide: ClassVar[Any]
    #: Names of the values :meth:`params` returns, for error messages (``p0, p1...``
    #: when empty).
    param_names: ClassVar[tuple[str, ...]] = ()
    #: Length of the per-run state row ``state`` passed to ``decide``.
    state_size: ClassVar[int] = 0
    #: Whether ``decide`` reads ``W`` (a law without ``W`` can run only triggers that don't).
    needs_W: ClassVar[bool] = True
    #: Whether the supervisor needs a state report at every tick (false: only at its
    #: sends, as the self-triggered rule).
    reports_every_tick: ClassVar[bool] = True

    @property
    def gamma_value(self) -> Number:
        """Weight ``gamma`` of the heading term of ``V`` used to compute ``W`` (1.0
        unless the trigger has a ``gamma``)."""
        return getattr(self, "gamma", 1.0)

    def v_weight(self) -> Number | None:
        """The weight of the law's ``V`` this trigger sets (its ``gamma`` field, as in
        0.1.1), or None to keep the law's own."""
        return getattr(self, "gamma", None)

    def params(self) -> tuple[Number, ...]:
        """Values passed to ``decide`` as the array ``p`` (scalars or per-run arrays)."""
        return ()

    def state(self) -> tuple[Number, ...]:
        """Initial values of the state row (scalars or per-run arrays); ``state_size``
        zeros by default."""
        return (0.0,) * self.state_size

    def _check_rate(self, where: str) -> None:
        object.__setattr__(
            self, "rate_hz", check_real("rate_hz", self.rate_hz, low=0.0, high=MAX_RATE_HZ,
                                        where=where, allow_array=True)
        )


def make_trigger(name: str, **kwargs: Any) -> Trigger:
    """Build a registered trigger by name (:mod:`etnav.registry`; built-in:
    ``continuous``, ``periodic``, ``event``, ``relative``, ``dynamic``, ``deadband``),
    ignoring keyword values that are ``None`` and names that are not parameters of that
    trigger (:func:`etnav.registry.trigger_parameters`); unknown names are errors."""
    from .._validate import check_choice
    from ..registry import trigger_parameters, triggers

    table = triggers()
    check_choice("trigger", name, tuple(table))
    cls = table[name]
    # a dataclass or a factory naming its parameters (a wrapper: Deadband) filters by
    # those names; any other factory gets every keyword
    named = dataclasses.is_dataclass(cls) or callable(getattr(cls, "parameter_names", None))
    fields = set(trigger_parameters(name)) if named else set(kwargs)
    use = {k: v for k, v in kwargs.items() if v is not None and k in fields}
    return get_trigger(name, **use)  # type: ignore[no-any-return]


#: 0.1.1-style rules wrapped into the new interface, by rule (see :func:`rule_of`).
_ADAPTED: dict[Any, Any] = {}


def _adapt(old: Any) -> Any:
    """A 16-argument rule calling a 0.1.1-style 9-argument one (compiled, inlined)."""
    if old not in _ADAPTED:
        @nb.njit(nogil=True, error_model="numpy")
        def rule(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
            return old(tp, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn)

        _ADAPTED[old] = rule
    return _ADAPTED[old]


def rule_of(trigger: SampledTrigger) -> tuple[Any, int]:
    """``(decide, kind)`` for the engines: ``(None, id)`` for a built-in rule (cached
    kernels), else the compiled rule (a 0.1.1-style one wrapped) and ``-1``. A trigger
    with an ``engine_rule()`` method (a wrapper: :class:`etnav.triggers.Deadband`) gives
    its own pair."""
    own = getattr(trigger, "engine_rule", None)
    if callable(own):
        return own()  # type: ignore[no-any-return]
    rule = type(trigger).decide
    kind = _kernel.BUILTIN_KIND.get(rule, -1)
    if kind >= 0:
        return None, kind
    fn = getattr(rule, "py_func", None)
    if fn is None:
        raise ValidationError("decide", rule, "a numba.njit function",
                              where=type(trigger).__name__)
    try:
        nargs = len(inspect.signature(fn).parameters)
    except (TypeError, ValueError):
        nargs = 16
    if nargs == 9:
        return _adapt(rule), -1
    if nargs != 16:
        raise ValidationError("decide", f"a rule of {nargs} arguments",
                              "16 arguments (see etnav.triggers) or 0.1.1's 9",
                              where=type(trigger).__name__)
    return rule, -1


def state_matrix(trigger: SampledTrigger, n: int) -> np.ndarray:
    """The trigger's initial state, a writable C-contiguous (n, S) float64 array
    (S >= 1; ``state_size`` columns are the trigger's)."""
    size = int(getattr(trigger, "state_size", 0))
    vals = tuple(trigger.state()) if size else ()
    if len(vals) != size:
        raise ValidationError("state()", f"{len(vals)} values", f"state_size = {size}",
                              where=type(trigger).__name__)
    return _matrix(trigger, vals, tuple(f"state()[{j}]" for j in range(size)), n)


def params_matrix(trigger: Any, n: int) -> np.ndarray:
    """Stack ``trigger.params()`` into a C-contiguous (n, P) float64 array (P >= 1); the
    same for a law's (:class:`etnav.laws.Law`, whose ``params()`` feed its compiled rule).

    Each value must be a scalar or have one entry per run (or exactly one); otherwise a
    :class:`ValidationError` names the field, the length given and the length needed.
    """

    names = tuple(getattr(trigger, "param_names", ()))
    return _matrix(trigger, tuple(trigger.params()), names, n)


def _matrix(obj: Any, values: tuple[Any, ...], names: tuple[str, ...], n: int) -> np.ndarray:
    """Stack per-run ``values`` into a fresh, C-contiguous (n, len >= 1) float64 array;
    a bad value is a :class:`ValidationError` naming ``names[j]`` (``params()[j]``)."""
    from .._validate import per_run_value

    where = type(obj).__name__
    if not values:
        return np.zeros((n, 1))
    out = np.empty((n, len(values)))  # filled column by column: no stacked copies
    for j, v in enumerate(values):
        field = names[j] if j < len(names) else f"params()[{j}]"
        try:
            out[:, j] = per_run_value(field, v, n)
        except ValidationError as exc:
            raise ValidationError(exc.field, exc.value, exc.allowed, where=where) from None
        except (TypeError, ValueError):
            raise ValidationError(field, v, "a number or an array of numbers",
                                  where=where) from None
    return out
