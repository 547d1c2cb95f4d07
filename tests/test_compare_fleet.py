"""``etnav compare`` with a ``[fleet]`` table: every pair's deployed point on a fleet
scenario over the avoidance and density axes.

The deployed point is recomputed here from ``runs.parquet`` with pandas, and against a
plain loop on random score tables; each fleet row is rerun directly from the
parameters the row names, on the scenario's first robots with the row's filter.
"""

from __future__ import annotations

import dataclasses
import math

import hypothesis.strategies as st
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from typer.testing import CliRunner

from etnav import Gains, Limits, registry
from etnav.cli import app
from etnav.errors import ConfigError, ValidationError
from etnav.fleet.scenario import load_scenario
from etnav.study.compare import compare
from etnav.study.compare_fleet import FLEET_METRICS, FleetCompare, deployed_point
from etnav.study.compare_run import plan_compare
from etnav.study.compare_settings import CompareSettings, Method
from etnav.study.fleet_axes import first_robots
from etnav.world.avoidance import SafetyFilter

FLEET = FleetCompare(scenario="clutter", avoidance=(False, True), margin=(0.05, 0.15),
                     fleet_size=(6, 12))
SMALL = CompareSettings(
    laws=(Method("efimov", "efimov", {"k1": [2.0, 5.0], "k2_ratio": [1.5],
                                      "eta_ratio": [1.0]}),
          Method("move-to-point", "move-to-point", {"kv": [0.5], "kh": [2.0, 4.0]})),
    triggers=(Method("periodic", "periodic", {"rate_hz": [5.0]}),
              Method("event", "event", {"alpha": [0.5, 1.0], "gamma": [5.0],
                                        "tie": ["send"]})),
    distances=(0.5, 2.0), headings_deg=(45.0, 135.0), n_heldout=2, seed=3, fleet=FLEET)
PAIRS = [(lw, tr) for lw in ("efimov", "move-to-point") for tr in ("periodic", "event")]
# per pair: 2 sizes x (off + 2 margins)
CELLS = 2 * (1 + 2)


@pytest.fixture(scope="module")
def fleet_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare_fleet")
    return compare(out, SMALL), out


def test_fleet_rows_cover_every_pair_and_cell(fleet_out):
    rep, out = fleet_out
    f = pd.read_csv(out / "fleet.csv")
    assert len(f) == len(PAIRS) * CELLS
    assert list(f.columns[:5]) == ["law", "trigger", "priority", "law_point", "trigger_point"]
    assert set(zip(f.law, f.trigger, strict=True)) == set(PAIRS)
    assert (f.priority == "speed").all() and (f.status == "ran").all()
    for (_, _), g in f.groupby(["law", "trigger"]):
        cells = set(zip(g.fleet_size, g.avoidance, g.margin.fillna(-1), strict=True))
        assert cells == {(n, False, -1) for n in (6, 12)} | {
            (n, True, m) for n in (6, 12) for m in (0.05, 0.15)}
    assert set(FLEET_METRICS) <= set(f.columns)
    assert len(rep.fleet) == len(f)
    # the filter on: no footprints overlap; off, robots of the denser fleet collide
    assert (f[f.avoidance].collisions == 0).all()
    assert (f[f.avoidance].min_gap_m > 0).all()
    assert f[~f.avoidance & (f.fleet_size == 12)].collisions.sum() > 0
    assert (f[~f.avoidance].filter_active_share == 0).all()
    assert (f[f.avoidance].filter_active_share > 0).all()
    md = (out / "summary.md").read_text()
    assert "## Fleet: clutter" in md
    assert md.count("| on (0.15, 2) |") == len(PAIRS) * 2


