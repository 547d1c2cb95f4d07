"""The fleet robustness study over the stages (issue "robustness", item 6 for fleets):
cell keys and exact recompute, resume after an interruption, the intervals against
scipy, agreement with the loss x delay study and with direct runs, bad input, the CLI,
the figure, a finding, and docs/robustness.md against its JSON."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest
import scipy.stats as ss
from scenarios import TINY
from typer.testing import CliRunner

from etnav import EventTriggered
from etnav.cli import app
from etnav.errors import ValidationError
from etnav.fleet.scenario import load_scenario
from etnav.study import fleet_stages_sweep as fs
from etnav.study import robustness as rb
from etnav.study.fleet_stages_sweep import FleetSweepSettings, fleet_stage_sweep

runner = CliRunner()



@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return load_scenario(p)


def small(**kw) -> FleetSweepSettings:
    base = {"triggers": ("scenario",), "observers": ("none", "ekf"), "losses": (0.0, 0.2),
            "noise_xy": (0.0, 0.05), "reps": 2, "seed": 3}
    return FleetSweepSettings(**{**base, **kw})


class Counter:
    """Wraps :func:`run_cell` and records which cells ran; raises after ``fail_after``."""

    def __init__(self, monkeypatch, fail_after: int | None = None) -> None:
        self.calls: list[tuple] = []
        self.real = fs.run_cell
        self.fail_after = fail_after
        monkeypatch.setattr(fs, "run_cell", self)

    def __call__(self, scenario, settings, label, trigger, observer, axes):
        if self.fail_after is not None and len(self.calls) >= self.fail_after:
            raise KeyboardInterrupt  # a Ctrl-C between two cells
        self.calls.append((label, tuple(map(str, axes.values()))))
        return self.real(scenario, settings, label, trigger, observer, axes)


# ------------------------------------------------------------------ keys and resume


def test_changing_one_setting_recomputes_exactly_the_affected_cells(tiny, tmp_path,
                                                                    monkeypatch):
    out = tmp_path / "cells.jsonl"
    s = small()
    c = Counter(monkeypatch)
    fleet_stage_sweep(tiny, s, out=out)
    assert len(c.calls) == 8  # 2 observers x 2 losses x 2 noise levels
    moved = dataclasses.replace(tiny, x0=tiny.x0 + np.array([0.0, 0.1, 0.0]))
    slower = dataclasses.replace(tiny, trigger=dataclasses.replace(tiny.trigger, alpha=0.6))
    cases = [
        (tiny, s, 0),                                            # nothing changed
        (dataclasses.replace(tiny, name="other"), s, 0),         # the name is no setting
        (tiny, s.replace(noise_xy=(0.0, 0.05, 0.1)), 4),         # one new noise level
        (tiny, s.replace(observers=("none", "ekf", "predictor")), 4),  # one new observer
        (tiny, s.replace(losses=(0.0, 0.2, 0.3)), 4),            # one new loss rate
        (tiny, s.replace(observers=("ekf",)), 0),                # fewer cells: all stored
        (tiny, s.replace(tau=(0.1,)), 8),                        # input delay everywhere
        (tiny, s.replace(p_drop=(0.0, 0.3)), 8),                 # p_drop 0 is stored
        (tiny, s.replace(mean_burst=2.0), 8),
        (tiny, s.replace(delays=(0.05,)), 8),
        (tiny, s.replace(seed=4), 8),
        (tiny, s.replace(reps=3), 8),
        (tiny, s.replace(confidence=0.9), 8),
        (moved, s, 8),                                           # the scenario's content
        (slower, s, 8),                                          # its trigger's alpha
    ]
    for sc, settings, expect in cases:
        c.calls.clear()
        df = fleet_stage_sweep(sc, settings, out=out)
        assert len(c.calls) == expect, (settings, expect, c.calls)
        assert len(df) == len(settings.cells(sc))
    # the 'p_drop = (0, 0.3)' case computed only the 0.3 half of its cells the first time
    c.calls.clear()
    fleet_stage_sweep(tiny, s.replace(p_drop=(0.0, 0.3, 0.5)), out=out)
    assert len(c.calls) == 8


def test_keys_are_distinct_per_cell_and_ignore_other_cells(tiny) -> None:
    s = small()
    keys = [fs.cell_key(tiny, s, *c[1:]) for c in s.cells(tiny)]
    assert len(set(keys)) == len(keys) == 8 and all(len(k) == 64 for k in keys)
    wider = s.replace(noise_xy=(0.0, 0.05, 0.1), observers=("ekf", "none"))
    by_cell = {(c[0], str(c[3])): fs.cell_key(tiny, wider, *c[1:]) for c in wider.cells(tiny)}
    for c, k in zip(s.cells(tiny), keys, strict=True):
        assert by_cell[(c[0], str(c[3]))] == k


def test_the_loss_x_delay_studys_keys_are_unchanged(tiny) -> None:
    # the keys of the older study do not mix with these: a stage-free cell keeps its key
    net = rb._network(tiny.network, 0.1, 0.0, 4.0)
    k = rb.cell_key(tiny, tiny.trigger, net, loss=0.1, delay=0.0, mean_burst=4.0)
    assert len(k) == 16
    ours = FleetSweepSettings(triggers=("scenario",), losses=(0.1,), reps=1)
    (_, trig, obs, axes), = ours.cells(tiny)
    assert fs.cell_key(tiny, ours, trig, obs, axes) != k


def test_an_interrupted_sweep_resumes_without_redoing_finished_cells(tiny, tmp_path,
                                                                     monkeypatch):
    out = tmp_path / "cells.jsonl"
    s = small()
    c = Counter(monkeypatch, fail_after=3)
    with pytest.raises(KeyboardInterrupt):
        fleet_stage_sweep(tiny, s, out=out)
    lines = out.read_text().splitlines()
    assert len(lines) == 3  # the finished cells were written as they came
    c.fail_after = None
    c.calls.clear()
    df = fleet_stage_sweep(tiny, s, out=out)
    assert len(c.calls) == 5 and out.read_text().splitlines()[:3] == lines
    done = {tuple(map(str, (r["method"], r["loss"], r["noise_xy"]))) for r in map(
        json.loads, lines)}
    assert not done & {(lab, ax[0], ax[2]) for lab, ax in c.calls}
    fresh = fleet_stage_sweep(tiny, s)  # the same numbers as an uninterrupted sweep
    cols = [m for m in fs.METRICS] + [f"{m}_lo" for m in fs.METRICS] + ["key"]
    pd.testing.assert_frame_equal(df[cols], fresh[cols])


# ------------------------------------------------------------------ numbers


def _by_hand(sc, seeds, **run):
    """The fleet summary's messages per robot per second, completion time and completed
    fraction of each seed, from the FleetResult's arrays."""
    out = []
    for seed in seeds:
        r = sc.run(seed=seed, **run)
        out.append((r.n_messages.sum() / np.nansum(r.T), np.nanmax(r.T),
                    r.completed.sum() / len(r)))
    return np.array(out)


