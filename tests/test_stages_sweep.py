"""The single-robot robustness study (issue 11, item 6): cell keys, resume, intervals,
agreement with a direct simulate() call, validation, TOML, CLI and figure."""

from __future__ import annotations

import json
import math
import statistics

import numpy as np
import pandas as pd
import pytest
import scipy.stats as ss
from typer.testing import CliRunner

import etnav
from etnav.cli import app
from etnav.errors import ConfigError, ValidationError
from etnav.stages import Actuator, Sensor
from etnav.study import stages_sweep as sw
from etnav.study.stages_sweep import Method, StageSweepSettings

runner = CliRunner()


def small(**kw) -> StageSweepSettings:
    base = {"methods": ("efimov/event/none", "efimov/event/ekf"), "noise_xy": (0.0, 0.05),
            "distances": (0.5,), "headings_deg": (30.0, 120.0), "reps": 3, "seed": 4}
    return StageSweepSettings(**{**base, **kw})


class Counter:
    """Wraps :func:`run_cell` and records which cells ran."""

    def __init__(self, monkeypatch, fail_after: int | None = None) -> None:
        self.calls: list[tuple[str, tuple, float]] = []
        self.real = sw.run_cell
        self.fail_after = fail_after
        monkeypatch.setattr(sw, "run_cell", self)

    def __call__(self, settings, method, stages, d):
        if self.fail_after is not None and len(self.calls) >= self.fail_after:
            raise KeyboardInterrupt  # a Ctrl-C between two cells
        self.calls.append((method.label, tuple(map(str, stages.values())), d))
        return self.real(settings, method, stages, d)


# ------------------------------------------------------------------ keys and resume


def test_changing_a_setting_recomputes_exactly_the_affected_cells(tmp_path, monkeypatch):
    out = tmp_path / "cells.jsonl"
    s = small()
    c = Counter(monkeypatch)
    sw.stage_sweep(s, out=out)
    assert len(c.calls) == 4  # 2 methods x 2 noise levels x 1 distance
    cases = [
        (s, 0),                                                   # nothing changed
        (s.replace(noise_xy=(0.0, 0.05, 0.1)), 2),                # one new noise level
        (s.replace(distances=(0.5, 2.0)), 4),                     # a new distance
        (s.replace(methods=(Method("efimov", "event", "none"),    # one method's alpha
                            Method("efimov", "event", "ekf", trigger_params={"alpha": 0.5}))), 2),
        (s.replace(methods=("efimov/event/none",                  # one observer's q_v
                            Method("efimov", "event", "ekf", observer_params={"q_v": 0.01}))), 2),
        (s.replace(methods=("efimov/event/none", "efimov/event/ekf", "efimov/periodic/none")), 2),
        (s.replace(seed=5), 4), (s.replace(reps=4), 4), (s.replace(headings_deg=(30.0, 121.0)), 4),
        (s.replace(eps=0.11), 4), (s.replace(u2max=1.6), 4), (s.replace(confidence=0.9), 4),
        (s.replace(delay=(0.2,)), 4), (s.replace(p_drop=(0.1,)), 4),
        (s.replace(disturbance=((0.0, 0.01),)), 4), (s.replace(slip=(0.95,)), 4),
        (s.replace(noise_theta=(0.01,)), 4),
    ]
    for j, (settings, expected) in enumerate(cases):
        before = len(c.calls)
        sw.stage_sweep(settings, out=out)
        assert len(c.calls) - before == expected, j
        sw.stage_sweep(settings, out=out)  # and then all of them are stored
        assert len(c.calls) - before == expected, j
    # the key covers the etnav version and the row format too
    m, st, d = s.cells()[0]
    k = sw.cell_key(s, m, st, d)
    monkeypatch.setattr(sw, "__version__", "0.0.0-other")
    assert sw.cell_key(s, m, st, d) != k
    monkeypatch.undo()
    monkeypatch.setattr(sw, "ROW_FORMAT", sw.ROW_FORMAT + 1)
    assert sw.cell_key(s, m, st, d) != k


def test_keys_are_full_sha256_and_distinct_per_cell() -> None:
    s = small(noise_xy=(0.0, 0.01, 0.05), distances=(0.5, 2.0, 5.0))
    keys = [sw.cell_key(s, *c) for c in s.cells()]
    assert len(set(keys)) == len(keys) == 2 * 3 * 3
    assert all(len(k) == 64 and int(k, 16) >= 0 for k in keys)
    # equal settings built another way (a list, a scalar slip) give equal keys
    same = StageSweepSettings(**{**{f: getattr(s, f) for f in ("noise_xy", "distances",
                                                               "headings_deg", "reps", "seed")},
                                 "methods": [Method.parse("efimov/event/none"),
                                             "efimov/event/ekf"], "slip": [1.0]})
    assert [sw.cell_key(same, *c) for c in same.cells()] == keys


