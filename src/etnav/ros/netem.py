"""The fleet simulator's network model on the live link: loss, Gilbert-Elliott bursts,
delay, jitter, reordering, duplication and outages of a :class:`etnav.fleet.Network`,
drawn exactly as the simulated fleet draws them.

Every number is the simulated fleet's own: draw slot ``s`` of robot ``i`` at tick ``k`` is
word ``s % 4`` of the Philox4x64-10 block with counter ``(k, i, s // 4, NETWORK)`` and key
``(seed, KEY1)`` (``docs/fleet.md``, "Randomness"; :mod:`etnav.engine.fleet_network`),
computed here with :class:`numpy.random.Philox`. So the fate of robot ``i``'s report of
tick ``k`` and of the command its supervisor sends at tick ``k`` is a pure function of
``(seed, i, k)``, the same as in ``etnav fleet`` on the same scenario; both ends of the
live link evaluate it (the robot to hold or drop its report, the supervisor to hold or
drop its command and to know which report is due at a tick, as a network emulator's
arrival stamp would tell it). Delays are simulated seconds; a :class:`DelayLine` holds
a message for the delay's wall-clock time (``delay / time_scale``) before it is put.
Not modelled on the live link: the downlink's shared capacity, and a robot's rejection
of a command computed for another leg (a ``Twist`` carries no leg).
"""

from __future__ import annotations

import heapq
import itertools
import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..engine import fleet_state as S
from ..engine.fleet_network import draw_map
from ..engine.rng import KEY1, NETWORK
from ..fleet.network import Link, Network

__all__ = ["DelayLine", "LinkModel"]

_MASK = (1 << 64) - 1


def _blocks(seed: int, robot: int, blk: int, tick0: int, m: int) -> np.ndarray:
    """Philox4x64-10 blocks of the counters ``(tick, robot, blk, NETWORK)`` for ticks
    ``tick0 .. tick0 + m - 1`` under the key ``(seed, KEY1)``, shape ``(m, 4)`` uint64.
    NumPy increments its 256-bit counter (first word lowest) before each block."""
    c = (tick0 | robot << 64 | blk << 128 | NETWORK << 192) - 1
    prev = np.array([(c >> (64 * j)) & _MASK for j in range(4)], np.uint64)
    bg = np.random.Philox(counter=prev, key=np.array([seed, KEY1], np.uint64))
    return bg.random_raw(4 * m).reshape(m, 4)


def _u01(w: np.uint64 | int) -> float:
    """The engine's uniform on [0, 1): ``1 - ((w >> 11) + 1) / 2**53``."""
    return 1.0 - float((int(w) >> 11) + 1) / 2.0**53


def _lost(u: float, bad: bool, link: Link) -> bool:
    b = link.burst
    pstate = 0.0 if b is None else (b.loss_bad if bad else b.loss_good)
    return u < 1.0 - (1.0 - link.loss) * (1.0 - pstate)