def test_deployed_point_is_the_best_mean_score_over_conditions(fleet_out):
    _, out = fleet_out
    runs = pd.read_parquet(out / "runs.parquet")
    f = pd.read_csv(out / "fleet.csv")
    for (lw, tr), g in runs.groupby(["law", "trigger"]):
        nt = int(g.trigger_point.max()) + 1
        g = g.assign(point=g.law_point * nt + g.trigger_point)
        table = g.pivot(index="condition", columns="point", values="tune_speed")
        table = table[np.isfinite(table).any(axis=1)]  # conditions some point converged
        mean = table.mean(axis=0)  # -inf where a point failed at one of them
        best = int(mean.idxmax())
        row = f[(f.law == lw) & (f.trigger == tr)].iloc[0]
        assert (row.law_point, row.trigger_point) == (best // nt, best % nt)


def _law(row: pd.Series) -> object:
    if row.law == "efimov":
        g = Gains.from_ratios(row.law_k1, row.law_k2_ratio, row.law_eta_ratio,
                              Limits(SMALL.u1max, SMALL.u2max))
        return registry.get_law("efimov", k1=g.k1, k2=g.k2, eta=g.eta)
    return registry.get_law("move-to-point", kv=row.law_kv, kh=row.law_kh)


def _trigger(row: pd.Series) -> object:
    if row.trigger == "periodic":
        return registry.get_trigger("periodic", rate_hz=row.trigger_rate_hz)
    return registry.get_trigger("event", alpha=row.trigger_alpha, gamma=row.trigger_gamma,
                                tie=row.trigger_tie, rate_hz=SMALL.rate_hz)


@pytest.mark.parametrize("k", [0, 5, 8, 13])  # rows of different pairs, sizes, filters
def test_fleet_row_equals_a_direct_run_of_its_parameters(fleet_out, k):
    _, out = fleet_out
    row = pd.read_csv(out / "fleet.csv").iloc[k]
    sc = first_robots(load_scenario("clutter"), int(row.fleet_size))
    law = _law(row)
    sc = dataclasses.replace(sc, controller=law, schedule=None,
                             **({"gains": law.gains} if row.law == "efimov" else {}))
    filt = (dataclasses.replace(sc.avoidance or SafetyFilter(), margin=row.margin,
                                sense_radius=row.sense_radius) if row.avoidance else False)
    s = sc.run(trigger=_trigger(row), seed=int(row.seed), record=True,
               avoidance=filt).summary()
    assert row.messages == s["messages"]
    assert row.collisions == s["contacts"]["collisions"]
    assert row.completed_fraction == s["completed"] / s["robots"]
    assert math.isclose(row.mean_mission_s, s["mean_mission_s"], rel_tol=1e-12)
    assert math.isclose(row.min_gap_m, s["contacts"]["min_gap_m"], rel_tol=1e-12)


def test_rerun_reuses_the_chunks_and_writes_the_same_table(fleet_out):
    _, out = fleet_out
    before = (out / "fleet.csv").read_bytes()
    rep = compare(out)
    assert rep.stats["computed"] == 0 and rep.stats["reused"] == len(PAIRS)
    assert (out / "fleet.csv").read_bytes() == before


def test_settings_without_fleet_keep_their_chunks_and_key():
    s = dataclasses.replace(SMALL, fleet=None)
    assert "fleet" not in s.to_dict()
    assert plan_compare(s).chunk_plan().parts == ("runs", "heldout", "paths")
    assert plan_compare(SMALL).chunk_plan().parts == ("runs", "heldout", "paths", "fleet")
    assert plan_compare(s).key != plan_compare(SMALL).key


def test_fleet_table_round_trips_through_toml(tmp_path):
    SMALL.to_toml(tmp_path / "s.toml")
    assert CompareSettings.from_toml(tmp_path / "s.toml") == SMALL
    s = dataclasses.replace(SMALL, fleet=FleetCompare())
    s.to_toml(tmp_path / "d.toml")
    assert CompareSettings.from_toml(tmp_path / "d.toml").fleet == FleetCompare()


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 6), st.integers(1, 8), st.integers(0, 2**32 - 1))
def test_deployed_point_against_a_plain_loop(nc, npts, seed):
    rng = np.random.default_rng(seed)
    sc = rng.normal(size=(nc, npts)).round(1)  # rounded: ties happen
    sc[rng.uniform(size=sc.shape) < 0.3] = -np.inf
    best, best_mean = -1, -math.inf
    for j in range(npts):
        vals = [sc[c, j] for c in range(nc) if any(math.isfinite(x) for x in sc[c])]
        if not vals or any(not math.isfinite(v) for v in vals):
            continue
        m = sum(vals) / len(vals)
        if m > best_mean + 1e-12:  # ties: the lowest index
            best, best_mean = j, m
    got = deployed_point(sc)
    if best < 0:
        assert got == -1
    else:
        assert np.isclose(sc[np.isfinite(sc).any(axis=1), got].mean(), best_mean)
        assert got <= best


