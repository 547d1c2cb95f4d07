"""The self-triggered supervisor's scheduler (Numba): at a send, predict the motion under
the held command on the exact arc and find the first tick at which (9) would fire.

:func:`schedule` moves a copy of the reported state sample by sample exactly as the engine
moves the robot (:func:`etnav.engine.stages.arc_pose` repeats the operations of
:func:`etnav.engine.heading.sample_heading`, and the ``eps`` circle is searched as
:func:`etnav.engine.kernel.advance_arc` does), computes the law's fresh command and ``W``
at each predicted tick and applies the event rule (9) with its tie reading. With a
perfect model the predicted states are the robot's, bit for bit, so the self-triggered
supervisor sends exactly the event trigger's commands at the same ticks, while it needs
a state report only at its sends.
"""

from __future__ import annotations

import numba as nb

from .arcs import first_entry
from .jit import LEAF
from .stages import arc_pose
from .step import builtin_control, builtin_W2, decide_event

#: "No further send": the predicted motion reaches the circle first.
NEVER = 1e300


# a real call (at sends only): inlined into the kernels it would multiply their compile time
@nb.njit(**LEAF)
def schedule(law_u, law_w, law_id, lp, tp, k, h, kmax, eps, search, x, y, th, c, s, e,
             u1h, u2h, u1m, u2m):
    """Time of the next send after a send at tick ``k`` from the reported state
    ``(x, y, th, c, s, e)`` with the held command ``(u1h, u2h)``: the first predicted
    tick ``j < kmax`` where (9) fires, as ``j h``; :data:`NEVER` when the predicted
    motion reaches the ``eps`` circle first or no tick fires."""
    j = k
    eps2 = eps * eps
    while j + 1 < kmax:
        r2 = x * x + y * y
        if search:
            reach = eps + abs(u1h) * h
            if r2 <= reach * reach and first_entry(x, y, c, s, u1h, u2h, h, eps2) >= 0.0:
                return NEVER
        x, y, th, c, s, e = arc_pose(x, y, th, c, s, e, u1h, u2h, h)
        j += 1
        r2 = x * x + y * y
        if not search and r2 <= eps2:
            return NEVER
        if law_u is None:
            u1n, u2n = builtin_control(law_id, lp, x, y, th, c, s, e, r2, u1m, u2m)
            Wh, Wn = builtin_W2(law_id, lp, x, y, th, c, s, e, r2, u1h, u2h, u1n, u2n)
        else:
            u1n, u2n = law_u(lp, x, y, th, c, s, e, r2, u1m, u2m)
            Wh = law_w(lp, x, y, th, c, s, e, r2, u1h, u2h)
            Wn = law_w(lp, x, y, th, c, s, e, r2, u1n, u2n)
        if decide_event(tp, tp, 0.0, 0.0, x, y, th, x, y, th, u1h, u2h, u1n, u2n, Wh, Wn):
            return j * h
    return NEVER
