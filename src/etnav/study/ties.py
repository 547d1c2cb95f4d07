"""The other reading of a tie in (9): the event trigger's chosen parameters re-run with
``tie="hold"`` (``>``, the strict reading), for the extra column of Table I.

(9) as printed sends on ``W(X, U(t_k)) >= alpha W(X, U(t))``. With ``alpha = 1``, the
choice at most conditions, many ticks are exact double-precision ties where the fresh
command differs from the held one only by round-off, and ``>=`` re-sends it; ``>``
keeps the held command. :func:`hold_runs` re-runs each condition's chosen event-trigger
parameters (the same gains, ``alpha`` and ``gamma``) with ``tie="hold"``: one run per
condition and priority, so Table I can show both readings' triggering frequency at
the same tuning.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import registry
from ..simulate import Status, initial_pose, simulate
from .sweep import SweepResult

__all__ = ["hold_runs"]


def hold_runs(result: SweepResult) -> pd.DataFrame:
    """The chosen event-trigger parameters of every condition and priority, run again
    with ``tie="hold"``.

    Parameters
    ----------
    result : SweepResult
        A sweep (of either reading; under ``tie="hold"`` the runs repeat its own).

    Returns
    -------
    DataFrame
        One row per ET row of ``result.best`` that converged: ``condition, d,
        heading_deg, priority, alpha, gamma, status`` (of the hold run), ``T``,
        ``updates``, ``tf`` (Hz), ``m_s``, ``m_d``, ``m_h``.
    """
    s = result.settings
    b = result.best
    b = b[(b.controller == "et") & (b.status == "converged")].reset_index(drop=True)
    n = len(b)
    cols = ["condition", "d", "heading_deg", "priority", "alpha", "gamma"]
    if n == 0:
        return pd.DataFrame({**{c: b[c] for c in cols}, "status": pd.Series([], dtype=str),
                             **{k: pd.Series([], dtype=float)
                                for k in ("T", "updates", "tf", "m_s", "m_d", "m_h")}})
    x0 = initial_pose(b.d.to_numpy(), np.deg2rad(b.heading_deg.to_numpy()))
    law = registry.get_law("efimov", k1=b.k1.to_numpy(), k2=b.k2.to_numpy(),
                           eta=b.eta.to_numpy())
    trig = registry.get_trigger("event", alpha=b.alpha.to_numpy(), gamma=b.gamma.to_numpy(),
                                rate_hz=s.rate_hz, tie="hold")
    r = simulate(x0, controller=law, trigger=trig, limits=s.limits, eps=s.eps,
                 stop=s.stop)  # type: ignore[arg-type]
    out = b[cols].copy()
    out["status"] = [Status(int(v)).name.lower() for v in r.status]
    out["T"], out["updates"], out["tf"] = r.T, r.updates, r.tf
    out["m_s"], out["m_d"], out["m_h"] = r.m_s, r.m_d, r.m_h
    return out
