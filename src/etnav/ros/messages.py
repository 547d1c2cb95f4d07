"""ROS 2 messages of etnav's runs, built and serialised (CDR) with ``rosbags``.

The types are those of ROS 2 Jazzy (``rosbags.typesys.Stores.ROS2_JAZZY``):
``geometry_msgs/msg/Twist`` (a command: ``linear.x = u1`` m/s, ``angular.z = u2`` rad/s,
REP 103), ``nav_msgs/msg/Odometry`` (true pose and held velocity), ``geometry_msgs/msg/
PoseStamped`` (a waypoint) and ``diagnostic_msgs/msg/DiagnosticArray`` (mission status).
Poses are in the world frame, named ``odom`` (REP 105); a robot's body frame is
``<robot>/base_link``. Times are simulated time, s, as ``builtin_interfaces/msg/Time``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = [
    "CLOCK",
    "DIAGNOSTIC_ARRAY",
    "MAP_FRAME",
    "MARKER_ARRAY",
    "MISSION",
    "OCCUPANCY_GRID",
    "ODOMETRY",
    "PATH",
    "POSE_STAMPED",
    "TF",
    "TWIST",
    "TWIST_STAMPED",
    "WORLD_FRAME",
    "clock",
    "diagnostic_array",
    "marker_array",
    "mission_status",
    "mission_values",
    "nanoseconds",
    "occupancy_grid",
    "odometry",
    "odometry_bytes",
    "odometry_fields",
    "path",
    "pose_stamped",
    "quaternion_yaw",
    "quaternion_yaws",
    "serialize",
    "tf_message",
    "twist",
    "twist_bytes",
    "twist_fields",
    "twist_stamped",
    "twist_stamped_bytes",
    "twist_stamped_fields",
    "type_hash",
    "typestore",
    "warm_up",
    "waypoint_markers",
]

TWIST = "geometry_msgs/msg/Twist"
ODOMETRY = "nav_msgs/msg/Odometry"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
PATH = "nav_msgs/msg/Path"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
TF = "tf2_msgs/msg/TFMessage"
CLOCK = "rosgraph_msgs/msg/Clock"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
MAP_FRAME = "map"
#: A robot's mission state on the live link (``/<robot>/mission`` from the supervisor,
#: echoed back on ``/<robot>/mission_state``): key/value pairs, see :func:`mission_status`.
MISSION = "diagnostic_msgs/msg/DiagnosticStatus"
#: The world frame every pose is given in.
WORLD_FRAME = "odom"
#: diagnostic_msgs/msg/DiagnosticStatus levels
OK, WARN, ERROR = 0, 1, 2


@functools.cache
def typestore() -> Any:
    """The ``rosbags`` type store of ROS 2 Jazzy (built once; read-only afterwards)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def warm_up() -> None:
    """Build the type store and each message's (de)serialiser now (about 2 s the first
    time): a live process does it before it reports ready, not at its first tick."""
    ts = typestore()
    for msg in (twist(0.0, 0.0), odometry(0.0, "r", 0.0, 0.0, 0.0, 0.0, 0.0),
                mission_status("r", {"leg": 0})):
        ts.deserialize_cdr(serialize(msg), msg.__msgtype__)


@functools.cache
def type_hash(msgtype: str) -> str:
    """The type's ``RIHS01_<sha256>`` hash (REP 2011), as ROS 2 Iron+ computes it."""
    return str(typestore().hash_rihs01(msgtype))


def nanoseconds(t: float) -> int:
    """Time ``t`` s as integer nanoseconds (rounded to the nearest)."""
    return round(float(t) * 1e9)


def _stamp(t: float) -> Any:
    ns = nanoseconds(t)
    return typestore().types["builtin_interfaces/msg/Time"](sec=ns // 10**9,
                                                             nanosec=ns % 10**9)


def _header(t: float, frame: str) -> Any:
    return typestore().types["std_msgs/msg/Header"](stamp=_stamp(t), frame_id=frame)


def _pose(x: float, y: float, theta: float) -> Any:
    T = typestore().types
    # yaw about z: q = (0, 0, sin(theta/2), cos(theta/2))
    return T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(float(theta) / 2), w=math.cos(float(theta) / 2)))


def twist(u1: float, u2: float) -> Any:
    """A ``Twist`` with ``linear.x = u1`` (m/s) and ``angular.z = u2`` (rad/s)."""
    T = typestore().types
    v3 = T["geometry_msgs/msg/Vector3"]
    return T[TWIST](linear=v3(x=float(u1), y=0.0, z=0.0),
                    angular=v3(x=0.0, y=0.0, z=float(u2)))


