"""Structural checks of the figures (etnav.plots): small multiples have one axes per
panel, legends draw lines as the plot does, colours read on white (WCAG contrast),
axis labels write units as ``(unit)``, the heading panel follows the dense trajectory,
the fleet animation draws heading arrows, follows ``speed`` and writes a real MP4
through imageio-ffmpeg's ffmpeg."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.quiver import Quiver
from matplotlib.text import Annotation
from PIL import Image
from typer.testing import CliRunner

import etnav
from etnav.cli import app
from etnav.fleet.result import TickFlag
from etnav.fleet.scenario import load_scenario
from etnav.plots import compare as cmp_plots
from etnav.plots import fleet as fleet_plots
from etnav.plots import paper
from etnav.plots.animate import _scene, frame_times, motion_of_fleet
from etnav.plots.run import plot_run
from etnav.plots.style import MIN_CONTRAST, PALETTE, contrast_on_white

runner = CliRunner()

#: a unit in square brackets: the figures write ``(m)``, ``(s)``...
BRACKET_UNIT = re.compile(r"\[(m|s|deg|Hz|rad|m/s|rad/s|m²|1/s)\]")

DUO = """name = "duo"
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


def _labels(fig) -> list[str]:
    return [s for ax in fig.axes for s in (ax.get_xlabel(), ax.get_ylabel())]


def _units_ok(fig) -> None:
    for s in _labels(fig):
        assert not BRACKET_UNIT.search(s), s


def test_palette_reads_on_white() -> None:
    # independent reference values of the WCAG formula: black 21, white 1, #777 4.48
    assert contrast_on_white("#000000") == pytest.approx(21.0)
    assert contrast_on_white("#ffffff") == pytest.approx(1.0)
    assert contrast_on_white("#777777") == pytest.approx(4.48, abs=0.01)
    assert contrast_on_white("#ffff00") < MIN_CONTRAST  # yellow: what the fix removes
    assert all(contrast_on_white(c) >= MIN_CONTRAST for c in PALETTE)


# -- etnav compare ------------------------------------------------------------------------

def _compare_tables() -> tuple[pd.DataFrame, pd.DataFrame]:
    rng = np.random.default_rng(3)
    rows, tuned = [], []
    for pr in ("speed", "distance"):
        for lw in ("efimov", "aicardi", "move-to-point"):
            for tr in ("periodic", "event", "event-hold"):
                tf = rng.uniform(0.5, 4.5, 30)
                if tr == "periodic":
                    tf[:8] = 10.2  # the 10 Hz grid point
                score = -1.0 + 0.1 * np.log(tf) + rng.normal(0, 0.05, tf.size)
                for k in range(tf.size):
                    rows.append({"priority": pr, "d": 2.0, "law": lw, "trigger": tr,
                                 "law_point": k, "trigger_point": 0,
                                 "motion_score": score[k], "tf": tf[k], "converged": 1.0})
                tuned.append({"priority": pr, "d": 2.0, "law": lw, "trigger": tr,
                              "motion_score": float(score.max()), "tf": float(tf[1 + 8])})
    par = pd.DataFrame(rows)
    par["pareto"] = False
    for _, g in par.groupby(["priority", "d"]):
        from etnav.study.score import pareto_front
        par.loc[g.index, "pareto"] = pareto_front(g.motion_score.to_numpy(), g.tf.to_numpy())
    return par, pd.DataFrame(tuned)


def test_compare_pareto_small_multiples() -> None:
    par, tuned = _compare_tables()
    fig = cmp_plots.pareto_figure(par, tuned)
    FigureCanvasAgg(fig).draw()
    assert len(fig.axes) == 2 * 3  # (priority, d) rows x triggers
    assert [ax.get_title() for ax in fig.axes[:3]] == ["periodic", "event", "event-hold"]
    xmax = fig.axes[0].get_xlim()[1]
    assert all(ax.get_xlim() == fig.axes[0].get_xlim() for ax in fig.axes)  # shared
    assert tuned.tf.max() < xmax < 10.0  # the 10 Hz points do not stretch the axis ...
    notes = [t.get_text() for t in fig.axes[0].texts if "beyond" in t.get_text()]
    row = par[(par.priority == "speed") & (par.trigger == "periodic")]
    n_beyond = int((row.tf > xmax).sum())
    assert n_beyond >= 3 * 8  # ... they are counted
    assert notes and notes[0].startswith(f"{n_beyond} points beyond")
    rend = fig.canvas.get_renderer()
    for ax in fig.axes:  # each tuned choice is labelled with its law, labels apart
        labels = [t for t in ax.texts if isinstance(t, Annotation)]
        assert sorted(t.get_text() for t in labels) == ["aicardi", "efimov", "move-to-point"]
        boxes = [t.get_window_extent(rend) for t in labels]
        assert not any(boxes[i].overlaps(boxes[j]) for i in range(3) for j in range(i + 1, 3))
        for coll in ax.collections:  # grid points faint, tuned choices opaque
            if len(coll.get_offsets()) > 3:
                assert coll.get_alpha() is not None and coll.get_alpha() <= 0.2
        for ln in ax.lines:
            assert contrast_on_white(ln.get_color()) >= MIN_CONTRAST
    legend = fig.legends[0].get_window_extent(rend)
    assert legend.y1 < min(ax.get_window_extent(rend).y0 for ax in fig.axes)  # below
    _units_ok(fig)
    assert "(Hz)" in fig.axes[-1].get_xlabel()


