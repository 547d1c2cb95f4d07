"""``/tf`` and ``/clock`` on the live link, published by the supervisor, so that RViz
(through ``rmw_zenoh``) and Foxglove place the robots with no frame setup, as they do
from a bag (:mod:`etnav.ros.bag`).

Each tick the supervisor publishes one ``tf2_msgs/msg/TFMessage`` with
``odom -> <robot>/base_link`` for every robot whose newest report is newer than the one
it last published (stamped with that report's time, the report's pose: tf2 warns about
a transform repeated at the same stamp, so a robot that stopped reporting is left
out), and a ``rosgraph_msgs/msg/Clock`` of the tick's simulated time. Both are in the
supervisor node's liveliness tokens (:data:`PUBLISHES`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from . import messages as M
from .link import topic_key

__all__ = ["PUBLISHES", "LinkFrames"]

#: The topics :class:`LinkFrames` publishes, as ``(topic, type)``.
PUBLISHES = (("/tf", M.TF), ("/clock", M.CLOCK))


class LinkFrames:
    """The supervisor's ``/tf`` and ``/clock`` publishers on ``session`` for the robots
    ``names`` (see the module doc)."""

    def __init__(self, session: Any, names: Sequence[str], domain_id: int = 0) -> None:
        self._tf = session.declare_publisher(topic_key("/tf", M.TF, domain_id))
        self._clock = session.declare_publisher(topic_key("/clock", M.CLOCK, domain_id))
        self._children = [f"{nm}/base_link" for nm in names]
        self._sent = np.full(len(names), -np.inf)  # the stamp last published per robot

    def tick(self, t: float, stamps: np.ndarray, X: np.ndarray) -> None:
        """Publish the tick at ``t`` s: ``stamps`` (N,) each robot's newest report time
        (-inf before the first), ``X`` (N, 3) its pose."""
        self._clock.put(M.clock_bytes(t))
        new = np.flatnonzero(stamps > self._sent)
        if new.size:
            self._sent[new] = stamps[new]
            self._tf.put(M.tf_bytes(stamps[new].tolist(), M.WORLD_FRAME,
                                    [self._children[i] for i in new.tolist()],
                                    X[new].tolist()))

    def undeclare(self) -> None:
        self._tf.undeclare()
        self._clock.undeclare()