def test_an_interrupted_run_resumes_without_redoing_finished_cells(tmp_path, monkeypatch):
    s = small(noise_xy=(0.0, 0.02, 0.05))
    reference = sw.stage_sweep(s)  # no file
    out = tmp_path / "cells.jsonl"
    c = Counter(monkeypatch, fail_after=4)
    with pytest.raises(KeyboardInterrupt):
        sw.stage_sweep(s, out=out)
    assert len(out.read_text().splitlines()) == 4
    c.fail_after = None
    done_first = list(c.calls)
    df = sw.stage_sweep(s, out=out)
    assert len(c.calls) - len(done_first) == 2  # only the two cells not yet written
    assert not set(c.calls[4:]) & set(done_first)
    pd.testing.assert_frame_equal(df, reference)
    # a torn last line (a kill during the write) is dropped and its cell recomputed
    text = out.read_text()
    out.write_text(text[:-30])
    with pytest.warns(UserWarning, match="incomplete"):
        again = sw.stage_sweep(s, out=out)
    assert len(c.calls) - len(done_first) == 3
    assert out.read_text() == text
    pd.testing.assert_frame_equal(again, reference)


# ------------------------------------------------------------------ the numbers


def _reference_cell(s: StageSweepSettings, method: str, sensor: Sensor, actuator: Actuator):
    """The cell's numbers from a direct simulate() call and plain Python statistics."""
    law, trig, obs = Method.parse(method).build()
    H = len(s.headings_deg)
    x0 = np.array([etnav.initial_pose(s.distances[0], math.radians(h))
                   for _ in range(s.reps) for h in s.headings_deg])
    r = etnav.simulate(x0, controller=law, trigger=trig, sensor=sensor, actuator=actuator,
                       observer=obs, seed=s.seed, throw=False)
    out = {}
    for name, col in (("converged", None), ("T", r.T), ("m_s", r.m_s), ("m_d", r.m_d),
                      ("m_h", r.m_h), ("messages_per_s", r.tf)):
        per_rep = []
        for rep in range(s.reps):
            idx = range(rep * H, (rep + 1) * H)
            if col is None:
                per_rep.append(sum(bool(r.converged[i]) for i in idx) / H)
            else:
                vals = [float(col[i]) for i in idx if r.converged[i]]
                if vals:
                    per_rep.append(statistics.fmean(vals))
        m = statistics.fmean(per_rep)
        sd = statistics.stdev(per_rep)
        lo, hi = (m, m) if sd == 0.0 else ss.t.interval(
            s.confidence, len(per_rep) - 1, loc=m, scale=sd / math.sqrt(len(per_rep)))
        out[name] = (m, lo, hi)
    return out


def test_a_cell_equals_a_direct_simulate_call_with_the_same_seed() -> None:
    s = small(methods=("efimov/event/ekf",), noise_xy=(0.05,), noise_theta=(0.02,),
              p_drop=(0.1,), delay=(0.3,), disturbance=((0.02, 0.05),), slip=(0.95,), reps=4)
    row = sw.stage_sweep(s).iloc[0]
    ref = _reference_cell(s, "efimov/event/ekf", Sensor(0.05, 0.02, p_drop=0.1),
                          Actuator(disturbance=(0.02, 0.05), slip=0.95, delay=0.3))
    for name, (m, lo, hi) in ref.items():
        assert row[name] == pytest.approx(m, rel=1e-12, abs=1e-15), name
        assert row[f"{name}_lo"] == pytest.approx(lo, rel=1e-9, abs=1e-12), name
        assert row[f"{name}_hi"] == pytest.approx(hi, rel=1e-9, abs=1e-12), name
    assert row["runs"] == 8 and row["n_converged"] == round(ref["converged"][0] * 8)
    assert ref["messages_per_s"][1] < ref["messages_per_s"][2]  # the cell was not trivial


def test_intervals_contain_the_mean_and_shrink_with_more_repetitions() -> None:
    s = small(methods=("efimov/event/none",), noise_xy=(0.05,), headings_deg=(50.0, 130.0))
    widths = {}
    for reps in (4, 32):
        row = sw.stage_sweep(s.replace(reps=reps)).iloc[0]
        for m in sw.METRICS:
            assert row[f"{m}_lo"] <= row[m] <= row[f"{m}_hi"], (reps, m)
        widths[reps] = {m: row[f"{m}_hi"] - row[f"{m}_lo"] for m in ("T", "m_d", "m_h",
                                                                     "messages_per_s")}
    for m, w in widths[32].items():
        assert 0.0 < w < widths[4][m], m
    # noise-free: every repetition is the same run, the interval has zero width
    row = sw.stage_sweep(s.replace(noise_xy=(0.0,))).iloc[0]
    assert row["T_hi"] - row["T_lo"] == pytest.approx(0.0, abs=1e-12)


