"""What a live process takes from the wire, checked: every payload is someone else's
input. A command (``Twist``) is refused when not finite and clamped to the robot's
limits (:func:`admit_command`); a mission message, a start message or an attachment
that does not decode is :data:`GARBAGE` to the caller (one rate-limited log line,
:class:`etnav.ros.burstlog.BurstLog`, instead of a traceback in Zenoh's thread); and
a message counts for the robot whose key it came on (:func:`key_robot`), not for the one
its payload names.
"""

from __future__ import annotations

import json
import math
import struct
from typing import Any

from rosbags.serde import SerdeError

from . import messages as M
from .burstlog import BurstLog
from .link import dds_type_name

__all__ = ["GARBAGE", "MISSION_STATES", "admit_command", "brief", "key_robot", "payload",
           "read_mission", "read_start", "read_twist"]

#: What decoding a malformed payload raises (the codecs', ``rosbags``' (not a
#: ``ValueError``), ``json``'s).
GARBAGE: tuple[type[Exception], ...] = (ValueError, TypeError, KeyError, IndexError,
                                        struct.error, SerdeError)

#: The states a mission message may carry (:func:`etnav.ros.messages.mission_status`).
MISSION_STATES = frozenset({"running", "completed", "time_limit", "lost"})


def key_robot(key: Any) -> str:
    """The robot a topic's key expression names: ``<domain>/<robot>/<topic>/...``
    (:func:`etnav.ros.link.topic_key`) gives ``<robot>``; ``""`` for another key."""
    parts = str(key).split("/", 2)
    return parts[1] if len(parts) == 3 else ""


def payload(sample: Any) -> bytes:
    """A Zenoh sample's payload as bytes."""
    return bytes(sample.payload.to_bytes())


#: The key chunk of a ``TwistStamped`` topic (:func:`etnav.ros.link.topic_key`).
_STAMPED = dds_type_name(M.TWIST_STAMPED)


def read_twist(raw: bytes, key: Any = "") -> tuple[float, float]:
    """``(u1, u2)`` of a serialised ``Twist``, or of a ``TwistStamped`` where the key
    expression ``key`` names that type (raises one of :data:`GARBAGE`)."""
    if f"/{_STAMPED}/" in str(key):
        return M.twist_stamped_fields(raw)
    return M.twist_fields(raw)


def admit_command(u1: float, u2: float, u1max: float, u2max: float, log: BurstLog
                  ) -> tuple[float, float] | None:
    """The command a robot holds for a received ``(u1, u2)``: ``None`` (refused: the
    held command stays) when either is NaN or infinite; else each clamped to its bound,
    ``|u1| <= u1max``, ``|u2| <= u2max``. A refusal or a clamp is logged on ``log``
    (once per burst)."""
    if not (math.isfinite(u1) and math.isfinite(u2)):
        log.event("refused cmd_vel", f"non-finite command u1 = {u1!r}, u2 = {u2!r} "
                  "ignored (the held command stays)")
        return None
    c1 = min(max(u1, -u1max), u1max)
    c2 = min(max(u2, -u2max), u2max)
    if c1 != u1 or c2 != u2:
        log.event("clamped cmd_vel", f"command u1 = {u1:.6g}, u2 = {u2:.6g} is beyond the "
                  f"limits |u1| <= {u1max:g}, |u2| <= {u2max:g}: held as ({c1:.6g}, {c2:.6g})")
    return c1, c2


def read_mission(raw: bytes) -> tuple[str, dict[str, str]]:
    """``(robot, values)`` of a serialised mission message, checked: ``leg`` an integer
    >= 0, ``state`` one of :data:`MISSION_STATES`, ``t_end`` a number, ``epoch`` a finite
    number (each where present). Raises one of :data:`GARBAGE` otherwise."""
    robot, vals = M.mission_values(raw)
    if "leg" in vals and not int(vals["leg"]) >= 0:
        raise ValueError(f"leg = {vals['leg']!r}")
    if "state" in vals and vals["state"] not in MISSION_STATES:
        raise ValueError(f"state = {vals['state']!r}")
    if "t_end" in vals:
        float(vals["t_end"])
    if "epoch" in vals and not math.isfinite(float(vals["epoch"])):
        raise ValueError(f"epoch = {vals['epoch']!r}")
    return robot, vals


def read_start(raw: bytes) -> float:
    """The epoch (Unix s, finite) of a start message ``{"epoch": ...}``."""
    epoch = float(json.loads(raw)["epoch"])
    if not math.isfinite(epoch):
        raise ValueError(f"epoch = {epoch!r}")
    return epoch


def brief(raw: bytes, limit: int = 24) -> str:
    """A malformed payload, for a log line: its length and first bytes."""
    return f"{len(raw)} bytes {raw[:limit]!r}{'...' if len(raw) > limit else ''}"
