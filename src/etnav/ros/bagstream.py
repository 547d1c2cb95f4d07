"""A ROS 2 bag written as a live run goes (:class:`BagStream`), split by size or time.

:func:`etnav.ros.bag.write_bag` writes a finished run's tracks, which a supervisor would
have to keep in memory for the whole run. A long deployment streams instead: each
report, command, leg start and status goes to the bag when the supervisor has it, and
memory does not grow with the run. The topics and messages are :mod:`etnav.ros.bag`'s
(``/<robot>/odom``, ``/<robot>/cmd_vel``, ``/<robot>/goal``, ``/tf``, ``/clock``,
``/diagnostics``, the same QoS profiles), in the order the supervisor handled them.

Layout, as ``ros2 bag record`` splits a bag: the folder ``path`` holds the parts
``<name>_0.mcap``, ``<name>_1.mcap``, ... and one ``metadata.yaml`` listing them. A part
is written in ``path/.writing/`` and moved beside the others once complete, and
``metadata.yaml`` is rewritten (atomically) after each part, so a bag interrupted in the
middle (a killed process, a power cut) still reads back with every completed part. With
a :class:`BagSplit` a new part starts at the first tick after the current one holds
``max_bytes`` of messages (MCAP records; the file is a little larger: the schemas and
the index) or spans ``max_duration`` simulated seconds.

When the disk fills (or any other write fails) the bag stops: the error is logged once,
:attr:`BagStream.error` says why, the parts already complete stay listed and readable,
the unfinished part is kept beside them as ``<name>_<i>.mcap.incomplete`` (no index:
``mcap recover`` reads what reached the disk), and the run goes on.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ValidationError
from . import messages as M
from .interrupt import on_sigint, restore_sigint
from .qos import offered_qos

__all__ = ["BagSplit", "BagStream", "parse_split"]

_BYTES = {"b": 1, "kb": 10**3, "mb": 10**6, "gb": 10**9, "kib": 2**10, "mib": 2**20,
          "gib": 2**30}
_SECONDS = {"s": 1.0, "min": 60.0, "h": 3600.0}


@dataclass(frozen=True)
class BagSplit:
    """When a streamed bag starts a new part: at ``max_bytes`` (bytes of messages) or
    ``max_duration`` (simulated s) per part; None: no limit of that kind."""

    max_bytes: int | None = None
    max_duration: float | None = None


def parse_split(option: str, value: str) -> BagSplit:
    """``--bag-split`` values: a size (``500MB``, ``1GiB``: B, KB, MB, GB, KiB, MiB,
    GiB) or a duration of simulated time (``600s``, ``10min``, ``1h``), > 0."""
    allowed = ("a part size (e.g. 500MB, 1GiB: B, KB, MB, GB, KiB, MiB, GiB; at least "
               "1MB) or a simulated duration (e.g. 600s, 10min, 1h), > 0")
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:e[+-]?[0-9]+)?)\s*([A-Za-z]+)\s*", value)
    if m is None:
        raise ValidationError(option, value, allowed)
    num, unit = float(m.group(1)), m.group(2).lower()
    if unit in _BYTES and num * _BYTES[unit] >= 10**6 and np.isfinite(num):
        return BagSplit(max_bytes=int(num * _BYTES[unit]))
    if unit in _SECONDS and num > 0 and np.isfinite(num):
        return BagSplit(max_duration=num * _SECONDS[unit])
    raise ValidationError(option, value, allowed)


class BagStream:
    """A rosbag2 bag of a live run (MCAP parts; see the module doc) at the new folder
    ``path``, for the robots ``names``. ``metadata`` goes into ``custom_data``;
    ``cmd_vel_stamped``: ``cmd_vel`` as ``geometry_msgs/msg/TwistStamped``; ``split``: when
    to start a new part (None: one part for the whole run)."""

    def __init__(self, path: str | os.PathLike[str], names: Sequence[str], *,
                 metadata: dict[str, str] | None = None, cmd_vel_stamped: bool = False,
                 split: BagSplit | None = None) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise ValidationError("path", str(path), "a folder that does not exist yet")
        self.names = list(names)
        self.metadata = dict(metadata or {})
        self.stamped = cmd_vel_stamped
        self.split = split or BagSplit()
        #: why the bag stopped (a failed write: a full disk...), None while it records
        self.error: str | None = None
        #: whether a Ctrl-C came while :meth:`close` finished the bag
        self.interrupted = False
        #: the parts complete on disk, and the messages written
        self.parts: list[str] = []
        self.messages = 0
        self._info: dict[str, Any] | None = None  # the parts' metadata, merged
        self._writer: Any = None
        self._part_t0: float | None = None
        self._clocked = -1  # the newest stamp given a /clock, ns
        self._ts = M.typestore()
        self.path.mkdir()
        self._open()

    # --- what the supervisor hands over -------------------------------------------
    def reports(self, idx: np.ndarray, t: np.ndarray, X: np.ndarray, V: np.ndarray) -> None:
        """Reports received (robot ``idx``, stamp ``t`` s, pose ``X`` (m, 3), velocity
        ``V`` (m, 2)): each robot's ``odom``; per stamp a ``/tf`` of those robots
        (``odom -> <robot>/base_link``), and a ``/clock`` at each newer stamp."""
        if self._writer is None or idx.size == 0:
            return
        try:
            ns = np.array([M.nanoseconds(v) for v in t.tolist()], np.int64)
            for a, i in enumerate(idx.tolist()):
                nm = self.names[i]
                self._write(self._odom[i], int(ns[a]), M.odometry_bytes(
                    float(t[a]), nm, X[a, 0], X[a, 1], X[a, 2], V[a, 0], V[a, 1]))
            for s in np.unique(ns).tolist():
                if s > self._clocked:
                    self._write(self._clock, s, M.serialize(M.clock(s * 1e-9)))
                    self._clocked = s
                at = np.flatnonzero(ns == s)
                self._write(self._tf, s, M.serialize(M.tf_message(s * 1e-9, [
                    (M.WORLD_FRAME, f"{self.names[idx[a]]}/base_link", float(X[a, 0]),
                     float(X[a, 1]), float(X[a, 2])) for a in at.tolist()])))
        except OSError as exc:
            self._fail(exc)

    def commands(self, ids: np.ndarray, t: float, U: np.ndarray) -> None:
        """Commands ``U`` (m, 2) sent to the robots ``ids`` at simulated time ``t``."""
        if self._writer is None or ids.size == 0:
            return
        try:
            ns = M.nanoseconds(t)
            for i, u1, u2 in zip(ids.tolist(), U[:, 0].tolist(), U[:, 1].tolist(),
                                 strict=True):
                self._write(self._cmd[i], ns, M.twist_stamped_bytes(t, self.names[i], u1, u2)
                            if self.stamped else M.twist_bytes(u1, u2))
        except OSError as exc:
            self._fail(exc)

    def goal(self, i: int, t: float, g: np.ndarray) -> None:
        """Robot ``i`` starts the leg to waypoint ``g`` (m, 2) at ``t`` s."""
        if self._writer is None:
            return
        try:
            self._write(self._goal[i], M.nanoseconds(t),
                        M.serialize(M.pose_stamped(t, float(g[0]), float(g[1]))))
        except OSError as exc:
            self._fail(exc)

    def diagnostics(self, t: float, statuses: Sequence[tuple[int, str, dict[str, Any]]]
                    ) -> None:
        """Each robot's status (level, message, values) at ``t`` s: one ``/diagnostics``."""
        if self._writer is None:
            return
        try:
            self._write(self._diag, M.nanoseconds(t), M.serialize(M.diagnostic_array(
                t, [(lv, nm, msg, v) for nm, (lv, msg, v) in zip(self.names, statuses,
                                                                 strict=True)])))
        except OSError as exc:
            self._fail(exc)

    def tick(self, t: float) -> None:
        """The supervisor's tick at ``t`` s: start a new part here when the current one
        is full (:class:`BagSplit`)."""
        if self._writer is None:
            return
        if self._part_t0 is None:
            self._part_t0 = t
        sp = self.split
        try:
            # (a part spans max_duration from its first tick to its last, ticks included)
            full = (sp.max_duration is not None
                    and t - self._part_t0 >= sp.max_duration - 1e-9) or \
                (sp.max_bytes is not None and self._part_bytes >= sp.max_bytes)
            if full:
                self._close_part()
                self._open()
                self._part_t0 = None  # (the next tick's)
        except OSError as exc:
            self._fail(exc)

    def close(self) -> Path:
        """Finish the current part and ``metadata.yaml``; the bag's folder. A Ctrl-C
        meanwhile (main thread) waits for the part to be complete and sets
        :attr:`interrupted`."""
        flag, prev = on_sigint()
        try:
            if self._writer is not None:
                try:
                    self._close_part()
                except OSError as exc:
                    self._fail(exc)
            shutil.rmtree(self.path / ".writing", ignore_errors=self.error is not None)
        finally:
            restore_sigint(prev)
        self.interrupted = self.interrupted or flag[0]
        return self.path

    # --- parts --------------------------------------------------------------------
    def _open(self) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        part = f"{self.path.name}_{len(self.parts)}"
        staging = self.path / ".writing" / part
        staging.parent.mkdir(exist_ok=True)
        w = Writer(staging, version=9, storage_plugin=StoragePlugin.MCAP)
        for k, v in self.metadata.items():
            w.set_custom_data(k, str(v))
        w.open()
        self._writer = w
        self._file = staging / f"{part}.mcap"
        self._part_bytes = 0

        def conn(topic: str, msgtype: str) -> Any:
            return w.add_connection(topic, msgtype, typestore=self._ts,
                                    offered_qos_profiles=[offered_qos(topic)])

        cmd_type = M.TWIST_STAMPED if self.stamped else M.TWIST
        self._cmd = [conn(f"/{nm}/cmd_vel", cmd_type) for nm in self.names]
        self._goal = [conn(f"/{nm}/goal", M.POSE_STAMPED) for nm in self.names]
        self._odom = [conn(f"/{nm}/odom", M.ODOMETRY) for nm in self.names]
        self._tf, self._clock = conn("/tf", M.TF), conn("/clock", M.CLOCK)
        self._diag = conn("/diagnostics", M.DIAGNOSTIC_ARRAY)

    def _write(self, connection: Any, ns: int, data: bytes) -> None:
        self._writer.write(connection, ns, data)
        self.messages += 1
        self._part_bytes += len(data) + 31  # (an MCAP message record's header)

    def _close_part(self) -> None:
        import yaml

        w, self._writer = self._writer, None
        w.close()
        staging = Path(w.path)
        info = yaml.safe_load((staging / "metadata.yaml").read_text())
        part = info["rosbag2_bagfile_information"]
        # (merged as they come: memory grows by a files entry per part, not a part's topics)
        self._info = part if self._info is None else _merged([self._info, part])
        os.replace(self._file, self.path / self._file.name)
        self.parts.append(self._file.name)
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": self._info},
                                      sort_keys=False))
        os.replace(tmp, self.path / "metadata.yaml")
        shutil.rmtree(staging)

    def _fail(self, exc: OSError) -> None:
        """Stop the bag after a failed write, once: log it, keep the complete parts."""
        if self.error is not None:
            return
        self.error = f"{type(exc).__name__}: {exc}"
        w, self._writer = self._writer, None
        kept = ""
        if w is not None:
            try:
                w.abort()
                os.replace(self._file, self.path / f"{self._file.name}.incomplete")
                kept = f", the unfinished one as {self._file.name}.incomplete"
            except OSError:
                pass
        print(f"error: the bag {self.path} stopped ({self.error}); the run goes on, "
              f"{len(self.parts)} complete part(s) kept{kept}", file=sys.stderr, flush=True)


