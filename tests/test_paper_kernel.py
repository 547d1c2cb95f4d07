"""The single-robot engine's specialisation for the paper's method (law (5) with a rule
of the (9) family): chosen exactly for those runs, the same bits as the specialisation
for every built-in rule, and the compile notice follows the specialisation a run needs."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import etnav
from etnav.cli import _compile
from etnav.cli._compile import compiled_for
from etnav.engine import jit, step
from etnav.engine import kernel as K
from etnav.laws import Aicardi, MoveToPoint
from etnav.stages import Observer, Sensor
from etnav.triggers import Deadband, Dynamic, Relative, SelfTriggered

RNG = np.random.default_rng(11)
X0 = np.column_stack([RNG.uniform(-3, 3, 40), RNG.uniform(-3, 3, 40), RNG.uniform(-3, 3, 40)])
X0[0] = (2.0, -0.0, 0.0)  # a signed zero


def _law_ids(monkeypatch, **kw):
    """The ``law_id`` that each call of the cached loop got in ``etnav.simulate(**kw)``."""
    seen = []
    real = K.run_range

    def spy(lo, hi, order, law_u, law_w, law_id, *rest):
        seen.append(law_id)
        return real(lo, hi, order, law_u, law_w, law_id, *rest)

    monkeypatch.setattr(K, "run_range", spy)
    etnav.simulate(X0[:3], **kw)
    monkeypatch.undo()
    return seen


@pytest.mark.parametrize("trigger", [etnav.EventTriggered(), etnav.Periodic(),
                                     SelfTriggered(alpha=0.9),
                                     etnav.EventTriggered(alpha=0.8, tie="hold")])
def test_the_papers_method_runs_in_its_own_specialisation(monkeypatch, trigger):
    ids = _law_ids(monkeypatch, trigger=trigger)
    assert ids and all(i is None for i in ids)


@pytest.mark.parametrize("kw", [
    {"trigger": Relative(sigma=0.2)},
    {"trigger": Dynamic(alpha=0.9)},
    {"trigger": Deadband(etnav.EventTriggered(), du1=0.01, du2=0.01)},
    {"controller": Aicardi()},
    {"controller": MoveToPoint(), "trigger": etnav.Periodic()},
])
def test_every_other_built_in_rule_runs_in_the_general_one(monkeypatch, kw):
    ids = _law_ids(monkeypatch, **kw)
    assert ids and all(isinstance(i, int) for i in ids)


def test_paper_method_is_the_law_5_with_a_9_family_rule_and_nothing_else():
    for kind in step.PAPER_RULES:
        assert K.paper_method(None, step.EFIMOV, None, kind)
    for kind in (step.RELATIVE, step.DYNAMIC, step.DEADBAND, -1):
        assert not K.paper_method(None, step.EFIMOV, None, kind)
    assert not K.paper_method(None, step.AICARDI, None, step.EVENT)
    assert not K.paper_method(object(), step.EFIMOV, None, step.EVENT)  # a user law
    assert not K.paper_method(None, step.EFIMOV, object(), step.EVENT)  # a user rule


def _arrays(r):
    out = [np.asarray(getattr(r, f)) for f in ("T", "s", "updates", "final", "status", "m_h",
                                               "min_iet", "u_applied_max")
           if getattr(r, f, None) is not None]
    return out + [v for v in r._record if isinstance(v, np.ndarray)]


@pytest.mark.parametrize(("trigger", "stages"), [
    (etnav.EventTriggered(alpha=0.9), {}),
    (etnav.EventTriggered(alpha=0.9, tie="hold"), {}),
    (etnav.Periodic(), {}),
    (SelfTriggered(alpha=0.9), {}),
    (etnav.EventTriggered(alpha=0.9),
     {"sensor": Sensor(noise_xy=0.02, noise_theta=0.02), "observer": Observer("ekf")}),
])
def test_both_specialisations_give_the_same_bits(monkeypatch, trigger, stages):
    """The general loop (every built-in rule, dispatched by id) against the paper's own,
    on the same runs: every result and recorded array equal bit for bit."""
    kw = {"trigger": trigger, "record": True, "seed": 4, **stages}
    own = _arrays(etnav.simulate(X0, **kw))
    monkeypatch.setattr(K, "paper_method", lambda *a: False)
    general = _arrays(etnav.simulate(X0, **kw))
    assert len(own) == len(general) >= 8
    for a, b in zip(own, general, strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _index(monkeypatch, law_types, sp_types, avd_types=None):
    """A disk-cache index of ``run_range`` with one entry per ``(law_id, sp, avd)`` type
    (``avd`` None by default)."""
    from numba.core import types

    names = list(inspect.signature(K._run_range).parameters)
    keys = {}
    for q, (lt, st) in enumerate(zip(law_types, sp_types, strict=True)):
        sig = [types.none] * len(names)
        sig[names.index("law_id")] = lt
        sig[names.index("sp")] = st
        if avd_types is not None:
            sig[names.index("avd")] = avd_types[q]
        keys[(tuple(sig), "magic", "hash")] = None
    monkeypatch.setattr(K.run_range._cache._cache_file, "_load_index", lambda: keys)
    monkeypatch.setattr(jit, "is_cached", lambda d: True)


def test_compiled_for_reads_the_specialisation_off_the_cache_index(monkeypatch):
    from numba.core import types

    arr = types.Array(types.float64, 2, "C")
    _index(monkeypatch, [types.none], [types.none])
    assert compiled_for(True, False)
    assert not compiled_for(False, False) and not compiled_for(True, True)
    _index(monkeypatch, [types.int64, types.none], [arr, types.none])
    assert compiled_for(False, True) and compiled_for(True, False)
    assert not compiled_for(False, False) and not compiled_for(True, True)
    # the paper's method compiled only with the onboard filter: not the plain run's
    _index(monkeypatch, [types.none], [types.none], [types.UniTuple(arr, 2)])
    assert not compiled_for(True, False)
    monkeypatch.setattr(jit, "is_cached", lambda d: False)  # no index at all
    assert not compiled_for(True, False)


def test_this_processs_paper_run_is_in_the_cache_when_there_is_one():
    etnav.simulate(X0[:2])
    assert compiled_for(True, False) == jit.is_cached(K.run_range)


@pytest.mark.parametrize(("argv", "spec", "words"), [
    ([], (True, False), "the single-robot engine (first use"),
    (["--controller", "aicardi"], (False, False), "for this law and trigger (first use"),
    (["--trigger", "relative"], (False, False), "for this law and trigger (first use"),
    (["--noise-xy", "0.02"], (True, True), "engine with stages (first use"),
])
def test_the_simulate_notice_asks_for_the_specialisation_of_the_run(monkeypatch, argv, spec,
                                                                   words):
    from typer.testing import CliRunner

    from etnav.cli.app import app

    asked = []
    monkeypatch.setattr(_compile, "compiled_for", lambda paper, staged: asked.append(
        (paper, staged)) or False)
    r = CliRunner().invoke(app, ["simulate", "--json", *argv])
    assert r.exit_code == 0, r.output
    assert asked and asked[0] == spec
    assert words in r.stderr
    assert f"about {_compile._SIMULATE_S[spec]} s" in r.stderr
    asked.clear()
    monkeypatch.setattr(_compile, "compiled_for", lambda paper, staged: asked.append(1) or True)
    r = CliRunner().invoke(app, ["simulate", "--json", *argv])
    assert asked and "compiling" not in r.stderr  # that specialisation is cached: silent
