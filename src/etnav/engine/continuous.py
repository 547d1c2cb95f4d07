"""The continuous controller's engine: the closed loop (1) with ``U(t) = U(X(t))`` at
every instant, integrated by SciPy's ``solve_ivp`` (``rtol = 1e-10``) with a terminal
event at ``r = eps``; the right-hand side is compiled (Numba). Used by
:func:`etnav.simulate` with :class:`etnav.Continuous`.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import NDArray

from ..model.unicycle import wrap_angle
from .arcs import wrap
from .jit import CACHE
from .kernel import CONVERGED, TIME_LIMIT
from .step import builtin_control

F = NDArray[np.float64]


def _rhs(law_u, law_id, z, lp, u1max, u2max):  # pragma: no cover - compiled
    x, y, th = z[0], z[1], z[2]
    c, s = math.cos(th), math.sin(th)
    r2 = x * x + y * y
    e = wrap(th - math.atan2(-y, -x))
    if law_u is None:
        u1, u2 = builtin_control(law_id, lp, x, y, th, c, s, e, r2, u1max, u2max)
    else:
        u1, u2 = law_u(lp, x, y, th, c, s, e, r2, u1max, u2max)
    out = np.empty(5)
    out[0] = u1 * c
    out[1] = u1 * s
    out[2] = u2
    out[3] = abs(u1)
    out[4] = abs(e)
    return out


#: Right-hand side of (1) with the law's control and the ``s``, ``int |e|`` integrands:
#: cached for the built-in laws (``law_u=None``), compiled per process for a user law.
_continuous_rhs = nb.njit(cache=CACHE)(_rhs)
_continuous_rhs_user = nb.njit(_rhs)


def simulate_continuous(
    X: F, law_u: Any, law_id: int, lawp: F, u1max: F, u2max: F, eps: F, tmax: F, record: bool
) -> tuple[Any, ...]:
    """Run every state of ``X`` (N, 3) under the law (``law_u``, ``law_id``: see
    :func:`etnav.laws.base.law_rules`; ``lawp`` its (N, PL) parameters); returns the
    per-run arrays of :func:`etnav.simulate`'s result, as the sampled engine does."""
    # imported here: scipy.integrate takes about 0.3 s to import, and only the continuous
    # trigger needs it (every etnav.simulate imports this module)
    from scipy.integrate import solve_ivp

    n = X.shape[0]
    status = np.full(n, TIME_LIMIT, np.int8)
    T, s, ih = np.zeros(n), np.zeros(n), np.zeros(n)
    e_init = np.abs(wrap_angle(X[:, 2] - np.arctan2(-X[:, 1], -X[:, 0])))
    final = X.copy()
    traj = []
    rhs = _continuous_rhs if law_u is None else _continuous_rhs_user
    for i in range(n):
        z0 = np.array([*X[i], 0.0, 0.0])
        e2 = eps[i] ** 2
        if z0[0] ** 2 + z0[1] ** 2 <= e2:
            status[i] = CONVERGED
            traj.append((np.zeros(1), X[i : i + 1].copy()))
            continue
        args = (law_u, law_id, lawp[i], u1max[i], u2max[i])

        def reach(t: float, z: F, *_: Any, e2: float = e2) -> float:
            return z[0] * z[0] + z[1] * z[1] - e2

        reach.terminal = True  # type: ignore[attr-defined]
        reach.direction = -1  # type: ignore[attr-defined]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = solve_ivp(
                lambda t, z, u, j, *a: rhs(u, j, z, *a), (0.0, tmax[i]), z0, args=args,
                events=reach, rtol=1e-10, atol=1e-12, dense_output=False,
            )
        zf = sol.y[:, -1] if sol.t_events[0].size == 0 else sol.y_events[0][0]
        tf_ = sol.t[-1] if sol.t_events[0].size == 0 else sol.t_events[0][0]
        if sol.t_events[0].size:
            status[i] = CONVERGED
        T[i], s[i], ih[i] = tf_, zf[3], zf[4]
        final[i] = [zf[0], zf[1], float(wrap_angle(zf[2]))]
        if record:
            traj.append((np.append(sol.t, tf_), np.vstack([sol.y[:3].T, zf[:3]])))
    nan = np.full(n, np.nan)
    rec = ("continuous", traj) if record else None
    return (status, T, s, ih, e_init, final, np.zeros(n, np.int64), nan.copy(), nan.copy(),
            np.zeros(n, np.int64), rec)