@pytest.mark.parametrize(("kw", "field"), [
    ({"avoidance": ()}, "avoidance"),
    ({"avoidance": ("on",)}, "avoidance[0]"),
    ({"margin": (-0.1,)}, "margin[0]"),
    ({"margin": (math.nan,)}, "margin[0]"),
    ({"sense_radius": (0.0,)}, "sense_radius[0]"),
    ({"sense_radius": (math.inf,)}, "sense_radius[0]"),
    ({"fleet_size": (0,)}, "fleet_size[0]"),
    ({"fleet_size": (4, 4)}, "fleet_size[1]"),
    ({"reps": 0}, "reps"),
    ({"scenario": " "}, "scenario"),
])
def test_fleet_table_bad_values_name_the_field(kw, field):
    with pytest.raises(ValidationError) as exc:
        FleetCompare(**kw)
    assert exc.value.field == field


def test_fleet_table_in_a_settings_file_names_the_table(tmp_path):
    for text, field in (('[fleet]\nspeed = 1\n', "[fleet].speed"),
                        ('[fleet]\nmargin = [-2]\n', "[fleet].margin[0]"),
                        ('[fleet]\npriority = "fast"\n', "[fleet].priority"),
                        ('fleet = 3\n', "[fleet]")):
        (tmp_path / "s.toml").write_text(text)
        with pytest.raises(ConfigError) as exc:
            CompareSettings.from_toml(tmp_path / "s.toml")
        assert exc.value.field == field, text


def test_too_many_robots_or_no_such_scenario_is_refused_before_writing(tmp_path):
    for fc, field in ((FleetCompare(fleet_size=(99,)), "[fleet].fleet_size[0]"),
                      (FleetCompare(scenario="nosuch"), "[fleet].scenario")):
        with pytest.raises(ValidationError) as exc:
            compare(tmp_path / "o", dataclasses.replace(SMALL, fleet=fc))
        assert exc.value.field == field
        assert not (tmp_path / "o" / "settings.toml").exists()


@pytest.mark.parametrize(("args", "says"), [
    (["--margin", "0.1"], "--margin needs --fleet SCENARIO"),
    (["--fleet", "clutter", "--margin", "-1"], "--margin[0] = -1.0 is not allowed"),
    (["--fleet", "clutter", "--sense-radius", "nan"], "--sense-radius[0] = nan"),
    (["--fleet", "clutter", "--fleet-size", "50"], "--fleet-size[0] = 50 is not allowed"),
    (["--fleet", "clutter", "--avoidance", "maybe"], "--avoidance = 'maybe'"),
    (["--fleet", "nosuch"], "--fleet = 'nosuch' is not allowed"),
])
def test_cli_bad_fleet_options_exit_2_before_anything_runs(tmp_path, args, says):
    res = CliRunner().invoke(app, ["compare", "--out", str(tmp_path / "o"), "-q", *args])
    assert res.exit_code == 2, res.output
    assert says in res.output and len(res.output.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_cli_fleet_options_fill_the_fleet_table(tmp_path):
    s = dataclasses.replace(SMALL, fleet=None,
                            laws=SMALL.laws[1:], triggers=SMALL.triggers[:1])
    s.to_toml(tmp_path / "in.toml")
    res = CliRunner().invoke(app, ["compare", "--out", str(tmp_path / "o"), "-q",
                                   "--no-figures", "--settings", str(tmp_path / "in.toml"),
                                   "--fleet", "swap16", "--fleet-size", "4,8",
                                   "--avoidance", "on", "--margin", "0.1"])
    assert res.exit_code == 0, res.output
    saved = CompareSettings.from_toml(tmp_path / "o" / "settings.toml").fleet
    assert saved == FleetCompare(scenario="swap16", avoidance=(True,), margin=(0.1,),
                                 fleet_size=(4, 8))
    f = pd.read_csv(tmp_path / "o" / "fleet.csv")
    assert list(f.fleet_size) == [4, 8] and (f.collisions == 0).all()
