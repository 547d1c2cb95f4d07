"""A test-only stateful trigger: send every ``k``-th tick, counting the ticks since the
last send in its state row. One file plus one registry line: the seam for triggers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numba

from etnav.registry import register_trigger
from etnav.triggers.base import SampledTrigger


@numba.njit(cache=True)
def every_kth(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
    ts[0] += 1.0  # ticks since the last send (the forced first send is tick 0)
    if ts[0] >= tp[0]:
        ts[0] = 0.0
        ts[1] += 1.0  # sends decided by this rule
        return True
    return False


@dataclass(frozen=True)
class EveryKth(SampledTrigger):
    k: float = 3.0
    rate_hz: float = 5.0
    name: ClassVar[str] = "every-kth"
    decide: ClassVar[Any] = every_kth
    param_names: ClassVar[tuple[str, ...]] = ("k",)
    state_size: ClassVar[int] = 2
    needs_W: ClassVar[bool] = False

    def params(self) -> tuple[float, ...]:
        return (self.k,)


register_trigger("every-kth", EveryKth)
