"""The supervisor's vectorised tick (etnav.ros.ticks) against the obvious per-report and
per-robot code it replaced: the reports decoded together equal
etnav.ros.messages.odometry_fields one by one, the newest report per robot is the
sequential rule's, and a tick's decisions (waypoints reached, law and trigger, time
limits, lost robots, repairs, keepalives) are those of the robot-by-robot loop, message
for message and in the same order."""

import contextlib
import math

import numpy as np
import pytest

from etnav.fleet import Mission
from etnav.fleet.missions import pack_missions
from etnav.laws import Efimov
from etnav.ros import messages as M
from etnav.ros.ticks import Decisions, ReportBook, decode_reports


def _decode_reports_is_odometry_fields() -> None:
    rng = np.random.default_rng(3)
    n = 1500
    raws, ref = [], []
    for _ in range(400):
        i = int(rng.integers(0, n))
        t = float(rng.uniform(0, 1e4))
        x, y, th, u1, u2 = rng.normal(0, 50, 5)
        raws.append(M.odometry_bytes(t, f"robot_{i}", x, y, th, u1, u2))
        f = M.odometry_fields(raws[-1])
        ref.append((i, *f[:6]))
    # not robots of this supervisor, or not Odometry: left out, the rest in order
    junk = [M.odometry_bytes(1.0, nm, 1, 2, 3, 4, 5)
            for nm in ("robot_01", "robot_x", "other", "robot_1500", "robot_99999", "a/b")]
    junk += [b"\x00\x00\x00\x00" + bytes(600), M.twist_bytes(1.0, 2.0), b""]
    mixed = raws[:100] + junk + raws[100:]
    idx, t, X, V = decode_reports(mixed, n)
    got = [(int(i), float(a), *map(float, x), *map(float, v))
           for i, a, x, v in zip(idx, t, X, V, strict=True)]
    assert got == [tuple(r) for r in ref]
    empty = decode_reports([], n)
    assert all(a.shape[0] == 0 for a in empty) and empty[2].shape == (0, 3)


@pytest.mark.numerics
@pytest.mark.parametrize("kernels", ["this CPU's", "shifted"])
def test_decode_reports_is_odometry_fields(kernels: str, numpy_ulp_shift) -> None:
    # decode_reports and odometry_fields take the yaw by one function: the same bits also
    # where NumPy's SIMD arctan2 gives others (the AVX-512 failure of issue 24)
    with numpy_ulp_shift() if kernels == "shifted" else contextlib.nullcontext():
        _decode_reports_is_odometry_fields()


def test_report_book_keeps_the_newest_report() -> None:
    rng = np.random.default_rng(4)
    n = 7
    book = ReportBook(n)
    seq_t = np.full(n, -np.inf)
    seq_X = np.zeros((n, 3))
    arrived: list[list[float]] = [[] for _ in range(n)]
    for _ in range(30):
        m = int(rng.integers(0, 12))
        idx = rng.integers(0, n, m)
        t = rng.integers(0, 8, m).astype(float)  # equal stamps happen
        X = rng.normal(size=(m, 3))
        book.add(idx, t, X, rng.normal(size=(m, 2)))
        for a in range(m):  # the sequential rule: a strictly newer stamp replaces
            arrived[idx[a]].append(t[a])
            if t[a] > seq_t[idx[a]]:
                seq_t[idx[a]] = t[a]
                seq_X[idx[a]] = X[a]
    assert np.array_equal(book.t, seq_t) and np.array_equal(book.X, seq_X)
    assert [list(p[0]) for p in book.per_robot()] == arrived
    assert book.count == sum(map(len, arrived))


def _reference_tick(st: dict, reps: list, k: int, h: float, law, repair_on: bool,
                    dmax: float) -> list:
    """The supervisor's tick as it was written robot by robot (etnav 0.x), on dict
    state; returns the messages in order: ("stop"|"cmd"|"mission", robot)."""
    out = []
    tk = k * h
    due = []
    for i, (t_rep, X, _) in reps:
        j = int(st["leg"][i])
        while not st["done"][i] and math.hypot(X[0] - st["wp"][i, j, 0],
                                               X[1] - st["wp"][i, j, 1]) <= st["rad"][i, j]:
            if j + 1 >= st["nwp"][i]:
                st["done"][i] = True
                st["status"][i] = "completed"
                st["T"][i] = t_rep
                out += [("stop", i), ("mission", i)]
            else:
                j += 1
        st["leg"][i] = j
        if not st["done"][i]:
            due.append((i, X))
    sent_now = set()
    if due:
        idx = np.array([d[0] for d in due])
        Xr = np.array([d[1] for d in due])
        Xr[:, 0] -= st["wp"][idx, st["leg"][idx], 0]
        Xr[:, 1] -= st["wp"][idx, st["leg"][idx], 1]
        Un = np.asarray(law.mirror(Xr, st["u1max"][idx], st["u2max"][idx]), float)
        forced = (st["leg_eval"][idx] != st["leg"][idx]) | (st["updates"][idx] == 0)
        Wh = np.asarray(law.W(Xr, st["Uh"][idx]), float)
        Wn = np.asarray(law.W(Xr, Un), float)
        fire = Wh >= 0.9 * Wn
        for a, i in enumerate(idx):
            if forced[a]:
                st["leg_eval"][i] = st["leg"][i]
                out.append(("mission", int(i)))
            if forced[a] or fire[a]:
                st["Uh"][i] = Un[a]
                st["updates"][i] += 1
                st["k_tx"][i] = k
                sent_now.add(int(i))
                out.append(("cmd", int(i)))
    now = {i: r for i, r in reps}
    for i in range(len(st["done"])):
        if st["done"][i]:
            continue
        seen = st["seen"][i]
        if tk - seen > 2.0:
            st["done"][i] = True
            st["status"][i] = "lost"
        elif tk >= st["tmax"][i]:
            st["done"][i] = True
            st["status"][i] = "time_limit"
            out += [("stop", i), ("mission", i)]
        elif (repair_on and i in now and i not in sent_now and st["updates"][i] > 0
              and st["leg_eval"][i] == st["leg"][i] and np.any(now[i][2] != st["Uh"][i])
              and now[i][0] >= st["k_tx"][i] * h + dmax - 1e-9):
            st["k_tx"][i] = k
            out.append(("cmd", i))
        elif i not in sent_now and st["updates"][i] > 0 and k - st["k_tx"][i] >= 3:
            st["k_tx"][i] = k
            out.append(("cmd", i))
    return out


