"""Scenario texts shared by the tests (TOML, as a user would write them)."""

#: Two robots (one with a pass-through waypoint), a lossy downlink, the event trigger.
TINY = """
name = "tiny"
[trigger]
kind = "event"
alpha = 0.5
[network.downlink]
loss = 0.05
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[2.0, 0.0], [2.0, 2.0]]
radius = [0.5, 0.1]
pass_through = [true, false]
[[robots]]
pose = [0.0, 2.0, 1.0]
waypoints = [[2.0, 3.0]]
"""

#: Two robots on a perfect network (one with two legs), the event trigger: short live runs.
TWO_LIVE = """
name = "two_live"
[trigger]
kind = "event"
alpha = 0.9
gamma = 100.0
[[robots]]
pose = [0.0, 0.0, 0.0]
waypoints = [[1.5, 0.0], [1.5, 1.0]]
[[robots]]
pose = [0.0, 2.0, 1.0]
waypoints = [[1.0, 3.0]]
"""
