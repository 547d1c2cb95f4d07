"""ROS 2 interoperability: bags of etnav's runs (:mod:`etnav.ros.bag`), the ROS 2
messages they hold (:mod:`etnav.ros.messages`) and the live supervisor/robot link over
Zenoh (:mod:`etnav.ros.live`). Needs the ``ros`` extra (``rosbags``, ``eclipse-zenoh``).
"""

from __future__ import annotations

__all__: list[str] = []
