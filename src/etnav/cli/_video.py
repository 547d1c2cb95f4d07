"""The ``--mp4 FILE`` and ``--fps`` options of ``etnav simulate`` and ``etnav fleet``:
checked before the run (a bad name or rate must not cost the run), written after."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .app import check_out_file

__all__ = ["check_video", "write_fleet_video", "write_run_video"]


def check_video(mp4: str | None, fps: float) -> Path | None:
    """The validated ``--mp4`` path (``None`` without one); ``--fps`` must be > 0."""
    from .._validate import check_real  # NumPy: not at the import of the commands

    check_real("--fps", fps, low=0.0)
    if mp4 is None:
        return None
    return check_out_file("--mp4", mp4, (".mp4",))


def write_run_video(res: Any, args: dict[str, Any], path: Path, fps: float) -> Path:
    """The video of run 0 of a :func:`etnav.simulate` result recorded with ``record=True``
    (``args``: the arguments it ran with)."""
    from ..plots.animate import motion_of_run, write_mp4

    title = f"{res.trigger} trigger, {res.controller} law"
    motion = motion_of_run(res.trajectory(0), eps=float(args["eps"]), title=title)
    return write_mp4(motion, path, fps=fps)


def write_fleet_video(res: Any, name: str, path: Path, fps: float) -> Path:
    """The video of a fleet run recorded with ``record=True``."""
    from ..plots.animate import motion_of_fleet, write_mp4

    title = f"{name}: {len(res)} robots, {res.trigger} trigger"
    return write_mp4(motion_of_fleet(res, title=title), path, fps=fps)
