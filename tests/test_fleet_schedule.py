"""Gains scheduled per leg in a fleet: the compiled lookup (:mod:`etnav.engine.fleet_schedule`)
against :meth:`GainSchedule.values` and SciPy, ``simulate_fleet(schedule=...)`` against
``run_missions(schedule=...)``, scenario files and ``etnav fleet --schedule``."""

from __future__ import annotations

import contextlib
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import RegularGridInterpolator

from etnav import EventTriggered, Limits, Periodic, ValidationError
from etnav.engine import fleet_kernel as K
from etnav.engine import fleet_schedule as FSC
from etnav.errors import ConfigError
from etnav.fleet import simulate_fleet
from etnav.fleet.missions import Mission
from etnav.fleet.network import Link, Network
from etnav.fleet.scenario import load_scenario, parse_scenario
from etnav.laws import efimov_math as control
from etnav.laws.schedule import MARGIN, GainSchedule
from etnav.study.mission import random_missions, run_missions

SPEED = GainSchedule.default("speed")
DIST = GainSchedule.default("distance")
X1, W1 = random_missions(24, 1, seed=11)  # one leg each
X5, W5 = random_missions(16, 5, seed=12)  # five legs each
LEGS = ("k1", "k2", "eta", "alpha", "gamma")


def _compiled(s: GainSchedule, d, e, u1: float, u2: float) -> np.ndarray:
    tab = np.full((s.distances.size, s.headings_deg.size, FSC.NFIELD), np.nan)
    for f, name in enumerate(s.fields):
        tab[:, :, f] = getattr(s, name)
    out = np.empty((len(d), FSC.NFIELD))
    FSC.lookup_many(s.distances, np.deg2rad(s.headings_deg), tab, np.asarray(d, float),
                    np.asarray(e, float), *(np.full(len(d), u) for u in (u1, u2)), out)
    return out


# --- the lookup ---------------------------------------------------------------------------


def test_margin_is_the_compiled_lookups() -> None:
    assert MARGIN == FSC.MARGIN == 1e-9


def _scipy_projected(s: GainSchedule, d, e, u1: float, u2: float) -> dict[str, np.ndarray]:
    """The module notes' formula from independent parts: SciPy's linear interpolation on
    the clamped query, then the projection by the NumPy mirrors of (7)-(8)."""
    hr = np.deg2rad(s.headings_deg)
    rgi = RegularGridInterpolator((s.distances, hr), np.stack(
        [getattr(s, f) for f in s.fields], axis=-1), method="linear")
    raw = rgi(np.stack([np.clip(d, s.distances[0], s.distances[-1]),
                        np.clip(np.abs(e), hr[0], hr[-1])], axis=-1))
    out = {f: raw[:, i] for i, f in enumerate(s.fields)}
    k1 = out["k1"]
    out["k2"] = np.maximum(out["k2"], (1 + MARGIN) * control.k2_min(k1, u1, u2))
    out["eta"] = np.maximum(out["eta"], (1 + MARGIN) * control.eta_min(k1, out["k2"], u1, u2))
    if s.tunes_trigger:
        out["alpha"] = np.minimum(out["alpha"], 1.0)
    return out


@pytest.mark.numerics
@settings(max_examples=60, deadline=None)
@given(d=st.lists(st.floats(0.0, 12.0), min_size=1, max_size=20),
       e=st.floats(-np.pi, np.pi), u1=st.floats(0.1, 2.0), u2=st.floats(0.3, 4.0),
       dist=st.booleans())
def test_gain_schedule_values_are_the_compiled_lookup(d, e, u1, u2, dist) -> None:
    s = DIST if dist else SPEED
    ee = np.resize(np.array([e, -e, e / 3.0]), len(d))
    got = _compiled(s, d, ee, u1, u2)
    ref = s.values(d, ee, limits=Limits(u1, u2))
    # one implementation: values() runs the fleet's lookup, the same bits on every CPU
    for f, name in enumerate(LEGS):
        np.testing.assert_array_equal(got[:, f], ref[name], err_msg=name)
    # and that is the formula: SciPy's interpolation (another operation order: 1e-13) and
    # the NumPy mirrors' projection (their log within 4 ulp: far inside that)
    other = _scipy_projected(s, np.asarray(d, float), ee, u1, u2)
    for name in s.fields:
        np.testing.assert_allclose(ref[name], other[name], rtol=1e-13, atol=0, err_msg=name)