def test_intervals_equal_scipys_t_interval_over_direct_runs(tiny) -> None:
    from etnav.stages import Actuator, Observer, Sensor

    s = FleetSweepSettings(triggers=("scenario",), observers=("ekf",), losses=(0.2,),
                           delays=(0.05,), noise_xy=(0.05,), tau=(0.1,), reps=6, seed=11)
    row = fleet_stage_sweep(tiny, s).iloc[0]
    assert (row["loss"], row["delay"], row["noise_xy"], row["tau"]) == (0.2, 0.05, 0.05, 0.1)
    net = rb._network(tiny.network, 0.2, 0.05, 4.0)
    vals = _by_hand(tiny, range(11, 17), network=net, sensor=Sensor(noise_xy=0.05),
                    actuator=Actuator(delay=0.1), observer=Observer("ekf"))
    for j, m in enumerate(("messages_per_robot_s", "time_s", "completed_fraction")):
        x = vals[:, j]
        np.testing.assert_allclose(row[f"{m}_values"], x, rtol=1e-12)
        assert row[m] == pytest.approx(x.mean(), rel=1e-12)
        if np.ptp(x) == 0:
            assert row[f"{m}_lo"] == row[f"{m}_hi"] == row[m]
            continue
        lo, hi = ss.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=ss.sem(x))
        assert (row[f"{m}_lo"], row[f"{m}_hi"]) == (pytest.approx(lo, rel=1e-10),
                                                    pytest.approx(hi, rel=1e-10))
        assert row[f"{m}_n"] == 6
    assert np.ptp(vals[:, 0]) > 0  # the seeds do differ: the interval has a width


