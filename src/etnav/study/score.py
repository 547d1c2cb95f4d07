"""The score (11) of Section V, its tie-breaking, and the Pareto front of the
communication-weighted view.

Score (11) of candidate ``i`` among the candidates ``C`` of one condition that converged::

    w_s m_s[i] / max_C m_s - w_d m_d[i] / min_C m_d - w_h m_h[i] / min_C m_h
        - w_c tf[i] / min_C tf                                  (event sweep only)

Candidates that did not converge score ``-inf`` and never win. Ties go to the lowest
index in the grid order. The communication weight ``w_c`` (default 0 = the paper) only
enters the event-trigger sweep: the periodic controller's message rate is fixed by its
rate, so it is not a choice there.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ValidationError
from .settings import Priority

__all__ = ["best_index", "pareto_front", "score"]

F = NDArray[np.float64]


def score(
    m_s: ArrayLike,
    m_d: ArrayLike,
    m_h: ArrayLike,
    ok: ArrayLike,
    weights: Priority,
    tf: ArrayLike | None = None,
) -> F:
    """Score (11) of each candidate, normalised over the valid candidates.

    Parameters
    ----------
    m_s, m_d, m_h : (..., n) arrays
        Speed, distance and heading indicators of ``n`` candidates of one condition
        (leading axes: independent conditions).
    ok : (..., n) bool array
        Which candidates may win (converged). The best values ``max m_s``, ``min m_d``,
        ``min m_h`` (and ``min tf``) are taken over these only.
    weights : Priority
        ``w_s``, ``w_d``, ``w_h`` (and ``w_c``, used only when ``tf`` is given).
    tf : (..., n) array, optional
        Triggering frequency, Hz; adds ``- w_c tf / min(tf)``.

    Returns
    -------
    (..., n) float64 array; ``-inf`` where ``ok`` is false.
    """
    m_s, m_d, m_h = (np.asarray(a, dtype=np.float64) for a in (m_s, m_d, m_h))
    ok = np.asarray(ok, dtype=bool) & np.isfinite(m_s) & np.isfinite(m_d) & np.isfinite(m_h)
    if tf is not None and weights.w_c != 0.0:
        tf_a = np.asarray(tf, dtype=np.float64)
        ok = ok & np.isfinite(tf_a)

    def best(a: F, fn: Any) -> F:
        with np.errstate(all="ignore"):
            return fn(np.where(ok, a, np.nan), axis=-1, keepdims=True)  # type: ignore[no-any-return]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices: nothing converged
        out = (weights.w_s * (m_s / best(m_s, np.nanmax))
               - weights.w_d * (m_d / best(m_d, np.nanmin))
               - weights.w_h * (m_h / best(m_h, np.nanmin)))
        if tf is not None and weights.w_c != 0.0:
            out = out - weights.w_c * (tf_a / best(tf_a, np.nanmin))
    return np.where(ok, out, -np.inf)


def best_index(scores: ArrayLike) -> int:
    """Index of the best score; ties go to the lowest index; ``-1`` if every score is
    ``-inf`` (no candidate converged)."""
    a = np.asarray(scores, dtype=np.float64)
    if a.size == 0 or not np.isfinite(a).any():
        return -1
    return int(np.argmax(a))


def pareto_front(quality: ArrayLike, cost: ArrayLike) -> NDArray[np.bool_]:
    """Mask of the non-dominated candidates when ``quality`` is maximised and ``cost``
    minimised (both (n,) arrays). A candidate is dominated when another one is at least
    as good in both and strictly better in one; exact duplicates of a front point are
    all on the front. NaNs are never on the front."""
    q = np.asarray(quality, dtype=np.float64)
    c = np.asarray(cost, dtype=np.float64)
    if q.shape != c.shape or q.ndim != 1:
        raise ValidationError("quality.shape", q.shape, f"(n,) like cost {c.shape}")
    front = np.zeros(q.shape, bool)
    valid = np.flatnonzero(np.isfinite(q) & np.isfinite(c))
    if valid.size == 0:
        return front
    qv, cv = q[valid], c[valid]
    order = np.lexsort((-qv, cv))  # cost ascending, then quality descending
    best_q = -np.inf  # best quality among strictly cheaper candidates
    j = 0
    while j < order.size:
        k = j
        while k + 1 < order.size and cv[order[k + 1]] == cv[order[j]]:
            k += 1
        group = order[j : k + 1]
        gq = qv[group[0]]  # highest quality at this cost
        if gq > best_q:
            front[valid[group[qv[group] == gq]]] = True
            best_q = gq
        j = k + 1
    return front
