"""The ``--mp4 FILE``, ``--fps`` and ``--speed`` options of ``etnav simulate`` and
``etnav fleet``: checked before the run (a bad name or rate must not cost the run),
written after. The MP4 goes through the ffmpeg that the imageio-ffmpeg wheel ships
(``imageio_ffmpeg.get_ffmpeg_exe()``): no system ffmpeg is needed."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .app import check_out_file

__all__ = ["SPEED_HELP", "check_speed", "check_video", "write_fleet_video", "write_run_video"]

#: Help text of ``--speed``.
SPEED_HELP = ("Play the videos (--mp4, --animation) K times faster than real time (finite, "
              "> 0; default: --mp4 in real time, --animation as fast as fits 150 frames).")


def check_speed(speed: float | None) -> float | None:
    """The validated ``--speed`` (``None``: each video's default): finite and > 0."""
    from .._validate import check_real  # NumPy: not at the import of the commands
    from ..errors import ValidationError

    if speed is None:
        return None
    v = float(check_real("--speed", speed, low=0.0))
    if not math.isfinite(v):
        raise ValidationError("--speed", speed, "a finite number > 0")
    return v


def check_video(mp4: str | None, fps: float, speed: float | None = None) -> Path | None:
    """The validated ``--mp4`` path (``None`` without one); ``--fps`` must be finite and
    > 0, ``--speed`` too (:func:`check_speed`)."""
    from .._validate import check_real
    from ..errors import ValidationError

    if not math.isfinite(float(check_real("--fps", fps, low=0.0))):
        raise ValidationError("--fps", fps, "a finite number > 0")
    check_speed(speed)
    if mp4 is None:
        return None
    return check_out_file("--mp4", mp4, (".mp4",))


def write_run_video(res: Any, args: dict[str, Any], path: Path, fps: float,
                    speed: float | None = None) -> Path:
    """The video of run 0 of a :func:`etnav.simulate` result recorded with ``record=True``
    (``args``: the arguments it ran with), ``speed`` times real time (``None``: 1)."""
    from ..plots.animate import motion_of_run, write_mp4

    title = f"{res.trigger} trigger, {res.controller} law"
    motion = motion_of_run(res.trajectory(0), eps=float(args["eps"]), title=title)
    return write_mp4(motion, path, fps=fps, speed=1.0 if speed is None else speed)


def write_fleet_video(res: Any, name: str, path: Path, fps: float,
                      speed: float | None = None, world: Any = None) -> Path:
    """The video of a fleet run recorded with ``record=True``, ``speed`` times real time
    (``None``: 1); with the scenario's ``world``, its map and footprints."""
    from ..plots.animate import motion_of_fleet, write_mp4

    title = f"{name}: {len(res)} robots, {res.trigger} trigger"
    return write_mp4(motion_of_fleet(res, title=title, world=world), path, fps=fps,
                     speed=1.0 if speed is None else speed)
