"""The run's horizon and the paper's initial condition: the default time limits
(:func:`default_t_max`, :func:`default_t_cap`), the stall window of the default limit
(:func:`stall_window`) and :func:`initial_pose`. Re-exported by :mod:`etnav.simulate`."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import MAX_COORD, finite_array, first_bad
from .errors import ValidationError

__all__ = ["CAP_FACTOR", "MAX_TICKS", "STALL_FRACTION", "default_t_cap", "default_t_max",
           "initial_pose", "stall_window"]

F = NDArray[np.float64]


#: Most ticks one run may be given (its time limit times its rate): about 100 s of the
#: engine's time for one robot (1e7 robot-samples/s); beyond it a run would take hours
#: (and, near 9.2e18, overflow the engine's int64 counter).
MAX_TICKS = 10**9

#: The default time limit's factor on the straight-run time ``r0 / u1max`` (see
#: :func:`default_t_cap`); the slowest converging event-triggered runs measured take
#: about 5 times it.
CAP_FACTOR = 100.0

#: Stall rule with the default time limit: a run stops as ``STALLED`` when its distance
#: to the waypoint has not fallen by this fraction within the stall window
#: (:func:`stall_window`).
STALL_FRACTION = 1e-3



def initial_pose(distance: ArrayLike, heading_error: ArrayLike) -> F:
    """The paper's initial condition: distance ``d`` (m) from the waypoint at the origin
    and initial heading error ``theta_init_tilde`` (rad).

    The robot stands at ``(-d, 0)`` so that ``theta_d = 0`` and its heading equals the
    heading error. Returns a ``(..., 3)`` array.

    Raises
    ------
    ValidationError
        For a distance that is negative, above :data:`~etnav._validate.MAX_COORD`
        (1e8 m) or not a real finite number, or a heading error outside ``[-pi, pi]``
        (radians: convert degrees with ``np.deg2rad``).
    """
    d = finite_array("distance", distance, "a finite distance >= 0, m")
    e = finite_array("heading_error", heading_error, "a finite angle in [-pi, pi], rad")
    first_bad("distance", d, d < 0.0, "a finite distance >= 0, m")
    first_bad("distance", d, d > MAX_COORD, f"a distance <= {MAX_COORD:g} m (MAX_COORD)")
    first_bad("heading_error", e, np.abs(e) > math.pi,
               "an angle in [-pi, pi], rad (degrees? pass np.deg2rad(heading))")
    try:
        d, e = np.broadcast_arrays(d, e)
    except ValueError:
        raise ValidationError("heading_error.shape", e.shape,
                              f"a shape that broadcasts with distance.shape = {d.shape}") from None
    return np.stack([-d, np.zeros_like(d), e], axis=-1)


def default_t_max(r0: ArrayLike, u1max: ArrayLike) -> F:
    """The fixed time limit of 0.1.1, s: ``30 + 4 r0 / u1max`` (the straight run takes
    ``r0 / u1max``; turning and slowing down cost the rest).

    :func:`simulate` uses it only for the continuous trigger now; sampled runs get
    :func:`default_t_cap` plus the stall rule. The fleet engine still uses it.
    """
    return 30.0 + 4.0 * np.asarray(r0, dtype=np.float64) / np.asarray(u1max, dtype=np.float64)


def default_t_cap(r0: ArrayLike, u1max: ArrayLike, u2max: ArrayLike, k1: ArrayLike = 2.0,
                  eps: ArrayLike = 0.1) -> F:
    """Default time limit of a sampled run, s:
    ``30 + 100 r0 / u1max + 40 pi / u2max + 20 ln(1 + r0 / eps) / (k1 u1max)``.

    A safety net, not the expected time (:func:`simulate` caps it at :data:`MAX_TICKS`
    samples): runs that stop making progress end earlier, by the stall rule
    (:func:`stall_window`). The terms cover, many times over, the straight run, the
    half turn, and the approach within ``1 / k1`` of the waypoint, where ``r`` decays
    like ``exp(-k1 u1max t)`` at best. The slowest event-triggered runs with gains that
    satisfy (7)-(8) measured (``alpha`` down to 0.01) take about ``30 r0 / u1max``
    (``tests/test_trust_engine.py`` checks a random sample).
    """
    r0 = np.asarray(r0, dtype=np.float64)
    u1 = np.asarray(u1max, dtype=np.float64)
    u2 = np.asarray(u2max, dtype=np.float64)
    near = np.log1p(r0 / np.asarray(eps, np.float64)) / (np.asarray(k1, np.float64) * u1)
    return 30.0 + CAP_FACTOR * r0 / u1 + 40.0 * math.pi / u2 + 20.0 * near


def stall_window(k1: ArrayLike, u1max: ArrayLike, u2max: ArrayLike, h: ArrayLike) -> F:
    """Stall window, s: ``60 + 20 (pi / u2max + 1 / (k1 u1max)) + 100 h``.

    With the default time limit a run stops as ``STALLED`` when its distance to the
    waypoint has not fallen by :data:`STALL_FRACTION` (0.1 %) of its value within this
    window. The window is many times the slowest progress of a converging run: a half
    turn takes ``pi / u2max``; close to the waypoint ``r`` decays like
    ``exp(-k1 u1max t)`` at best; and a held control lasts some samples ``h``.
    """
    k1 = np.asarray(k1, dtype=np.float64)
    u1 = np.asarray(u1max, dtype=np.float64)
    u2 = np.asarray(u2max, dtype=np.float64)
    return 60.0 + 20.0 * (math.pi / u2 + 1.0 / (k1 * u1)) + 100.0 * np.asarray(h, np.float64)
