"""A test-only control law: saturated proportional, ``u1 = -u1max sat(kp p)``,
``u2 = -u2max sat(kh e)`` (``p = x cos th + y sin th``), with ``V = x^2 + y^2 + e^2``.
One file plus one registry line: the seam for laws."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numba
import numpy as np

from etnav.laws.base import Law
from etnav.laws.efimov_math import heading_error, lyapunov_V, lyapunov_W
from etnav.registry import register_law


@numba.njit(cache=True)
def satp_control(lp, x, y, th, c, s, e, r2, u1max, u2max):
    u1 = -u1max * min(1.0, max(-1.0, lp[0] * (x * c + y * s)))
    u2 = -u2max * min(1.0, max(-1.0, lp[1] * e))
    return u1, u2


@numba.njit(cache=True)
def satp_W(lp, x, y, th, c, s, e, r2, u1, u2):
    thd_dot = u1 * (x * s - y * c) / r2 if r2 > 0.0 else 0.0
    return 2.0 * u1 * (x * c + y * s) + 2.0 * e * (u2 - thd_dot)


@dataclass(frozen=True)
class SatP(Law):
    kp: float = 2.0
    kh: float = 3.0
    name: ClassVar[str] = "satp"
    control: ClassVar[Any] = satp_control
    lyap_W: ClassVar[Any] = satp_W
    param_names: ClassVar[tuple[str, ...]] = ("kp", "kh")

    def params(self) -> tuple[float, ...]:
        return (self.kp, self.kh)

    def approach_gain(self) -> float:
        return self.kp

    def mirror(self, X: Any, u1max: Any = 0.5, u2max: Any = 1.65) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        p = X[..., 0] * np.cos(X[..., 2]) + X[..., 1] * np.sin(X[..., 2])
        u1 = -np.asarray(u1max) * np.clip(self.kp * p, -1, 1)
        u2 = -np.asarray(u2max) * np.clip(self.kh * heading_error(X), -1, 1)
        return np.stack(np.broadcast_arrays(u1, u2), axis=-1)

    def V(self, X: Any) -> np.ndarray:
        return lyapunov_V(X, 1.0)

    def W(self, X: Any, U: Any) -> np.ndarray:
        return lyapunov_W(X, U, 1.0)


def satp_py(x: float, y: float, th: float, kp: float, kh: float, u1max: float,
            u2max: float, e: float) -> tuple[float, float]:
    """The same law in plain Python floats, for the slow reference loop."""
    u1 = -u1max * min(1.0, max(-1.0, kp * (x * math.cos(th) + y * math.sin(th))))
    return u1, -u2max * min(1.0, max(-1.0, kh * e))


register_law("satp", SatP)