def test_compiled_lookup_at_the_nodes_and_outside_the_grid() -> None:
    dd, hh = np.meshgrid(SPEED.distances, SPEED.headings_deg, indexing="ij")
    got = _compiled(SPEED, dd.ravel(), -np.deg2rad(hh.ravel()), SPEED.u1max, SPEED.u2max)
    for f, name in enumerate(LEGS):  # a node is the table's value (inside (7)-(8) already)
        np.testing.assert_array_equal(got[:, f], getattr(SPEED, name).ravel())
    far = _compiled(SPEED, [0.0, 40.0], [0.0, np.pi], SPEED.u1max, SPEED.u2max)
    edge = _compiled(SPEED, [0.5, 5.0], np.deg2rad([5.0, 175.0]), SPEED.u1max, SPEED.u2max)
    np.testing.assert_array_equal(far, edge)


@pytest.mark.numerics
def test_values_equal_scipys_regular_grid_interpolator() -> None:
    # the independent reference: SciPy's linear interpolation on the clamped query
    rng = np.random.default_rng(7)
    d = rng.uniform(0.0, 8.0, 5000)
    e = rng.uniform(-np.pi, np.pi, 5000)
    for s in (SPEED, DIST):
        hr = np.deg2rad(s.headings_deg)
        rgi = RegularGridInterpolator((s.distances, hr), np.stack(
            [getattr(s, f) for f in s.fields], axis=-1), method="linear")
        ref = rgi(np.stack([np.clip(d, s.distances[0], s.distances[-1]),
                            np.clip(np.abs(e), hr[0], hr[-1])], axis=-1))
        got = s.values(d, e)  # inside (7)-(8) at the table's limits: no projection
        for i, f in enumerate(s.fields):
            np.testing.assert_allclose(got[f], ref[:, i], rtol=1e-14, atol=0, err_msg=f)


# --- the fleet ----------------------------------------------------------------------------


def _same_one_leg(fr, rm) -> None:
    for a, b in ((fr.T, rm.T[:, 0]), (fr.s, rm.s[:, 0]), (fr.updates, rm.updates[:, 0]),
                 (fr.final, rm.final[:, 0])):
        np.testing.assert_array_equal(a, b)
    for k in LEGS:
        np.testing.assert_array_equal(fr.leg_gains[k][:, 0], rm.leg_gains[k][:, 0], err_msg=k)


@pytest.mark.numerics
@pytest.mark.parametrize("kernels", ["this CPU's", "shifted"])
@pytest.mark.parametrize("schedule_trigger", [True, False])
def test_one_leg_fleet_equals_run_missions_bit_for_bit(schedule_trigger: bool, kernels: str,
                                                       numpy_ulp_shift) -> None:
    # per-robot limits other than the table's: the projection guard acts per robot
    lim = Limits(u1max=np.linspace(0.3, 0.8, len(X1)), u2max=np.linspace(1.0, 2.5, len(X1)))
    fr = simulate_fleet(X1, [Mission(w) for w in W1], schedule=SPEED, limits=lim,
                        schedule_trigger=schedule_trigger)
    run_missions(X1[:1], W1[:1], schedule=SPEED)  # compiled before any shift
    # both look the gains up through one compiled implementation: the same bits also where
    # NumPy's SIMD arctan2 and log give others (issue 24, on AVX-512)
    with numpy_ulp_shift() if kernels == "shifted" else contextlib.nullcontext():
        rm = run_missions(X1, W1, schedule=SPEED, limits=lim,
                          schedule_trigger=schedule_trigger)
    assert fr.completed.all() and rm.completed.all()
    _same_one_leg(fr, rm)
    if not schedule_trigger:  # the trigger's own pair
        assert (fr.leg_gains["alpha"][:, 0] == 1.0).all()


