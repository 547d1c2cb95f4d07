"""The robot: the unicycle (1), its exact arcs and its velocity bounds (NumPy)."""

from .limits import Limits
from .unicycle import arc_step, unicycle_rhs, wrap_angle

__all__ = ["Limits", "arc_step", "unicycle_rhs", "wrap_angle"]
