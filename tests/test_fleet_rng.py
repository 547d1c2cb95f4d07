"""Issue 9, item 4: the fleet's random numbers are counter-based Philox draws of
(seed, robot, tick, slot) made inside the kernel, and its records are declared once.

- a lossy run does not depend on the thread count or on the chunking of the ticks (both
  the robot-parallel path and the tick-synchronous one of a finite capacity);
- same seed, same bits; another seed, other draws;
- the loss decisions are exactly those of NumPy's own Philox on the documented counter
  layout, and the loss fraction is the configured loss within binomial bounds;
- the link and network settings are packed by field name into the layouts of
  :mod:`etnav.engine.fleet_state`.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from etnav import Periodic
from etnav.engine import fleet_state as S
from etnav.engine import rng
from etnav.fleet.missions import Mission
from etnav.fleet.network import GilbertElliott, Link, Network
from etnav.fleet.simulate import simulate_fleet

#: Result fields compared bit for bit.
FIELDS = ("status", "T", "s", "final", "updates", "keepalives", "repairs", "n_messages",
          "lost_down", "lost_up", "delivered", "ignored", "watchdog_stops", "watchdog_time",
          "dropped", "channel")

#: Every random feature on, both ways (uplink: no duplicates, by definition).
FULL = Network(
    downlink=Link(delay=0.02, jitter=0.05, loss=0.1, burst=GilbertElliott.from_rate(0.1, 3.0),
                  duplicate=0.1, reorder=0.1, reorder_delay=0.15),
    uplink=Link(delay=0.02, jitter=0.04, loss=0.1, burst=GilbertElliott.from_rate(0.1, 3.0),
                reorder=0.1, reorder_delay=0.1),
)


def _fleet(n: int, seed: int) -> tuple[np.ndarray, list[Mission]]:
    g = np.random.default_rng(seed)
    x0 = np.column_stack([g.uniform(-4, 4, (n, 2)), g.uniform(-np.pi, np.pi, n)])
    ms = [Mission.through([w, w + g.uniform(-2, 2, 2)], radius=0.3)
          for w in g.uniform(-6, 6, (n, 2))]
    return x0, ms


def _bits(r) -> list[bytes]:
    return [np.ascontiguousarray(getattr(r, f)).tobytes() for f in FIELDS]


def _same(a, b) -> None:
    for f, x, y in zip(FIELDS, _bits(a), _bits(b), strict=True):
        assert x == y, f


@pytest.mark.parametrize("capacity", [None, 18])
def test_lossy_run_does_not_depend_on_threads_or_chunking(capacity) -> None:
    x0, ms = _fleet(24, 1)
    net = FULL.with_(capacity=capacity)
    ref = simulate_fleet(x0, ms, network=net, seed=5)
    assert ref.lost_down.sum() > 0 and ref.lost_up.sum() > 0 and ref.completed.all()
    if capacity:  # the tick-synchronous path, with a queue that fills
        assert ref.channel[:, S.C_QUEUED].max() > 0
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = simulate_fleet(x0, ms, network=net, seed=5, chunk_ticks=7)
    finally:
        numba.set_num_threads(threads)
    _same(ref, one)
    for chunk in (1, 13, 10_000):
        _same(ref, simulate_fleet(x0, ms, network=net, seed=5, chunk_ticks=chunk))


def test_same_seed_same_bits_other_seeds_differ() -> None:
    x0, ms = _fleet(16, 2)
    a = simulate_fleet(x0, ms, network=FULL, seed=3)
    _same(a, simulate_fleet(x0, ms, network=FULL, seed=3))
    big = 2**64 - 1  # the whole key range is usable
    others = [simulate_fleet(x0, ms, network=FULL, seed=s) for s in (4, big)]
    for o in others:
        assert not np.array_equal(a.T, o.T)
        assert not np.array_equal(a.lost_down, o.lost_down)


def _philox_blocks(seed: int, robot: int, slot: int, ticks: int) -> np.ndarray:
    """NumPy's Philox4x64 blocks of the counters (tick, robot, slot, NETWORK) for ticks
    ``0 .. ticks-1`` under the key (seed, KEY1): the reference of the engine's layout.
    NumPy increments its 256-bit counter (first word lowest) before each block."""
    c = (robot << 64 | slot << 128 | rng.NETWORK << 192) - 1
    prev = np.array([(c >> (64 * j)) & (2**64 - 1) for j in range(4)], np.uint64)
    bg = np.random.Philox(counter=prev, key=np.array([seed, rng.KEY1], np.uint64))
    return bg.random_raw(4 * ticks).reshape(ticks, 4)


def _u01(words: np.ndarray) -> np.ndarray:
    """The engine's uniform on [0, 1) of a word: 1 - ((w >> 11) + 1) / 2**53."""
    return 1.0 - ((words >> np.uint64(11)) + np.uint64(1)).astype(np.float64) / 2.0**53


