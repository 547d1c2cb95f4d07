"""Frozen, validated parameters: Limits, Gains, from_ratios and the (7)-(8) check."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from etnav import GainBoundError, GainBoundWarning, Gains, Limits, ValidationError
from etnav.laws import efimov_math as control

BAD = [0.0, -1.0, math.nan, math.inf, -math.inf]


@pytest.mark.parametrize("value", BAD)
@pytest.mark.parametrize(
    ("cls", "name"),
    [(Limits, "u1max"), (Limits, "u2max"), (Gains, "k1"), (Gains, "k2"), (Gains, "eta")],
)
def test_non_positive_or_non_finite_fields(cls, name: str, value: float) -> None:
    with pytest.raises(ValidationError) as exc:
        cls(**{name: value})
    err = exc.value
    assert err.field == name and err.where == cls.__name__
    text = str(err)
    assert name in text and repr(value) in text and "(0, inf)" in text
    assert isinstance(err, ValueError)


@pytest.mark.parametrize("value", ["1", True, None, object(), [1.0, "x"]])
def test_non_numeric_fields(value) -> None:
    with pytest.raises(ValidationError) as exc:
        Gains(k1=value)
    assert exc.value.field.startswith("k1")


def test_array_fields() -> None:
    g = Gains(k1=[1.0, 2.0, 3.0])
    assert isinstance(g.k1, np.ndarray) and not g.k1.flags.writeable
    with pytest.raises(ValueError):
        g.k1[0] = 5.0
    with pytest.raises(ValidationError) as exc:
        Limits(u1max=np.array([0.5, -0.5, 0.5]))
    assert exc.value.field == "u1max[1]" and "-0.5" in str(exc.value)
    with pytest.raises(ValidationError) as exc:
        Gains(eta=np.ones((2, 2)))
    assert exc.value.field == "eta.shape"
    assert isinstance(Gains(k1=np.float64(3.0)).k1, float)


def test_frozen_and_equality() -> None:
    g = Gains()
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.k1 = 3.0  # type: ignore[misc]
    assert g == Gains(2.0, 1.5, 0.25) and g != Gains(k1=2.5)
    assert Limits(u1max=[0.5, 0.6]) == Limits(u1max=np.array([0.5, 0.6]))
    assert Limits() != Gains()


def test_defaults_satisfy_the_conditions_silently() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Gains().check(Limits()) == []
        assert Gains().check(Limits(), strict=True) == []
    assert Limits().u1max == 0.5 and Limits().u2max == 1.65


def test_derived_bounds() -> None:
    lim = Limits(0.4, 2.0)
    g = Gains(3.0, 2.0, 1.0)
    assert g.kappa_max(lim) == pytest.approx(math.sqrt(2) * 3.0 * 0.4, rel=1e-15)
    assert g.k2_min(lim) == pytest.approx(math.sqrt(2) * 3.0 * 0.4 / 2.0, rel=1e-15)
    assert g.eta_min(lim) == pytest.approx(float(control.eta_min(3.0, 2.0, 0.4, 2.0)), rel=1e-15)
    assert g.k2_min() == pytest.approx(float(control.k2_min(3.0, 0.5, 1.65)), rel=1e-15)


@pytest.mark.parametrize("k1", [1.0, 2.0, 7.5, 15.0])
@pytest.mark.parametrize(("k2r", "etar"), [(1.0, 1.0), (1.5, 1.2), (3.0, 2.0)])
def test_from_ratios(k1: float, k2r: float, etar: float) -> None:
    lim = Limits(0.5, 1.65)
    g = Gains.from_ratios(k1, k2r, etar, lim)
    k2m = float(control.k2_min(k1, 0.5, 1.65))
    assert g.k1 == k1
    assert g.k2 == pytest.approx(max(k2r, 1 + 1e-9) * k2m, rel=1e-15)
    etam = float(control.eta_min(k1, g.k2, 0.5, 1.65))
    assert g.eta == pytest.approx(max(etar, 1 + 1e-9) * etam, rel=1e-15)
    # ratio 1 is nudged so the strict conditions hold
    assert g.check(lim, strict=True) == []


def test_from_ratios_arrays() -> None:
    k1 = np.array([1.0, 4.0, 9.0])
    g = Gains.from_ratios(k1, np.array([1.0, 2.0, 3.0]), 1.5)
    assert g.k2.shape == (3,) and g.eta.shape == (3,)
    assert g.check(strict=True) == []
    np.testing.assert_allclose(g.k2 / control.k2_min(k1), [1 + 1e-9, 2.0, 3.0], rtol=1e-15)


def test_check_warns_for_8_naming_bound_and_margin() -> None:
    g = Gains(k1=2.0, k2=0.5, eta=5.0)
    k2m = float(control.k2_min(2.0))
    with pytest.warns(GainBoundWarning) as rec:
        problems = g.check()
    assert len(problems) == 1 and len(rec) == 1
    msg = str(rec[0].message)
    assert "(8)" in msg and "k2_min" in msg and "k2 = 0.5" in msg
    assert f"{k2m:.6g}" in msg and f"margin {0.5 - k2m:+.3g}" in msg
    with pytest.raises(GainBoundError) as exc:
        g.check(strict=True)
    assert exc.value.field == "k2" and "(8)" in str(exc.value)
    assert isinstance(exc.value, ValidationError)


def test_check_warns_for_7_naming_bound_and_margin() -> None:
    g = Gains(k1=2.0, k2=1.5, eta=0.01)
    etam = float(control.eta_min(2.0, 1.5))
    with pytest.warns(GainBoundWarning) as rec:
        problems = g.check()
    assert len(problems) == 1
    msg = str(rec[0].message)
    assert "(7)" in msg and "eta_min" in msg and f"{etam:.6g}" in msg
    assert f"margin {0.01 - etam:+.3g}" in msg
    with pytest.raises(GainBoundError) as exc:
        g.check(strict=True)
    assert exc.value.field == "eta"


def test_check_both_and_per_run_index() -> None:
    g = Gains(k1=2.0, k2=np.array([1.5, 0.1, 1.5]), eta=np.array([0.25, 0.25, 0.001]))
    with pytest.warns(GainBoundWarning):
        problems = g.check()
    assert any("(8)" in p and "index 1" in p for p in problems)
    assert any("(7)" in p and "index 2" in p for p in problems)
    # exactly on the bound is a violation: (7) and (8) are strict
    k2m = float(control.k2_min(2.0))
    with pytest.warns(GainBoundWarning):
        assert Gains(k1=2.0, k2=k2m, eta=1.0).check()