@pytest.mark.numerics
def test_scheduled_gains_differ_from_fixed_and_follow_the_table() -> None:
    fixed = simulate_fleet(X1, [Mission(w) for w in W1])
    sched = simulate_fleet(X1, [Mission(w) for w in W1], schedule="distance")
    assert fixed.leg_gains is None and sched.leg_gains is not None
    assert not np.array_equal(fixed.updates, sched.updates)
    g = sched.leg_gains
    ref = DIST.values(g["d_start"][:, 0], g["e_start"][:, 0])
    for k in LEGS:
        np.testing.assert_array_equal(g[k][:, 0], ref[k])
    np.testing.assert_array_equal(g["d_start"][:, 0], np.hypot(*(X1[:, :2] - W1[:, 0]).T))


@pytest.mark.numerics
def test_multi_leg_gains_are_the_table_at_each_observed_leg_start() -> None:
    fr = simulate_fleet(X5, [Mission(w) for w in W5], schedule=SPEED)
    rm = run_missions(X5, W5, schedule=SPEED)
    assert fr.completed.all() and rm.completed.all()
    g = fr.leg_gains
    ref = SPEED.values(g["d_start"].ravel(), g["e_start"].ravel())
    for k in LEGS:
        np.testing.assert_array_equal(g[k].ravel(), ref[k], err_msg=k)
        # leg 0 starts from the same pose: the same bits; later legs start from the fleet's
        # own crossing (frame shift and carried cos/sin round differently): close
        np.testing.assert_array_equal(g[k][:, 0], rm.leg_gains[k][:, 0])
        np.testing.assert_allclose(g[k], rm.leg_gains[k], rtol=1e-6)
    np.testing.assert_allclose(fr.leg_s, rm.s, rtol=1e-6)
    # a stop waypoint waits for the next tick: at most one sample per later leg
    h = 1.0 / 5.0
    lag = fr.T - rm.mission_time
    assert (lag >= -1e-9).all() and (lag <= 4 * h + 1e-6).all()
    legs = fr.to_pandas("leg")
    assert {"k1", "gamma", "d_start", "e_start"} <= set(legs.columns)