def test_one_repetition_has_no_interval_and_equals_the_loss_x_delay_study(tiny) -> None:
    s = FleetSweepSettings(losses=(0.0, 0.2), delays=(0.05,), reps=1)
    ours = fleet_stage_sweep(tiny, s)
    old = rb.robustness_sweep(tiny, losses=(0.0, 0.2), delays=(0.05,))
    assert list(ours["method"]) == ["periodic/none"] * 2 + ["event/none"] * 2
    assert list(ours["trigger"]) == list(old["trigger"])
    for k in ("messages", "time_s", "messages_per_robot_s", "watchdog_stops"):
        np.testing.assert_array_equal(ours[k].to_numpy(float), old[k].to_numpy(float))
    assert ours["messages_lo"].isna().all() and (ours["messages_n"] == 1).all()


def test_axes_left_out_take_the_scenarios_values(tiny) -> None:
    from etnav.stages import Actuator, Observer, Sensor

    sc = dataclasses.replace(tiny, sensor=Sensor(noise_xy=0.03, bias=(0.01, 0.0, 0.0)),
                             actuator=Actuator(slip=0.9), observer=Observer("ekf", q_v=0.02))
    s = FleetSweepSettings(triggers=("scenario",), p_drop=(0.0, 0.2), reps=2)
    df = fleet_stage_sweep(sc, s)
    assert list(df["noise_xy"]) == [0.03] * 2 and list(df["observer"]) == ["ekf"] * 2
    assert df["slip"].iloc[0] == [0.9, 0.9] and df["loss"].isna().all()
    # the scenario's network, bias and q_v are kept: the cell is the scenario's own run
    direct = _by_hand(sc, [sc.seed, sc.seed + 1], sensor=dataclasses.replace(
        sc.sensor, p_drop=0.2))
    np.testing.assert_allclose(df["messages_per_robot_s_values"].iloc[1], direct[:, 0],
                               rtol=1e-12)
    np.testing.assert_allclose(df["messages_per_robot_s_values"].iloc[0],
                               _by_hand(sc, [sc.seed, sc.seed + 1])[:, 0], rtol=1e-12)


# ------------------------------------------------------------------ bad input


@pytest.mark.parametrize(("change", "field"), [
    ({"noise_xy": (-0.1,)}, "noise_xy[0]"),
    ({"noise_theta": (0.1, 0.1)}, "noise_theta[1]"),
    ({"p_drop": (1.5,)}, "p_drop[0]"),
    ({"tau": (0.0, -0.2)}, "tau[1]"),
    ({"disturbance": ((0.1, 0.2, 0.3),)}, "disturbance[0]"),
    ({"slip": (0.0,)}, "slip[0]"),
    ({"observers": ("kalman",)}, "observers[0]"),
    ({"observers": ()}, "observers"),
    ({"losses": (1.0,)}, "losses[0]"),
    ({"delays": (-0.01,)}, "delays[0]"),
    ({"losses": "0.1"}, "losses"),
    ({"mean_burst": 0.5}, "mean_burst"),
    ({"reps": 0}, "reps"),
    ({"reps": 2.0}, "reps"),
    ({"seed": -1}, "seed"),
    ({"seed": 2**53 - 1, "reps": 2}, "seed"),
    ({"confidence": 1.0}, "confidence"),
    ({"triggers": ()}, "triggers"),
    ({"triggers": ("event",)}, "triggers[0]"),
])
def test_bad_settings_name_field_value_and_range(change, field) -> None:
    with pytest.raises(ValidationError) as exc:
        FleetSweepSettings(**change)
    assert exc.value.field == field and exc.value.allowed
    assert exc.value.where == "FleetSweepSettings"
    assert field.split("[")[0] in str(exc.value)


def test_triggers_of_one_name_and_unknown_fields_are_errors(tiny) -> None:
    s = FleetSweepSettings(triggers=("scenario", EventTriggered(alpha=0.2)))
    with pytest.raises(ValidationError, match="distinct names"):
        fleet_stage_sweep(tiny, s)
    # a periodic scenario: its own trigger is the periodic baseline, run once
    per = dataclasses.replace(tiny, trigger=tiny.periodic())
    assert [c[0] for c in FleetSweepSettings().cells(per)] == ["periodic/none"]
    with pytest.raises(ValidationError, match="delay"):  # tau is the input delay here
        FleetSweepSettings().replace(delay=(0.1,))
    with pytest.raises(ValidationError, match="Scenario"):
        fleet_stage_sweep("warehouse20", FleetSweepSettings())  # type: ignore[arg-type]


