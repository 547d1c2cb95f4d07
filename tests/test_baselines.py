"""The engine benchmark's baselines compute what etnav computes (so its speedups compare
equal work): the NumPy loop reproduces :func:`etnav.simulate` to round-off, the
``solve_ivp`` sample-and-hold loop to its integration tolerance.

Budget: about 10 s on the 2-core machine (most of it the ``solve_ivp`` loop).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from etnav.engine import arcs, heading, kernel

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _load(name: str) -> ModuleType:
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


B = _load("baselines")
METRICS = ("T", "s", "m_s", "m_d", "m_h")


@pytest.fixture(scope="module")
def work() -> Any:
    """200 benchmark runs plus the edge cases of the loop: time limits (one not a
    multiple of h), starts inside eps, 1 Hz sampling (arcs split into two pieces for the
    first-entry search) and headings near +-pi."""
    w = B.workload(200, seed=7)
    X0 = w.X0.copy()
    t_max = w.t_max.copy()
    h = w.h.copy()
    t_max[0:8] = 1.0
    t_max[8] = 1.55
    X0[9:11, 0] = [-0.05, 0.03]
    h[11:19] = 1.0
    t_max[11:19] = 200.0
    X0[19:23, 2] = np.deg2rad([179.9, -179.9, 179.99, -179.0])
    return dataclasses.replace(w, X0=X0, t_max=t_max, h=h)


@pytest.fixture(scope="module")
def reference(work: Any) -> Any:
    return B.run_etnav(work)


def _same_discrete(a: Any, b: Any) -> None:
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_array_equal(a.updates, b.updates)
    np.testing.assert_array_equal(a.n_ticks, b.n_ticks)


def test_edge_cases_are_exercised(reference: Any) -> None:
    assert np.all(reference.status[0:9] == kernel.TIME_LIMIT)
    assert reference.T[8] == pytest.approx(1.6)  # ceil(1.55 / 0.2) = 8 samples
    assert np.all(reference.T[9:11] == 0.0)
    assert np.all(reference.status[9:] == kernel.CONVERGED)
    assert reference.robot_samples > 200 * 10


@pytest.mark.numerics
def test_numpy_reproduces_etnav(work: Any, reference: Any) -> None:
    got = B.run_numpy(work)
    _same_discrete(reference, got)
    for f in METRICS:
        np.testing.assert_allclose(getattr(got, f), getattr(reference, f), rtol=1e-11,
                                   atol=1e-14, err_msg=f)
    # the NumPy loop's sin, cos, arctan2, exp are NumPy's kernels, chosen by CPU (within
    # 4 ulp of the C library's, which etnav calls): a run of up to 1000 samples carries a
    # last-bit difference to 1e-12 in the final pose (tests/conftest.py numpy_ulp_shift
    # measured 1.0e-12 on this workload); the metrics' rtol covers it
    np.testing.assert_allclose(got.final, reference.final, rtol=0, atol=1e-11)


@pytest.mark.numerics
def test_solve_ivp_agrees_with_etnav(work: Any, reference: Any) -> None:
    got = B.run_solve_ivp(work)
    _same_discrete(reference, got)
    for f in ("T", "s", "m_s", "m_d"):
        np.testing.assert_allclose(getattr(got, f), getattr(reference, f), rtol=1e-6,
                                   atol=1e-9, err_msg=f)
    # m_h: solve_ivp integrates the kinked |e| adaptively, to ~1.5e-6 at rtol 1e-8; etnav's
    # quadrature is within ~1e-7 at 5 Hz and ~1e-6 at 1 Hz (measured against an adaptive
    # scipy.integrate.quad along etnav's own arcs).
    np.testing.assert_allclose(got.m_h, reference.m_h, rtol=5e-6, atol=1e-12)


@pytest.mark.numerics
def test_vectorised_helpers_match_kernel_scalars() -> None:
    """Branches the workload rarely reaches: unwrapped nodes leaving [-pi, pi) (Simpson
    fallback), linear and root-free quadratics, arcs that dip into the circle and leave."""
    rng = np.random.default_rng(11)
    n = 400
    e0 = rng.uniform(-3.5, 3.5, n)
    em = e0 + rng.uniform(-0.6, 0.6, n)
    e1 = em + rng.uniform(-0.6, 0.6, n)
    em[:20] = 0.5 * (e0[:20] + e1[:20])  # exactly linear
    tau = rng.uniform(0.01, 0.2, n)
    vec = B._abs_quad_integral(e0, em, e1, tau)
    quad_ref = [heading.abs_quad_integral(*v) for v in zip(e0, em, e1, tau, strict=True)]
    np.testing.assert_allclose(vec, quad_ref, rtol=1e-13, atol=1e-16)

    # the quintic Hermite rule, with sign changes inside (the vectorised version handles
    # the kink at e = 0 only, so compare where e cannot reach +-pi, as the loop uses it)
    d0, dm, d1 = (rng.uniform(-1.0, 1.0, n) for _ in range(3))
    half_d = 0.5 * np.max(np.abs([d0, dm, d1]), axis=0)
    ok = np.max(np.abs([e0, em, e1]), axis=0) + half_d < math.pi
    assert ok.sum() > 100
    vec = B._quintic_abs_integral(e0[ok], em[ok], e1[ok], d0[ok], dm[ok], d1[ok])
    quint_ref = [heading._quintic_abs_integral(*v)
                 for v in zip(e0[ok], em[ok], e1[ok], d0[ok], dm[ok], d1[ok], strict=True)]
    # the kernel stops its root search after a Newton step below 1e-3 (an error of order
    # 1e-12 |p'| in the integral, see heading._quintic_root); the vectorised one converges
    np.testing.assert_allclose(vec, quint_ref, rtol=1e-10, atol=1e-13)

    # whole samples on real arcs: quintic, tiny-|e| quadratic, and the hard samples (near
    # the waypoint, |e| near pi) that the NumPy loop hands to the kernel's scalar helper
    k = 600
    r0 = rng.uniform(0.05, 3.0, k)
    phi = rng.uniform(-math.pi, math.pi, k)
    x, y = r0 * np.cos(phi), r0 * np.sin(phi)
    # a third heading almost at the waypoint (e changes sign), a third almost away (|e|
    # crosses pi), a third anywhere
    th = B._wrap(np.arctan2(-y, -x) + np.concatenate([
        rng.uniform(-0.3, 0.3, k // 3), math.pi + rng.uniform(-0.3, 0.3, k // 3),
        rng.uniform(-math.pi, math.pi, k - 2 * (k // 3))]))
    th[:20] = np.arctan2(-y[:20], -x[:20]) + 1e-7  # |e| < E_SMALL
    c, s = np.cos(th), np.sin(th)
    q = x * s - y * c
    r2 = x * x + y * y
    u1 = rng.uniform(-0.5, 0.5, k)
    u2 = rng.uniform(-1.65, 1.65, k)
    tau = rng.uniform(0.02, 0.2, k)
    e_0 = B._wrap(th - np.arctan2(-y, -x))
    *vec_out, n_hard = B._sample_heading(x, y, th, c, s, q, r2, e_0, u1, u2, tau)
    ref_out = np.array([heading.sample_heading(*v) for v in zip(
        x, y, th, c, s, q, r2, e_0, u1, u2, tau, strict=True)])
    assert 30 < n_hard < k - 200
    for j, name in enumerate(("int|e|", "e_end", "x_end", "y_end", "theta_end", "cos_end",
                              "sin_end")):
        np.testing.assert_allclose(vec_out[j], ref_out[:, j], rtol=1e-12, atol=1e-15,
                                   err_msg=name)

    # arcs from points near the circle, some turning more than pi/2 per sample
    m = 4000
    r = rng.uniform(0.1, 0.25, m)
    phi = rng.uniform(-math.pi, math.pi, m)
    th = rng.uniform(-math.pi, math.pi, m)
    x, y = r * np.cos(phi), r * np.sin(phi)
    c, s = np.cos(th), np.sin(th)
    u1 = rng.uniform(-0.5, 0.5, m)
    u2 = rng.uniform(-8.0, 8.0, m)
    h = np.full(m, 0.2)
    eps2 = np.full(m, 0.01)
    vec = B._first_entry(x, y, c, s, u1, u2, h, eps2)
    ref = np.array([arcs.first_entry(*v) for v in zip(x, y, c, s, u1, u2, h, eps2,
                                                            strict=True)])
    px, py, _, _ = B._arc_point(x, y, c, s, u1, u2, h)
    enters_and_leaves = (ref >= 0) & (px * px + py * py > eps2)
    assert np.sum(ref >= 0) > 200 and np.sum(ref < 0) > 200 and enters_and_leaves.sum() > 5
    assert np.sum(np.abs(u2) * h > 0.5 * math.pi) > 50  # several pieces per arc
    np.testing.assert_array_equal(vec < 0, ref < 0)
    np.testing.assert_allclose(vec, ref, rtol=1e-12, atol=1e-15)


def test_engine_benchmark_json(capsys: pytest.CaptureFixture[str]) -> None:
    engine = _load("engine")
    assert engine.main(["--n", "300", "--repeat", "1", "--ivp-n", "4", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    for key in ("robot_samples_per_s", "speedup_vs_solve_ivp", "speedup_vs_numpy",
                "runs_per_s", "compile_s"):
        assert res[key] > 0, key
    assert res["runs"] == 300
    assert res["machine"]["numba_threads"] >= 1
    assert res["agreement_max_rel_diff"]["numpy"]["T"] < 1e-11
    assert res["agreement_max_rel_diff"]["solve_ivp"]["updates_differ"] == 0