def test_the_schedule_free_fleet_is_unchanged_and_compiles_nothing_new() -> None:
    ms = [Mission(w) for w in W5]
    a = simulate_fleet(X5, ms)
    simulate_fleet(X5, ms, schedule=SPEED)
    kernel = K.kernel_for(len(X5), True)  # the loop these runs use
    n_sig = len(kernel.signatures)
    assert n_sig >= 2  # with and without the schedule
    b = simulate_fleet(X5, ms, schedule=None)
    assert len(kernel.signatures) == n_sig  # the schedule-free specialisation ran
    for f in ("T", "s", "updates", "keepalives", "final", "leg_s", "leg_updates"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    assert b.leg_gains is None and "gains" not in b.summary()


def test_lossy_network_schedules_from_the_reports_that_arrive() -> None:
    net = Network(downlink=Link(delay=0.05, jitter=0.05, loss=0.2),
                  uplink=Link(delay=0.05, loss=0.2))
    ms = [Mission(w) for w in W5[:8]]
    a = simulate_fleet(X5[:8], ms, schedule=SPEED, network=net, seed=4)
    b = simulate_fleet(X5[:8], ms, schedule=SPEED, network=net, seed=4)
    g = a.leg_gains
    ok = ~np.isnan(g["k1"])
    ref = SPEED.values(g["d_start"][ok], g["e_start"][ok])
    for k in LEGS:
        np.testing.assert_array_equal(g[k][ok], ref[k])
        np.testing.assert_array_equal(g[k], b.leg_gains[k])
    s = a.summary()["gains"]
    assert s["kind"] == "scheduled" and s["schedule"] == "speed" and s["alpha_gamma_scheduled"]
    assert s["legs"] == int(ok.sum())


def test_bad_schedule_arguments_raise_naming_the_field() -> None:
    ms = [Mission(w) for w in W1[:2]]
    from etnav import Gains

    for kw, field in ((dict(schedule="nope"), "schedule"),
                      (dict(schedule=SPEED, gains=Gains()), "gains"),
                      (dict(schedule=SPEED, controller="aicardi"), "controller"),
                      (dict(schedule=SPEED, schedule_trigger="yes"), "schedule_trigger")):
        with pytest.raises(ValidationError) as ei:
            simulate_fleet(X1[:2], ms, **kw)
        assert ei.value.field == field, kw


def test_periodic_trigger_keeps_its_parameters() -> None:
    fr = simulate_fleet(X1[:6], [Mission(w) for w in W1[:6]], schedule=SPEED,
                        trigger=Periodic(rate_hz=5.0))
    rm = run_missions(X1[:6], W1[:6], schedule=SPEED, trigger=Periodic(rate_hz=5.0))
    for k in ("k1", "k2", "eta"):
        np.testing.assert_array_equal(fr.leg_gains[k][:, 0], rm.leg_gains[k][:, 0])
    assert np.isnan(fr.leg_gains["alpha"]).all()
    np.testing.assert_array_equal(fr.updates, rm.updates[:, 0])


# --- scenarios and the CLI ----------------------------------------------------------------

_TOML = """
name = "two"
[[robots]]
pose = [0.0, 0.0, 0.5]
waypoints = [[3.0, 1.0], [4.0, 4.0]]
[[robots]]
pose = [1.0, -2.0, 2.0]
waypoints = [[-1.0, 2.0]]
"""


def test_scenario_gains_schedule_and_relative_table_file(tmp_path) -> None:
    DIST.to_csv(tmp_path / "tab.csv")
    p = tmp_path / "s.toml"
    p.write_text(_TOML + '[gains]\nschedule = "tab.csv"\nschedule_trigger = false\n')
    sc = load_scenario(p)
    assert sc.schedule == DIST and sc.schedule_trigger is False
    a = sc.run()
    b = simulate_fleet(sc.x0, sc.missions, schedule=DIST, schedule_trigger=False)
    for k in LEGS:
        np.testing.assert_array_equal(a.leg_gains[k], b.leg_gains[k])
    c = sc.run(schedule="speed", schedule_trigger=True)  # the override
    np.testing.assert_array_equal(c.leg_gains["k1"], simulate_fleet(
        sc.x0, sc.missions, schedule=SPEED).leg_gains["k1"])
    assert isinstance(sc.trigger, EventTriggered)


@pytest.mark.parametrize("gains, field", [
    ('schedule = "fast"', "gains.schedule"),
    ('schedule = "missing.csv"', "gains.schedule"),
    ('schedule = "default"\nk1 = 3.0', "gains.k1"),
    ('schedule = "default"\nschedule_trigger = 1', "gains.schedule_trigger"),
    ("schedule_trigger = false", "gains.schedule_trigger"),
])
def test_bad_scenario_schedules_name_the_field(tmp_path, gains: str, field: str) -> None:
    import tomllib

    with pytest.raises(ConfigError) as ei:
        parse_scenario(tomllib.loads(_TOML + "[gains]\n" + gains + "\n"),
                       where=str(tmp_path / "s.toml"))
    assert ei.value.field == field


def test_cli_fleet_schedule(tmp_path) -> None:
    from typer.testing import CliRunner

    from etnav.cli.app import app

    p = tmp_path / "s.toml"
    p.write_text(_TOML)
    r = CliRunner().invoke(app, ["fleet", str(p), "--json", "--no-compare", "-q",
                                 "--schedule", "distance"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["gains"]["kind"] == "scheduled" and s["gains"]["schedule"] == "distance"
    assert s["gains"]["legs"] == 3 and s["completed"] == 2
    r = CliRunner().invoke(app, ["fleet", str(p), "--json", "--no-compare", "-q"])
    assert json.loads(r.stdout.strip().splitlines()[-1])["gains"] == {
        "kind": "fixed", "k1": 2.0, "k2": 1.5, "eta": 0.25}
    for bad in ("fastest", str(tmp_path / "nope.csv")):
        r = CliRunner().invoke(app, ["fleet", str(p), "--json", "-q", "--schedule", bad])
        assert r.exit_code == 2 and "error: --schedule" in r.output, r.output


def test_robustness_cell_keys_cover_the_schedule() -> None:
    import dataclasses

    from etnav.study.robustness import cell_key

    sc = load_scenario("warehouse20")
    kw = dict(loss=0.1, delay=0.05, mean_burst=3.0)
    base = cell_key(sc, sc.trigger, sc.network, **kw)
    keys = {base}
    for change in (dict(schedule=SPEED), dict(schedule=DIST),
                   dict(schedule=SPEED, schedule_trigger=False)):
        keys.add(cell_key(dataclasses.replace(sc, **change), sc.trigger, sc.network, **kw))
    assert len(keys) == 4
    # a schedule-free scenario's key does not see the (unused) schedule_trigger flag
    assert cell_key(dataclasses.replace(sc, schedule_trigger=False), sc.trigger, sc.network,
                    **kw) == base


def test_the_warehouse20_comparison_is_a_fresh_run_and_the_docs_quote_it(capsys) -> None:
    # docs/scheduling.md's table is docs/img/fleet_schedule_compare.json, the output of
    # scripts/fleet_schedule_compare.py; a fresh run prints the same JSON
    import runpy
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    mod = runpy.run_path(str(root / "scripts" / "fleet_schedule_compare.py"))
    assert mod["main"]([]) == 0
    fresh = json.loads(capsys.readouterr().out)
    saved = json.loads((root / "docs" / "img" / "fleet_schedule_compare.json").read_text())
    assert fresh == saved
    doc = (root / "docs" / "scheduling.md").read_text()
    for net in saved["results"].values():
        for row in net.values():
            assert f"| {row['mean_mission_s']:.2f} |" in doc


def test_out_copy_of_a_scenario_with_a_table_file_reruns_alone(tmp_path) -> None:
    import shutil

    from typer.testing import CliRunner

    from etnav.cli import app

    src = tmp_path / "src"
    src.mkdir()
    DIST.to_csv(src / "tab.csv")
    (src / "s.toml").write_text(_TOML + '[gains]\nschedule = "tab.csv"\n')
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["fleet", str(src / "s.toml"), "--json", "--no-compare",
                                 "-q", "--out", str(out)])
    assert r.exit_code == 0, r.output
    first = json.loads(r.output.strip().splitlines()[-1])
    copies = sorted(p.name for p in out.iterdir() if "schedule" in p.name)
    assert copies and all(c.startswith(first["scenario"]) for c in copies)
    shutil.rmtree(src)  # the original table is gone: the copy must not need it
    copy = next(out.glob("*_scenario.toml"))
    r2 = CliRunner().invoke(app, ["fleet", str(copy), "--json", "--no-compare", "-q"])
    assert r2.exit_code == 0, r2.output
    again = json.loads(r2.output.strip().splitlines()[-1])
    assert first["gains"]["kind"] == again["gains"]["kind"] == "scheduled"
    # the same run: the copied table is the original's
    for k in ("messages", "completed", "mean_mission_s", "gains"):
        assert again[k] == first[k], k
    # the rerun that `etnav report` shows: from the copy into its own folder (the copy
    # and its table are then written onto themselves; that raised SameFileError)
    table = next(out.glob("*_schedule.*"))
    before = table.read_bytes()
    r3 = CliRunner().invoke(app, ["fleet", str(copy), "--json", "--no-compare", "-q",
                                  "--out", str(out)])
    assert r3.exit_code == 0, r3.output
    third = json.loads(r3.output.strip().splitlines()[-1])
    for k in ("messages", "completed", "mean_mission_s", "gains"):
        assert third[k] == first[k], k
    assert table.read_bytes() == before
    assert sorted(p.name for p in out.iterdir() if "schedule" in p.name) == copies
