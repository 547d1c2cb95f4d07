"""Plots of single runs. Functions take results and return a Matplotlib figure; they
compute nothing beyond evaluating the recorded trajectory."""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..laws.efimov_math import control_law, heading_error, lyapunov_V
from ..laws.gains import Gains
from ..model.limits import Limits
from ..simulate import Trajectory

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
        (as a dotted line), showing what the trigger compares against; for a continuous
        run (no held command) ``U(X(t))`` is the control applied.
    dt : float
        Spacing of the dense points drawn between ticks, s (path, heading error, ``V``
        and ``U(X(t))``; where the robot applied the held command, see
        :meth:`~etnav.results.Trajectory.dense`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    sampled = len(traj.U) > 0  # a continuous run has states only: no held command
    # the exact arcs between the ticks where the robot applied the held command (a
    # heading error drawn from the ticks alone is angular); the recorded states otherwise
    # (a continuous run's solver steps, an actuator stage's ticks)
    t, X = traj.dense(dt) if sampled and traj.applies_U else (traj.t, traj.X)
    ev = traj.event_times
    fig, ax = plt.subplots(2, 2, figsize=(10, 7.5), layout="constrained")
    a = ax[0, 0]
    a.plot(X[:, 0], X[:, 1], lw=1.5, label="path")
    if sampled:
        xe = traj.X[:-1][traj.sent]
        a.plot(xe[:, 0], xe[:, 1], "o", ms=3.5, color="C3", label="message sent")
    a.plot(X[0, 0], X[0, 1], "s", color="k", label="start")
    a.add_patch(plt.Circle((0.0, 0.0), eps, fill=False, ls="--", color="C2"))
    a.plot(0.0, 0.0, "+", color="C2", ms=10, label=f"waypoint (eps = {eps:g} m)")
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("x (m)")
    a.set_ylabel("y (m)")
    a.legend(loc="best", fontsize=8)
    a.set_title("path")

    a = ax[0, 1]
    a.plot(t, np.rad2deg(heading_error(X)), lw=1.2)
    a.axhline(0.0, color="0.6", lw=0.8)
    a.set_xlabel("t (s)")
    a.set_ylabel("e = theta - theta_d (deg)")
    a.set_title("heading error")

    a = ax[1, 0]
    a.semilogy(t, np.maximum(lyapunov_V(X, traj.gamma), 1e-300), lw=1.2, label="V(X(t))")
    if sampled:
        # (9) compares decay rates at the ticks only, and the command is then held: V
        # may rise between ticks (and from tick to tick) near the waypoint, where the
        # held turn rate overshoots. Mark where the trigger looks.
        a.semilogy(traj.t[:-1], np.maximum(lyapunov_V(traj.X[:-1], traj.gamma), 1e-300),
                   ".", ms=4, color="C3", label="at the ticks (trigger checked)")
        a.text(0.02, 0.03, "(9) is checked only at the ticks and the command is\n"
               "held in between: near the waypoint V can rise",
               transform=a.transAxes, fontsize=7.5, color="0.3", va="bottom")
        a.legend(loc="upper right", fontsize=8)
    a.set_xlabel("t (s)")
    a.set_ylabel("V (m²)")
    a.set_title(f"Lyapunov function V = x² + y² + γ e²  (γ = {traj.gamma:g} m²/rad²)",
                fontsize=10)

    a = ax[1, 1]
    lim = limits or Limits()
    Uc = (control_law(X, gains.k1, gains.k2, gains.eta, lim.u1max, lim.u2max)
          if gains is not None else None)
    if sampled:
        tt = traj.t
        a.plot(tt, np.append(traj.U[:, 0], traj.U[-1, 0]), drawstyle="steps-post", lw=1.6,
               color="C0", label="u1 held (m/s)")
        a.plot(tt, np.append(traj.U[:, 1], traj.U[-1, 1]), drawstyle="steps-post", lw=1.6,
               color="C1", label="u2 held (rad/s)")
        if Uc is not None:
            a.plot(t, Uc[:, 0], ":", lw=0.9, color="C0", label="u1 = U(X(t)), not sent")
            a.plot(t, Uc[:, 1], ":", lw=0.9, color="C1", label="u2 = U(X(t)), not sent")
        for te in ev:
            a.axvline(te, color="C3", lw=0.5, alpha=0.5)
        a.set_title(f"controls ({len(ev)} messages, red lines)")
        a.legend(loc="best", fontsize=8)
    elif Uc is not None:
        a.plot(t, Uc[:, 0], lw=1.2, color="C0", label="u1 = U(X(t)) (m/s)")
        a.plot(t, Uc[:, 1], lw=1.2, color="C1", label="u2 = U(X(t)) (rad/s)")
        a.set_title("controls (continuous feedback: no messages)")
        a.legend(loc="best", fontsize=8)
    else:
        a.text(0.5, 0.5, "continuous feedback: no messages sent\n"
               "(pass gains= to draw U(X(t)))", ha="center", va="center",
               transform=a.transAxes, color="0.3")
        a.set_title("controls (continuous feedback)")
    a.set_xlabel("t (s)")
    a.set_ylabel("u1 (m/s), u2 (rad/s)")
    if title:
        fig.suptitle(title)
    return fig
