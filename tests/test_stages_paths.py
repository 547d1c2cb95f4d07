"""The single-robot engine's actuator fast path (no delay, slip or disturbance: one arc
under the held command, no ring of held commands) gives the same bits as its general
path, which a disturbance too small to move a float (the least subnormal, 5e-324 m/s
and rad/s: ``u + d == u`` for every command that is not itself subnormal) selects."""

from __future__ import annotations

import numpy as np
import pytest

import etnav
from etnav.stages import Actuator, Observer, Sensor

FIELDS = ("T", "s", "final", "m_h", "m_d", "updates", "n_ticks", "min_iet")


@pytest.mark.parametrize("observer", ["none", "predictor", "ekf"])
@pytest.mark.parametrize("trigger", [etnav.EventTriggered(alpha=0.9), etnav.Periodic()],
                         ids=["event", "periodic"])
def test_the_fast_path_equals_the_general_path(observer, trigger):
    rng = np.random.default_rng(5)
    x0 = np.column_stack([rng.uniform(-3, 3, 120), rng.uniform(-3, 3, 120),
                          rng.uniform(-3, 3, 120)])
    kw = dict(sensor=Sensor(noise_xy=0.02, noise_theta=0.02, p_drop=0.1),
              observer=Observer(observer), trigger=trigger, seed=4, record=True)
    fast = etnav.simulate(x0, actuator=Actuator(), **kw)
    general = etnav.simulate(x0, actuator=Actuator(disturbance=(5e-324, 5e-324)), **kw)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(fast, f), getattr(general, f), err_msg=f)
    assert (fast.status == 0).mean() > 0.9  # the runs reach the waypoint
    assert fast.updates.sum() > 120  # and send commands along the way
