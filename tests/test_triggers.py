"""Triggers: periodic, event-triggered (9), a user-defined one, the message count rule and
validation of the trigger settings."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numba
import numpy as np
import pytest
import reference as ref

from etnav import (
    Continuous,
    EventTriggered,
    Periodic,
    SampledTrigger,
    Status,
    ValidationError,
    initial_pose,
    simulate,
)
from etnav.triggers import make_trigger, params_matrix


@numba.njit(cache=True)
def _decide_every_nth(p, t, t_last, u1h, u2h, u1n, u2n, Wh, Wn):
    # p[0] = n / rate_hz: send when n samples have passed since the last message
    return t - t_last >= p[0] * (1.0 - 1e-9)


@dataclass(frozen=True, eq=False)
class EveryNth(SampledTrigger):
    """User-defined trigger: a message every ``n``-th tick (uses ``t`` and ``t_last``)."""

    n: float = 3.0
    rate_hz: Any = 5.0
    name: ClassVar[str] = "every-nth"
    decide: ClassVar[Any] = _decide_every_nth

    def __post_init__(self) -> None:
        self._check_rate("EveryNth")

    def params(self) -> tuple[Any, ...]:
        return (self.n / np.asarray(self.rate_hz, dtype=np.float64),)


POSES = initial_pose(np.array([0.3, 0.5, 2.0, 5.0, 12.0, 2.0, 0.5, 40.0]),
                     np.array([0.1, 3.0, 1.0, -2.0, math.pi / 2, -math.pi, 0.0, 2.5]))


def test_periodic_sends_every_tick() -> None:
    for rate in (5.0, 2.0, 13.0):
        res = simulate(POSES, trigger=Periodic(rate_hz=rate), record=True)
        assert res.converged.all()
        np.testing.assert_array_equal(res.updates, res.n_ticks)
        for i in range(len(POSES)):
            assert res.trajectory(i).sent.all()
        np.testing.assert_allclose(res.mean_iet[res.updates > 1], 1 / rate, rtol=1e-12)


def test_counting_rule() -> None:
    """The initial command counts, every re-send counts, the final zero does not."""
    # ends within the first sample: exactly one message (the initial command)
    # (d = 0.12: u1 = u1max k1 d = 0.12 m/s covers 0.024 m > d - eps in one sample)
    res = simulate(initial_pose(0.12, 0.0), trigger=Periodic())
    assert res.converged[0] and res.n_ticks[0] == 1 and res.updates[0] == 1
    # periodic: one message per sample started, none for the stop at the circle
    res = simulate(initial_pose(3.0, 1.0), trigger=Periodic(), record=True)
    tr = res.trajectory(0)
    assert res.updates[0] == len(tr.U) == res.n_ticks[0]
    assert res.tf[0] == pytest.approx(res.updates[0] / res.T[0], rel=1e-15)
    # already inside: nothing is sent
    res = simulate([0.01, 0.0, 0.0], trigger=EventTriggered())
    assert res.updates[0] == 0 and res.T[0] == 0.0
    # continuous control sends no messages; its TF is undefined
    res = simulate(initial_pose(1.0, 1.0), trigger=Continuous())
    assert res.updates[0] == 0 and math.isnan(res.tf[0]) and math.isnan(res.min_iet[0])


def test_event_trigger_sends_fewer_with_small_alpha() -> None:
    X = initial_pose(np.repeat([0.5, 2.0, 5.0], 6), np.tile(np.linspace(0.1, 3.0, 6), 3))
    counts = {}
    for alpha in (0.05, 0.5, 1.0):
        res = simulate(X, trigger=EventTriggered(alpha=alpha))
        assert res.converged.all()
        counts[alpha] = int(res.updates.sum())
    per = simulate(X, trigger=Periodic())
    assert counts[0.05] < counts[1.0] <= int(per.updates.sum())
    assert counts[0.05] <= counts[0.5] <= counts[1.0]
    assert counts[0.05] < 0.7 * counts[1.0]


def test_event_sends_exactly_when_rule_9_holds() -> None:
    """Each tick's decision is W(X, U(t_k)) >= alpha W(X, U(t)), recomputed here."""
    from etnav.laws.efimov_math import control_law, lyapunov_W

    alpha, gamma = 0.6, 4.0
    res = simulate(POSES, trigger=EventTriggered(alpha=alpha, gamma=gamma), record=True)
    checked = 0
    for i in range(len(POSES)):
        tr = res.trajectory(i)
        if len(tr.U) == 0:
            continue
        assert tr.sent[0]
        for k in range(1, len(tr.U)):
            X = tr.X[k]
            Un = control_law(X, 2.0, 1.5, 0.25, 0.5, 1.65)
            Wh = float(lyapunov_W(X, tr.U[k - 1], gamma))
            Wn = float(lyapunov_W(X, Un, gamma))
            if abs(Wh - alpha * Wn) > 1e-12 * (abs(Wh) + abs(Wn)):  # not a tie
                assert bool(tr.sent[k]) == (Wh >= alpha * Wn), (i, k)
                checked += 1
            if tr.sent[k]:
                np.testing.assert_allclose(tr.U[k], Un, atol=1e-15)
            else:
                np.testing.assert_array_equal(tr.U[k], tr.U[k - 1])
    assert checked > 100


@pytest.mark.parametrize("n", [1.0, 2.0, 3.0, 7.0])
def test_user_defined_trigger(n: float) -> None:
    res = simulate(POSES, trigger=EveryNth(n=n), record=True)
    if n <= 3:
        assert res.converged.all()
    # (holding a command for 7 samples, the 12 m run oscillates to its time limit; the
    # count rule holds all the same)
    expected = (res.n_ticks - 1) // int(n) + 1  # ticks 0, n, 2n, ... before the stop
    np.testing.assert_array_equal(res.updates, expected)
    for i in range(len(POSES)):
        sent = res.trajectory(i).sent
        assert np.flatnonzero(sent).tolist() == list(range(0, len(sent), int(n)))
    assert res.trigger == "every-nth"


