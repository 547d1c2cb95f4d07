"""Gains scheduled per leg (issue 11, item 5): the table and its interpolation
(:mod:`etnav.laws.schedule`) and the single-robot mission runner
(:mod:`etnav.study.mission`)."""

from __future__ import annotations

import contextlib

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from etnav import EventTriggered, Gains, Limits, Periodic, Status, ValidationError, simulate
from etnav.laws import efimov_math as control
from etnav.laws.schedule import MARGIN, PRIORITIES, GainSchedule, project
from etnav.study.mission import NOT_RUN, leg_start, random_missions, resolve_schedule, run_missions
from etnav.study.settings import DEFAULT_ETA_RATIO, DEFAULT_K1, DEFAULT_K2_RATIO

SPEED = GainSchedule.default("speed")


def _bilinear(s: GainSchedule, field: str, d: float, h_deg: float) -> float:
    """Obviously-correct bilinear interpolation on the table (clamped), for reference."""
    D, H, V = s.distances, s.headings_deg, getattr(s, field)
    d = min(max(d, D[0]), D[-1])
    h = min(max(h_deg, H[0]), H[-1])
    i = min(int(np.searchsorted(D, d, side="right")) - 1, D.size - 2)
    j = min(int(np.searchsorted(H, h, side="right")) - 1, H.size - 2)
    u = (d - D[i]) / (D[i + 1] - D[i])
    v = (h - H[j]) / (H[j + 1] - H[j])
    return float((1 - u) * (1 - v) * V[i, j] + u * (1 - v) * V[i + 1, j]
                 + (1 - u) * v * V[i, j + 1] + u * v * V[i + 1, j + 1])


# --- the table ----------------------------------------------------------------------------


@pytest.mark.parametrize("priority", PRIORITIES)
def test_interpolation_equals_the_table_at_every_node(priority: str) -> None:
    s = GainSchedule.default(priority)
    assert s.tunes_trigger and s.fields == ("k1", "k2", "eta", "alpha", "gamma")
    dd, hh = np.meshgrid(s.distances, s.headings_deg, indexing="ij")
    for sign in (1.0, -1.0):  # the sign of the heading error does not matter
        v = s.values(dd.ravel(), sign * np.deg2rad(hh.ravel()))
        for f in s.fields:
            np.testing.assert_array_equal(v[f], getattr(s, f).ravel())


def test_interpolation_is_bilinear_and_between_the_neighbours() -> None:
    rng = np.random.default_rng(3)
    d = rng.uniform(0.5, 5.0, 400)
    h = rng.uniform(5.0, 175.0, 400)
    v = SPEED.values(d, np.deg2rad(h))
    D, H = SPEED.distances, SPEED.headings_deg
    for f in SPEED.fields:
        tab = getattr(SPEED, f)
        for q in range(d.size):
            ref = _bilinear(SPEED, f, d[q], h[q])
            assert v[f][q] == pytest.approx(ref, rel=1e-12)
            i = min(int(np.searchsorted(D, d[q], side="right")) - 1, D.size - 2)
            j = min(int(np.searchsorted(H, h[q], side="right")) - 1, H.size - 2)
            corners = tab[i:i + 2, j:j + 2]
            assert corners.min() * (1 - 1e-12) <= v[f][q] <= corners.max() * (1 + 1e-12)


def test_outside_the_grid_the_query_is_clamped_to_its_edge() -> None:
    near = SPEED.values([0.0, 0.2, 9.0, 50.0], [0.0, np.pi, -np.pi, 0.01])
    edge = SPEED.values([0.5, 0.5, 5.0, 5.0], np.deg2rad([5.0, 175.0, 175.0, 5.0]))
    for f in SPEED.fields:
        np.testing.assert_array_equal(near[f], edge[f])


def test_shipped_tables_are_nodes_of_the_paper_grid() -> None:
    # each node is a gain set of the default sweep: k1 on the k1 grid, k2 and eta the
    # grid's ratios times the bounds, exactly as Gains.from_ratios builds them
    for p in PRIORITIES:
        s = GainSchedule.default(p)
        assert s.priority == p and (s.u1max, s.u2max) == (0.5, 1.65)
        np.testing.assert_array_equal(s.distances, [0.5, 2.0, 5.0])
        np.testing.assert_array_equal(s.headings_deg, np.arange(5.0, 180.0, 10.0))
        for k1, k2, eta in zip(s.k1.ravel(), s.k2.ravel(), s.eta.ravel(), strict=True):
            assert k1 in DEFAULT_K1
            k2r = k2 / control.k2_min(k1)
            r2 = min(DEFAULT_K2_RATIO, key=lambda r: abs(r - k2r))
            er = eta / control.eta_min(k1, k2)
            r3 = min(DEFAULT_ETA_RATIO, key=lambda r: abs(r - er))
            g = Gains.from_ratios(k1, r2, r3)
            assert (g.k2, g.eta) == (k2, eta)
        assert set(np.unique(s.alpha)) <= set(np.arange(1, 11) / 10)
        assert set(np.unique(s.gamma)) <= set(map(float, range(1, 21)))