class LinkModel:
    """Both directions of robot ``robot``'s link under ``network`` with draws of ``seed``
    (tick ``h`` s). :meth:`report` and :meth:`command` give the fates."""

    def __init__(self, network: Network, seed: int, robot: int, h: float) -> None:
        self.net = network
        self.seed = int(seed)
        self.robot = int(robot)
        self.h = float(h)
        self.dmap = draw_map(network.uplink, network.downlink)
        # burst states per tick (uplink, downlink), grown on demand from tick 0
        self._ge: list[tuple[bool, bool]] = []
        self._tick: dict[int, np.ndarray] = {}
        self._rep: dict[int, float | None] = {}

    def _u(self, w: np.uint64, slot: int) -> float:
        return float(S.NEUTRAL[slot]) if self.dmap[slot] < 0 else _u01(w)

    def _words(self, k: int, blk: int) -> np.ndarray:
        if blk == S.B_TICK:
            w = self._tick.get(k)
            if w is None:
                w = self._tick[k] = _blocks(self.seed, self.robot, blk, k, 1)[0]
            return w
        return _blocks(self.seed, self.robot, blk, k, 1)[0]

    def _state(self, k: int) -> tuple[bool, bool]:
        """Burst states (uplink bad, downlink bad) at tick ``k``: the chain of
        :func:`etnav.engine.fleet_network._ge_step`, stationary start, one step per tick."""
        while len(self._ge) <= k:
            j0 = len(self._ge)
            m = max(64, k + 1 - j0)
            words = _blocks(self.seed, self.robot, S.B_TICK, j0, m)
            for a in range(m):
                j = j0 + a
                st = []
                for d, (link, slot) in enumerate(((self.net.uplink, S.D_UGE),
                                                  (self.net.downlink, S.D_DGE))):
                    b = link.burst
                    if b is None:
                        st.append(False)
                        continue
                    u = self._u(words[a, slot], slot)
                    if j == 0:
                        st.append(u < b.bad_fraction)
                    elif not self._ge[j - 1][d]:
                        st.append(u < b.p_gb)
                    else:
                        st.append(not u < b.p_bg)
                self._ge.append((st[0], st[1]))
        return self._ge[k]

    def _cut(self, t: float) -> bool:
        return any((r < 0 or r == self.robot) and t0 <= t < t1 for r, t0, t1 in self.net.outages)

    def report(self, k: int) -> float | None:
        """Delay (simulated s) of the robot's report of tick ``k``, ``None`` if lost."""
        if k in self._rep:
            return self._rep[k]
        up = self.net.uplink
        w = self._words(k, S.B_TICK)
        out: float | None = None
        if not (self._cut(k * self.h) or _lost(self._u(w[2], S.D_ULOSS), self._state(k)[0],
                                               up)):
            d = up.delay + up.jitter * self._u(w[3], S.D_UJIT)
            if self.dmap[S.D_UREO] >= 0:
                wr = self._words(k, S.B_REORDER)
                if self._u(wr[0], S.D_UREO) < up.reorder:
                    d += up.reorder_delay
            out = d
        self._rep[k] = out
        if len(self._rep) > 4096:  # only recent ticks are asked for again
            for j in [j for j in self._rep if j < k - 1024]:
                del self._rep[j]
        return out

    def due(self, k: int) -> int | None:
        """The newest tick ``j <= k`` whose report has arrived by ``t_k`` (simulated
        arrival ``t_j + delay <= t_k``), among the last ``max delay`` ticks; ``None``
        when none of them has (then no newer report than those already due is owed)."""
        span = math.ceil(self.net.uplink.max_delay / self.h + 1e-9)
        for j in range(k, max(-1, k - span - 1), -1):
            d = self.report(j)
            if d is not None and j * self.h + d <= k * self.h + 1e-9:
                return j
        return None

    def command(self, k: int) -> list[float]:
        """Delays (simulated s) of the copies of the command sent at tick ``k`` that
        arrive: none (lost), one, or two (duplicated)."""
        dn = self.net.downlink
        if self._cut(k * self.h):
            return []
        w = self._words(k, S.B_MSG)
        if _lost(self._u(w[0], S.D_DLOSS), self._state(k)[1], dn):
            return []
        d = dn.delay + dn.jitter * self._u(w[1], S.D_DJIT)
        if self.dmap[S.D_DREO] >= 0:
            wr = self._words(k, S.B_REORDER)
            if self._u(wr[1], S.D_DREO) < dn.reorder:
                d += dn.reorder_delay
        out = [d]
        if self._u(w[2], S.D_DDUP) < dn.duplicate:
            out.append(dn.delay + dn.jitter * self._u(w[3], S.D_DDUPJIT))
        return out


class DelayLine:
    """Calls each submitted function at its wall-clock time (Unix s), in time order, in
    one thread of its own; a function due now is called at once, in the caller's thread."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, Callable[[], None]]] = []
        self._count = itertools.count()
        self._cv = threading.Condition()
        self._stop = False
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    def submit(self, due: float, fn: Callable[[], None]) -> None:
        if due <= time.time():
            fn()
            return
        with self._cv:
            heapq.heappush(self._heap, (due, next(self._count), fn))
            self._cv.notify()

    def _loop(self) -> None:
        while True:
            with self._cv:
                while not self._stop and (not self._heap or self._heap[0][0] > time.time()):
                    wait = self._heap[0][0] - time.time() if self._heap else None
                    self._cv.wait(wait)
                if self._stop:
                    return
                _, _, fn = heapq.heappop(self._heap)
            fn()

    def close(self, flush: bool = True) -> None:
        """Stop the thread; with ``flush``, first wait for what is due within 1 s."""
        if flush:
            t_end = time.time() + 1.0
            while time.time() < t_end:
                with self._cv:
                    if not self._heap:
                        break
                time.sleep(0.005)
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout=2.0)


class Reports:
    """The supervisor's side of one robot's uplink under a :class:`LinkModel`: the
    reports that have arrived (by tick), which one is owed at a tick, and the newest
    one that has arrived by then (the simulated fleet's rule: arrival ``<= t_k``)."""

    def __init__(self, model: LinkModel) -> None:
        self.model = model
        self.got: dict[int, Any] = {}
        self.taken = -1

    def add(self, k: int, report: Any) -> None:
        if k > self.taken:
            self.got[k] = report

    def owed(self, k: int) -> bool:
        """True while the report due at tick ``k`` (:meth:`LinkModel.due`) has not come."""
        j = self.model.due(k)
        return j is not None and j > self.taken and j not in self.got

    def take(self, k: int) -> Any:
        """The newest new report that has arrived by ``t_k``, or ``None``."""
        h = self.model.h
        ok = [j for j in self.got
              if (d := self.model.report(j)) is not None and j * h + d <= k * h + 1e-9]
        if not ok:
            return None
        j = max(ok)
        rep = self.got[j]
        for m in [m for m in self.got if m <= j]:
            del self.got[m]
        self.taken = j
        return rep