def test_compare_trajectories_small_multiples() -> None:
    th0 = math.radians(135)
    X = np.column_stack([np.linspace(-2, 0, 50), np.zeros(50), np.full(50, th0)])
    paths = {f"d = 2 m, heading {h}°": {(lw, tr): X for lw in ("efimov", "aicardi")
                                         for tr in ("periodic", "event", "self")}
             for h in (45, 135)}
    fig = cmp_plots.trajectory_figure(paths, priority="speed")
    FigureCanvasAgg(fig).draw()
    assert len(fig.axes) == 2 * 2  # conditions x laws
    for ax in fig.axes:
        assert len(ax.lines) == 3 + 1  # one per trigger, the waypoint
        arrows = [t for t in ax.texts if isinstance(t, Annotation) and t.arrow_patch]
        assert len(arrows) == 1  # the start pose
        (x0, y0), (x1, y1) = arrows[0].xyann, arrows[0].xy
        assert (x0, y0) == pytest.approx((-2.0, 0.0))
        assert math.atan2(y1 - y0, x1 - x0) == pytest.approx(th0)
    title = fig._suptitle.get_text()
    assert "'speed' priority" in title and "first" in title  # what "first" means
    _units_ok(fig)


# -- reproduce's Pareto ---------------------------------------------------------------------

def test_reproduce_pareto_few_labels_and_caption() -> None:
    rows = []
    for pr in ("speed", "distance"):
        tfs = np.linspace(1.5, 4.9, 25)
        for i, tf in enumerate(tfs):
            rows.append({"d": 2.0, "priority": pr, "alpha": round(0.1 * (i % 10 + 1), 1),
                         "gamma": float(i + 1), "motion_score": -3.0 + 0.1 * i, "tf": tf,
                         "converged": 1.0, "pareto": True, "chosen": i == len(tfs) - 1})
    fig = paper.pareto_figure(pd.DataFrame(rows), rate_hz=5.0)
    for ax in fig.axes:
        front = [t for t in ax.texts if not t.get_text().startswith("chosen")]
        assert 1 <= len(front) <= paper.LABELS  # a few, not 24 piled up
    caption = " ".join(t.get_text() for t in fig.texts)
    assert f"{100 * 4.9 / 5.0:.0f} % of the ticks" in caption  # 98 %: almost every tick
    assert "almost every tick" in caption


# -- fleet -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def warehouse():
    return load_scenario("warehouse20").run(record=True)


@pytest.fixture(scope="module")
def duo(tmp_path_factory):
    p = tmp_path_factory.mktemp("duo") / "duo.toml"
    p.write_text(DUO)
    return load_scenario(p).run(record=True)


def test_fleet_paths_watchdog_small_and_counted(warehouse) -> None:
    fig = fleet_plots.plot_paths(warehouse)
    n = int(np.count_nonzero(warehouse.flags & TickFlag.WATCHDOG))
    assert n > 0  # the scenario has watchdog stops to draw
    crosses = [ln for ln in fig.axes[0].lines if ln.get_marker() == "x" and len(ln.get_xdata())]
    assert len(crosses) == 1 and len(crosses[0].get_xdata()) == n
    start = next(ln for ln in fig.axes[0].lines if ln.get_marker() == "^")
    assert crosses[0].get_markersize() < start.get_markersize()
    assert crosses[0].get_alpha() <= 0.5
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert f"watchdog stop (ticks: {n})" in texts
    _units_ok(fig)
    _units_ok(fleet_plots.plot_channel(warehouse))