def twist_stamped(t: float, robot: str, u1: float, u2: float) -> Any:
    """A ``TwistStamped`` (the command type of recent ROS 2 controllers): :func:`twist`
    with a header stamped ``t`` s in the robot's body frame ``<robot>/base_link``."""
    return typestore().types[TWIST_STAMPED](header=_header(t, f"{robot}/base_link"),
                                            twist=twist(u1, u2))


def tf_message(t: float, transforms: Sequence[tuple[str, str, float, float, float]]) -> Any:
    """A ``TFMessage`` at ``t`` s: per ``(parent, child, x, y, theta)`` a
    ``TransformStamped`` from frame ``parent`` to ``child``, translation ``(x, y, 0)``
    m and rotation ``theta`` rad about z (as :func:`odometry`'s pose)."""
    T = typestore().types
    out = []
    for parent, child, x, y, theta in transforms:
        q = _pose(x, y, theta).orientation
        out.append(T["geometry_msgs/msg/TransformStamped"](
            header=_header(t, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=0.0),
                rotation=q)))
    return T[TF](transforms=out)


def clock(t: float) -> Any:
    """A ``rosgraph_msgs/msg/Clock`` of simulated time ``t`` s."""
    return typestore().types[CLOCK](clock=_stamp(t))


def odometry(t: float, robot: str, x: float, y: float, theta: float, u1: float,
             u2: float, pose_cov: Any = None) -> Any:
    """An ``Odometry`` at time ``t`` s: pose ``(x, y, theta)`` (m, m, rad) in the world
    frame, twist ``(u1, u2)`` in the body frame ``<robot>/base_link``.

    ``pose_cov``: the (3, 3) covariance of ``(x, y, theta)`` (m^2, m rad, rad^2), placed
    at rows and columns 0, 1 and 5 (x, y, yaw) of the message's row-major 6 x 6 pose
    covariance; the others, and the twist's, stay zero. None: all zero (the simulated
    pose is exact)."""
    import numpy as np

    T = typestore().types
    cov = np.zeros(36, dtype=np.float64)
    if pose_cov is not None:
        ix = np.array([0, 1, 5])
        cov.reshape(6, 6)[np.ix_(ix, ix)] = np.asarray(pose_cov, dtype=np.float64)
    return T[ODOMETRY](
        header=_header(t, WORLD_FRAME), child_frame_id=f"{robot}/base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(x, y, theta), covariance=cov),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist(u1, u2),
                                                          covariance=np.zeros(36)))


def pose_stamped(t: float, x: float, y: float, theta: float = 0.0) -> Any:
    """A ``PoseStamped`` waypoint ``(x, y)`` m in the world frame, stamped ``t`` s."""
    return typestore().types[POSE_STAMPED](header=_header(t, WORLD_FRAME),
                                          pose=_pose(x, y, theta))


def diagnostic_array(t: float, statuses: Sequence[tuple[int, str, str, Mapping[str, Any]]]
                     ) -> Any:
    """A ``DiagnosticArray`` at ``t`` s: one ``DiagnosticStatus`` per
    ``(level, name, message, values)`` (level 0 OK, 1 WARN, 2 ERROR; ``values`` become
    ``KeyValue`` pairs, formatted with ``str``)."""
    T = typestore().types
    kv = T["diagnostic_msgs/msg/KeyValue"]
    st = T["diagnostic_msgs/msg/DiagnosticStatus"]
    return T[DIAGNOSTIC_ARRAY](header=_header(t, ""), status=[
        st(level=int(level), name=name, message=msg, hardware_id=name,
           values=[kv(key=k, value=str(v)) for k, v in values.items()])
        for level, name, msg, values in statuses])


def mission_status(robot: str, values: Mapping[str, Any]) -> Any:
    """A ``DiagnosticStatus`` named ``robot`` carrying ``values`` as ``KeyValue`` pairs
    (formatted with ``str``; floats with ``repr``, so that they read back exactly). The
    live link's mission state: ``leg`` (index of the current waypoint), ``state``
    (``running``, ``completed``, ``time_limit``), ``t_end`` (simulated s, NaN while
    running) and ``epoch`` (the run's start, Unix s)."""
    T = typestore().types
    kv = T["diagnostic_msgs/msg/KeyValue"]
    return T[MISSION](level=OK, name=robot, message=str(values.get("state", "")),
                      hardware_id=robot, values=[
                          kv(key=k, value=repr(v) if isinstance(v, float) else str(v))
                          for k, v in values.items()])