def test_one_repetition_gives_a_mean_without_an_interval() -> None:
    row = sw.stage_sweep(small(methods=("efimov/periodic/none",), reps=1)).iloc[0]
    assert np.isfinite(row["T"]) and np.isnan(row["T_lo"]) and row["T_n"] == 1


# ------------------------------------------------------------------ validation and TOML


@pytest.mark.parametrize(("change", "field"), [
    ({"noise_xy": (0.0, -0.1)}, "noise_xy[1]"), ({"noise_theta": ()}, "noise_theta"),
    ({"p_drop": (1.0,)}, "p_drop[0]"), ({"delay": ("a",)}, "delay[0]"),
    ({"disturbance": ((0.1, -1.0),)}, "disturbance[0]"), ({"slip": (0.0,)}, "slip[0]"),
    ({"noise_xy": (0.1, 0.1)}, "noise_xy[1]"), ({"distances": (0.0,)}, "distances"),
    ({"headings_deg": (190.0,)}, "headings_deg"), ({"reps": 0}, "reps"),
    ({"reps": 2.5}, "reps"), ({"seed": -1}, "seed"), ({"confidence": 1.0}, "confidence"),
    ({"eps": 0.0}, "eps"), ({"methods": ()}, "methods"), ({"methods": ("efimov/event",)}, "method"),
    ({"methods": ("nolaw/event/none",)}, "controller"),
    ({"methods": ("efimov/continuous/none",)}, "trigger"),
    ({"methods": ("efimov/event/kalman",)}, "observer"),
    ({"methods": ("efimov/event/none", "efimov/event/none")}, "methods"),
    ({"noise_xy": 0.1}, "noise_xy"),
])
def test_bad_settings_name_the_field(change, field) -> None:
    with pytest.raises(ValidationError) as err:
        small(**change)
    assert err.value.field.startswith(field), (err.value.field, field)


def test_bad_method_parameters_name_the_field() -> None:
    with pytest.raises(ValidationError, match="alpha"):
        Method("efimov", "event", "none", trigger_params={"alpha": 2.0})
    with pytest.raises(ValidationError, match="q_v"):
        Method("efimov", "event", "ekf", observer_params={"q_v": -1.0})
    with pytest.raises(ValidationError):
        Method("efimov", "event", "ekf", observer_params={"r": 1.0})


def test_settings_round_trip_through_toml(tmp_path) -> None:
    s = small(methods=(Method("efimov", "event", "ekf", {"k1": 3.0}, {"alpha": 0.5},
                              {"q_v": 0.02}), "efimov/periodic/predictor"),
              disturbance=(0.0, (0.01, 0.1)), slip=(1.0, 0.9), delay=(0.0, 0.1 + 0.2),
              confidence=0.9)
    p = tmp_path / "s.toml"
    s.to_toml(p)
    back = StageSweepSettings.from_toml(p)
    assert back == s
    assert [sw.cell_key(back, *c) for c in back.cells()] == [sw.cell_key(s, *c)
                                                               for c in s.cells()]
    p.write_text(p.read_text() + "\n[extra]\nx = 1\n")
    with pytest.raises(ConfigError, match=r"\[extra\]"):
        StageSweepSettings.from_toml(p)
    p.write_text("[axes]\nnoise_xy = [-1.0]\n")
    with pytest.raises(ConfigError, match=r"noise_xy\[0\]") as err:
        StageSweepSettings.from_toml(p)
    assert str(p) in str(err.value)
    p.write_text("[axes]\nnoise = [0.1]\n")
    with pytest.raises(ConfigError, match=r"\[axes\]\.noise"):
        StageSweepSettings.from_toml(p)


# ------------------------------------------------------------------ CLI and figure


