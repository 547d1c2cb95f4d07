"""The self-triggered rule (issue 10): with a perfect model it sends exactly the event
trigger's commands, at the same ticks, and needs a state report only at its sends."""

from __future__ import annotations

import numpy as np
import pytest

import etnav
from etnav import EventTriggered, Gains, initial_pose, simulate
from etnav.errors import ValidationError
from etnav.stages import Sensor
from etnav.triggers import SelfTriggered


def _poses(n: int, seed: int) -> np.ndarray:
    g = np.random.default_rng(seed)
    return initial_pose(g.uniform(0.3, 6.0, n), g.uniform(-3.1, 3.1, n))


@pytest.mark.parametrize("alpha, tie, stop", [(1.0, "send", "crossing"), (1.0, "hold", "tick"),
                                               (0.6, "send", "crossing")])
def test_self_sends_the_event_triggers_commands_at_the_same_ticks(alpha, tie, stop) -> None:
    X = _poses(200, 1)
    # the paper's Table I gains for 2 m (many exact ties at alpha = 1) and random ones
    g = Gains.from_ratios(np.where(np.arange(200) % 2, 6.0, 2.0), 1.5, 1.2, etnav.Limits())
    ev = simulate(X, gains=g, trigger=EventTriggered(alpha=alpha, tie=tie), stop=stop,
                  record=True)
    sf = simulate(X, gains=g, trigger=SelfTriggered(alpha=alpha, tie=tie), stop=stop,
                  record=True)
    assert sf.trigger == "self"
    for f in ("status", "T", "s", "m_h", "updates", "final"):
        assert getattr(ev, f).tobytes() == getattr(sf, f).tobytes(), f
    for i in range(0, 200, 7):
        assert np.array_equal(ev.trajectory(i).sent, sf.trajectory(i).sent)
    # one state report per command, against one per tick for the event trigger
    assert sf.reports is not None and ev.reports is not None
    assert (sf.reports == sf.updates).all() and (ev.reports == ev.n_ticks).all()
    assert sf.reports.sum() < ev.reports.sum()


def test_self_by_name_from_the_registry_and_with_a_user_law() -> None:
    from toy_law import SatP

    X = _poses(30, 2)
    assert etnav.registry.get_trigger("self", alpha=0.8).alpha == 0.8
    a = simulate(X, controller=SatP(), trigger=EventTriggered(alpha=0.9), record=True)
    b = simulate(X, controller=SatP(), trigger=SelfTriggered(alpha=0.9), record=True)
    assert a.updates.tobytes() == b.updates.tobytes() and a.T.tobytes() == b.T.tobytes()


def test_self_with_a_noisy_sensor_is_open_loop_between_sends() -> None:
    X = _poses(40, 3)
    sens = Sensor(noise_xy=0.05, noise_theta=0.05)
    sf = simulate(X, trigger="self", sensor=sens, seed=2)
    assert (sf.status == 0).mean() > 0.9
    assert sf.reports is not None and (sf.reports == sf.updates).all()


def test_self_rejects_bad_parameters_like_the_event_trigger() -> None:
    with pytest.raises(ValidationError) as exc:
        SelfTriggered(alpha=1.5)
    assert exc.value.field == "alpha"
    with pytest.raises(ValidationError) as exc:
        SelfTriggered(tie="maybe")
    assert exc.value.field == "tie"
