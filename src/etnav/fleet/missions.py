"""Missions: an ordered list of waypoints per robot, each with a radius.

The controller regulates to the current waypoint in coordinates centred on it. When the
robot's arc enters the waypoint's radius it moves on to the next one: at a *stop*
waypoint (the default, and always the last) it halts there and waits for the command of
the next leg; at a *pass-through* waypoint it keeps its held command until the new leg's
first command arrives. Pass-through waypoints usually get a larger radius so that the
robot does not slow down (the control (5) slows down inside ``|p| < 1 / k1``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import MAX_COORD, check_real, real_array
from ..errors import ValidationError

__all__ = ["Mission", "pack_missions"]

F = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Mission:
    """An ordered list of waypoints.

    Parameters
    ----------
    waypoints : (M, 2) array
        Waypoint positions ``[x, y]``, m, visited in order (M >= 1); real, finite,
        within ``+-1e8`` m (:data:`etnav._validate.MAX_COORD`).
    radius : float or (M,) array, optional
        Radius of each waypoint, m (> 0). ``None``: the fleet's ``eps`` for every one.
    pass_through : bool or (M,) bool array, default False
        Pass through the waypoint instead of halting at it. The last waypoint is always a
        stop (a true value there is an error).
    """

    waypoints: Any
    radius: Any = None
    pass_through: Any = False

    def __post_init__(self) -> None:
        w = "Mission"
        wp = real_array("waypoints", self.waypoints, "an (M, 2) array of numbers", where=w)
        if wp.ndim == 1 and wp.shape[0] == 2:
            wp = wp[None, :]
        if wp.ndim != 2 or wp.shape[1] != 2 or wp.shape[0] < 1:
            raise ValidationError("waypoints.shape", wp.shape, "(M, 2) with M >= 1", where=w)
        bad = np.argwhere(~(np.abs(wp) <= MAX_COORD))  # NaN too
        if bad.size:
            j, c = bad[0]
            raise ValidationError(f"waypoints[{j}, {c}]", float(wp[j, c]), "a finite number "
                                  f"in [-{MAX_COORD:g}, {MAX_COORD:g}] m (MAX_COORD)", where=w)
        wp.setflags(write=False)
        m = wp.shape[0]
        object.__setattr__(self, "waypoints", wp)
        if self.radius is not None:
            r = check_real("radius", self.radius, low=0.0, where=w, allow_array=True)
            if np.ndim(r) == 1 and np.shape(r)[0] != m:
                raise ValidationError("radius.shape", np.shape(r), f"a scalar or ({m},)", where=w)
            object.__setattr__(self, "radius", r)
        pt = np.array(self.pass_through)
        if pt.dtype != np.bool_ or pt.ndim > 1 or (pt.ndim == 1 and pt.shape[0] != m):
            raise ValidationError("pass_through", self.pass_through,
                                  f"true/false or a list of {m} of them", where=w)
        pt = np.array(np.broadcast_to(pt, (m,)))
        if pt[-1] and (np.ndim(self.pass_through) == 1 or m == 1):
            raise ValidationError(f"pass_through[{m - 1}]", True,
                                  "false: the last waypoint is always a stop", where=w)
        pt[-1] = False
        pt.setflags(write=False)
        object.__setattr__(self, "pass_through", pt)

    def __len__(self) -> int:
        return int(self.waypoints.shape[0])

    def radii(self, eps: float) -> F:
        """Radius of every waypoint, m, with ``eps`` where none was given; shape (M,)."""
        if self.radius is None:
            return np.full(len(self), float(eps))
        r = np.empty(len(self))
        r[:] = self.radius
        return r

    def length(self, start: ArrayLike) -> float:
        """Length of the polyline ``start -> waypoint 0 -> ... -> waypoint M-1``, m."""
        pts = np.vstack([np.asarray(start, dtype=np.float64)[:2], self.waypoints])
        return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))

    @classmethod
    def through(cls, waypoints: ArrayLike, *, radius: float = 0.5, eps: float = 0.1) -> Mission:
        """Pass through every waypoint but the last (radius ``radius``, m) and stop at the
        last (radius ``eps``, m)."""
        wp = np.asarray(waypoints, dtype=np.float64)
        m = len(wp)
        pt = np.ones(m, bool)
        pt[-1] = False
        return cls(wp, np.append(np.full(m - 1, radius), eps), pt)

    def to_table(self) -> dict[str, Any]:
        """TOML-ready dict (``waypoints``, ``radius``, ``pass_through``)."""
        out: dict[str, Any] = {"waypoints": self.waypoints.tolist(),
                               "pass_through": self.pass_through.tolist()}
        if self.radius is not None:
            out["radius"] = np.asarray(self.radius).tolist()
        return out


def pack_missions(missions: Sequence[Mission], x0: F, eps: F) -> tuple[F, F, NDArray[np.int8],
                                                                         NDArray[np.int64]]:
    """Pack N missions into padded arrays for the engine.

    Returns ``(wp, rad, pass_through, n_wp)`` with shapes (N, M, 2), (N, M), (N, M) and
    (N,), ``M`` the longest mission. Padding repeats the last waypoint.
    """
    n = len(missions)
    lens = np.fromiter((m.waypoints.shape[0] for m in missions), np.int64, n)
    mmax = int(lens.max())
    if (lens == mmax).all():  # the common case, without a Python loop per waypoint
        wp = np.stack([m.waypoints for m in missions])
        rad = np.empty((n, mmax))
        rad[:] = np.asarray(eps, dtype=np.float64)[:, None]
        for i, m in enumerate(missions):
            if m.radius is not None:
                rad[i] = m.radius
        pt = np.stack([m.pass_through for m in missions]).astype(np.int8)
        return wp, rad, pt, lens
    wp = np.empty((n, mmax, 2))
    rad = np.empty((n, mmax))
    pt = np.zeros((n, mmax), np.int8)
    for i, m in enumerate(missions):
        k = len(m)
        wp[i, :k] = m.waypoints
        wp[i, k:] = m.waypoints[-1]
        r = m.radii(float(eps[i]))
        rad[i, :k] = r
        rad[i, k:] = r[-1]
        pt[i, :k] = m.pass_through
    return wp, rad, pt, lens