# --- bounds (7)-(8) ---------------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(d=st.floats(0.0, 30.0), e=st.floats(-np.pi, np.pi),
       u1=st.floats(0.1, 3.0), u2=st.floats(0.3, 5.0),
       p=st.sampled_from(PRIORITIES))
def test_every_scheduled_set_satisfies_7_and_8(d: float, e: float, u1: float, u2: float,
                                                p: str) -> None:
    s = GainSchedule.default(p)
    for lim in (None, Limits(u1, u2)):  # the table's limits, and any other (projected)
        g = s.gains(d, e, limits=lim)
        L = s.limits if lim is None else lim
        assert g.k2[0] > control.k2_min(g.k1[0], L.u1max, L.u2max)
        assert g.eta[0] > control.eta_min(g.k1[0], g.k2[0], L.u1max, L.u2max)
        assert g.check(L) == []
    a = s.values(d, e)
    assert 0.0 < a["alpha"][0] <= 1.0 and a["gamma"][0] > 0.0


@pytest.mark.numerics
def test_projection_moves_only_sets_outside_the_bounds(numpy_kernel_rtol: float) -> None:
    lim = Limits()
    k1 = np.array([2.0, 2.0, 4.0])
    k2m = control.k2_min(k1)
    k2 = np.array([1.5, 0.5 * k2m[1], 3.0])  # the second violates (8)
    eta = np.array([0.25, 5.0, 0.01])  # the third violates (7)
    pk1, pk2, peta = project(k1, k2, eta, lim)
    np.testing.assert_array_equal(pk1, k1)
    assert pk2[0] == 1.5 and peta[0] == 0.25  # valid: unchanged, bit for bit
    assert pk2[1] == (1 + MARGIN) * k2m[1] and peta[1] == 5.0  # sqrt: correctly rounded
    # eta_min through the compiled log against NumPy's (the mirror): their kernels'
    # bound; the products after it add a few roundings
    assert pk2[2] == 3.0 and peta[2] == pytest.approx(
        (1 + MARGIN) * control.eta_min(4.0, 3.0), rel=2 * numpy_kernel_rtol, abs=0)
    assert peta[2] > (1 + MARGIN / 2) * control.eta_min(4.0, 3.0)


def test_a_node_outside_the_bounds_is_refused_naming_it() -> None:
    k2 = SPEED.k2.copy()
    k2[1, 4] = 0.5 * control.k2_min(SPEED.k1[1, 4])
    with pytest.raises(ValidationError, match=r"condition \(8\)") as ei:
        GainSchedule(SPEED.distances, SPEED.headings_deg, SPEED.k1, k2, SPEED.eta)
    assert ei.value.field == "k2[1, 4]"


# --- files --------------------------------------------------------------------------------


def test_round_trips_to_csv_and_toml(tmp_path) -> None:
    for s in (SPEED, GainSchedule(SPEED.distances, SPEED.headings_deg, SPEED.k1, SPEED.k2,
                                  SPEED.eta, u1max=0.5, u2max=1.65, priority="")):
        s.to_csv(tmp_path / "s.csv")
        s.to_toml(tmp_path / "s.toml")
        for back in (GainSchedule.from_csv(tmp_path / "s.csv"),
                     GainSchedule.from_toml(tmp_path / "s.toml")):
            assert back == s
            assert back.tunes_trigger == s.tunes_trigger


