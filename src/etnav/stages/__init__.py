"""Stages between the robot and the supervisor: sensor, observer and actuator.

The supervisor does not see the true state: a :class:`Sensor` turns it into a noisy,
biased, sometimes missing measurement, an :class:`Observer` turns measurements into the
estimate that the control law and the trigger use, and an :class:`Actuator` turns the
held command into the velocities the robot applies (slip, disturbance, input delay).
The robot moves on the true state and every metric is computed on it. All three default
to the identity (a perfect sensor, no observer, a perfect actuator): with them a run is
the stage-free run, bit for bit.

>>> import etnav
>>> from etnav.stages import Sensor, Observer
>>> r = etnav.simulate(etnav.initial_pose(2.0, 1.0), sensor=Sensor(noise_xy=0.02),
...                    observer=Observer("ekf"), seed=1)
>>> int(r.status[0])
0

The compiled stages and the exact meaning of each parameter are in
:mod:`etnav.engine.stages`; randomness is counter-based (:mod:`etnav.engine.rng`): a
draw depends only on ``(seed, run index, tick, slot)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import check_choice, check_real
from ..engine import stages as _st
from ..errors import ValidationError

__all__ = ["OBSERVERS", "Actuator", "Observer", "Sensor", "check_seed", "resolve_stages",
           "stage_matrix"]

#: Observer kinds, in the order of their engine ids.
OBSERVERS = ("none", "predictor", "ekf")
#: Largest seed (the engine keeps it in a float64 column, exact below 2**53).
MAX_SEED = 2**53 - 1


def _real(field: str, v: Any, where: str, low: float | None = None,
          high: float | None = None, low_open: bool = False, high_open: bool = False
          ) -> float:
    return float(check_real(field, v, low=low, high=high, low_open=low_open,
                            high_open=high_open, where=where))


def _pair(field: str, v: Any, where: str, low: float, low_open: bool) -> tuple[float, float]:
    if isinstance(v, int | float | np.floating | np.integer) and not isinstance(v, bool):
        v = (v, v)
    try:
        a, b = v
    except (TypeError, ValueError):
        raise ValidationError(field, v, "a number or a pair (u1, u2)", where=where) from None
    return (_real(f"{field}[0]", a, where, low, None, low_open),
            _real(f"{field}[1]", b, where, low, None, low_open))


@dataclass(frozen=True)
class Sensor:
    """Localisation model: what the supervisor measures of the pose at each tick.

    ``z = X + bias + n``, ``n ~ N(0, diag(noise_xy^2, noise_xy^2, noise_theta^2))``,
    independent per tick; with probability ``p_drop`` a tick brings no measurement (never
    the first tick).

    Parameters
    ----------
    noise_xy : float, default 0
        Standard deviation of the position noise on each of x and y, m (>= 0).
    noise_theta : float, default 0
        Standard deviation of the heading noise, rad (>= 0).
    bias : (3,) tuple, default (0, 0, 0)
        Constant offset ``(m, m, rad)`` added to the measurement.
    p_drop : float, default 0
        Probability that a tick brings no new measurement, in [0, 1).
    """

    noise_xy: float = 0.0
    noise_theta: float = 0.0
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    p_drop: float = 0.0

    def __post_init__(self) -> None:
        w = "Sensor"
        object.__setattr__(self, "noise_xy", _real("noise_xy", self.noise_xy, w, 0.0))
        object.__setattr__(self, "noise_theta", _real("noise_theta", self.noise_theta, w, 0.0))
        try:
            b = tuple(self.bias)
        except TypeError:
            raise ValidationError("bias", self.bias, "three numbers (m, m, rad)", where=w) from None
        if len(b) != 3:
            raise ValidationError("bias", self.bias, "three numbers (m, m, rad)", where=w)
        object.__setattr__(self, "bias", tuple(_real(f"bias[{j}]", v, w) for j, v in enumerate(b)))
        object.__setattr__(self, "p_drop", _real("p_drop", self.p_drop, w, 0.0, 1.0,
                                                 high_open=True))

    @property
    def is_identity(self) -> bool:
        return (self.noise_xy == 0.0 and self.noise_theta == 0.0 and self.p_drop == 0.0
                and self.bias == (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class Actuator:
    """Actuator and plant: the velocities the robot applies for the held command.

    ``u_applied(t) = slip * u(t - delay) + d_k`` per axis, where ``u(t - delay)`` is the
    command held ``delay`` seconds earlier (zero before the first one arrives) and
    ``d_k`` is uniform in ``[-disturbance, disturbance]``, drawn per tick and held over the
    sample so that the motion stays an exact arc. The bounds ``u1max``, ``u2max`` hold
    for the commanded values; the applied ones are reported
    (:attr:`etnav.SimulationResult.u_applied_max`).

    Parameters
    ----------
    disturbance : float or (d1, d2), default 0
        Bound of the additive velocity disturbance, (m/s, rad/s) (>= 0).
    slip : float or (s1, s2), default 1
        Scale factor on ``u1`` and ``u2`` (wheel slip), > 0.
    delay : float, default 0
        Input delay ``tau``, s (>= 0): a command takes effect ``tau`` after it is computed.
    """

    disturbance: Any = (0.0, 0.0)
    slip: Any = (1.0, 1.0)
    delay: float = 0.0

    def __post_init__(self) -> None:
        w = "Actuator"
        object.__setattr__(self, "disturbance", _pair("disturbance", self.disturbance, w, 0.0,
                                                      False))
        object.__setattr__(self, "slip", _pair("slip", self.slip, w, 0.0, True))
        object.__setattr__(self, "delay", _real("delay", self.delay, w, 0.0, 3600.0))

    @property
    def is_identity(self) -> bool:
        return self.disturbance == (0.0, 0.0) and self.slip == (1.0, 1.0) and self.delay == 0.0


@dataclass(frozen=True)
class Observer:
    """What turns measurements into the estimate used by the law and the trigger.

    Parameters
    ----------
    kind : {"none", "predictor", "ekf"}, default "none"
        ``"none"``: the latest measurement (held over dropouts). ``"predictor"``: the
        latest measurement dead-reckoned on the exact arc with the commands the robot
        applies, to the current tick and then over the input delay. ``"ekf"``: an
        extended Kalman filter on the unicycle with the known commands, fusing the
        measurements, then the same prediction over the delay (model in
        :mod:`etnav.engine.stages`).
    q_v, q_w : float, optional
        EKF process noise: standard deviation of the velocity error held over a sample,
        m/s and rad/s (>= 0). Default: that of the actuator's uniform disturbance
        plus the slip's error, ``d / sqrt(3) + |slip - 1| umax`` per axis, floored at
        1e-3 (m/s, rad/s).
    """

    kind: str = "none"
    q_v: float | None = None
    q_w: float | None = None

    def __post_init__(self) -> None:
        w = "Observer"
        object.__setattr__(self, "kind", check_choice("observer", self.kind, OBSERVERS, where=w))
        for f in ("q_v", "q_w"):
            v = getattr(self, f)
            if v is not None:
                object.__setattr__(self, f, _real(f, v, w, 0.0))

    @property
    def is_identity(self) -> bool:
        return self.kind == "none"


def resolve_stages(sensor: Any, actuator: Any, observer: Any
                   ) -> tuple[Sensor, Actuator, Observer] | None:
    """The stages a front door was given, validated (``None`` for a stage left out, an
    observer also by its kind's name), or ``None`` when every one is the identity (the
    stage-free engine runs)."""
    if isinstance(observer, str):
        observer = Observer(observer)
    for name, v, cls in (("sensor", sensor, Sensor), ("actuator", actuator, Actuator),
                         ("observer", observer, Observer)):
        if v is not None and not isinstance(v, cls):
            raise ValidationError(name, v, f"an etnav.stages.{cls.__name__} or None")
    st = (sensor or Sensor(), actuator or Actuator(), observer or Observer())
    return None if all(x.is_identity for x in st) else st


def check_seed(seed: Any) -> int:
    """The seed as an int in [0, 2**53), or a :class:`ValidationError`."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not (
            0 <= int(seed) <= MAX_SEED):
        raise ValidationError("seed", seed, f"an integer in [0, {MAX_SEED}]")
    return int(seed)


