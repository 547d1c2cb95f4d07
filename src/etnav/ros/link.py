"""The live link's plumbing: Zenoh key expressions in ``rmw_zenoh``'s layout, loopback-only
session configurations, the publication attachment, and the sim-time clock.

Key expressions follow ``rmw_zenoh``'s design document (ros2/rmw_zenoh, ``docs/design.md``,
"Topic and Service name mapping to Zenoh key expressions"):
``<domain_id>/<fully_qualified_name>/<type_name>/<type_hash>``, the name without its
leading ``/``, the type name as DDS spells it (``geometry_msgs::msg::dds_::Twist_``) and
the REP 2011 hash ``RIHS01_<sha256 hex>``. Control-plane keys of etnav's own (start,
ready, end) live under ``@etnav/<run>/`` (a verbatim chunk: no ROS 2 wildcard matches it).
"""

from __future__ import annotations

import json
import re
import socket
import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .._validate import check_real
from ..errors import EtnavError, ValidationError
from . import messages as M
from .security import Security, secure

__all__ = ["Clock", "Endpoint", "RouterUnreachable", "check_run", "control_key",
           "dds_type_name", "decode_attachment", "encode_attachment", "free_port",
           "open_client", "session_config", "topic_key"]


def dds_type_name(msgtype: str) -> str:
    """``pkg/msg/Name`` as DDS (and ``rmw_zenoh``) names it: ``pkg::msg::dds_::Name_``."""
    parts = msgtype.split("/")
    if len(parts) != 3 or not all(parts):
        raise ValidationError("msgtype", msgtype, "a ROS 2 type 'package/msg/Name'")
    pkg, kind, name = parts
    return f"{pkg}::{kind}::dds_::{name}_"


def topic_key(topic: str, msgtype: str, domain_id: int = 0) -> str:
    """The Zenoh key expression of a ROS 2 topic under ``rmw_zenoh``:
    ``<domain_id>/<topic without the leading />/<DDS type name>/<RIHS01 type hash>``."""
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise ValidationError("domain_id", domain_id, "an integer in [0, 232] (ROS_DOMAIN_ID)")
    if not topic.startswith("/") or topic.endswith("/") or "//" in topic:
        raise ValidationError("topic", topic, "a fully qualified ROS 2 name such as /robot_0/odom")
    return f"{domain_id}/{topic[1:]}/{dds_type_name(msgtype)}/{M.type_hash(msgtype)}"


_RUN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def check_run(field: str, run: Any) -> str:
    """A run id, checked: one key chunk of letters, digits, ``_``, ``.`` and ``-``
    (starting with a letter or digit, at most 64 characters), so that it is one level of
    the control keys (no ``/``, no Zenoh wildcard)."""
    if not isinstance(run, str) or _RUN.fullmatch(run) is None:
        raise ValidationError(field, run, "a run id of 1 to 64 letters, digits, '_', '.' "
                              "or '-', starting with a letter or digit (no '/')")
    return run


def control_key(run: str, *parts: str) -> str:
    """A key of etnav's control plane (start, ready, end) for the run ``run``."""
    return "/".join(("@etnav", run, *parts))


_ATTACHMENT = struct.Struct("<qqB16s")


def encode_attachment(seq: int, t_ns: int, gid: bytes) -> bytes:
    """The attachment of a publication, as ``rmw_zenoh`` lays it out (design document,
    "Publishers"): sequence number (int64 LE), source timestamp (int64 LE, wall-clock ns
    since the Unix epoch), the GID's length (one byte, 16) and the publisher's 16-byte
    GID: the bytes ``zenoh.ext.z_serialize`` makes of ``(Int64, Int64, bytes)``, packed
    with :mod:`struct` (ten times faster; ``tests/test_ros_graph.py`` checks both)."""
    if len(gid) != 16:
        raise ValidationError("gid", gid, "16 bytes")
    return _ATTACHMENT.pack(int(seq), int(t_ns), 16, bytes(gid))


def decode_attachment(data: Any) -> tuple[int, int, bytes]:
    """``(seq, t_ns, gid)`` of :func:`encode_attachment` (bytes or a ``zenoh.ZBytes``)."""
    raw = data.to_bytes() if hasattr(data, "to_bytes") else bytes(data)
    seq, t, n, gid = _ATTACHMENT.unpack(raw)
    if n != 16:
        raise ValidationError("attachment", raw, "rmw_zenoh's layout (GID length 16)")
    return int(seq), int(t), bytes(gid)