def test_from_best_reads_a_sweeps_best_table_and_its_reproduce_folder(tmp_path) -> None:
    t = SPEED.to_frame().rename(columns={"d_m": "d"}).assign(controller="et")
    other = t.assign(priority="distance", k1=np.nan)  # another priority: ignored
    best = pd.concat([t, other, t.assign(controller="periodic", alpha=np.nan)])
    assert GainSchedule.from_best(best, "speed", "et") == SPEED
    per = GainSchedule.from_best(best, "speed", "periodic")
    assert not per.tunes_trigger and np.array_equal(per.k1, SPEED.k1)
    best.to_csv(tmp_path / "best.csv", index=False)
    (tmp_path / "settings.toml").write_text("[simulation]\nu1max = 0.5\nu2max = 1.65\n")
    assert GainSchedule.from_reproduce(tmp_path, "speed") == SPEED
    with pytest.raises(ValidationError) as ei:  # a condition without a tuned set
        GainSchedule.from_best(best, "distance", "et")
    assert ei.value.field == "k1[0, 0]"


def test_bad_tables_and_queries_raise_naming_the_field(tmp_path) -> None:
    D, H = SPEED.distances, SPEED.headings_deg
    cases = [
        (dict(distances=[2.0, 0.5, 5.0]), "distances"),
        (dict(headings_deg=np.append(H[:-1], 190.0)), "headings_deg[17]"),
        (dict(k1=SPEED.k1[:2]), "k1.shape"),
        (dict(alpha=np.full(SPEED.k1.shape, 1.5)), "alpha[0, 0]"),
        (dict(gamma=None), "gamma"),
        (dict(u1max=-1.0), "u1max"),
    ]
    base = dict(distances=D, headings_deg=H, k1=SPEED.k1, k2=SPEED.k2, eta=SPEED.eta,
                alpha=SPEED.alpha, gamma=SPEED.gamma)
    for change, field in cases:
        with pytest.raises(ValidationError) as ei:
            GainSchedule(**{**base, **change})
        assert ei.value.field == field
    for args, field in (((-1.0, 0.0), "distance"), ((1.0, 4.0), "heading_error"),
                        ((np.nan, 0.0), "distance")):
        with pytest.raises(ValidationError) as ei:
            SPEED.values(*args)
        assert ei.value.field == field
    with pytest.raises(ValidationError) as ei:
        GainSchedule.default("fast")
    assert ei.value.field == "priority"
    (tmp_path / "x.toml").write_text('[gains]\nk3 = 1\n')
    with pytest.raises(ValidationError) as ei:
        GainSchedule.from_toml(tmp_path / "x.toml")
    assert ei.value.field == "gains.k3"


# --- the mission runner -----------------------------------------------------------------

X0, WPS = random_missions(6, 4, seed=11)


def _legs_by_hand(x0, wps, gains_of, trig_of):
    """Each leg as its own simulate() call from the previous leg's end (reference)."""
    pose = np.asarray(x0, dtype=np.float64)
    out = []
    for w in wps:
        wp = np.array([w[0], w[1], 0.0])
        rel = pose - wp
        d, e = leg_start(rel)  # the leg's start as run_missions (and a fleet) take it
        r = simulate(rel, gains=gains_of(d, e), trigger=trig_of(d, e))
        out.append(r)
        pose = r.final[0] + wp
    return out


@pytest.mark.numerics
@pytest.mark.parametrize("scheduled", [False, True])
def test_legs_equal_separate_simulate_calls_bit_for_bit(scheduled: bool) -> None:
    fixed = Gains(3.0, 2.0, 0.5)
    trig = EventTriggered(alpha=0.6, gamma=2.0)
    res = run_missions(X0, WPS, schedule=SPEED if scheduled else None,
                       gains=None if scheduled else fixed, trigger=trig)
    assert res.completed.all()
    for i in range(len(X0)):
        legs = _legs_by_hand(
            X0[i], WPS[i],
            (lambda d, e: SPEED.gains(d, e)) if scheduled else (lambda d, e: fixed),
            (lambda d, e: SPEED.trigger(d, e, base=trig)) if scheduled else (lambda d, e: trig))
        for j, r in enumerate(legs):
            assert res.T[i, j] == r.T[0] and res.s[i, j] == r.s[0]
            assert res.updates[i, j] == r.updates[0]
            np.testing.assert_array_equal(res.final[i, j], r.final[0] + [*WPS[i, j], 0.0])
        assert res.mission_time[i] == sum(r.T[0] for r in legs)
        assert res.path_length[i] == sum(r.s[0] for r in legs)
        assert res.messages[i] == sum(int(r.updates[0]) for r in legs)
        np.testing.assert_array_equal(res.start[i, 0], X0[i])
        np.testing.assert_array_equal(res.start[i, 1:], res.final[i, :-1])