def _merged(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """One rosbag2 ``metadata.yaml`` (its ``rosbag2_bagfile_information``) of parts that
    rosbags wrote one file each: the files listed in order, counts summed per topic."""
    first = dict(parts[0])
    full = [p for p in parts if p["message_count"]] or parts[:1]  # (an empty part has
    start = min(p["starting_time"]["nanoseconds_since_epoch"] for p in full)  # no times)
    end = max(p["starting_time"]["nanoseconds_since_epoch"] + p["duration"]["nanoseconds"]
              for p in full)
    topics: dict[str, dict[str, Any]] = {}
    for p in parts:
        for tw in p["topics_with_message_count"]:
            name = tw["topic_metadata"]["name"]
            if name in topics:
                topics[name]["message_count"] += tw["message_count"]
            else:
                topics[name] = {"topic_metadata": tw["topic_metadata"],
                                "message_count": tw["message_count"]}
    first.update({
        "relative_file_paths": [f for p in parts for f in p["relative_file_paths"]],
        "starting_time": {"nanoseconds_since_epoch": start},
        "duration": {"nanoseconds": max(0, end - start)},
        "message_count": sum(p["message_count"] for p in parts),
        "topics_with_message_count": list(topics.values()),
        "files": [f for p in parts for f in p["files"]],
    })
    return first