def _robustness_df() -> pd.DataFrame:
    rows = []
    for trig in ("periodic", "event"):
        for d in (0.0, 0.05, 0.1, 0.2):
            for loss in (0.0, 0.1, 0.2):
                rows.append({"trigger": trig, "delay": d, "loss": loss, "time_s": 40 + loss,
                             "messages_per_robot_s": 5.0 if trig == "periodic" else 2.0,
                             "completed": 20, "robots": 20})
    return pd.DataFrame(rows)


def test_fleet_robustness_legend_matches_lines_and_colours_read() -> None:
    fig = fleet_plots.plot_robustness(_robustness_df())
    ax = fig.axes[1]
    styles = {ln.get_linestyle() for ln in ax.lines}
    assert styles == {"--", "-"}
    lg = fig.legends[0]
    by_text = {t.get_text(): h for t, h in zip(lg.get_texts(), lg.legend_handles, strict=True)}
    # the trigger key draws each trigger as its lines are drawn
    for trig, style in fleet_plots.TRIGGER_STYLES.items():
        assert by_text[trig].get_linestyle() == style
    for a in fig.axes:
        for ln in a.lines:
            assert contrast_on_white(ln.get_color()) >= MIN_CONTRAST, ln.get_color()
    _units_ok(fig)


# -- one run -------------------------------------------------------------------------------

def test_run_heading_panel_is_dense_and_units_in_parentheses() -> None:
    x0 = etnav.initial_pose(2.0, np.deg2rad(120))
    gains = etnav.Gains(k1=5.0, k2=3.0, eta=0.85)
    res = etnav.simulate(x0, gains=gains, trigger=etnav.EventTriggered(alpha=0.5), record=True)
    traj = res.trajectory(0)
    fig = plot_run(traj, gains=gains, dt=0.01)
    line = fig.axes[1].lines[0]
    t_dense, X_dense = traj.dense(0.01)
    assert len(line.get_xdata()) == len(t_dense) > 3 * len(traj.t)  # not the ticks only
    e = np.rad2deg(etnav.laws.efimov_math.heading_error(X_dense))
    assert np.allclose(line.get_ydata(), e)
    _units_ok(fig)
    assert fig.axes[1].get_ylabel().endswith("(deg)") and fig.axes[1].get_xlabel() == "t (s)"


def test_run_with_an_actuator_stage_draws_its_tick_states() -> None:
    # no exact arcs where the robot did not apply the held command (slip): the ticks
    from etnav.stages import Actuator

    x0 = etnav.initial_pose(2.0, np.deg2rad(60))
    res = etnav.simulate(x0, trigger=etnav.EventTriggered(alpha=0.5), record=True,
                         actuator=Actuator(slip=(0.8, 1.0)))
    traj = res.trajectory(0)
    assert not traj.applies_U
    fig = plot_run(traj)
    assert len(fig.axes[1].lines[0].get_xdata()) == len(traj.t)


# -- the fleet animation ---------------------------------------------------------------------

def test_animation_has_heading_arrows(duo) -> None:
    _, ax, art = _scene(motion_of_fleet(duo), 640)
    assert isinstance(art["quiv"], Quiver) and art["quiv"] in ax.get_children()
    assert art["quiv"].N == len(duo)  # one arrow per robot


@pytest.mark.parametrize("speed", [1.0, 4.0])
def test_animation_follows_speed_and_writes_mp4(duo, tmp_path: Path, monkeypatch,
                                                speed: float) -> None:
    monkeypatch.setenv("PATH", "")  # no system ffmpeg: imageio-ffmpeg's own binary
    files = fleet_plots.animate(duo, tmp_path / "duo.gif", fps=10, speed=speed)
    assert [f.name for f in files] == ["duo.mp4", "duo.gif"]
    duration = float(duo.times[-1] - duo.times[0])
    with Image.open(tmp_path / "duo.gif") as im:
        assert im.n_frames == len(frame_times(duration, 10.0, speed))
        assert im.n_frames == math.floor(duration * 10 / speed + 1e-9) + 1
        assert im.size[0] == 640
    head = (tmp_path / "duo.mp4").read_bytes()[:12]
    assert head[4:8] == b"ftyp"  # an ISO base media (MP4) file


@pytest.mark.parametrize("bad", ["0", "-1", "inf", "nan"])
def test_speed_is_validated(tmp_path: Path, bad: str) -> None:
    r = runner.invoke(app, ["fleet", "warehouse20", "--mp4", str(tmp_path / "a.mp4"),
                            "--speed", bad])
    assert r.exit_code == 2, r.output
    assert "--speed" in r.output
    assert not (tmp_path / "a.mp4").exists()
