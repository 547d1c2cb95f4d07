"""Plots of single runs. Functions take results and return a Matplotlib figure; they
compute nothing beyond evaluating the recorded trajectory."""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .control import control_law, heading_error, lyapunov_V
from .params import Gains, Limits
from .simulate import Trajectory

__all__ = ["plot_run"]


def plot_run(
    traj: Trajectory,
    *,
    eps: float = 0.1,
    gains: Gains | None = None,
    limits: Limits | None = None,
    title: str | None = None,
    dt: float = 0.01,
) -> Any:
    """Path, heading error, ``V`` and the controls of one run, events marked.

    Parameters
    ----------
    traj : Trajectory
        From ``simulate(..., record=True).trajectory(i)``.
    eps : float
        Radius of the target circle drawn around the waypoint, m.
    gains, limits
        Used only to draw the continuous-feedback control ``U(X(t))`` beside the held one
        (as a thin line), showing what the trigger compares against.
    dt : float
        Spacing of the dense points drawn between ticks, s.

    Returns
    -------
    matplotlib.figure.Figure
    """
    t, X = traj.dense(dt) if len(traj.U) else (traj.t, traj.X)
    ev = traj.event_times
    fig, ax = plt.subplots(2, 2, figsize=(10, 7.5), layout="constrained")
    a = ax[0, 0]
    a.plot(X[:, 0], X[:, 1], lw=1.5, label="path")
    if len(traj.U):
        xe = traj.X[:-1][traj.sent]
        a.plot(xe[:, 0], xe[:, 1], "o", ms=3.5, color="C3", label="message sent")
    a.plot(X[0, 0], X[0, 1], "s", color="k", label="start")
    a.add_patch(plt.Circle((0.0, 0.0), eps, fill=False, ls="--", color="C2"))
    a.plot(0.0, 0.0, "+", color="C2", ms=10, label="waypoint")
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("x [m]")
    a.set_ylabel("y [m]")
    a.legend(loc="best", fontsize=8)
    a.set_title("path")

    a = ax[0, 1]
    a.plot(t, np.rad2deg(heading_error(X)), lw=1.2)
    a.axhline(0.0, color="0.6", lw=0.8)
    a.set_xlabel("t [s]")
    a.set_ylabel("e = theta - theta_d [deg]")
    a.set_title("heading error")

    a = ax[1, 0]
    a.semilogy(t, np.maximum(lyapunov_V(X, traj.gamma), 1e-300), lw=1.2)
    a.set_xlabel("t [s]")
    a.set_ylabel(f"V (gamma = {traj.gamma:g})")
    a.set_title("Lyapunov function")

    a = ax[1, 1]
    if len(traj.U):
        tt = traj.t
        a.step(tt, np.append(traj.U[:, 0], traj.U[-1, 0]), where="post", label="u1 held [m/s]")
        a.step(tt, np.append(traj.U[:, 1], traj.U[-1, 1]), where="post",
               label="u2 held [rad/s]")
        if gains is not None:
            lim = limits or Limits()
            Uc = control_law(X, gains.k1, gains.k2, gains.eta, lim.u1max, lim.u2max)
            a.plot(t, Uc[:, 0], lw=0.6, color="C0", alpha=0.6, label="u1 = U(X(t))")
            a.plot(t, Uc[:, 1], lw=0.6, color="C1", alpha=0.6, label="u2 = U(X(t))")
        for te in ev:
            a.axvline(te, color="C3", lw=0.5, alpha=0.5)
    a.set_xlabel("t [s]")
    a.set_title(f"controls ({len(ev)} messages, red lines)")
    a.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    return fig
