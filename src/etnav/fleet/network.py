"""The network between the central supervisor and the robots: frozen, validated settings.

Two directions, each a :class:`Link`:

* the **downlink** carries control commands from the supervisor to a robot;
* the **uplink** carries the robots' state reports (one per tick) to the supervisor.

Per message a link draws a delay ``delay + jitter * U(0, 1)`` (s), a loss (independent
probability ``loss`` combined with an optional bursty :class:`GilbertElliott` chain),
a reordering hold-back (probability ``reorder``, extra ``reorder_delay`` s) and, on the
downlink, a duplicate copy (probability ``duplicate``, own delay draw). The downlink is a
shared channel of ``capacity`` messages per tick; what does not fit is queued (FIFO) or
dropped (``policy``). A robot holds its last command and stops when no command has
arrived for ``watchdog`` seconds; the supervisor sends keepalives so that legitimate
event-triggered silences do not trip it. ``docs/fleet.md`` gives every rule in full.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, ClassVar

import numpy as np

from .._validate import check_choice, check_real
from ..engine import fleet_state as S
from ..errors import ValidationError

__all__ = ["GilbertElliott", "Link", "Network"]


def _prob(name: str, v: Any, where: str) -> float:
    return float(check_real(name, v, low=0.0, high=1.0, low_open=False, where=where))


def _nonneg(name: str, v: Any, where: str) -> float:
    return float(check_real(name, v, low=0.0, low_open=False, where=where))


@dataclass(frozen=True)
class GilbertElliott:
    """Bursty loss: a two-state Markov chain (Good/Bad) stepped once per tick per link.

    Parameters
    ----------
    p_gb : float, default 0.0
        Probability per tick of going from Good to Bad, in [0, 1].
    p_bg : float, default 1.0
        Probability per tick of going from Bad back to Good, in (0, 1].
    loss_good, loss_bad : float, defaults 0.0 and 1.0
        Loss probability of a message sent in each state, in [0, 1].

    The chain starts from its stationary distribution. Build one from a target loss rate
    and mean burst length with :meth:`from_rate`.
    """

    p_gb: float = 0.0
    p_bg: float = 1.0
    loss_good: float = 0.0
    loss_bad: float = 1.0

    def __post_init__(self) -> None:
        w = "GilbertElliott"
        object.__setattr__(self, "p_gb", _prob("p_gb", self.p_gb, w))
        object.__setattr__(
            self, "p_bg", float(check_real("p_bg", self.p_bg, low=0.0, high=1.0, where=w))
        )
        object.__setattr__(self, "loss_good", _prob("loss_good", self.loss_good, w))
        object.__setattr__(self, "loss_bad", _prob("loss_bad", self.loss_bad, w))

    @classmethod
    def from_rate(cls, loss_rate: float, mean_burst: float = 4.0) -> GilbertElliott:
        """The chain with ``loss_bad = 1``, ``loss_good = 0``, a stationary loss rate
        ``loss_rate`` in [0, 1) and a mean burst of ``mean_burst`` ticks (>= 1)."""
        w = "GilbertElliott.from_rate"
        r = float(check_real("loss_rate", loss_rate, low=0.0, high=1.0, low_open=False,
                             high_open=True, where=w))
        b = float(check_real("mean_burst", mean_burst, low=1.0, low_open=False, where=w))
        p_bg = 1.0 / b
        return cls(p_gb=min(1.0, r * p_bg / (1.0 - r)), p_bg=p_bg)

    @property
    def bad_fraction(self) -> float:
        """Stationary probability of the Bad state."""
        return self.p_gb / (self.p_gb + self.p_bg)

    @property
    def loss_rate(self) -> float:
        """Stationary loss probability of the chain alone."""
        b = self.bad_fraction
        return b * self.loss_bad + (1.0 - b) * self.loss_good

    @property
    def mean_burst(self) -> float:
        """Mean stay in the Bad state, ticks."""
        return 1.0 / self.p_bg


@dataclass(frozen=True)
class Link:
    """One direction of the network.

    Parameters
    ----------
    delay : float, default 0.0
        Fixed delay of every message, s (>= 0).
    jitter : float, default 0.0
        Extra delay, uniform in ``[0, jitter]`` s, drawn per message (>= 0).
    loss : float, default 0.0
        Independent loss probability per message, in [0, 1].
    burst : GilbertElliott, optional
        Bursty loss on top of ``loss`` (a message is lost if either loses it).
    duplicate : float, default 0.0
        Probability that a command is delivered twice (second copy with its own delay).
        Downlink only: a duplicated state report changes nothing, so the uplink rejects
        a non-zero value.
    reorder : float, default 0.0
        Probability that a message is held back an extra ``reorder_delay``, so that later
        messages overtake it, in [0, 1].
    reorder_delay : float, default 0.2
        The hold-back, s (>= 0).
    """

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    burst: GilbertElliott | None = None
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_delay: float = 0.2

    def __post_init__(self) -> None:
        w = "Link"
        object.__setattr__(self, "delay", _nonneg("delay", self.delay, w))
        object.__setattr__(self, "jitter", _nonneg("jitter", self.jitter, w))
        object.__setattr__(self, "loss", _prob("loss", self.loss, w))
        object.__setattr__(self, "duplicate", _prob("duplicate", self.duplicate, w))
        object.__setattr__(self, "reorder", _prob("reorder", self.reorder, w))
        object.__setattr__(self, "reorder_delay", _nonneg("reorder_delay", self.reorder_delay, w))
        if self.burst is not None and not isinstance(self.burst, GilbertElliott):
            raise ValidationError("burst", self.burst, "None or an etnav.GilbertElliott",
                                  where=w)

    @property
    def perfect(self) -> bool:
        """True when the link neither delays, loses, duplicates nor reorders."""
        return self.delay == 0.0 and not self.random

    @property
    def random(self) -> bool:
        """True when the link draws random numbers (any loss, jitter, duplication...)."""
        return not (self.jitter == 0.0 and self.loss == 0.0 and self.duplicate == 0.0
                    and self.reorder == 0.0 and self.burst is None)

    @property
    def max_delay(self) -> float:
        """Longest possible delay of one message, s."""
        return self.delay + self.jitter + (self.reorder_delay if self.reorder > 0 else 0.0)

    def _packed(self) -> list[float]:
        """This link's settings in the column order of the engine's link record
        (:data:`etnav.engine.fleet_state.LINK_FIELDS`), packed by field name."""
        b = self.burst or GilbertElliott()
        return S.pack(S.LINK_FIELDS, {
            "delay": self.delay, "jitter": self.jitter, "loss": self.loss,
            "p_gb": b.p_gb, "p_bg": b.p_bg, "loss_good": b.loss_good, "loss_bad": b.loss_bad,
            "reorder": self.reorder, "reorder_delay": self.reorder_delay,
            "duplicate": self.duplicate,
            "bad_fraction": b.bad_fraction if b.p_gb + b.p_bg > 0 else 0.0,
        })


@dataclass(frozen=True)
class Network:
    """Network settings of a fleet run (defaults: a perfect network, unlimited capacity).

    Parameters
    ----------
    downlink, uplink : Link
        Commands supervisor -> robot and state reports robot -> supervisor.
    capacity : int, optional
        Commands the shared downlink carries per tick, over the whole fleet (>= 1).
        ``None`` (default): unlimited.
    policy : {"queue", "drop"}, default "queue"
        What happens to a command that does not fit in the tick: wait in a FIFO queue
        (at most ``queue_limit`` commands; beyond, it is dropped) or be dropped.
    queue_limit : int, optional
        Size of the FIFO queue; default 8 commands per robot.
    watchdog : float, default 0.5
        A robot stops when no command has arrived for this long, s (> 0), and resumes
        with the next command. 0.5 s is what common base drivers use.
    keepalive : bool, default True
        Re-send the held command when nothing was sent for ``keepalive_ticks`` ticks, so
        that silent event-triggered periods do not trip the watchdog. Keepalives count
        as messages (their own column) but do not change the held command.
    keepalive_ticks : int, optional
        Default: the most ticks ``n`` with ``n h < watchdog - downlink.jitter`` (>= 1).
    repair : bool, default True
        Re-send the held command at once when a state report shows the robot not holding
        it although it had time to arrive (lost command, watchdog stop). Counted as
        ``repairs``. Never happens on a perfect network.
    predict : bool, default False
        The supervisor propagates a stale report to the current tick with the command the
        robot reported holding (exact arc) before computing the control.
    discard_stale : bool, default True
        A robot ignores a command older (by sequence number) than the one it holds.
    outages : tuple of (robot, t_start, t_end)
        Link cuts: every message of robot ``robot`` (``-1``: all robots) sent in
        ``[t_start, t_end)`` is lost, both ways.
    """

    downlink: Link = field(default_factory=Link)
    uplink: Link = field(default_factory=Link)
    capacity: int | None = None
    policy: str = "queue"
    queue_limit: int | None = None
    watchdog: float = 0.5
    keepalive: bool = True
    keepalive_ticks: int | None = None
    repair: bool = True
    predict: bool = False
    discard_stale: bool = True
    outages: tuple[tuple[int, float, float], ...] = ()

    POLICIES: ClassVar[tuple[str, ...]] = ("queue", "drop")

    def __post_init__(self) -> None:
        w = "Network"
        for name in ("downlink", "uplink"):
            if not isinstance(getattr(self, name), Link):
                raise ValidationError(name, getattr(self, name), "an etnav.Link", where=w)
        if self.uplink.duplicate != 0.0:
            raise ValidationError("uplink.duplicate", self.uplink.duplicate,
                                  "0 (a duplicated state report changes nothing)", where=w)
        for name in ("capacity", "queue_limit", "keepalive_ticks"):
            v = getattr(self, name)
            if v is not None:
                if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                    raise ValidationError(name, v, "None or an integer >= 1", where=w)
                object.__setattr__(self, name, int(v))
        check_choice("policy", self.policy, self.POLICIES, where=w)
        object.__setattr__(self, "watchdog", float(check_real("watchdog", self.watchdog,
                                                              low=0.0, where=w)))
        for name in ("keepalive", "repair", "predict", "discard_stale"):
            if not isinstance(getattr(self, name), bool):
                raise ValidationError(name, getattr(self, name), "true or false", where=w)
        outs = []
        for j, o in enumerate(self.outages):
            try:
                r, t0, t1 = o
            except (TypeError, ValueError):
                raise ValidationError(f"outages[{j}]", o, "(robot, t_start, t_end)",
                                      where=w) from None
            if isinstance(r, bool) or not isinstance(r, int | np.integer) or r < -1:
                raise ValidationError(f"outages[{j}].robot", r, "-1 (all) or a robot index",
                                      where=w)
            t0 = _nonneg(f"outages[{j}].t_start", t0, w)
            t1 = float(check_real(f"outages[{j}].t_end", t1, low=t0, where=w)) \
                if not (isinstance(t1, float) and math.isinf(t1)) else math.inf
            outs.append((int(r), t0, t1))
        object.__setattr__(self, "outages", tuple(outs))

    @classmethod
    def perfect(cls) -> Network:
        """No delay, no loss, unlimited capacity (the default)."""
        return cls()

    @classmethod
    def lossy(cls, loss: float, delay: float, *, mean_burst: float = 4.0, jitter: float = 0.0,
              **kwargs: Any) -> Network:
        """Both links with bursty Gilbert-Elliott loss of rate ``loss`` (mean burst
        ``mean_burst`` ticks) and a fixed ``delay`` plus ``jitter`` (s)."""
        burst = GilbertElliott.from_rate(loss, mean_burst) if loss > 0 else None
        link = Link(delay=delay, jitter=jitter, burst=burst)
        return cls(downlink=link, uplink=link, **kwargs)

    def with_(self, **changes: Any) -> Network:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    @property
    def perfect_links(self) -> bool:
        """True when both links are perfect and nothing is ever cut."""
        return self.downlink.perfect and self.uplink.perfect and not self.outages

    def _packed(self, h: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The engine's rows for a fleet of ``n`` robots at tick length ``h`` (s), packed by
        field name (layouts in :mod:`etnav.engine.fleet_state`): floats ``netf`` (uplink,
        downlink, watchdog) and ints ``neti`` (:data:`~etnav.engine.fleet_state.NET_INT_FIELDS`)."""
        netf = np.empty(S.NNF)
        netf[S.NET_UP:S.NET_UP + S.NL] = self.uplink._packed()
        netf[S.NET_DOWN:S.NET_DOWN + S.NL] = self.downlink._packed()
        netf[S.NET_WATCHDOG] = self.watchdog
        neti = np.array(S.pack(S.NET_INT_FIELDS, {
            "keepalive_ticks": self.keepalive_period(h), "capacity": self.capacity or 0,
            "policy": 0 if self.policy == "queue" else 1, "predict": int(self.predict),
            "discard_stale": int(self.discard_stale),
            "queue_limit": self.queue_limit or 8 * n, "repair": int(self.repair),
        }), dtype=np.int64)
        return netf, neti

    def keepalive_period(self, h: float) -> int:
        """Ticks between keepalives for tick length ``h`` (s); 0 when keepalives are off."""
        if not self.keepalive:
            return 0
        if self.keepalive_ticks is not None:
            return self.keepalive_ticks
        room = self.watchdog - self.downlink.jitter
        return max(1, math.ceil(room / h - 1e-9) - 1)
