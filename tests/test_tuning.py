"""Tests of etnav.study (settings, score, chunk, sweep, analysis): the score (11),
tie-breaking, the Pareto front, the sweeps' choices against brute force with an
independent scoring, and the settings."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from etnav import EventTriggered, Gains, Limits, Periodic, initial_pose, simulate
from etnav.errors import ConfigError, ValidationError
from etnav.study.analysis import pareto_table, tradeoff
from etnav.study.chunk import run_chunk
from etnav.study.score import best_index, pareto_front, score
from etnav.study.settings import Priority, SweepSettings
from etnav.study.sweep import sweep

SMALL = SweepSettings(
    distances=(0.5, 2.0),
    headings_deg=(25.0, 135.0),
    k1=(1.0, 4.0, 8.0, 12.0),
    k2_ratio=(1.0, 2.0, 3.0),
    eta_ratio=(1.0, 1.5, 2.0),
    alpha=(0.3, 0.7, 1.0),
    gamma=(1.0, 5.0, 20.0),
)


@pytest.fixture(scope="module")
def small_result():
    return sweep(SMALL)


# --- an independent scoring, written from the paper's formula (11) -------------------


def ref_score(ms, md, mh, ok, w, tf=None, w_c=0.0):
    """(11) by plain Python loops: normalise by the best of the converged candidates."""
    idx = [i for i in range(len(ms)) if ok[i]]
    if not idx:
        return [-math.inf] * len(ms), -1
    best_s = max(ms[i] for i in idx)
    best_d = min(md[i] for i in idx)
    best_h = min(mh[i] for i in idx)
    best_t = min(tf[i] for i in idx) if tf is not None else None
    out = []
    for i in range(len(ms)):
        if not ok[i]:
            out.append(-math.inf)
            continue
        v = w[0] * ms[i] / best_s - w[1] * md[i] / best_d - w[2] * mh[i] / best_h
        if tf is not None:
            v -= w_c * tf[i] / best_t
        out.append(v)
    top = max(out)
    return out, min(i for i in range(len(out)) if out[i] == top)


# --- score, ties, Pareto ---------------------------------------------------------------


def test_score_normalises_by_best_converged_candidate():
    ms = np.array([0.9, 0.5, 2.0, 0.8])  # index 2 did not converge: its m_s must not count
    md = np.array([1.1, 1.0, 0.1, 1.3])
    mh = np.array([0.2, 0.4, 0.01, 0.1])
    ok = np.array([True, True, False, True])
    w = Priority("speed", 0.4, 0.3, 0.3)
    got = score(ms, md, mh, ok, w)
    ref, b = ref_score(ms, md, mh, ok, (0.4, 0.3, 0.3))
    assert got[2] == -np.inf
    np.testing.assert_allclose(got[ok], np.array(ref)[ok], rtol=1e-15)
    # hand value for candidate 0: 0.4 * 0.9/0.9 - 0.3 * 1.1/1.0 - 0.3 * 0.2/0.1
    assert got[0] == pytest.approx(0.4 - 0.33 - 0.6, rel=1e-14)
    assert best_index(got) == b


def test_score_is_scale_free_and_batched():
    rng = np.random.default_rng(3)
    ms, md, mh = rng.uniform(0.2, 1, (3, 4, 9))
    ok = rng.uniform(size=(4, 9)) > 0.2
    w = Priority("distance", 0.2, 0.65, 0.15)
    s = score(ms, 1 + md, mh, ok, w)
    for row in range(4):
        ref, _ = ref_score(ms[row], 1 + md[row], mh[row], ok[row], (0.2, 0.65, 0.15))
        np.testing.assert_allclose(s[row], ref, rtol=1e-14)
    # normalised metrics: scaling a metric by a constant leaves the score unchanged
    np.testing.assert_allclose(score(7 * ms, 3 * (1 + md), 5 * mh, ok, w), s, rtol=1e-13)


def test_communication_term_and_no_winner():
    ms, md, mh = np.ones(3), np.ones(3), np.ones(3)
    tf = np.array([4.0, 2.0, 5.0])
    w = Priority("p", 0.4, 0.3, 0.3, w_c=0.5)
    got = score(ms, md, mh, np.ones(3, bool), w, tf=tf)
    np.testing.assert_allclose(got, -0.2 - 0.5 * tf / 2.0, rtol=1e-15)
    assert best_index(got) == 1
    # without tf the communication weight plays no part
    np.testing.assert_allclose(score(ms, md, mh, np.ones(3, bool), w), np.full(3, -0.2),
                               rtol=1e-15)
    none = score(ms, md, mh, np.zeros(3, bool), w, tf=tf)
    assert np.all(none == -np.inf) and best_index(none) == -1


def test_ties_go_to_lowest_index():
    assert best_index([0.1, 0.5, 0.5, -np.inf, 0.5]) == 1
    assert best_index([-np.inf, -np.inf]) == -1


@pytest.mark.parametrize("seed", range(6))
def test_pareto_front_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = 60
    q = rng.integers(0, 8, n).astype(float)  # small ranges: many ties and duplicates
    c = rng.integers(0, 8, n).astype(float)
    q[rng.integers(0, n, 3)] = np.nan
    got = pareto_front(q, c)
    for i in range(n):
        if not (np.isfinite(q[i]) and np.isfinite(c[i])):
            assert not got[i]
            continue
        dominated = any(
            np.isfinite(q[j]) and q[j] >= q[i] and c[j] <= c[i] and (q[j] > q[i] or c[j] < c[i])
            for j in range(n)
        )
        assert got[i] == (not dominated), i


# --- the sweeps against brute force ----------------------------------------------------


def test_gain_sweep_best_is_brute_force_best(small_result):
    s = SMALL
    lim = Limits(s.u1max, s.u2max)
    runs = small_result.runs
    for c in range(s.n_conditions):
        d, h = s.condition(c)
        rows = runs[runs.condition == c].sort_values("run")
        assert len(rows) == 4 * 3 * 3
        ms, md, mh, ok = [], [], [], []
        i = 0
        for k1 in s.k1:  # documented grid order: k1, then k2 ratio, then eta ratio
            for k2r in s.k2_ratio:
                for er in s.eta_ratio:
                    g = Gains.from_ratios(k1, k2r, er, lim)
                    r = simulate(initial_pose(d, np.deg2rad(h)), gains=g, limits=lim,
                                 trigger=Periodic(5.0), eps=0.1, stop="crossing")
                    row = rows.iloc[i]
                    assert (row.k1, row.k2_ratio, row.eta_ratio) == (k1, k2r, er)
                    assert row.k2 == g.k2 and row.eta == g.eta
                    for m in ("m_s", "m_d", "m_h", "T"):
                        assert row[m] == pytest.approx(getattr(r, m)[0], rel=1e-12, abs=0)
                    ms.append(r.m_s[0]), md.append(r.m_d[0]), mh.append(r.m_h[0])
                    ok.append(bool(r.converged[0]))
                    i += 1
        for p in s.priorities:
            ref, b = ref_score(ms, md, mh, ok, (p.w_s, p.w_d, p.w_h))
            np.testing.assert_allclose(rows[f"score_{p.name}"], ref, rtol=1e-9)
            assert int(np.flatnonzero(rows[f"best_{p.name}"].to_numpy())[0]) == b
            assert rows[f"best_{p.name}"].sum() == 1
            best = small_result.best_for(p.name, "periodic")
            assert best.loc[best.condition == c, "k1"].item() == rows.iloc[b].k1


def test_event_sweep_best_pair_tf_and_messages_saved(small_result):
    s = SMALL
    lim = Limits(s.u1max, s.u2max)
    for c in range(s.n_conditions):
        d, h = s.condition(c)
        for p in s.priorities:
            per = small_result.best_for(p.name, "periodic").set_index("condition").loc[c]
            et = small_result.best_for(p.name, "et").set_index("condition").loc[c]
            assert (et.k1, et.k2, et.eta) == (per.k1, per.k2, per.eta)
            g = Gains(per.k1, per.k2, per.eta)
            ms, md, mh, ok, tf, up, pairs = [], [], [], [], [], [], []
            for a in s.alpha:  # alpha major, gamma minor
                for gm in s.gamma:
                    r = simulate(initial_pose(d, np.deg2rad(h)), gains=g, limits=lim,
                                 trigger=EventTriggered(alpha=a, gamma=gm, rate_hz=5.0))
                    ms.append(r.m_s[0]), md.append(r.m_d[0]), mh.append(r.m_h[0])
                    ok.append(bool(r.converged[0]))
                    tf.append(int(r.updates[0]) / r.T[0]), up.append(int(r.updates[0]))
                    pairs.append((a, gm))
            _, b = ref_score(ms, md, mh, ok, (p.w_s, p.w_d, p.w_h))
            assert (et.alpha, et.gamma) == pairs[b]
            assert et.tf == pytest.approx(tf[b], rel=1e-12)
            rp = simulate(initial_pose(d, np.deg2rad(h)), gains=g, limits=lim,
                          trigger=Periodic(5.0))
            assert per.updates == rp.updates[0]
            assert et.messages_saved == pytest.approx(1 - up[b] / int(rp.updates[0]),
                                                      rel=1e-12)


def test_communication_weight_prefers_fewer_messages(small_result):
    heavy = dataclasses.replace
    s = SMALL.replace(priorities=tuple(heavy(p, w_c=1e6) for p in SMALL.priorities))
    res = sweep(s)
    for p in s.priorities:
        for c in range(s.n_conditions):
            ev = res.event_runs[(res.event_runs.condition == c) & (res.event_runs.priority
                                                                   == p.name)]
            conv = ev[ev.status == "converged"]
            chosen = ev[ev.best].iloc[0]
            assert chosen.tf == conv.tf.min()
            # motion-only score is unchanged by w_c
            base = small_result.event_runs
            b = base[(base.condition == c) & (base.priority == p.name)]
            np.testing.assert_array_equal(b.motion_score.to_numpy(),
                                          ev.motion_score.to_numpy())


def test_tradeoff_tf_does_not_rise_with_w_c(small_result):
    t = tradeoff(small_result, w_c=(0.0, 0.1, 1.0, 10.0))
    for _, g in t.groupby(["d", "priority"]):
        tf = g.sort_values("w_c").tf.to_numpy()
        assert np.all(np.diff(tf) <= 1e-12)
    zero = t[t.w_c == 0.0].set_index(["d", "priority"])
    et = small_result.best[small_result.best.controller == "et"]
    for (d, pr), g in et.groupby(["d", "priority"]):
        assert zero.loc[(d, pr), "tf"] == pytest.approx(g.tf.mean(), rel=1e-12)


def test_pareto_table_front_and_choice(small_result):
    par = pareto_table(small_result)
    assert len(par) == len(SMALL.distances) * 2 * SMALL.n_pairs
    for _, g in par.groupby(["d", "priority"]):
        assert g.pareto.any() and g.chosen.sum() == 1
        full = g[g.converged == 1.0]
        np.testing.assert_array_equal(
            g.pareto.to_numpy(),
            pareto_front(np.where(g.converged == 1.0, g.motion_score, np.nan), g.tf))
        # the front holds the best motion score among fully converged pairs
        assert g.loc[full.motion_score.idxmax(), "pareto"]
        # the marked pair is the one chosen at the most headings
        d, pr = g.d.iloc[0], g.priority.iloc[0]
        ev = small_result.event_runs
        picks = ev[ev.best & (ev.d == d) & (ev.priority == pr)]
        counts = picks.groupby(["alpha", "gamma"]).size()
        mark = g[g.chosen].iloc[0]
        assert counts.get((mark.alpha, mark.gamma), 0) == counts.max()


def test_run_chunk_is_deterministic():
    a = run_chunk(SMALL, 3)
    b = run_chunk(SMALL, 3)
    for x, y in zip(a, b, strict=True):
        assert x.equals(y)


# --- settings ----------------------------------------------------------------------------


def test_default_settings_match_the_notes():
    s = SweepSettings()
    assert s.distances == (0.5, 2.0, 5.0)
    assert s.headings_deg == tuple(float(h) for h in range(5, 180, 10))
    assert len(s.k1) == 29 and s.k1[0] == 1.0 and s.k1[-1] == 15.0
    assert len(s.k2_ratio) == 21 and len(s.eta_ratio) == 11
    assert s.n_gains == 6699 and s.n_conditions == 54
    assert s.alpha == tuple(i / 10 for i in range(1, 11))
    assert s.gamma == tuple(float(g) for g in range(1, 21))
    w = {p.name: (p.w_s, p.w_d, p.w_h, p.w_c) for p in s.priorities}
    assert w == {"speed": (0.4, 0.3, 0.3, 0.0), "distance": (0.2, 0.65, 0.15, 0.0)}
    assert (s.u1max, s.u2max, s.eps, s.rate_hz, s.stop) == (0.5, 1.65, 0.1, 5.0, "crossing")


def test_settings_toml_round_trip(tmp_path):
    s = SMALL.replace(priorities=(Priority("speed", 0.4, 0.3, 0.3, 0.25),))
    s.to_toml(tmp_path / "s.toml")
    back = SweepSettings.from_toml(tmp_path / "s.toml")
    assert back == s and back.key == s.key
    assert SMALL.key != s.key
    assert SweepSettings().key == SweepSettings().key


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"distances": (0.5, -2.0)}, "distances[1]"),
        ({"headings_deg": (5.0, 180.0)}, "headings_deg[1]"),
        ({"k2_ratio": (0.9, 2.0)}, "k2_ratio[0]"),
        ({"alpha": (0.5, 1.5)}, "alpha[1]"),
        ({"k1": (3.0, 2.0)}, "k1"),
        ({"k1": ()}, "k1"),
        ({"eps": 0.0}, "eps"),
        ({"stop": "never"}, "stop"),
        ({"priorities": ()}, "priorities"),
        ({"nonsense": 1}, "nonsense"),
    ],
)
def test_settings_errors_name_the_field(changes, field):
    with pytest.raises(ValidationError) as exc:
        SMALL.replace(**changes)
    assert exc.value.field == field


def test_settings_file_errors(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[grid]\nk1 = [1.0, 2.0]\nk3 = [1.0]\n")
    with pytest.raises(ConfigError, match=r"\[grid\]\.k3"):
        SweepSettings.from_toml(p)
    p.write_text("[priorities.speed]\nw_s = -1.0\nw_d = 0.3\nw_h = 0.3\n")
    with pytest.raises(ConfigError, match=r"w_s"):
        SweepSettings.from_toml(p)
    p.write_text("[conditions]\ndistances = [0.0]\n")
    with pytest.raises(ConfigError, match=r"distances\[0\]"):
        SweepSettings.from_toml(p)
    with pytest.raises(ValidationError, match="name"):
        Priority("Speed!", 1, 0, 0)
