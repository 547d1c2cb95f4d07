"""Running sampled triggers in the compiled engine: the batch in parts, the record pass
and the stages (used by :func:`etnav.simulate`)."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import per_run
from .engine.fleet_avoid import ROBOT_ROWS
from .engine.kernel import mixed_order, run_batch
from .engine.step import SELF
from .engine.warm import warming
from .laws.base import Law, law_rules
from .stages import Actuator, Observer, Sensor, stage_matrix
from .triggers.base import SampledTrigger, params_matrix, rule_of, state_matrix

F = NDArray[np.float64]

#: Runs per call of the compiled engine are limited so that a call does about this many
#: robot-samples (estimated; about a second on two cores): Ctrl-C is handled between
#: calls, and the results do not depend on the split.
CHUNK_WORK = 10_000_000

#: With ``record=True``, a record larger than this (bytes) for the time limit is not
#: allocated up front: the batch runs once to learn its tick counts, then again.
REC_BYTES = 2**28

#: Stall rule: the fraction by which the distance must fall within the stall window
#: (:func:`etnav.simulate.stall_window`).
STALL_FRACTION = 1e-3


def simulate_sampled(
    trigger: SampledTrigger, law: Law, X: F, u1max: F, u2max: F, eps: F, h: F, tmax: F,
    stall_k: NDArray[np.int64], stop_at_tick: bool, record: bool,
    stages: tuple[Sensor, Actuator, Observer, int] | None = None,
    avoid: tuple[Any, Any, float, F | None, F] | None = None,
) -> tuple[Any, ...]:
    """Run a batch in the compiled engine; ``stages`` is ``(sensor, actuator, observer,
    seed)`` or ``None`` (no stages); ``avoid`` is ``(SafetyFilter, OccupancyGrid,
    footprint radius, goals (N, 2) or None, starts (N, 2))`` in the map's frame, or
    ``None``. Returns the arrays :func:`etnav.simulate` assembles (with ``avoid``, then
    the filter's arrays last)."""
    n = X.shape[0]
    wp = avd = None
    if avoid is not None:
        p, grid, radius, goals, starts = avoid
        avd = p._arrays(np.full(n, float(radius)), grid, float(h[0]), starts)
        wp = np.zeros((n, 1, 2))
        if goals is not None:
            wp[:, 0] = goals
        avd0 = (avd[10].copy(), avd[11].copy())
    if stages is None:
        sp, n_hist = None, 1
    else:
        sp, n_hist = stage_matrix(*stages[:3], h, u1max, u2max, stages[3])
    tparams = params_matrix(trigger, n)
    tstate = state_matrix(trigger, n)
    lawp = params_matrix(law, n)
    status, T, s, ih, e_init, final, updates, min_iet, first, last, n_ticks, u_app = \
        _outputs(n)
    u_app[:] = 0.0
    kmax = np.ceil(tmax / h - 1e-9)
    decide, kind = rule_of(trigger)
    law_u, law_w, law_id = law_rules(law)
    builtin = decide is None and law_u is None
    self_sched = True if decide is None and kind == SELF else None
    X = np.ascontiguousarray(X)
    shrink2 = (1.0 - STALL_FRACTION) ** 2
    state0 = tstate.copy()  # a second pass (record) starts from the same state

    def run(rec_X: F, rec_U: F, rec_sent: NDArray[np.bool_], rec_obs: F,
            record: bool) -> None:
        tstate[:] = state0
        if avd is not None:  # the filter's results and deadlock watch start afresh
            avd[10][:], avd[11][:] = avd0
        # a first-use compile shares its work with a helper process (etnav.engine.warm)
        with warming("simulate"):
            for a, b in _chunks(X, u1max, u2max, h, kmax):
                r = (slice(a, b),) if record else (slice(0, 1),)
                ro = (slice(a, b),) if record and sp is not None else (slice(0, 1),)
                run_batch(
                    law_u, law_w, law_id, lawp[a:b], decide, kind, self_sched,
                    mixed_order(b - a), X[a:b], u1max[a:b], u2max[a:b], eps[a:b], h[a:b],
                    tmax[a:b], stall_k[a:b], shrink2, tparams[a:b], tstate[a:b], stop_at_tick,
                    record, status[a:b], T[a:b], s[a:b], ih[a:b], e_init[a:b], final[a:b],
                    updates[a:b], min_iet[a:b], first[a:b], last[a:b], n_ticks[a:b],
                    rec_X[r], rec_U[r], rec_sent[r], None if sp is None else sp[a:b], n_hist,
                    u_app[a:b], rec_obs[ro], None if wp is None else wp[a:b],
                    None if avd is None else _rows(avd, a, b), builtin=builtin,
                )

    no_rec = (np.empty((1, 1, 3)), np.empty((1, 1, 2)), np.empty((1, 1), bool),
              np.empty((1, 1, 12)))
    rec = None
    if record:
        kk = int(kmax.max()) + 1 if n else 1
        if n * kk * 48 > REC_BYTES:
            # a long limit (the default cap): run once to learn the ticks each run
            # takes, then again with room for exactly those (same inputs, same bits)
            run(*no_rec, False)
            kk = int(n_ticks.max()) + 1
        rec_X = np.full((n, kk + 1, 3), np.nan)
        rec_U = np.full((n, kk, 2), np.nan)
        rec_sent = np.zeros((n, kk), np.bool_)
        rec_obs = (np.full((n, kk, 12), np.nan) if sp is not None else no_rec[3])
        run(rec_X, rec_U, rec_sent, rec_obs, True)
        rec = ("sampled", rec_X, rec_U, rec_sent, h, per_run("gamma", law.v_weight(), n),
               rec_obs if sp is not None else None)
    else:
        run(*no_rec, False)
    with np.errstate(divide="ignore", invalid="ignore"):
        mean_iet = np.where(updates > 1, (last - first) / (updates - 1), np.nan)
    return (status, T, s, ih, e_init, final, updates, min_iet, mean_iet, n_ticks, rec,
            None if sp is None else u_app, avd)


def _rows(avd: tuple[Any, ...], a: int, b: int) -> tuple[Any, ...]:
    """The filter's arrays of runs ``a .. b - 1`` (views: the engine writes through)."""
    return tuple(v[a:b] if j in ROBOT_ROWS else v for j, v in enumerate(avd))


#: The engine's outputs per run: (dtype, columns), in the order :func:`_outputs` returns.
_OUTPUTS = ((np.int8, 0), (np.float64, 0), (np.float64, 0), (np.float64, 0), (np.float64, 0),
            (np.float64, 3), (np.int64, 0), (np.float64, 0), (np.float64, 0), (np.float64, 0),
            (np.int64, 0), (np.float64, 2))


def _outputs(n: int) -> list[np.ndarray]:
    """The engine's output arrays for ``n`` runs (status, T, s, ih, e_init, final (n, 3),
    updates, min_iet, first, last, n_ticks, u_app (n, 2)), carved out of one allocation:
    a dozen fresh arrays of a large batch each cost their own page faults (on this
    2-core VM about a tenth of a 50,000-run call went to them), one block costs one
    mapping (and huge pages where the OS grants them). Each is C-contiguous, as the
    compiled engine expects."""
    sizes = [n * max(c, 1) * np.dtype(d).itemsize for d, c in _OUTPUTS]
    starts = np.cumsum([0] + [-(-b // 64) * 64 for b in sizes])  # 64-byte aligned
    block = np.empty(int(starts[-1]) + 64, np.uint8)
    base = -block.ctypes.data % 64
    out = []
    for (d, c), a, b in zip(_OUTPUTS, starts[:-1], sizes, strict=True):
        arr = block[base + a: base + a + b].view(d)
        out.append(arr.reshape(n, c) if c else arr)
    return out


def _chunks(X: F, u1max: F, u2max: F, h: F, kmax: F) -> list[tuple[int, int]]:
    """Contiguous ``[a, b)`` parts of the batch of about :data:`CHUNK_WORK` estimated
    robot-samples each (a run is estimated at twice its straight run plus a half turn,
    at most its tick limit)."""
    n = X.shape[0]
    if n == 0:
        return []
    est = np.hypot(X[:, 0], X[:, 1])  # in place from here: a few ms per 10^5 runs
    est *= 2.0
    est /= u1max
    est += math.pi / u2max
    est += 1.0
    est /= h
    np.minimum(est, kmax, out=est)
    cum = np.cumsum(np.nan_to_num(est, copy=False, nan=1.0), out=est)
    if cum[-1] <= CHUNK_WORK:
        return [(0, n)]
    cuts = np.searchsorted(cum, np.arange(CHUNK_WORK, cum[-1], CHUNK_WORK), side="right")
    edges = np.unique(np.concatenate(([0], np.minimum(cuts, n), [n])))
    return [(int(a), int(b)) for a, b in itertools.pairwise(edges) if b > a]


