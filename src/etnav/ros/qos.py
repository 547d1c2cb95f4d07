"""The QoS profiles etnav's publishers offer, as ``ros2 bag record`` writes them into a
bag's ``metadata.yaml`` (``offered_qos_profiles``), so that ``ros2 bag play`` offers the
same ones again.

- the default of ``rclcpp``/``rclpy`` publishers (reliable, volatile, keep the last 10):
  ``cmd_vel``, ``odom``, ``goal``, ``plan``, ``/diagnostics``, ``/obstacles``;
- ``/map``: transient local, keep the last 1 (``map_server``'s latched map: a late
  subscriber still gets it);
- ``/tf``: the ``tf2_ros.TransformBroadcaster``'s (reliable, volatile, keep the last
  100);
- ``/clock``: ``rclcpp::ClockQoS`` (best effort, keep the last 1).

Durations are infinite (ROS 2's ``RMW_DURATION_INFINITE``: ``sec = 9223372036``,
``nsec = 854775807``, as recorded bags have them).
"""

from __future__ import annotations

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

__all__ = ["CLOCK_QOS", "DEFAULT_QOS", "LATCHED_QOS", "TF_QOS", "offered_qos"]

#: RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE = QosTime(sec=9223372036, nsec=854775807)


def _qos(depth: int, reliability: QosReliability, durability: QosDurability) -> Qos:
    return Qos(history=QosHistory.KEEP_LAST, depth=depth, reliability=reliability,
               durability=durability, deadline=INFINITE, lifespan=INFINITE,
               liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=INFINITE,
               avoid_ros_namespace_conventions=False)


DEFAULT_QOS = _qos(10, QosReliability.RELIABLE, QosDurability.VOLATILE)
LATCHED_QOS = _qos(1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL)
TF_QOS = _qos(100, QosReliability.RELIABLE, QosDurability.VOLATILE)
CLOCK_QOS = _qos(1, QosReliability.BEST_EFFORT, QosDurability.VOLATILE)


def offered_qos(topic: str) -> Qos:
    """The profile a publisher of ``topic`` offers (module doc)."""
    return {"/map": LATCHED_QOS, "/tf": TF_QOS, "/clock": CLOCK_QOS}.get(topic, DEFAULT_QOS)