def test_cli_runs_resumes_and_names_bad_options(tmp_path) -> None:
    out = tmp_path / "r"
    args = ["robustness", "--noise-xy", "0,0.05", "--delay", "0,0.3", "--method",
            "efimov/event/ekf", "--method", "efimov/periodic/none", "--reps", "2",
            "--distance", "0.5", "--heading", "60", "--seed", "3", "--out", str(out),
            "--json", "--quiet"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert len(rows) == 2 * 2 * 2
    assert {r["method"] for r in rows} == {"efimov/event/ekf", "efimov/periodic/none"}
    for name in ("single_robustness.jsonl", "single_robustness.parquet", "settings.toml",
                 "single_robustness_noise_xy.png", "single_robustness_delay.png"):
        assert (out / name).is_file(), name
    lines = (out / "single_robustness.jsonl").read_text()
    again = runner.invoke(app, ["robustness", "--settings", str(out / "settings.toml"),
                                "--out", str(out), "--json", "--quiet"])
    assert again.exit_code == 0, again.output
    assert json.loads(again.stdout) == rows  # the same settings from the file
    assert (out / "single_robustness.jsonl").read_text() == lines  # nothing recomputed
    assert again.stderr == ""  # no progress bar: stderr is not a terminal here
    # an option overrides the file's value; only the new cells run
    more = runner.invoke(app, ["robustness", "--settings", str(out / "settings.toml"),
                               "--noise-xy", "0,0.05,0.1", "--out", str(out), "--json",
                               "--quiet"])
    assert more.exit_code == 0, more.output
    assert len(json.loads(more.stdout)) == 2 * 3 * 2
    assert len((out / "single_robustness.jsonl").read_text().splitlines()) == 8 + 4
    assert StageSweepSettings.from_toml(out / "settings.toml").noise_xy == (0.0, 0.05, 0.1)
    assert pd.read_parquet(out / "single_robustness.parquet")["slip"].iloc[0].tolist() == [1, 1]
    for bad, words in ((["--noise-xy", "0,-0.1"], "--noise-xy[1] = -0.1"),
                       (["--p-drop", "1.5"], "--p-drop[0] = 1.5"),
                       (["--slip", "1,2,3"], "--slip = '1,2,3'"),
                       (["--reps", "0"], "--reps = 0"),
                       (["--method", "efimov/event/kalman"], "--method = 'efimov/event/kalman'"),
                       (["--single", "--loss", "0.1"], "--loss")):
        res = runner.invoke(app, ["robustness", *bad, "--out", str(tmp_path / "x")])
        assert res.exit_code == 2, bad
        assert res.stderr.startswith("error: ") and words in res.stderr, res.stderr
    # (the stage axes apply to a scenario too since the fleet study over the stages;
    # --method stays the single-robot study's)
    res = runner.invoke(app, ["robustness", "warehouse20", "--method", "efimov/event/ekf"])
    assert res.exit_code == 2 and "--method" in res.stderr
    res = runner.invoke(app, ["robustness"])
    assert res.exit_code == 2 and "SCENARIO" in res.stderr


def test_figure_has_a_line_and_band_per_method_and_units() -> None:
    from etnav.plots.robustness import plot_stage_sweep

    s = small(noise_xy=(0.0, 0.05, 0.1), distances=(0.5, 2.0))
    fig = plot_stage_sweep(sw.stage_sweep(s), "noise_xy")
    axes = fig.get_axes()
    assert len(axes) == 4 * 2
    assert axes[-1].get_xlabel() == "position noise std noise_xy (m)"
    assert [a.get_ylabel() for a in axes[::2]] == [
        "converged fraction", "time to the eps circle T (s)", "distance indicator m_d",
        "messages per second (1/s)"]
    for a in axes:
        assert len(a.get_lines()) == 2 and len(a.collections) == 2  # lines, bands
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [m.label for m in s.methods]
    with pytest.raises(ValidationError, match="axis"):
        plot_stage_sweep(sw.stage_sweep(s), "noise")


def test_log_axis_below_a_decade_has_several_labelled_ticks() -> None:
    """A log panel spanning less than a decade (m_d from 1.02 to 6, like the delay figure's
    5 m column) is labelled at 1, 2, 5: with labels at the decades only it had one."""
    import matplotlib.pyplot as plt

    from etnav.plots.robustness import plot_stage_sweep

    m_d = np.array([1.02, 1.1, 3.0, 6.0])
    df = pd.DataFrame({"method": "efimov/event/none", "distance": 5.0,
                       "delay": [0.0, 0.5, 0.7, 0.8], "converged": 1.0,
                       "converged_lo": 1.0, "converged_hi": 1.0,
                       "m_d": m_d, "m_d_lo": m_d, "m_d_hi": m_d})
    fig = plot_stage_sweep(df, "delay", metrics=("converged", "m_d"), logy=("m_d",))
    fig.canvas.draw()
    ax = fig.get_axes()[1]
    lo, hi = ax.get_ylim()
    shown = [t.get_text() for t in ax.get_yticklabels()
             if t.get_text() and lo <= t.get_position()[1] <= hi]
    assert shown == ["1", "2", "5"]
    plt.close(fig)
