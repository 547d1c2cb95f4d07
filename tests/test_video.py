"""Tests of the videos (``--mp4`` of ``etnav simulate`` and ``etnav fleet``,
etnav.plots.animate): the files are valid MP4 (read back with imageio-ffmpeg's reader),
have ``floor(duration fps / speed) + 1`` frames of the stated size, change over time,
and bad values are clear errors before the run."""

from __future__ import annotations

import math
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from etnav.cli import app
from etnav.errors import ValidationError
from etnav.plots.animate import Motion, frame_times, write_mp4
from etnav.simulate import initial_pose, simulate

runner = CliRunner()

FLEET = """name = "duo"
seed = 1
[trigger]
kind = "event"
alpha = 0.9
gamma = 100.0
rate_hz = 5.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 0.0], [2.0, 1.5]]
[[robots]]
pose = [0.0, 1.0, 1.0]
waypoints = [[1.0, 2.0]]
"""


def read_mp4(path: Path) -> tuple[dict, list[np.ndarray]]:
    """The reader's metadata and every frame as an (H, W, 3) uint8 array."""
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = gen.__next__()
    w, h = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen]
    return meta, frames


def _differ(frames: list[np.ndarray]) -> None:
    """The first, middle and last frames all differ (the robots move, the clock runs)."""
    a, b, c = (frames[i].astype(float) for i in (0, len(frames) // 2, -1))
    assert np.abs(a - b).mean() > 0.05 and np.abs(b - c).mean() > 0.05
    assert a.std() > 10  # not blank


def test_frame_times() -> None:
    assert frame_times(1.0, 10.0).tolist() == pytest.approx([i / 10 for i in range(11)])
    assert len(frame_times(4.29, 10.0)) == 43  # floor(42.9) + 1
    assert len(frame_times(0.0, 5.0)) == 1


def test_simulate_mp4(tmp_path: Path) -> None:
    out = tmp_path / "run.mp4"
    r = runner.invoke(app, ["simulate", "--distance", "1.5", "--heading", "120", "--mp4",
                            str(out), "--fps", "12"])
    assert r.exit_code == 0, r.output
    # the same run, independently: its duration decides the frame count
    res = simulate(x0=initial_pose(1.5, math.radians(120)), record=True)
    T = float(res.trajectory(0).t[-1])
    meta, frames = read_mp4(out)
    assert meta["codec"] == "h264" and meta["fps"] == pytest.approx(12.0)
    assert len(frames) == math.floor(T * 12 + 1e-9) + 1
    w, h = meta["size"]
    assert w == 960 and h % 16 == 0 and frames[0].shape == (h, w, 3)
    _differ(frames)


def test_fleet_mp4(tmp_path: Path) -> None:
    (tmp_path / "duo.toml").write_text(FLEET)
    out = tmp_path / "fleet.mp4"
    r = runner.invoke(app, ["fleet", str(tmp_path / "duo.toml"), "--quiet", "--no-compare",
                            "--out", str(tmp_path / "o"), "--no-animation", "--mp4", str(out),
                            "--fps", "8"])
    assert r.exit_code == 0, r.output
    ticks = pd.read_parquet(tmp_path / "o" / "duo_event_ticks.parquet")
    duration = float(ticks.t.max() - ticks.t.min())
    meta, frames = read_mp4(out)
    assert len(frames) == math.floor(duration * 8 + 1e-9) + 1
    assert meta["size"][0] == 960
    _differ(frames)

    # both missions end before the last frame: the robots are drawn green (done) then,
    # blue before (the legend's green arrow is in every frame)
    def green(f: np.ndarray) -> int:
        return int(np.sum((f[..., 0] < 90) & (f[..., 1] > 130) & (f[..., 2] < 90)))

    assert green(frames[-1]) > green(frames[0]) + 30


def test_fleet_mp4_speed(tmp_path: Path) -> None:
    # --speed K: K times faster than real time, so about K times fewer frames
    (tmp_path / "duo.toml").write_text(FLEET)
    out = tmp_path / "fast.mp4"
    r = runner.invoke(app, ["fleet", str(tmp_path / "duo.toml"), "--quiet", "--no-compare",
                            "--out", str(tmp_path / "o"), "--no-animation", "--mp4", str(out),
                            "--fps", "8", "--speed", "2.5"])
    assert r.exit_code == 0, r.output
    ticks = pd.read_parquet(tmp_path / "o" / "duo_event_ticks.parquet")
    duration = float(ticks.t.max() - ticks.t.min())
    meta, frames = read_mp4(out)
    assert meta["fps"] == pytest.approx(8.0)
    assert len(frames) == math.floor(duration * 8 / 2.5 + 1e-9) + 1
    assert frame_times(duration, 8.0, 2.5)[1] == pytest.approx(2.5 / 8)  # s per frame
    _differ(frames)


def test_a_message_flashes(tmp_path: Path) -> None:
    # one still robot, one message at t = 1 s: only the frame just after it has the ring
    t = np.linspace(0.0, 2.0, 11)
    poses = np.zeros((1, 11, 3))
    m = Motion(t=t, poses=poses, waypoints=(np.array([[1.0, 1.0]]),),
               sends=(np.array([1.0]),), title="flash")
    _, frames = read_mp4(write_mp4(m, tmp_path / "f.mp4", fps=5.0))
    assert len(frames) == 11
    orange = [int(np.sum((f[..., 0] > 200) & (f[..., 1] > 100) & (f[..., 1] < 170)
                         & (f[..., 2] < 80))) for f in frames]
    ring_frame = int(np.argmax(orange))
    assert ring_frame == 5  # t = 1.0 s
    others = [o for i, o in enumerate(orange) if i != ring_frame]
    # the legend's ring is in every frame; the flash adds a larger one
    assert orange[ring_frame] > max(others) + 100


def test_simulate_mp4_speed(tmp_path: Path) -> None:
    # --speed K on simulate too: K times faster than real time, about K times fewer frames
    out = tmp_path / "fast.mp4"
    r = runner.invoke(app, ["simulate", "--distance", "1.5", "--heading", "120", "--mp4",
                            str(out), "--fps", "12", "--speed", "3"])
    assert r.exit_code == 0, r.output
    res = simulate(x0=initial_pose(1.5, math.radians(120)), record=True)
    T = float(res.trajectory(0).t[-1])
    meta, frames = read_mp4(out)
    assert meta["fps"] == pytest.approx(12.0)
    assert len(frames) == math.floor(T * 12 / 3 + 1e-9) + 1
    for bad in ("0", "-1", "nan", "inf"):
        r = runner.invoke(app, ["simulate", "--mp4", str(tmp_path / "b.mp4"), "--speed", bad])
        assert r.exit_code == 2 and "--speed" in r.output, r.output
    r = runner.invoke(app, ["simulate", "--speed", "2"])  # nothing to play faster
    assert r.exit_code == 2 and "--speed only with --mp4" in r.output, r.output


@pytest.mark.parametrize("fps", ["0", "-2", "nan"])
def test_bad_fps_is_an_error(tmp_path: Path, fps: str) -> None:
    r = runner.invoke(app, ["simulate", "--mp4", str(tmp_path / "a.mp4"), "--fps", fps])
    assert r.exit_code == 2
    assert "--fps" in r.output and "(0, inf)" in r.output
    assert not (tmp_path / "a.mp4").exists()


def test_unwritable_path_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("")
    for bad, says in ((tmp_path / "file" / "a.mp4", "is not a folder"),
                      (tmp_path / "none" / "a.mp4", "does not exist"),
                      (tmp_path / "a.avi", "ending in .mp4")):
        r = runner.invoke(app, ["simulate", "--mp4", str(bad)])
        assert r.exit_code == 2 and "--mp4" in r.output and says in r.output, r.output
    r = runner.invoke(app, ["fleet", "warehouse20", "--mp4", str(tmp_path / "none" / "a.mp4")])
    assert r.exit_code == 2 and "does not exist" in r.output


def test_write_mp4_checks_its_arguments(tmp_path: Path) -> None:
    m = Motion(t=np.array([0.0, 1.0]), poses=np.zeros((1, 2, 3)),
               waypoints=(np.zeros((1, 2)),), sends=(np.zeros(0),))
    with pytest.raises(ValidationError, match="fps"):
        write_mp4(m, tmp_path / "a.mp4", fps=0.0)
    with pytest.raises(ValidationError, match=r"\.mp4"):
        write_mp4(m, tmp_path / "a.gif")
    assert list(tmp_path.iterdir()) == []  # nothing left behind