def stage_matrix(sensor: Sensor, actuator: Actuator, observer: Observer, h: NDArray[np.float64],
                 u1max: NDArray[np.float64], u2max: NDArray[np.float64], seed: int,
                 first_index: int = 0) -> tuple[NDArray[np.float64], int]:
    """The (N, C) stage rows of :mod:`etnav.engine.stages` and the length of the ring of
    held commands the delay needs. Run ``j`` draws as robot ``first_index + j``."""
    n = h.shape[0]
    sp = np.zeros((n, len(_st.COLUMNS)))
    sp[:, _st.NXY] = sensor.noise_xy
    sp[:, _st.NTH] = sensor.noise_theta
    sp[:, _st.BX], sp[:, _st.BY], sp[:, _st.BTH] = sensor.bias
    sp[:, _st.PDROP] = sensor.p_drop
    sp[:, _st.D1], sp[:, _st.D2] = actuator.disturbance
    sp[:, _st.SL1], sp[:, _st.SL2] = actuator.slip
    # tau = a h + b with 0 <= b < h; b within 1e-9 h of 0 or h is rounded (a multiple)
    ratio = actuator.delay / h
    a = np.floor(ratio + 1e-9)
    b = actuator.delay - a * h
    b = np.where(np.abs(b) <= 1e-9 * h, 0.0, np.maximum(b, 0.0))
    sp[:, _st.TAU_A] = a
    sp[:, _st.TAU_B] = b
    sp[:, _st.OBS] = OBSERVERS.index(observer.kind)
    d1, d2 = actuator.disturbance
    s1, s2 = actuator.slip
    qv = observer.q_v if observer.q_v is not None else np.maximum(
        d1 / math.sqrt(3.0) + abs(s1 - 1.0) * u1max, 1e-3)
    qw = observer.q_w if observer.q_w is not None else np.maximum(
        d2 / math.sqrt(3.0) + abs(s2 - 1.0) * u2max, 1e-3)
    sp[:, _st.QV] = qv
    sp[:, _st.QW] = qw
    sp[:, _st.SEED] = seed
    sp[:, _st.ROBOT] = first_index + np.arange(n)
    n_hist = int(np.max(a)) + 3 if n else 3
    return np.ascontiguousarray(sp), n_hist