def test_a_tick_decides_as_the_robot_by_robot_loop() -> None:
    rng = np.random.default_rng(11)
    n, h, dmax = 40, 0.2, 0.1
    law = Efimov()
    x0 = np.column_stack([rng.uniform(-5, 5, (n, 2)), rng.uniform(-3, 3, n)])
    ms = [Mission(rng.uniform(-5, 5, (int(rng.integers(1, 4)), 2)), radius=2.5)
          for _ in range(n)]
    ms[:3] = [Mission([[100.0, 100.0]])] * 3  # robots 0-2: far, and lost (below)
    wp, rad, _, nwp = pack_missions(ms, x0, np.full(n, 0.1))
    tmax = rng.uniform(1.0, 6.0, n)
    tmax[:3] = 100.0
    u1, u2 = np.full(n, 0.5), np.full(n, 1.65)
    for repair_on in (False, True):
        dec = Decisions(law, wp, rad, nwp, u1, u2, tmax, True, 0.9, False, 3, 2.0)
        st = {"wp": wp, "rad": rad, "nwp": nwp, "u1max": u1, "u2max": u2, "tmax": tmax,
              "leg": dec.leg.copy(), "leg_eval": dec.leg_eval.copy(), "Uh": dec.Uh.copy(),
              "k_tx": dec.k_tx.copy(), "done": dec.done.copy(), "status": ["running"] * n,
              "T": dec.T.copy(), "updates": dec.updates.copy(), "seen": np.zeros(n)}
        X = x0.copy()
        seen = np.zeros(n)
        for k in range(40):
            who = np.flatnonzero(~dec.done & (rng.random(n) < 0.7))
            if k > 5:
                who = who[who >= 3]  # robots 0-2 go silent: lost 2 s after their last report
            X[who, :2] += rng.normal(0, 0.4, (who.size, 2))
            V = rng.choice([0.0, 0.3], (who.size, 2))
            t_rep = np.full(who.size, k * h)
            seen[who] = k * h
            st["seen"] = seen.copy()
            reps = [(int(i), (k * h, X[i].copy(), V[a])) for a, i in enumerate(who)]
            ref = _reference_tick(st, reps, k, h, law, repair_on, dmax)
            got = []
            fin = dec.reach(who, X[who], t_rep)
            got += [m for i in fin.tolist() for m in (("stop", i), ("mission", i))]
            new_leg, upd = dec.decide(who, X[who], k)
            got += [("mission", i) for i in new_leg.tolist()]
            got += [("cmd", i) for i in upd.tolist()]
            sent_now = np.zeros(n, bool)
            sent_now[upd] = True
            repair = None
            if repair_on:
                repair = np.zeros(n, bool)
                ok = ((dec.updates[who] > 0) & (dec.leg_eval[who] == dec.leg[who])
                      & np.any(V != dec.Uh[who], axis=1)
                      & (t_rep >= dec.k_tx[who] * h + dmax - 1e-9))
                repair[who[ok]] = True
                repair &= ~sent_now
            todo, kind = dec.upkeep(k, k * h, seen, sent_now, repair)
            for i, kd in zip(todo.tolist(), kind.tolist(), strict=True):
                got += [("stop", i), ("mission", i)] if kd == 0 else [("cmd", i)]
            # the same messages; per robot in the same order (the mission messages go on
            # their own topic: only their per-robot order matters)
            for i in range(n):
                assert [m for m in got if m[1] == i] == [m for m in ref if m[1] == i], (k, i)
            assert [m for m in got if m[0] != "mission"] == \
                [m for m in ref if m[0] != "mission"]
            assert dec.status == st["status"] and np.array_equal(dec.leg, st["leg"])
            assert np.array_equal(dec.Uh, st["Uh"]) and np.array_equal(dec.k_tx, st["k_tx"])
        assert {"completed", "time_limit", "lost"} <= set(dec.status)
        assert dec.keepalives.sum() > 0 and (dec.repairs.sum() > 0) == repair_on
