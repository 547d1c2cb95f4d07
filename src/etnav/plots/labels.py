"""Axis and metric labels (with units) of the robustness studies over the stages, shared
by the Matplotlib figures (:mod:`etnav.plots.robustness`) and the report page's Plotly
figures (:mod:`etnav.report.figures_stages`); importing it loads no Matplotlib."""

from __future__ import annotations

__all__ = ["AXIS_LABELS", "FLEET_AXIS_LABELS", "FLEET_METRIC_LABELS", "METRIC_LABELS",
           "U2_LABELS"]

#: x-axis label of each stage axis, with its unit.
AXIS_LABELS = {
    "noise_xy": "position noise std noise_xy (m)",
    "noise_theta": "heading noise std noise_theta (rad)",
    "p_drop": "dropout probability p_drop",
    "delay": "input delay tau (s)",
    "disturbance": "disturbance bound d1 on u1 (m/s)",
    "slip": "slip factor s1 on u1",
}
#: y-axis label of each metric, with its unit.
METRIC_LABELS = {
    "converged": "converged fraction",
    "T": "time to the eps circle T (s)",
    "m_s": "speed indicator m_s",
    "m_d": "distance indicator m_d",
    "m_h": "heading indicator m_h",
    "messages_per_s": "messages per second (1/s)",
}
#: x-axis label of each axis of the fleet study (:mod:`etnav.study.fleet_stages_sweep`);
#: there ``delay`` is the network's and ``tau`` the input delay.
FLEET_AXIS_LABELS = {
    "loss": "loss rate (bursty, both links)",
    "delay": "network delay, each way (s)",
    **{k: v for k, v in AXIS_LABELS.items() if k != "delay"},
    "tau": "input delay tau (s)",
    "avoidance": "onboard collision avoidance",
    "margin": "avoidance margin (m)",
    "fleet_size": "robots on the map (the scenario's first n)",
    "sense_radius": "sensing radius (m)",
}
#: y-axis label of each metric of the fleet study, with its unit.
FLEET_METRIC_LABELS = {
    "completed_fraction": "missions completed (fraction)",
    "time_s": "fleet completion time (s)",
    "mean_mission_s": "mean mission time (s)",
    "messages": "messages (commands sent)",
    "updates": "trigger updates (commands)",
    "messages_per_robot_s": "messages per robot per second (1/s)",
    "watchdog_stops": "watchdog stops",
    "collisions": "colliding pairs (at the ticks)",
    "min_gap_m": "smallest gap between footprints (m)",
    "deadlocks": "deadlocks",
    "filter_active_share": "filter active (share of robot time)",
}
#: Label of the second component of a pair axis (drawn against it where only the second
#: component varies).
U2_LABELS = {
    "disturbance": "disturbance bound d2 on u2 (rad/s)",
    "slip": "slip factor s2 on u2",
}