def test_a_one_leg_mission_is_simulate() -> None:
    x0 = np.array([1.0, -2.0, 0.7])
    w = np.array([4.0, 1.5])
    res = run_missions(x0, [w])
    r = simulate(x0 - [w[0], w[1], 0.0])
    assert (res.T[0, 0], res.s[0, 0], res.updates[0, 0]) == (r.T[0], r.s[0], r.updates[0])
    assert res.status[0, 0] == r.status[0]
    assert res.leg_gains["k1"][0, 0] == 2.0 and res.leg_gains["alpha"][0, 0] == 1.0


@pytest.mark.parametrize("schedule", [None, "default", "distance"])
def test_the_batch_equals_the_per_mission_loop(schedule: str | None) -> None:
    batch = run_missions(X0, WPS, schedule=schedule)
    for i in range(len(X0)):
        one = run_missions(X0[i], WPS[i], schedule=schedule)
        for f in ("status", "T", "s", "updates", "start", "final"):
            np.testing.assert_array_equal(getattr(batch, f)[i], getattr(one, f)[0])
        for k, v in batch.leg_gains.items():
            np.testing.assert_array_equal(v[i], one.leg_gains[k][0])


def test_a_failed_leg_ends_its_mission() -> None:
    res = run_missions(X0[:2], WPS[:2], t_max=3.0)
    assert not res.completed.any()
    first = res.status[:, 0]
    assert (first == int(Status.TIME_LIMIT)).all()  # 3 s is too short for these legs
    assert (res.status[:, 1:] == NOT_RUN).all() and np.isnan(res.mission_time).all()
    assert res.to_pandas()["status"].tolist().count("not_run") == 6


def test_a_periodic_trigger_keeps_its_own_parameters_under_a_schedule() -> None:
    res = run_missions(X0[:2], WPS[:2], schedule=SPEED, trigger=Periodic(rate_hz=5.0))
    assert np.isnan(res.leg_gains["alpha"]).all()
    np.testing.assert_array_equal(res.leg_gains["k1"][:, 0],
                                  SPEED.values(*_start(X0[:2], WPS[:2, 0]))["k1"])


def _start(x0, w):
    return leg_start(x0 - np.c_[w, np.zeros(len(w))])


@pytest.mark.numerics
def test_leg_start_is_the_distance_and_heading_error(numpy_kernel_rtol: float) -> None:
    # the engines' compiled hypot and wrap(theta - atan2(-y, -x)) against the NumPy
    # mirror: hypot is libm's on both sides (NumPy has no SIMD hypot), e within the
    # kernels' bound (4 ulp of atan2's result, |atan2| <= pi, plus e's own rounding); a
    # wrap at -pi may move e by 2 pi
    rng = np.random.default_rng(8)
    rel = np.c_[rng.normal(0, 5, (4000, 2)), rng.uniform(-np.pi, np.pi, 4000)]
    rel[:8, 2] = control.desired_heading(rel[:8]) - np.pi  # e = -pi up to round-off
    d, e = leg_start(rel)
    np.testing.assert_array_equal(d, np.hypot(rel[:, 0], rel[:, 1]))
    assert ((e >= -np.pi) & (e < np.pi)).all()
    diff = np.abs(e - control.heading_error(rel))
    diff = np.minimum(diff, 2 * np.pi - diff)
    assert diff.max() <= 2 * numpy_kernel_rtol * np.pi
    d1, e1 = leg_start(rel[5])  # one pose
    assert (d1[0], e1[0]) == (d[5], e[5])


def test_bad_mission_inputs_raise_naming_the_field() -> None:
    cases = [
        (dict(x0=X0, waypoints=WPS[:, :, :1]), "waypoints.shape"),
        (dict(x0=X0[:, :2], waypoints=WPS), "x0.shape"),
        (dict(x0=X0, waypoints=np.where(WPS > 9, np.nan, WPS)), "waypoints"),
        (dict(x0=X0, waypoints=WPS, schedule=SPEED, gains=Gains()), "gains"),
        (dict(x0=X0, waypoints=WPS, schedule="fastest"), "schedule"),
        (dict(x0=X0, waypoints=WPS, eps=0.0), "eps"),
        (dict(x0=X0, waypoints=WPS, gains=Gains(k1=[2.0, 3.0])), "gains.k1.shape"),
        (dict(x0=X0, waypoints=WPS, stop="never"), "stop"),
    ]
    for kw, field in cases:
        with pytest.raises(ValidationError) as ei:
            run_missions(**kw)
        assert ei.value.field.startswith(field), (field, ei.value.field)