# ------------------------------------------------------------------ CLI and figure


def _cli(*args):
    return runner.invoke(app, ["robustness", *map(str, args)])


def test_cli_fleet_stages_runs_writes_and_resumes(tmp_path) -> None:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    out = tmp_path / "rob"
    args = (p, "--noise-xy", "0,0.05", "--observer", "none,ekf", "--delay", "0.1",
            "--reps", "2", "--out", out, "--quiet", "--json")
    res = _cli(*args)
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout.strip().splitlines()[-1])
    assert len(rows) == 8  # 2 triggers x 2 observers x 2 noise levels
    assert {r["method"] for r in rows} == {"periodic/none", "periodic/ekf", "event/none",
                                           "event/ekf"}
    assert {r["tau"] for r in rows} == {0.1} and {r["reps"] for r in rows} == {2}
    jl = out / "tiny_robustness_stages.jsonl"
    lines = jl.read_text().splitlines()
    assert len(lines) == 8
    assert (out / "tiny_robustness_stages_noise_xy.png").stat().st_size > 0
    assert pd.read_parquet(out / "tiny_robustness_stages.parquet").shape[0] == 8
    run = json.loads((out / "tiny_robustness_stages_run.json").read_text())
    assert run["rerun"][:2] == ["etnav", "robustness"] and "--delay" in run["rerun"]
    assert not (out / "tiny_robustness.parquet").exists()  # not the loss x delay study's
    res2 = _cli(*args)
    assert jl.read_text().splitlines() == lines
    assert json.loads(res2.stdout.strip().splitlines()[-1]) == rows
    # the table form: a mean and an interval per cell
    res3 = _cli(*args[:-1])
    assert res3.exit_code == 0 and "event/ekf" in res3.stdout and "[" in res3.stdout


def test_cli_single_robot_tau_is_delay(tmp_path) -> None:
    common = ("--method", "efimov/event/none", "--distance", "2", "--heading", "60",
              "--reps", "1", "--quiet", "--json")
    a = _cli("--tau", "0,0.3", "--out", tmp_path / "a", *common)
    b = _cli("--delay", "0,0.3", "--out", tmp_path / "b", *common)
    assert a.exit_code == 0 and b.exit_code == 0, a.output + b.output
    ra, rb_ = (json.loads(r.stdout.strip().splitlines()[-1]) for r in (a, b))
    assert [r["key"] for r in ra] == [r["key"] for r in rb_] and len(ra) == 2
    assert [r["delay"] for r in ra] == [0.0, 0.3]


@pytest.mark.parametrize(("args", "needle"), [
    (["S", "--delay", "-1"], "--delay[0] = -1.0 is not allowed"),
    (["S", "--observer", "kalman"], "--observer[0] = 'kalman' is not allowed"),
    (["S", "--p-drop", "0,1.5"], "--p-drop[1] = 1.5"),
    (["S", "--noise-xy", "0", "--loss", "1"], "--loss[0] = 1.0"),
    (["S", "--noise-xy", "0", "--net-delay", "-1"], "--net-delay[0] = -1.0"),
    (["S", "--reps", "0"], "--reps = 0"),
    (["S", "--noise-xy", "a"], "--noise-xy = 'a'"),
    (["S", "--method", "efimov/event/ekf"], "--method is not allowed with a SCENARIO"),
    (["--observer", "ekf"], "part of --method"),
    (["--delay", "-0.5"], "--delay[0] = -0.5"),
    (["--net-delay", "0.1", "--single"], "--net-delay"),
    (["--loss", "0.1", "--single"], "--loss"),
])
def test_cli_bad_input_is_one_line_naming_the_option(tmp_path, args, needle) -> None:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    args = [str(p) if a == "S" else a for a in args]
    res = _cli(*args, "--out", tmp_path / "o", "--quiet")
    assert res.exit_code == 2, res.output
    err = res.stderr.strip()
    assert err.startswith("error: ") and needle in err and len(err.splitlines()) == 1, err


