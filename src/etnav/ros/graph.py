"""ROS 2 graph discovery on the live link: ``rmw_zenoh``'s liveliness tokens.

``rmw_zenoh`` builds its graph cache (``ros2 node list``, ``ros2 topic list``,
``ros2 topic info -v``) from Zenoh liveliness tokens, one per node and one per
publisher or subscription, with the key layout of its design document (ros2/rmw_zenoh,
``docs/design.md``, "Graph Cache"):

* node: ``@ros2_lv/<domain_id>/<session_id>/<node_id>/<node_id>/NN/<mangled_enclave>/
  <mangled_namespace>/<node_name>``;
* publisher (``MP``) or subscription (``MS``): ``@ros2_lv/<domain_id>/<session_id>/
  <node_id>/<entity_id>/<kind>/<mangled_enclave>/<mangled_namespace>/<node_name>/
  <mangled_qualified_name>/<type_name>/<type_hash>/<qos>``,

where a mangled name has each ``/`` replaced by ``%`` (an empty one is ``%``), the
session id is the Zenoh session's id (``str(session.zid())``), the type name is DDS's
and the hash REP 2011's (as in :func:`etnav.ros.link.topic_key`), and the QoS is the
compact form, for the default profile (reliable, volatile, keep last 10)
``::,10:,:,:,,``. Each etnav process is one context: a robot process has one node
(id 0), ``<robot>``, the supervisor one node ``etnav_supervisor``, their entity ids
counting from 1; a robot host (:mod:`etnav.ros.host`) has one node per robot, the ids
of node and entities taken from one counter of the context.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..errors import ValidationError
from . import messages as M
from .link import dds_type_name

__all__ = ["DEFAULT_QOS", "PREFIX", "declare_node", "entity_token", "mangle", "node_token",
           "qos_keyexpr"]

#: The hermetic prefix chunk of ``rmw_zenoh``'s liveliness tokens.
PREFIX = "@ros2_lv"


def qos_keyexpr(depth: int = 10) -> str:
    """The compact QoS of a reliable, volatile, keep-last-``depth`` profile (no deadline,
    lifespan or liveliness settings), as ``rmw_zenoh``'s ``qos_to_keyexpr`` writes it:
    reliability, durability, ``history,depth``, ``deadline s,ns``, ``lifespan s,ns``,
    ``liveliness,s,ns``, joined by ``:``, defaults left empty."""
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 1:
        raise ValidationError("depth", depth, "an integer >= 1")
    return f"::,{depth}:,:,:,,"


#: The QoS chunk of every etnav publisher and subscription.
DEFAULT_QOS = qos_keyexpr(10)


def mangle(name: str) -> str:
    """``name`` with each ``/`` replaced by ``%``; ``%`` for an empty name."""
    return name.replace("/", "%") if name else "%"


def node_token(domain_id: int, session_id: str, node_id: int, node_name: str,
               namespace: str = "", enclave: str = "") -> str:
    """The liveliness key of a node (kind ``NN``)."""
    return "/".join((PREFIX, str(domain_id), session_id, str(node_id), str(node_id), "NN",
                     mangle(enclave), mangle(namespace), node_name))


def entity_token(domain_id: int, session_id: str, node_id: int, entity_id: int, kind: str,
                 node_name: str, topic: str, msgtype: str, type_hash: str,
                 qos: str = DEFAULT_QOS, namespace: str = "", enclave: str = "") -> str:
    """The liveliness key of a publisher (``MP``), subscription (``MS``), service server
    (``SS``) or client (``SC``) on the fully qualified ``topic`` of type ``msgtype``
    (``pkg/msg/Name``) with hash ``type_hash`` (``RIHS01_...``)."""
    if kind not in ("MP", "MS", "SS", "SC"):
        raise ValidationError("kind", kind, "MP, MS, SS or SC")
    if not topic.startswith("/"):
        raise ValidationError("topic", topic, "a fully qualified ROS 2 name such as /chatter")
    return "/".join((PREFIX, str(domain_id), session_id, str(node_id), str(entity_id), kind,
                     mangle(enclave), mangle(namespace), node_name, mangle(topic),
                     dds_type_name(msgtype), type_hash, qos))


def declare_node(session: Any, node_name: str, publishers: Sequence[tuple[str, str]],
                 subscriptions: Sequence[tuple[str, str]], domain_id: int = 0,
                 node_id: int = 0) -> list[Any]:
    """Declare the liveliness tokens of node ``node_name`` (id ``node_id``) of ``session``
    and of its ``publishers`` and ``subscriptions`` (``(topic, msgtype)`` pairs, entity
    ids ``node_id + 1, node_id + 2, ...``: a context's one counter, as in ``rmw_zenoh``);
    returns the tokens (undeclare them, or close the session, to withdraw them)."""
    zid = str(session.zid())
    lv = session.liveliness()
    tokens = [lv.declare_token(node_token(domain_id, zid, node_id, node_name))]
    ents = [("MP", t, m) for t, m in publishers] + [("MS", t, m) for t, m in subscriptions]
    for e, (kind, topic, msgtype) in enumerate(ents, start=node_id + 1):
        tokens.append(lv.declare_token(entity_token(domain_id, zid, node_id, e, kind,
                                                    node_name, topic, msgtype,
                                                    M.type_hash(msgtype))))
    return tokens
