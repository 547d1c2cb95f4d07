"""``etnav compare`` on small grids, and ``etnav reproduce --tie hold``.

The tuned choices are recomputed here from the raw runs with pandas (the score (11)
written out again, not etnav's ``score``); the held-out poses from their documented
recipe; the hold column of Table I by simulating the chosen parameters directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pandas as pd
import pytest
import toy_law  # noqa: F401  (registers the law "satp")
import toy_trigger
from typer.testing import CliRunner

import etnav
from etnav import registry
from etnav.cli import app
from etnav.errors import ValidationError
from etnav.study import compare_run
from etnav.study.compare import compare
from etnav.study.compare_run import heldout_poses, plan_compare
from etnav.study.compare_settings import CompareSettings, Method
from etnav.study.reproduce import reproduce
from etnav.study.settings import SweepSettings


@dataclass(frozen=True)
class EveryKthAtSends(toy_trigger.EveryKth):
    """The toy trigger, declared to need the state only at its sends (like ``self``)."""

    name: ClassVar[str] = "every-kth-at-sends"
    reports_every_tick: ClassVar[bool] = False


registry.register_trigger("every-kth-at-sends", EveryKthAtSends)

SMALL = CompareSettings(
    laws=(Method("efimov", "efimov", {"k1": [2.0, 5.0], "k2_ratio": [1.5],
                                      "eta_ratio": [1.0, 1.5]}),
          Method("satp", "satp", {"kp": [1.0, 3.0], "kh": [3.0]}),
          Method("ghost", "no-such-law", {"a": [1.0]})),
    triggers=(Method("periodic", "periodic", {"rate_hz": [2.0, 5.0]}),
              Method("event-hold", "event", {"alpha": [0.5, 1.0], "gamma": [1.0],
                                             "tie": ["hold"]}),
              Method("kth", "every-kth-at-sends", {"k": [2.0, 3.0]}),
              Method("self", "self", {"alpha": [0.5, 1.0], "gamma": [1.0], "tie": ["hold"]})),
    distances=(0.5, 2.0), headings_deg=(45.0, 135.0), n_heldout=6, seed=7)
PAIRS = [(lw, tr) for lw in ("efimov", "satp") for tr in ("periodic", "event-hold", "kth", "self")]


@pytest.fixture(scope="module")
def small_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    return compare(out, SMALL), out


def test_outputs_and_columns(small_out):
    rep, out = small_out
    names = {"settings.toml", "compare.csv", "heldout.csv", "pareto.csv", "runs.parquet",
             "summary.md", "pareto.png", "pareto.svg", "trajectories.png",
             "trajectories.svg", "report.json"}
    assert names <= {p.name for p in out.iterdir()}
    assert (out / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    t = pd.read_csv(out / "compare.csv")
    assert len(t) == len(PAIRS) * 2 * SMALL.n_conditions  # law x trigger x priority x cond
    assert set(zip(t.law, t.trigger, strict=True)) == set(PAIRS)
    assert {"law", "trigger", "priority", "condition", "d", "heading_deg", "law_k1",
            "law_k2_ratio", "law_kp", "trigger_rate_hz", "trigger_alpha", "trigger_tie",
            "trigger_k", "status", "T", "s", "m_s", "m_d", "m_h", "tf", "reports_per_s",
            "score", "tune_score"} <= set(t.columns)
    assert (t.status == "converged").all()
    # a pair's parameters only: satp rows have no k1, efimov rows no kp
    assert t[t.law == "satp"].law_k1.isna().all() and t[t.law == "efimov"].law_kp.isna().all()
    h = pd.read_csv(out / "heldout.csv")
    assert len(h) == len(PAIRS) * 2 * SMALL.n_heldout
    md = (out / "summary.md").read_text()
    assert "law `ghost` (kind `no-such-law`) is not registered: skipped" in md
    for lw, tr in PAIRS:
        assert md.count(f"| {lw} | {tr} |") == 2  # one row per priority
    assert rep.summary.groupby("priority").size().tolist() == [len(PAIRS)] * 2


def _score_11(g: pd.DataFrame, w: tuple[float, float, float, float]) -> pd.Series:
    ok = g.status == "converged"
    ms, md, mh, tf = g.m_s[ok].max(), g.m_d[ok].min(), g.m_h[ok].min(), g.tf[ok].min()
    s = w[0] * g.m_s / ms - w[1] * g.m_d / md - w[2] * g.m_h / mh - w[3] * g.tf / tf
    return s.where(ok, -math.inf)


def test_tuned_choice_is_the_best_score_over_the_grid(small_out):
    _, out = small_out
    runs = pd.read_parquet(out / "runs.parquet")
    t = pd.read_csv(out / "compare.csv")
    weights = {p.name: (p.w_s, p.w_d, p.w_h, p.w_c) for p in SMALL.priorities}
    checked = 0
    for (lw, tr, c), g in runs.groupby(["law", "trigger", "condition"]):
        g = g.sort_values(["law_point", "trigger_point"])  # the grid order
        for pr, w in weights.items():
            sc = _score_11(g, w)
            best = g.loc[sc.idxmax()]  # first maximum: ties to the lowest index
            row = t[(t.law == lw) & (t.trigger == tr) & (t.condition == c)
                    & (t.priority == pr)].iloc[0]
            assert (row.law_point, row.trigger_point) == (best.law_point,
                                                           best.trigger_point)
            assert row.tune_score == pytest.approx(sc.max(), rel=1e-12)
            checked += 1
    assert checked == len(PAIRS) * SMALL.n_conditions * 2
    # the cross-method score: (11) over the tuned rows of each condition and priority
    for (_, pr), g in t.groupby(["condition", "priority"]):
        assert g.score.to_numpy() == pytest.approx(_score_11(g, weights[pr]).to_numpy(),
                                                   rel=1e-12)


def test_state_reports_per_trigger(small_out):
    _, out = small_out
    runs = pd.read_parquet(out / "runs.parquet")
    per = runs[runs.trigger == "periodic"]
    assert (per.reports == per.updates).all()  # periodic: a command at every tick
    ev = runs[runs.trigger == "event-hold"]
    assert (ev.reports >= ev.updates).all() and (ev.reports > ev.updates).any()
    # every tick of [0, T) needed the state: ceil(T rate) ticks at 5 Hz (crossing stop)
    assert (ev.reports == np.ceil(ev["T"] * 5.0 - 1e-9)).all()
    kth = runs[runs.trigger == "kth"]  # declared reports_every_tick = False
    assert (kth.reports == kth.updates).all()
    assert np.allclose(kth.reports_per_s, kth.tf)
    assert np.allclose(ev.reports_per_s, ev.reports * ev.tf / ev.updates)
    # self-triggered on the same grid as event-hold: the same commands, a report per send
    st = runs[runs.trigger == "self"].reset_index(drop=True)
    key = ["law", "condition", "law_point", "trigger_point"]
    evs = ev.sort_values(key).reset_index(drop=True)
    st = st.sort_values(key).reset_index(drop=True)
    for col in ("updates", "T", "m_s", "m_d", "m_h", "tf"):
        assert st[col].tolist() == evs[col].tolist(), col
    assert (st.reports == st.updates).all()


def test_heldout_poses_follow_the_documented_recipe(small_out):
    _, out = small_out
    u = np.random.default_rng(7).uniform(size=(6, 3))
    x0, near, head = heldout_poses(SMALL)
    for i in range(6):
        d = 0.5 + 4.5 * u[i, 0]
        b, th = -math.pi + 2 * math.pi * u[i, 1], -math.pi + 2 * math.pi * u[i, 2]
        assert x0[i].tolist() == pytest.approx([d * math.cos(b), d * math.sin(b), th])
        err = (th - math.atan2(-x0[i, 1], -x0[i, 0]) + math.pi) % (2 * math.pi) - math.pi
        assert head[i] == pytest.approx(abs(math.degrees(err)))
        i_d = min(range(2), key=lambda k: abs(math.log(d) - math.log(SMALL.distances[k])))
        i_h = min(range(2), key=lambda k: abs(head[i] - SMALL.headings_deg[k]))
        assert near[i] == i_d * 2 + i_h
    h = pd.read_csv(out / "heldout.csv")
    t = pd.read_csv(out / "compare.csv")
    m = h.merge(t, on=["law", "trigger", "priority", "condition"], suffixes=("", "_tuned"))
    assert len(m) == len(h)
    assert (m.law_point == m.law_point_tuned).all()
    assert (m.trigger_point == m.trigger_point_tuned).all()


def test_resume_after_interruption_redoes_nothing(small_out, tmp_path, monkeypatch):
    _, ref = small_out
    real = compare_run.run_pair
    calls: list[int] = []

    def flaky(plan, c):
        if len(calls) == 2:
            raise KeyboardInterrupt  # killed while the third pair runs
        calls.append(c)
        return real(plan, c)

    monkeypatch.setattr(compare_run, "run_pair", flaky)
    with pytest.raises(KeyboardInterrupt):
        compare(tmp_path, SMALL, figures=False)
    assert len(list((tmp_path / "chunks").glob("*/chunk-*"))) == 2
    assert not (tmp_path / "report.json").exists()

    def counting(plan, c):
        calls.append(c)
        return real(plan, c)

    calls.clear()
    monkeypatch.setattr(compare_run, "run_pair", counting)
    rep = compare(tmp_path, figures=False)  # no settings: the folder's
    assert calls == list(range(2, len(PAIRS))) and rep.stats["reused"] == 2
    calls.clear()
    again = compare(tmp_path, figures=False)
    assert calls == [] and again.stats["computed"] == 0
    for name in ("compare.csv", "heldout.csv", "pareto.csv"):
        assert (tmp_path / name).read_bytes() == (ref / name).read_bytes(), name


def test_settings_round_trip(tmp_path):
    for s in (SMALL, CompareSettings()):
        s.to_toml(tmp_path / "s.toml")
        back = CompareSettings.from_toml(tmp_path / "s.toml")
        assert back == s and back.digest() == s.digest()
    other = SMALL.replace(seed=8)
    assert other.digest() != SMALL.digest()
    res = CliRunner().invoke(app, ["compare", "--write-settings", str(tmp_path / "d.toml")])
    assert res.exit_code == 0, res.output
    assert CompareSettings.from_toml(tmp_path / "d.toml") == CompareSettings()


@pytest.mark.parametrize(("table", "field"), [
    ({"heldout": {"n": -1}}, "[heldout].n"),
    ({"heldout": {"seeds": 1}}, "[heldout].seeds"),
    ({"simulation": {"u1max": 0.0}}, "[simulation].u1max"),
    ({"conditions": {"headings_deg": [200.0]}}, "[conditions].headings_deg[0]"),
    ({"laws": {"efimov": {"k1": []}}}, "[laws.efimov].k1"),
    ({"triggers": {"event": {"alpha": ["a", 1.0]}}}, "[triggers.event].alpha"),
    ({"triggers": {"event": {"alpha": [float("nan")]}}}, "[triggers.event].alpha"),
    ({"priorities": {"speed": {"w_s": -1.0, "w_d": 0.3, "w_h": 0.3}}},
     "[priorities.speed].w_s"),
])
def test_bad_settings_name_the_field(table, field):
    with pytest.raises(ValidationError) as exc:
        CompareSettings.from_dict(table)
    assert exc.value.field == field


@pytest.mark.parametrize(("laws", "triggers", "field"), [
    ((Method("efimov", "efimov", {"k9": [1.0]}),), None, "[laws.efimov].k9"),
    (None, (Method("event", "event", {"alpha": [2.0]}),), "[triggers.event].alpha"),
    (None, (Method("event", "event", {"tie": ["maybe"]}),), "[triggers.event].tie"),
])
def test_bad_grid_values_name_the_field_when_planned(laws, triggers, field):
    s = SMALL.replace(**{k: v for k, v in (("laws", laws), ("triggers", triggers)) if v})
    with pytest.raises(ValidationError) as exc:
        plan_compare(s)
    assert exc.value.field == field


# --- reproduce --tie hold ---------------------------------------------------------------

TINY = SweepSettings(distances=(2.0, 5.0), headings_deg=(5.0, 95.0, 175.0), k1=(2.0, 4.0),
                     k2_ratio=(1.0, 2.0), eta_ratio=(1.0, 1.5), alpha=(0.5, 1.0),
                     gamma=(1.0, 10.0))


def test_sweep_settings_tie(tmp_path):
    hold = TINY.replace(tie="hold")
    hold.to_toml(tmp_path / "s.toml")
    assert SweepSettings.from_toml(tmp_path / "s.toml") == hold
    assert 'tie = "hold"' in (tmp_path / "s.toml").read_text()
    assert hold.key != TINY.key  # hold and send chunks never mix
    with pytest.raises(ValidationError) as exc:
        SweepSettings.from_dict({"event": {"tie": "maybe"}})
    assert exc.value.field == "tie"


@pytest.fixture(scope="module")
def tie_pair(tmp_path_factory):
    root = tmp_path_factory.mktemp("tie")
    send = reproduce(root / "send", TINY, figures=False)
    TINY.to_toml(root / "tiny.toml")
    res = CliRunner().invoke(app, ["reproduce", "--out", str(root / "hold"), "--settings",
                                   str(root / "tiny.toml"), "--tie", "hold", "--quiet"])
    assert res.exit_code == 0, res.output
    return send, root


def test_reproduce_tie_hold_differs_from_send_only_in_the_et_columns(tie_pair):
    _, root = tie_pair
    assert SweepSettings.from_toml(root / "hold" / "settings.toml") == TINY.replace(tie="hold")
    a, b = (pd.read_csv(root / k / "table1.csv") for k in ("send", "hold"))
    pd.testing.assert_frame_equal(a[a.controller == "periodic"], b[b.controller == "periodic"])
    ea, eb = a[a.controller == "et"], b[b.controller == "et"]
    assert not np.allclose(ea.avg_tf_hz, eb.avg_tf_hz)  # the ties are many at alpha = 1
    assert (eb.avg_tf_hz < ea.avg_tf_hz).all()
    assert np.allclose(eb.avg_tf_hold_hz, eb.avg_tf_hz, rtol=1e-12)  # hold re-run = itself
    pd.testing.assert_frame_equal(pd.read_parquet(root / "send" / "runs.parquet"),
                                  pd.read_parquet(root / "hold" / "runs.parquet"))
    md = (root / "send" / "table1.md").read_text()
    assert "avg TF, tie hold (Hz)" in md


def test_hold_column_is_the_chosen_parameters_rerun_with_hold(tie_pair):
    _, root = tie_pair
    best = pd.read_csv(root / "send" / "best.csv")
    et = best[(best.controller == "et") & (best.status == "converged")]
    tf = []
    for r in et.itertuples():
        res = etnav.simulate(etnav.initial_pose(r.d, math.radians(r.heading_deg)),
                             gains=etnav.Gains(r.k1, r.k2, r.eta),
                             trigger=etnav.EventTriggered(alpha=r.alpha, gamma=r.gamma,
                                                          tie="hold"))
        tf.append(float(res.tf[0]) if res.converged[0] else math.nan)
    mine = et.assign(tf_hold=tf).groupby(["d", "priority"]).tf_hold.mean()
    t1 = pd.read_csv(root / "send" / "table1.csv")
    t1 = t1[t1.controller == "et"].set_index(["d_m", "priority"]).avg_tf_hold_hz
    for (d, pr), v in mine.items():
        assert t1.loc[(d, pr)] == pytest.approx(v, rel=1e-12)


def test_cli_bad_values_are_one_line_errors_naming_the_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[heldout]\nn = -1\n", encoding="utf-8")
    res = CliRunner().invoke(app, ["compare", "--out", str(tmp_path / "o"), "--settings",
                                   str(bad)])
    assert res.exit_code == 2 and "[heldout].n" in res.output
    assert not (tmp_path / "o").exists()  # refused before any work
    res = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path / "r"), "--tie",
                                   "maybe"])
    assert res.exit_code == 2 and "tie" in res.output and "hold" in res.output


@pytest.mark.slow
def test_compare_on_a_local_dask_cluster_gives_the_same_tables(tmp_path):
    # built-in methods only: the workers are fresh processes (no test-only registrations)
    s = SMALL.replace(laws=SMALL.laws[:1], triggers=(SMALL.triggers[0], SMALL.triggers[3]))
    local = compare(tmp_path / "local", s, figures=False)
    dist = compare(tmp_path / "dask", s, figures=False, local_cluster=2)
    assert dist.stats["executor"] == "local-cluster[2]" and dist.stats["computed"] == 2
    for name in ("compare.csv", "heldout.csv", "pareto.csv"):
        assert (tmp_path / "dask" / name).read_bytes() == (
            tmp_path / "local" / name).read_bytes(), name
    assert local.stats["pairs"] == [["efimov", "periodic"], ["efimov", "self"]]