def test_figure_has_a_line_and_band_per_method_and_units(tiny) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    from etnav.plots.robustness import FLEET_AXIS_LABELS, plot_fleet_stage_sweep

    df = fleet_stage_sweep(tiny, small(losses=(0.0,), tau=(0.0, 0.2)))
    fig = plot_fleet_stage_sweep(df, "tau")
    try:
        axes = fig.axes
        assert len(axes) == 3
        for ax in axes:
            assert [ln.get_label() for ln in ax.get_lines()] == ["event/none", "event/ekf"]
            assert sum(isinstance(c, PolyCollection) for c in ax.collections) == 2
            assert ax.get_xlabel() == FLEET_AXIS_LABELS["tau"] == "input delay tau (s)"
        assert "(s)" in axes[1].get_ylabel() and "(1/s)" in axes[2].get_ylabel()
        assert "noise_xy = 0.0" in fig._suptitle.get_text()  # the fixed other axis
        x, _ = axes[2].get_lines()[0].get_data()
        assert list(x) == [0.0, 0.2]
    finally:
        plt.close(fig)
    with pytest.raises(ValidationError, match="loss"):
        plot_fleet_stage_sweep(fleet_stage_sweep(tiny, small(losses=None)), "loss")


# ------------------------------------------------------------------ a finding


def test_noise_makes_the_event_trigger_send_more_in_a_fleet() -> None:
    """warehouse20_open (20 robots, its lossy network): position noise raises the event
    trigger's messages in every repetition against the noise-free run on the same seeds,
    and leaves the periodic controller's rate per robot-second unchanged to within a
    few per cent."""
    sc = load_scenario("warehouse20_open")
    s = FleetSweepSettings(noise_xy=(0.0, 0.1), reps=3)
    df = fleet_stage_sweep(sc, s).set_index(["method", "noise_xy"])
    for m in ("messages", "updates"):
        clean, noisy = (np.array(df.loc[("event/none", v), f"{m}_values"]) for v in (0.0, 0.1))
        assert (noisy > clean).all(), m
        # repetition r of both cells runs on seed + r: a paired test (the cells' own
        # unpaired 95 % intervals at 3 repetitions are too wide to be the check)
        assert ss.ttest_rel(noisy, clean, alternative="greater").pvalue < 0.05, m
    per = [df.loc[("periodic/none", v), "messages_per_robot_s"] for v in (0.0, 0.1)]
    assert per[1] == pytest.approx(per[0], rel=0.05)
    assert not math.isnan(df.loc[("event/none", 0.1), "time_s_lo"])


# ------------------------------------------------------------------ the docs page


def _script():
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("robustness_fleet",
                                                  root / "scripts" / "robustness_fleet.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod, root


def test_page_table_is_the_json_table() -> None:
    mod, root = _script()
    data = json.loads((root / "docs" / "robustness_fleet.json").read_text())
    rows = mod.markdown_table(data)
    assert rows == data["table"] and len(rows) == 2 + 4 + 8 + 5
    page = (root / "docs" / "robustness.md").read_text().splitlines()
    start = page.index(rows[0])
    assert page[start:start + len(rows)] == rows


def test_json_cells_equal_a_fresh_run_of_the_noise_study() -> None:
    mod, root = _script()
    data = json.loads((root / "docs" / "robustness_fleet.json").read_text())
    assert data["reps"] == mod.REPS and data["scenario"] == mod.SCENARIO
    spec = mod.STUDIES["noise"]["settings"]
    assert data["studies"]["noise"]["settings"] == {k: list(v) for k, v in spec.items()}
    sc = load_scenario(mod.SCENARIO)
    # the event trigger without a filter at two of the noise levels (16 fleet runs)
    s = FleetSweepSettings(triggers=("scenario",), observers=("none",),
                           noise_xy=(0.0, 0.1), reps=mod.REPS)
    fresh = {r["noise_xy"]: r for r in fleet_stage_sweep(sc, s).to_dict("records")}
    for level, r in fresh.items():
        cell = mod.cell(data, "noise", "event/none", noise_xy=level)
        for m in mod.KEEP:
            assert cell[m] == round(r[m], 6), m
            assert cell[f"{m}_ci"] == [round(r[f"{m}_lo"], 6), round(r[f"{m}_hi"], 6)], m
