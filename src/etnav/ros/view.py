"""A live view of a supervised fleet in Foxglove: the supervisor serves its newest view
of every robot on a Foxglove WebSocket server (``foxglove-sdk``), which the Foxglove app
opens with *Open connection* -> *Foxglove WebSocket* -> ``ws://127.0.0.1:<port>``.

Channels (stamps and log times are simulated time, as in the bags):

- ``/tf`` (``foxglove.FrameTransforms``, every tick): ``odom -> <robot>/base_link`` at
  each robot's newest reported pose, and first ``map -> odom`` (the identity) where the
  scenario has a map;
- ``/robots`` (``foxglove.SceneUpdate``, every simulated second): per robot a disc of its
  footprint radius, a heading arrow and its name, locked to ``<robot>/base_link`` (the
  3D panel draws them at the ``/tf`` poses);
- ``/fleet/status`` (JSON, every tick): ``t`` (s), the count of robots per mission state
  and per robot its state, leg and commands sent so far.

The server and its channels live in a :class:`foxglove.Context` of their own (nothing
global), on ``127.0.0.1`` only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import ValidationError
from . import messages as M

__all__ = ["LiveView"]


def _stamp(t: float) -> Any:
    from foxglove.messages import Timestamp

    ns = M.nanoseconds(t)
    return Timestamp(sec=ns // 10**9, nsec=ns % 10**9)


class LiveView:
    """The Foxglove server of one supervised run (see the module doc).

    Parameters
    ----------
    names : sequence of str
        The robots, in the supervisor's order.
    radius : (N,) array_like
        Footprint radii, m.
    port : int
        TCP port on 127.0.0.1 (0: any free one; :attr:`port` says which).
    has_map : bool
        Whether ``/tf`` carries ``map -> odom``.
    """

    def __init__(self, names: Sequence[str], radius: Any, *, port: int = 8765,
                 has_map: bool = False) -> None:
        import foxglove
        from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValidationError("--foxglove", port, "a TCP port in [0, 65535]")
        self.names = list(names)
        self.radius = np.broadcast_to(np.asarray(radius, float), (len(self.names),))
        self.has_map = has_map
        self._ctx = foxglove.Context()
        try:
            self._server = foxglove.start_server(name="etnav supervisor", host="127.0.0.1",
                                                 port=port, context=self._ctx)
        except Exception as exc:  # foxglove's own error type for a port in use
            raise ValidationError("--foxglove", port, f"a free TCP port ({exc})") from None
        self._tf = FrameTransformsChannel("/tf", context=self._ctx)
        self._scene = SceneUpdateChannel("/robots", context=self._ctx)
        self._status = foxglove.Channel("/fleet/status", message_encoding="json",
                                        context=self._ctx)

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._server.port)

    def tick(self, t: float, X: np.ndarray, seen: np.ndarray, status: Sequence[str],
             legs: np.ndarray, sent: np.ndarray, scene: bool) -> None:
        """Publish tick ``t`` (s): poses ``X`` (N, 3) of the robots with a report so far
        (``seen``, (N,) bool), mission states, current legs and commands sent; with
        ``scene`` the robots' discs too."""
        import foxglove.messages as fm

        ts = _stamp(t)
        ns = M.nanoseconds(t)
        ident = fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
        tfs = [fm.FrameTransform(timestamp=ts, parent_frame_id=M.MAP_FRAME,
                                 child_frame_id=M.WORLD_FRAME, rotation=ident,
                                 translation=fm.Vector3(x=0.0, y=0.0, z=0.0))
               ] if self.has_map else []
        for i in np.flatnonzero(seen).tolist():
            x, y, th = (float(v) for v in X[i])
            tfs.append(fm.FrameTransform(
                timestamp=ts, parent_frame_id=M.WORLD_FRAME,
                child_frame_id=f"{self.names[i]}/base_link",
                translation=fm.Vector3(x=x, y=y, z=0.0),
                rotation=fm.Quaternion(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))))
        self._tf.log(fm.FrameTransforms(transforms=tfs), log_time=ns)
        counts: dict[str, int] = {}
        for s in status:
            counts[s] = counts.get(s, 0) + 1
        self._status.log({"t": t, "states": counts, "robots": [
            {"name": nm, "state": s, "leg": int(lg), "messages": int(m)}
            for nm, s, lg, m in zip(self.names, status, legs, sent, strict=True)]},
            log_time=ns)
        if scene:
            self._scene.log(fm.SceneUpdate(entities=[self._entity(i, ts) for i in
                                                     range(len(self.names))]), log_time=ns)

    def _entity(self, i: int, ts: Any) -> Any:
        import foxglove.messages as fm

        r = float(self.radius[i])
        here = fm.Pose(position=fm.Vector3(x=0.0, y=0.0, z=0.05),
                       orientation=fm.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))
        return fm.SceneEntity(
            timestamp=ts, frame_id=f"{self.names[i]}/base_link", id=self.names[i],
            frame_locked=True,
            cylinders=[fm.CylinderPrimitive(pose=here, size=fm.Vector3(x=2 * r, y=2 * r, z=0.1),
                                            bottom_scale=1.0, top_scale=1.0,
                                            color=fm.Color(r=0.2, g=0.5, b=0.9, a=0.6))],
            arrows=[fm.ArrowPrimitive(pose=here, shaft_length=r, shaft_diameter=0.04,
                                      head_length=0.08, head_diameter=0.1,
                                      color=fm.Color(r=0.9, g=0.3, b=0.1, a=1.0))],
            texts=[fm.TextPrimitive(pose=fm.Pose(position=fm.Vector3(x=0.0, y=0.0, z=0.3),
                                                 orientation=fm.Quaternion(x=0.0, y=0.0,
                                                                           z=0.0, w=1.0)),
                                    billboard=True, font_size=12.0, scale_invariant=True,
                                    color=fm.Color(r=1.0, g=1.0, b=1.0, a=1.0),
                                    text=self.names[i])])

    def close(self) -> None:
        """Stop the server."""
        self._server.stop()
