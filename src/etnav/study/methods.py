"""A method of the single-robot robustness study (:mod:`etnav.study.stages_sweep`): a
(law, trigger, observer) triple by registry names, with their parameters, written
``"efimov/event/ekf"``."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError, ValidationError
from ..registry import get_law, get_trigger
from ..stages import Observer

__all__ = ["Method"]


def _items(field: str, v: Any, where: str) -> tuple[tuple[str, Any], ...]:
    if v is None:
        return ()
    if isinstance(v, Mapping):
        v = tuple(v.items())
    try:
        items = tuple((str(k), x) for k, x in v)
    except (TypeError, ValueError):
        raise ValidationError(field, v, "a table of parameter = value", where=where) from None
    return tuple(sorted(items))


@dataclass(frozen=True)
class Method:
    """A (law, trigger, observer) triple by registry names, with their parameters.

    Parameters
    ----------
    law : str, default "efimov"
        A registered law (:func:`etnav.registry.get_law`).
    trigger : str, default "event"
        A registered sampled trigger (``"event"``, ``"periodic"``).
    observer : {"none", "predictor", "ekf"}, default "none"
    law_params, trigger_params, observer_params : mapping, optional
        Keyword parameters of each (e.g. ``{"alpha": 0.5}``; ``{"q_v": 0.01}``).
        Default: the registry's defaults (the paper's gains, ``alpha = gamma = 1``,
        5 Hz).
    """

    law: str = "efimov"
    trigger: str = "event"
    observer: str = "none"
    law_params: Any = ()
    trigger_params: Any = ()
    observer_params: Any = ()

    def __post_init__(self) -> None:
        w = "Method"
        for f in ("law", "trigger", "observer"):
            if not isinstance(getattr(self, f), str):
                raise ValidationError(f, getattr(self, f), "a registered name", where=w)
        for f in ("law_params", "trigger_params", "observer_params"):
            object.__setattr__(self, f, _items(f, getattr(self, f), w))
        self.build()  # unknown names or bad parameters fail here, naming the field

    @classmethod
    def parse(cls, spec: str) -> Method:
        """``Method`` from ``"law/trigger/observer"`` (``"efimov/event/ekf"``)."""
        parts = spec.split("/") if isinstance(spec, str) else []
        if len(parts) != 3 or not all(p.strip() for p in parts):
            raise ValidationError("method", spec, "law/trigger/observer, e.g. "
                                  "'efimov/event/ekf'")
        return cls(*(p.strip() for p in parts))

    @property
    def label(self) -> str:
        """``law/trigger/observer``, with the parameters in brackets when any are set."""
        p = [f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
             for k, v in self.law_params + self.trigger_params + self.observer_params]
        return f"{self.law}/{self.trigger}/{self.observer}" + (f" [{', '.join(p)}]" if p else "")

    def build(self) -> tuple[Any, Any, Observer]:
        """The law, trigger and :class:`~etnav.stages.Observer` objects."""
        law = get_law(self.law, **dict(self.law_params))
        trig = get_trigger(self.trigger, **dict(self.trigger_params))
        if trig.name == "continuous":
            raise ValidationError("trigger", self.trigger, "a sampled trigger (event, "
                                  "periodic): stages need ticks", where="Method")
        try:
            obs = Observer(self.observer, **dict(self.observer_params))
        except TypeError as exc:
            raise ValidationError("observer_params", dict(self.observer_params),
                                  "q_v and/or q_w", where="Method") from exc
        return law, trig, obs

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"spec": f"{self.law}/{self.trigger}/{self.observer}"}
        for f, key in (("law_params", "law"), ("trigger_params", "trigger"),
                       ("observer_params", "observer")):
            if getattr(self, f):
                d[key] = dict(getattr(self, f))
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "method") -> Method:
        if not isinstance(d, Mapping) or "spec" not in d:
            raise ConfigError(where, d, "a table with spec = 'law/trigger/observer'")
        for k in d:
            if k not in ("spec", "law", "trigger", "observer"):
                raise ConfigError(f"{where}.{k}", d[k], "one of spec, law, trigger, observer")
        m = cls.parse(d["spec"])
        return cls(m.law, m.trigger, m.observer, d.get("law"), d.get("trigger"),
                   d.get("observer"))