@dataclass(frozen=True)
class Endpoint:
    """Where the router listens: ``tcp/127.0.0.1:<port>``, or ``tls/...`` with ``tls``
    (loopback only)."""

    port: int
    tls: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.port, bool) or not isinstance(self.port, int) \
                or not 1 <= self.port <= 65535:
            raise ValidationError("port", self.port, "an integer in [1, 65535]")

    @property
    def locator(self) -> str:
        return f"{'tls' if self.tls else 'tcp'}/127.0.0.1:{self.port}"


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: Batches (64 KiB each) of a session's data queue (Zenoh's default is 2): 1 MiB, room
#: for a robot host's burst of reports at each tick (docs/performance.md).
TX_DATA_BATCHES = 16


def session_config(mode: str, endpoint: Endpoint, security: Security | None = None,
                   user: str | None = None, robots: Sequence[str] = ()) -> Any:
    """A Zenoh session configuration that stays on the machine.

    ``mode="router"`` listens on ``tcp/127.0.0.1:<port>``; ``"client"`` connects there and
    listens nowhere. Multicast and gossip scouting are off: no packet leaves loopback,
    and no session finds another one except through the router. With ``security``
    (:mod:`etnav.ros.security`) the link is TLS, the client logs in as ``user`` and
    the router enforces the access control of the supervisor and ``robots``."""
    import zenoh

    if mode not in ("router", "client"):
        raise ValidationError("mode", mode, "'router' or 'client'")
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    # room for a tick's burst: a robot host puts its robots' reports (about 760 bytes
    # each) back to back, and the default data queue (2 batches of 64 KiB) filled up
    # and dropped reports whenever its thread was not scheduled within 1 ms
    c.insert_json5("transport/link/tx/queue/size/data", str(TX_DATA_BATCHES))
    if mode == "router":
        c.insert_json5("listen/endpoints", json.dumps([endpoint.locator]))
    else:
        c.insert_json5("connect/endpoints", json.dumps([endpoint.locator]))
        c.insert_json5("listen/endpoints", "[]")
    if security is not None:
        if not endpoint.tls:
            raise ValidationError("endpoint", endpoint.locator, "a tls endpoint with security")
        secure(c, mode, security, user, robots)
    return c


class RouterUnreachable(EtnavError):
    """A client session found no Zenoh router at its endpoint (or, secured, the router
    refused its login)."""


def open_client(endpoint: Endpoint, security: Security | None = None,
                user: str | None = None) -> Any:
    """A client session connected to the router at ``endpoint``
    (:func:`session_config`); :class:`RouterUnreachable` naming the endpoint and how to
    start a router when none answers there."""
    import zenoh

    config = session_config("client", endpoint, security, user)
    try:
        return zenoh.open(config)
    except zenoh.ZError:
        login = f" (or it refused the login of {user!r} with {security.folder})" \
            if security is not None and user is not None else ""
        how = (f"etnav router SCENARIO --port {endpoint.port}"
               + (" --secure-dir DIR" if endpoint.tls else ""))
        raise RouterUnreachable(
            f"no Zenoh router answers at {endpoint.locator}{login}; start one there first "
            f"({how}), or run the whole fleet with etnav live, which starts its own "
            "router") from None


def open_clients(endpoint: Endpoint, security: Security | None = None,
                 user: str | None = None) -> tuple[Any, Any]:
    """Two client sessions (:func:`open_client`): one to receive, one for the publishers
    and liveliness tokens. A session resolves every sample it receives through its
    resource tree, which thousands of publishers and tokens declared in it make slow
    (``docs/performance.md``, "Live link on loopback")."""
    rx = open_client(endpoint, security, user)
    try:
        return rx, open_client(endpoint, security, user)
    except BaseException:
        rx.close()
        raise


@dataclass(frozen=True)
class Clock:
    """Simulated time from the wall clock: ``t = (time.time() - epoch) * time_scale``.

    Every process of a live run shares ``epoch`` (Unix time, s, sent by the supervisor
    at the start) and ``time_scale`` (simulated seconds per wall-clock second)."""

    epoch: float
    time_scale: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_scale", float(check_real(
            "time_scale", self.time_scale, low=0.0, where="Clock")))

    def now(self) -> float:
        """Simulated time now, s."""
        return (time.time() - self.epoch) * self.time_scale

    def sleep_until(self, t: float) -> None:
        """Sleep until simulated time ``t`` s (returns at once when it has passed)."""
        d = self.epoch + t / self.time_scale - time.time()
        if d > 0:
            time.sleep(d)