def test_resolve_schedule_names_and_files(tmp_path) -> None:
    assert resolve_schedule("default") == SPEED
    assert resolve_schedule("distance") == GainSchedule.default("distance")
    SPEED.to_toml(tmp_path / "s.toml")
    assert resolve_schedule(tmp_path / "s.toml") == SPEED
    assert resolve_schedule(None) is None


def test_random_missions_are_seeded_in_the_square_and_spaced() -> None:
    x0, w = random_missions(500, 5, seed=4, side=10.0, min_spacing=1.0)
    x1, w1 = random_missions(500, 5, seed=4)
    np.testing.assert_array_equal(x0, x1)
    np.testing.assert_array_equal(w, w1)
    assert not np.array_equal(w, random_missions(500, 5, seed=5)[1])
    assert ((w >= 0) & (w <= 10)).all() and ((x0[:, :2] >= 0) & (x0[:, :2] <= 10)).all()
    pts = np.concatenate([x0[:, None, :2], w], axis=1)
    assert (np.hypot(*np.diff(pts, axis=1).transpose(2, 0, 1)) >= 1.0).all()
    assert (np.abs(x0[:, 2]) <= np.pi).all()
    with pytest.raises(ValidationError) as ei:
        random_missions(0, 5, seed=1)
    assert ei.value.field == "n"


@pytest.mark.numerics
@pytest.mark.parametrize("kernels", ["this CPU's", "shifted"])
def test_the_studys_numbers_are_those_of_a_fresh_run(kernels: str, numpy_ulp_shift) -> None:
    # docs/scheduling.md quotes docs/img/schedule_study.json (scripts/schedule_study.py):
    # two of its methods recomputed from the documented settings give the same numbers,
    # also where NumPy's SIMD transcendentals give other bits (issue 24: an AVX-512
    # machine got 270.767 for 270.715 when run_missions looked gains up through them)
    import json
    from pathlib import Path

    out = json.loads((Path(__file__).resolve().parents[1] / "docs" / "img"
                      / "schedule_study.json").read_text())
    st_ = out["settings"]
    x0, wps = random_missions(st_["n_missions"], st_["legs"], seed=st_["seed"],
                              side=st_["square_m"], min_spacing=st_["min_spacing_m"])
    for name, kw in (("fixed_default", {}), ("scheduled_speed", {"schedule": "speed"})):
        run_missions(x0[:1], wps[:1], **kw)  # compiled before any shift
        with numpy_ulp_shift() if kernels == "shifted" else contextlib.nullcontext():
            r = run_missions(x0, wps, **kw)
        assert out["completed"][name] == int(r.completed.sum())
        for m in ("mission_time", "path_length", "messages"):
            assert out["methods"][name][m]["mean"] == pytest.approx(
                float(np.mean(getattr(r, m))), rel=1e-12)


def test_per_mission_gains_and_limits_follow_their_missions() -> None:
    # fields with one value per mission stay with their mission as others drop out
    k1 = np.linspace(1.5, 4.0, len(X0))
    lim = Limits(u1max=np.linspace(0.4, 0.6, len(X0)), u2max=1.65)
    gains = Gains.from_ratios(k1, 1.5, 1.2)
    batch = run_missions(X0, WPS, gains=gains, t_max=15.0)
    assert 0 < batch.completed.sum() < len(X0)  # some missions drop out on the way
    assert (batch.status == NOT_RUN).any()
    sched = run_missions(X0, WPS, schedule=SPEED, limits=lim)
    for i in range(len(X0)):
        one = run_missions(X0[i], WPS[i], gains=Gains(k1[i], gains.k2[i], gains.eta[i]),
                           t_max=15.0)
        np.testing.assert_array_equal(batch.T[i], one.T[0])
        np.testing.assert_array_equal(batch.status[i], one.status[0])
        li = Limits(float(lim.u1max[i]), 1.65)
        s1 = run_missions(X0[i], WPS[i], schedule=SPEED, limits=li)
        np.testing.assert_array_equal(sched.T[i], s1.T[0])
        np.testing.assert_array_equal(sched.leg_gains["eta"][i], s1.leg_gains["eta"][0])
        ran = sched.status[i] != NOT_RUN
        g = Gains(sched.leg_gains["k1"][i][ran], sched.leg_gains["k2"][i][ran],
                  sched.leg_gains["eta"][i][ran])
        assert g.check(li) == []  # projected inside (7)-(8) for this robot's limits
