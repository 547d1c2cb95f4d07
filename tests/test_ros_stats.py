"""Bounded summaries of the live link (etnav.ros.stats): quantiles within the sketch's
0.1 % of NumPy's exact ones, exact count and extremes, and a supervisor that keeps no
tracks without a bag."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from etnav.ros.stats import Quantiles
from etnav.ros.ticks import ReportBook


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.01, 5e4), min_size=1, max_size=400), st.integers(1, 4))
def test_quantiles_against_numpy(values: list[float], chunks: int) -> None:
    q = Quantiles()
    for part in np.array_split(np.asarray(values), chunks):
        q.add(part)
    v = np.asarray(values)
    assert q.count == v.size and q.max == v.max() and q.min == v.min()
    srt = np.sort(np.rint(v * 1e3) * 1e-3)  # the sketch counts whole microseconds
    for p in (50, 99):
        # HDR's quantile is the value at rank ceil(p/100 n) (nearest rank), within 0.1 %
        exact = srt[max(0, int(np.ceil(p / 100 * v.size)) - 1)]
        assert abs(q.quantile(p) - exact) <= 1e-3 * exact + 1e-3


def test_empty_and_non_finite() -> None:
    q = Quantiles()
    assert q.summary() == {"p50": None, "p99": None, "max": None}
    q.add([np.nan, np.inf, 2.0])
    assert q.count == 1 and q.summary()["max"] == 2.0


def test_memory_stays_bounded() -> None:
    q = Quantiles()
    rng = np.random.default_rng(0)
    before = len(q._h.counts)
    for _ in range(50):
        q.add(rng.exponential(3.0, 10_000))
    assert q.count == 500_000 and len(q._h.counts) == before  # fixed bucket array


def test_a_book_without_record_keeps_no_log() -> None:
    kept, bare = ReportBook(3), ReportBook(3, record=False)
    for k in range(200):
        idx = np.array([0, 1, 2])
        t = np.full(3, 0.2 * k)
        X = np.tile([float(k), 0.0, 0.0], (3, 1))
        for b in (kept, bare):
            b.add(idx, t, X, np.zeros((3, 2)))
    assert kept.count == bare.count == 600
    assert len(kept._log) == 200 and bare._log == []
    np.testing.assert_array_equal(kept.X, bare.X)  # the newest reports alike
    assert [len(r[0]) for r in kept.per_robot()] == [200, 200, 200]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.01, 5e4), min_size=0, max_size=200),
       st.lists(st.floats(0.01, 5e4), min_size=0, max_size=200))
def test_sketches_travel_as_json_and_merge(a: list[float], b: list[float]) -> None:
    import json

    # two processes' sketches, through JSON, merged: as one sketch of all the values
    qa, qb, whole = Quantiles(), Quantiles(), Quantiles()
    for v in a:
        qa.add(v)  # (the one-value path a robot takes per command)
    qb.add(b)
    whole.add(a + b)
    merged = Quantiles.from_dict(json.loads(json.dumps(qa.to_dict())))
    merged.merge(Quantiles.from_dict(json.loads(json.dumps(qb.to_dict()))))
    assert merged.count == whole.count == len(a) + len(b)
    assert merged.summary() == whole.summary()
    if a or b:
        assert merged.min == min(a + b)


def test_a_report_as_json_has_its_sketches() -> None:
    from etnav.ros.host import HostReport
    from etnav.ros.stats import report_dict

    rep = HostReport(robots=2)
    rep.tick_lateness_ms.add([1.0, 3.0])
    d = report_dict(rep)
    assert d["robots"] == 2 and d["commands"] == 0
    assert Quantiles.from_dict(d["tick_lateness_ms"]).summary() == rep.tick_lateness_ms.summary()
    assert Quantiles.from_dict(d["command_latency_ms"]).count == 0