#: Far goals and a time limit: every robot runs exactly KMAX ticks, one report each.
KMAX = 150


def _far_fleet(n: int) -> tuple[np.ndarray, list[Mission]]:
    x0 = np.column_stack([np.arange(n) * 3.0, np.zeros(n), np.full(n, 0.3)])
    return x0, [Mission([[1000.0 + 3 * i, 500.0]]) for i in range(n)]


@pytest.mark.parametrize("loss", [0.05, 0.3])
def test_uplink_losses_are_numpys_philox_draws_and_the_configured_fraction(loss) -> None:
    n, seed = 40, 77
    x0, ms = _far_fleet(n)
    per = Periodic(rate_hz=5.0)
    net = Network(uplink=Link(loss=loss), keepalive=False, repair=False)
    fr = simulate_fleet(x0, ms, trigger=per, network=net, seed=seed, t_max=KMAX / 5.0)
    assert (fr.status == S.TIME_LIMIT).all()
    # reports of ticks 0 .. KMAX-1; loss = word D_ULOSS of block B_TICK
    assert S.D_ULOSS // 4 == S.B_TICK
    want = [int((_u01(_philox_blocks(seed, i, S.B_TICK, KMAX)[:, S.D_ULOSS % 4]) < loss).sum())
            for i in range(n)]
    assert fr.lost_up.tolist() == want
    m = n * KMAX
    sd = np.sqrt(m * loss * (1 - loss))
    assert abs(fr.lost_up.sum() - m * loss) < 4.5 * sd  # two-sided p ~ 7e-6


@pytest.mark.parametrize("loss", [0.1, 0.5])
def test_downlink_losses_are_numpys_philox_draws_and_the_configured_fraction(loss) -> None:
    n, seed = 40, 78
    x0, ms = _far_fleet(n)
    per = Periodic(rate_hz=5.0)
    net = Network(downlink=Link(loss=loss), keepalive=False, repair=False)
    fr = simulate_fleet(x0, ms, trigger=per, network=net, seed=seed, t_max=KMAX / 5.0,
                        record=True)
    sent = (fr.flags & int(S.FLAG_SENT)) != 0
    assert sent.sum() == fr.n_messages.sum() > 0.9 * n * KMAX
    # a message's loss = word D_DLOSS of block B_MSG at the tick it was emitted
    assert S.D_DLOSS // 4 == S.B_MSG
    want = []
    for i in range(n):
        ticks = np.flatnonzero(sent[i])
        u = _u01(_philox_blocks(seed, i, S.B_MSG, int(ticks.max()) + 1)[ticks, S.D_DLOSS % 4])
        want.append(int((u < loss).sum()))
    assert fr.lost_down.tolist() == want
    m = int(fr.n_messages.sum())
    sd = np.sqrt(m * loss * (1 - loss))
    assert abs(fr.lost_down.sum() - m * loss) < 4.5 * sd
    assert (fr.delivered == fr.n_messages - fr.lost_down).all()


def test_bursty_loss_fraction_is_the_chains_stationary_rate() -> None:
    """Gilbert-Elliott: the burst state's draws and the loss draws together give the
    chain's stationary loss rate (a looser bound: losses are correlated within bursts)."""
    n = 60
    x0, ms = _far_fleet(n)
    ge = GilbertElliott.from_rate(0.2, mean_burst=3.0)
    net = Network(uplink=Link(burst=ge), keepalive=False, repair=False)
    fr = simulate_fleet(x0, ms, trigger=Periodic(rate_hz=5.0), network=net, seed=9,
                        t_max=KMAX / 5.0)
    m = n * KMAX
    # variance of a two-state chain's count: m p (1-p) (1 + r) / (1 - r), r = 1 - p_gb - p_bg
    r = 1.0 - ge.p_gb - ge.p_bg
    sd = np.sqrt(m * 0.2 * 0.8 * (1 + r) / (1 - r))
    assert abs(fr.lost_up.sum() - m * 0.2) < 4.5 * sd