def test_user_defined_trigger_matches_reference() -> None:
    n = 3.0
    res = simulate(POSES[:5], trigger=EveryNth(n=n), record=True)
    h = 0.2
    for i in range(5):
        r = ref.simulate_reference(
            *POSES[i], h=h, t_max=float(30 + 8 * abs(POSES[i, 0])),
            decide=lambda t, t_last, *_: t - t_last >= n * h * (1 - 1e-9),
        )
        assert r.updates == res.updates[i]
        assert r.sent == res.trajectory(i).sent.tolist()
        assert abs(r.T - res.T[i]) <= 1e-9


def test_user_trigger_with_per_run_params() -> None:
    res = simulate(POSES[:4], trigger=EveryNth(n=2.0, rate_hz=np.array([5.0, 10.0, 4.0, 5.0])))
    assert res.converged.all()
    np.testing.assert_array_equal(res.updates, (res.n_ticks - 1) // 2 + 1)


# --- validation ---------------------------------------------------------------------------


@pytest.mark.parametrize("alpha", [0.0, -0.1, 1.0000001, math.nan, math.inf, -math.inf])
def test_alpha_outside_0_1(alpha: float) -> None:
    with pytest.raises(ValidationError) as exc:
        EventTriggered(alpha=alpha)
    assert exc.value.field == "alpha"
    text = str(exc.value)
    assert "alpha" in text and repr(alpha) in text and "(0, 1]" in text
    assert "EventTriggered" in text


def test_alpha_edges_accepted() -> None:
    assert EventTriggered(alpha=1.0).alpha == 1.0
    assert EventTriggered(alpha=1e-300).alpha == 1e-300
    with pytest.raises(ValidationError) as exc:
        EventTriggered(alpha=np.array([0.5, 1.5, 0.2]))
    assert exc.value.field == "alpha[1]"
    with pytest.raises(ValidationError) as exc:
        EventTriggered(alpha=np.ones((2, 2)))
    assert exc.value.field == "alpha.shape"


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
@pytest.mark.parametrize(
    ("cls", "name"),
    [(EventTriggered, "gamma"), (EventTriggered, "rate_hz"), (Periodic, "rate_hz"),
     (EveryNth, "rate_hz")],
)
def test_positive_trigger_fields(cls, name: str, value: float) -> None:
    with pytest.raises(ValidationError) as exc:
        cls(**{name: value})
    assert exc.value.field == name
    top = "inf)" if name == "gamma" else "10000]"  # rate_hz <= MAX_RATE_HZ
    assert f"(0, {top}" in str(exc.value) and repr(value) in str(exc.value)


@pytest.mark.parametrize("value", ["5", True, None, [1.0, "a"]])
def test_non_numeric_trigger_fields(value) -> None:
    with pytest.raises(ValidationError):
        Periodic(rate_hz=value)


def test_triggers_are_frozen_and_compare_by_value() -> None:
    t = EventTriggered(alpha=0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.alpha = 0.7  # type: ignore[misc]
    assert t == EventTriggered(alpha=0.5)
    assert t != EventTriggered(alpha=0.6)
    a = EventTriggered(alpha=np.array([0.5, 1.0]))
    assert a == EventTriggered(alpha=np.array([0.5, 1.0]))
    assert not a.alpha.flags.writeable
    assert Periodic() == Periodic(rate_hz=5.0)
    assert Continuous() == Continuous()


def test_make_trigger_and_params_matrix() -> None:
    t = make_trigger("event", alpha=0.3, gamma=None, rate_hz=10.0, unrelated=1.0)
    assert t == EventTriggered(alpha=0.3, rate_hz=10.0)
    assert make_trigger("periodic", alpha=0.3) == Periodic()
    assert isinstance(make_trigger("continuous"), Continuous)
    with pytest.raises(ValidationError) as exc:
        make_trigger("sometimes")
    assert exc.value.field == "trigger" and "'event'" in str(exc.value)
    P = params_matrix(EventTriggered(alpha=np.array([0.2, 0.4, 0.6])), 3)
    assert P.shape == (3, 2) and P.flags.c_contiguous
    np.testing.assert_array_equal(P[:, 0], [0.2, 0.4, 0.6])
    assert params_matrix(Periodic(), 4).shape == (4, 1)


def test_time_limit_with_user_trigger() -> None:
    res = simulate(initial_pose(50.0, 1.0), trigger=EveryNth(n=2.0), t_max=2.0)
    assert res.status[0] == Status.TIME_LIMIT and res.updates[0] == 5


def test_tie_hold_is_the_strict_reading_of_9() -> None:
    # at the paper's tuning most ticks are exact ties W_held == alpha W_now (alpha = 1):
    # the strict reading keeps the held command there, so it sends fewer messages, and
    # every message it sends is one that (9) as printed would also have sent
    from etnav import EventTriggered, initial_pose, simulate
    X0 = initial_pose(np.array([2.0, 5.0]), np.deg2rad([95.0, 95.0]))
    send = simulate(X0, trigger=EventTriggered(alpha=1.0, tie="send"))
    hold = simulate(X0, trigger=EventTriggered(alpha=1.0, tie="hold"))
    assert (hold.updates <= send.updates).all() and hold.updates.sum() < send.updates.sum()
    assert (hold.status == 0).all() and (send.status == 0).all()
    with pytest.raises(ValidationError) as exc:
        EventTriggered(tie="strict")
    assert exc.value.field == "tie" and "'hold'" in str(exc.value)