def mission_values(raw: bytes) -> tuple[str, dict[str, str]]:
    """``(robot, {key: value})`` of a serialised :func:`mission_status`."""
    m = typestore().deserialize_cdr(raw, MISSION)
    return str(m.name), {str(v.key): str(v.value) for v in m.values}


@functools.lru_cache(maxsize=4096)
def _odom_layout(robot: str) -> tuple[bytes, int]:
    """The CDR bytes of an ``Odometry``'s two frame ids for ``robot`` (from the header's
    ``frame_id`` length to the alignment before the pose) and the pose's offset."""
    import struct

    child = f"{robot}/base_link".encode() + b"\0"
    frame = WORLD_FRAME.encode() + b"\0"
    body = struct.pack("<I", len(frame)) + frame  # at offset 8 (after the stamp)
    body += b"\0" * (-(8 + len(body)) % 4) + struct.pack("<I", len(child)) + child
    body += b"\0" * (-(8 + len(body)) % 8)
    return body, 8 + len(body)


_ODOM_TAIL = "<7d36x36x6d36x36x".replace("36x36x", "288x")


def odometry_bytes(t: float, robot: str, x: float, y: float, theta: float, u1: float,
                   u2: float) -> bytes:
    """``serialize(odometry(t, robot, x, y, theta, u1, u2))`` written directly with
    :mod:`struct` (about 15 times faster; ``tests/test_ros_host.py`` checks the bytes
    against ``rosbags``' serialiser): CDR little endian, stamp, frame ids, then 85 float64
    (pose, zero covariance, twist, zero covariance) aligned to 8."""
    import struct

    ns = nanoseconds(t)
    frames, _ = _odom_layout(robot)
    h = float(theta) / 2
    return (b"\x00\x01\x00\x00" + struct.pack("<iI", ns // 10**9, ns % 10**9) + frames
            + struct.pack(_ODOM_TAIL, float(x), float(y), 0.0, 0.0, 0.0, math.sin(h),
                          math.cos(h), float(u1), 0.0, 0.0, 0.0, 0.0, float(u2)))


def tf_bytes(t: Sequence[float], parent: str, children: Sequence[str],
             X: Sequence[Sequence[float]]) -> bytes:
    """A CDR ``tf2_msgs/msg/TFMessage`` (little endian) packed with :mod:`struct`: per
    child ``i`` a ``TransformStamped`` stamped ``t[i]`` s from ``parent`` to
    ``children[i]``, translation ``(x, y, 0)`` and rotation ``theta`` about z of
    ``X[i] = (x, y, theta)`` (as :func:`tf_message`'s, whose transforms share one stamp;
    ``tests/test_ros_link_tf.py`` checks the bytes against ``rosbags``' serialiser).
    Offsets align from the end of the 4-byte encapsulation header."""
    import struct

    pf = parent.encode() + b"\x00"
    out = bytearray(struct.pack("<I", len(children)))
    for tk, child, x in zip(t, children, X, strict=True):
        ns = nanoseconds(tk)
        out += b"\x00" * (-len(out) % 4)
        out += struct.pack("<iII", ns // 10**9, ns % 10**9, len(pf)) + pf
        cf = child.encode() + b"\x00"
        out += b"\x00" * (-len(out) % 4)
        out += struct.pack("<I", len(cf)) + cf
        out += b"\x00" * (-len(out) % 8)
        h = float(x[2]) / 2
        out += struct.pack("<7d", float(x[0]), float(x[1]), 0.0, 0.0, 0.0, math.sin(h),
                           math.cos(h))
    return b"\x00\x01\x00\x00" + bytes(out)


def clock_bytes(t: float) -> bytes:
    """A CDR ``rosgraph_msgs/msg/Clock`` of simulated time ``t`` s."""
    import struct

    ns = nanoseconds(t)
    return b"\x00\x01\x00\x00" + struct.pack("<iI", ns // 10**9, ns % 10**9)


def twist_bytes(u1: float, u2: float) -> bytes:
    """``serialize(twist(u1, u2))`` packed with :mod:`struct`: the encapsulation header
    and six float64 (linear x, y, z, angular x, y, z)."""
    import struct

    return b"\x00\x01\x00\x00" + struct.pack("<6d", float(u1), 0.0, 0.0, 0.0, 0.0, float(u2))


def twist_stamped_bytes(t: float, robot: str, u1: float, u2: float) -> bytes:
    """``serialize(twist_stamped(t, robot, u1, u2))`` packed with :mod:`struct`: the
    encapsulation header; the header's stamp (int32 s, uint32 ns) and ``frame_id``
    (uint32 length with the NUL, the bytes, the NUL); padding to 8 (counted after the
    encapsulation header); six float64."""
    import struct

    ns = nanoseconds(t)
    frame = f"{robot}/base_link".encode() + b"\x00"
    head = struct.pack("<iII", ns // 10**9, ns % 10**9, len(frame)) + frame
    head += b"\x00" * (-len(head) % 8)
    return b"\x00\x01\x00\x00" + head + struct.pack("<6d", float(u1), 0.0, 0.0, 0.0, 0.0,
                                                      float(u2))


def twist_stamped_fields(raw: bytes) -> tuple[float, float]:
    """``(twist.linear.x, twist.angular.z)`` of a CDR ``TwistStamped`` (little endian),
    read with :mod:`struct` after the header's variable-length ``frame_id``."""
    import struct

    if raw[:2] != b"\x00\x01" or len(raw) < 16:
        raise ValueError("not a little-endian CDR TwistStamped")
    (n,) = struct.unpack_from("<I", raw, 12)
    off = 16 + n
    off += -(off - 4) % 8
    if len(raw) != off + 48:
        raise ValueError("not a little-endian CDR TwistStamped (its length)")
    v = struct.unpack_from("<6d", raw, off)
    return v[0], v[5]


def twist_fields(raw: bytes) -> tuple[float, float]:
    """``(linear.x, angular.z)`` of a CDR ``Twist`` (little endian): six float64 after the
    4-byte encapsulation header."""
    import struct

    if raw[:2] != b"\x00\x01" or len(raw) != 52:
        raise ValueError("not a little-endian CDR Twist")
    v = struct.unpack_from("<6d", raw, 4)
    return v[0], v[5]


def odometry_fields(raw: bytes) -> tuple[float, float, float, float, float, float, str]:
    """``(t, x, y, theta, u1, u2, child_frame_id)`` of a CDR ``Odometry`` (little
    endian), read with :mod:`struct` at the offsets the two strings give (about 10 times
    faster than deserialising the whole message)."""
    import struct

    if raw[:2] != b"\x00\x01":
        raise ValueError("not a little-endian CDR message")
    d = memoryview(raw)[4:]
    sec, nsec, n1 = struct.unpack_from("<iII", d, 0)
    o = 12 + n1
    o += -o % 4
    (n2,) = struct.unpack_from("<I", d, o)
    child = bytes(d[o + 4:o + 3 + n2]).decode()
    o += 4 + n2
    o += -o % 8
    px, py, _, _, _, qz, qw = struct.unpack_from("<7d", d, o)
    u1, _, _, _, _, u2 = struct.unpack_from("<6d", d, o + 43 * 8)
    return (sec + nsec * 1e-9, px, py, quaternion_yaw(qz, qw), u1, u2, child)


def quaternion_yaw(qz: float, qw: float) -> float:
    """The yaw ``2 atan2(qz, qw)`` (rad) of a rotation about z, ``q = (0, 0, qz, qw)``,
    with the C library's ``atan2`` (:mod:`math`, as the compiled engines)."""
    return 2.0 * math.atan2(qz, qw)


def quaternion_yaws(qz: Any, qw: Any) -> Any:
    """:func:`quaternion_yaw` of arrays (N,), element by element: the same bits as the
    scalar on every CPU (NumPy's ``arctan2`` runs a SIMD kernel chosen by the CPU, whose
    last bit is not the C library's on AVX-512 machines), at about 0.1 us a report."""
    import numpy as np

    z = np.asarray(qz, dtype=np.float64).ravel().tolist()
    w = np.asarray(qw, dtype=np.float64).ravel().tolist()
    return np.fromiter(map(quaternion_yaw, z, w), np.float64, len(z))


def serialize(msg: Any) -> bytes:
    """The message in CDR (little endian, with its 4-byte encapsulation header), as
    ROS 2 puts it on the wire and in a bag."""
    return bytes(typestore().serialize_cdr(msg, msg.__msgtype__))


def occupancy_grid(t: float, state: Any, resolution: float,
                   origin: tuple[float, float, float]) -> Any:
    """``nav_msgs/msg/OccupancyGrid`` of an (rows, cols) int8 grid (0 free, 100 occupied,
    -1 unknown; row 0 the bottom row, as ``data`` is ordered), in the ``map`` frame."""
    import numpy as np

    T = typestore().types
    st = np.ascontiguousarray(state, dtype=np.int8)
    info = T["nav_msgs/msg/MapMetaData"](
        map_load_time=_stamp(t), resolution=float(resolution), width=int(st.shape[1]),
        height=int(st.shape[0]), origin=_pose(origin[0], origin[1], origin[2]))
    return T[OCCUPANCY_GRID](header=_header(t, MAP_FRAME), info=info, data=st.ravel())


def path(t: float, points: Sequence[Sequence[float]], frame: str = WORLD_FRAME) -> Any:
    """``nav_msgs/msg/Path`` through ``points`` ``[x, y]`` (m)."""
    T = typestore().types
    return T[PATH](header=_header(t, frame), poses=[
        T[POSE_STAMPED](header=_header(t, frame), pose=_pose(float(x), float(y), 0.0))
        for x, y in points])


def _marker(t: float, frame: str, ns: str, mid: int, kind: str, pts: Any, scale: float,
            rgb: tuple[float, float, float]) -> Any:
    """One ``visualization_msgs/msg/Marker`` (``kind``: ``LINE_STRIP``, ``SPHERE_LIST``) of
    the points ``pts`` (K, 2) on the ground plane, ``scale`` m (a line's width, a
    sphere's diameter), opaque colour ``rgb``."""
    import numpy as np

    T = typestore().types
    M = T["visualization_msgs/msg/Marker"]
    pts = np.asarray(pts, dtype=np.float64)
    side = 0.0 if kind == "LINE_STRIP" else float(scale)  # a line's width is x alone
    return M(
        header=_header(t, frame), ns=str(ns), id=int(mid), type=getattr(M, kind),
        action=M.ADD, pose=_pose(0.0, 0.0, 0.0),
        scale=T["geometry_msgs/msg/Vector3"](x=float(scale), y=side, z=side),
        color=T["std_msgs/msg/ColorRGBA"](r=rgb[0], g=rgb[1], b=rgb[2], a=1.0),
        lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
        frame_locked=False,
        points=[T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0)
                for x, y in pts[:, :2]],
        colors=[], texture_resource="",
        texture=T["sensor_msgs/msg/CompressedImage"](header=_header(t, frame), format="",
                                                    data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text="", mesh_resource="",
        mesh_file=T["visualization_msgs/msg/MeshFile"](filename="",
                                                       data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False)


def marker_array(t: float, outlines: Sequence[tuple[str, Any]], frame: str = WORLD_FRAME,
                 width: float = 0.05) -> Any:
    """``visualization_msgs/msg/MarkerArray`` of closed outlines: per ``(name, ring)``
    (a ring an (K, 2) array ``[x, y]``, m) one ``LINE_STRIP`` marker of namespace
    ``name`` (id its index), ``width`` m wide, in red, on the ground plane (z = 0)."""
    return typestore().types[MARKER_ARRAY](markers=[
        _marker(t, frame, name, k, "LINE_STRIP", ring, width, (0.85, 0.1, 0.1))
        for k, (name, ring) in enumerate(outlines)])


#: Diameter of a waypoint's sphere in :func:`waypoint_markers`, m.
WAYPOINT_SPHERE = 0.2


def waypoint_markers(t: float, routes: Sequence[tuple[str, Any]], frame: str = WORLD_FRAME,
                     width: float = 0.03) -> Any:
    """``visualization_msgs/msg/MarkerArray`` of the robots' routes: per ``(robot,
    points)`` (the start, then the waypoints, (K, 2), m) two markers of namespace
    ``robot``: id 0 a ``LINE_STRIP`` through the points, ``width`` m wide, id 1 a
    ``SPHERE_LIST`` of the waypoints (:data:`WAYPOINT_SPHERE` m), in blue."""
    out = []
    for name, pts in routes:
        out.append(_marker(t, frame, name, 0, "LINE_STRIP", pts, width, (0.1, 0.35, 0.85)))
        out.append(_marker(t, frame, name, 1, "SPHERE_LIST", pts[1:], WAYPOINT_SPHERE,
                           (0.1, 0.35, 0.85)))
    return typestore().types[MARKER_ARRAY](markers=out)