def test_seed_outside_the_key_range_is_a_named_error() -> None:
    from etnav.errors import ValidationError

    x0, ms = _fleet(2, 3)
    for bad in (-1, 2**64, 1.5, True):
        with pytest.raises(ValidationError, match="seed"):
            simulate_fleet(x0, ms, seed=bad)


# ------------------------------------------------------------------ records by field name


def test_links_and_networks_pack_by_field_name() -> None:
    ge = GilbertElliott(p_gb=0.4, p_bg=0.5, loss_good=0.6, loss_bad=0.7)
    link = Link(delay=0.1, jitter=0.2, loss=0.3, burst=ge, duplicate=0.8, reorder=0.9,
                reorder_delay=1.1)
    p = link._packed()
    assert len(p) == S.NL == len(S.LINK_FIELDS)
    want = {"delay": 0.1, "jitter": 0.2, "loss": 0.3, "p_gb": 0.4, "p_bg": 0.5,
            "loss_good": 0.6, "loss_bad": 0.7, "duplicate": 0.8, "reorder": 0.9,
            "reorder_delay": 1.1, "bad_fraction": 0.4 / 0.9}
    cols = {"delay": S.L_DELAY, "jitter": S.L_JIT, "loss": S.L_LOSS, "p_gb": S.L_PGB,
            "p_bg": S.L_PBG, "loss_good": S.L_LG, "loss_bad": S.L_LB, "duplicate": S.L_DUP,
            "reorder": S.L_REO, "reorder_delay": S.L_REOD, "bad_fraction": S.L_BAD}
    for name, v in want.items():
        assert S.LINK_FIELDS[cols[name]] == name
        assert p[cols[name]] == pytest.approx(v, rel=1e-15)
    net = Network(downlink=link, uplink=Link(delay=0.3), capacity=4, policy="drop",
                  queue_limit=9, watchdog=0.7, keepalive_ticks=3, predict=True,
                  discard_stale=False, repair=False)
    netf, neti = net._packed(0.2, 5)
    assert netf.shape == (S.NNF,) and netf[S.NET_WATCHDOG] == 0.7
    assert netf[S.NET_DOWN + S.L_DUP] == 0.8 and netf[S.NET_UP + S.L_DELAY] == 0.3
    ints = dict(zip(S.NET_INT_FIELDS, neti.tolist(), strict=True))
    assert ints == {"keepalive_ticks": 3, "capacity": 4, "policy": 1, "predict": 1,
                    "discard_stale": 0, "queue_limit": 9, "repair": 0}
    assert [S.N_NKA, S.N_CAP, S.N_POLICY, S.N_PREDICT, S.N_DISCARD, S.N_QLIM, S.N_REPAIR] == [
        S.NET_INT_FIELDS.index(f) for f in ints]
    with pytest.raises(KeyError, match="jitter"):
        S.pack(S.LINK_FIELDS, {f: 0.0 for f in S.LINK_FIELDS if f != "jitter"})
    with pytest.raises(KeyError, match="colour"):
        S.pack(S.NET_INT_FIELDS, {**ints, "colour": 1})


def test_message_record_fields_are_declared_once() -> None:
    assert [S.MSG_FLOAT_FIELDS[j] for j in (S.M_U1, S.M_U2, S.M_DLOSS, S.M_DJIT, S.M_DDUP,
                                            S.M_DDUPJIT, S.M_DREO)] == list(S.MSG_FLOAT_FIELDS)
    assert [S.MSG_INT_FIELDS[j] for j in (S.M_ROBOT, S.M_SEQ, S.M_LEG, S.M_KIND)] == [
        "robot", "seq", "leg", "kind"]
    assert (S.NMF, S.NMI) == (len(S.MSG_FLOAT_FIELDS), len(S.MSG_INT_FIELDS))
    # every draw slot sits in one Philox block word; the ten slots fill three blocks
    assert sorted((s // 4, s % 4) for s in range(S.ND))[-1] == (S.B_REORDER, 1)
    assert {S.D_UGE // 4, S.D_DGE // 4, S.D_ULOSS // 4, S.D_UJIT // 4} == {S.B_TICK}
    assert {S.D_DLOSS // 4, S.D_DJIT // 4, S.D_DDUP // 4, S.D_DDUPJIT // 4} == {S.B_MSG}
    assert {S.D_UREO // 4, S.D_DREO // 4} == {S.B_REORDER}
