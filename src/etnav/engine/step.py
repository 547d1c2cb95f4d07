"""The compiled decision step shared by both engines: control law, ``W``, trigger, send.

A tick of the supervisor, in :mod:`etnav.engine.kernel` (one robot) and in
:mod:`etnav.engine.fleet_kernel` (a fleet) alike, is :func:`decision` followed, when it sends,
by :func:`book_send`. Both are inlined (``inline="always"``) into the two engines, as
:func:`etnav.engine.kernel.advance_arc` is for the motion: the engines cannot drift apart, and a
perfect network reproduces :func:`etnav.simulate` bit for bit by construction.

**Laws.** A law's compiled rule is
``control(lp, x, y, th, c, s, e, r2, u1max, u2max) -> (u1, u2)`` where ``lp`` is the
run's row of the law's parameter matrix, ``(x, y, th)`` the observed state relative to
the waypoint, ``(c, s) = (cos th, sin th)``, ``e`` the heading error and ``r2 = x^2 +
y^2`` (the engine carries these exactly, so every law sees the same bits). Its ``W`` is
``W(lp, x, y, th, c, s, e, r2, u1, u2) -> float``: the derivative of the law's Lyapunov
function along the motion under the command ``(u1, u2)``.

**Triggers.** A trigger's compiled rule is
``decide(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn) -> bool``:
its parameter row ``tp``, its writable per-run state row ``ts``, the tick time and the
last send's time, the observation now and at the last send, the held command (the one
sent last) and the fresh one, and ``W`` under each. Returning true sends the fresh
command. It is not called at a forced send (the first tick of a run or of a leg).

Built-in laws and triggers are dispatched here by small integer ids (the engines pass
``None`` for the rule and an id): a compiled function as an argument gives the kernel a
type that differs in every process, so Numba's disk cache could not be reused. User rules
are compiled first-class arguments of the uncached kernels. The built-ins take array
rows (``lp``, ``tp``, ``ts``) and are therefore inlined (``inline="always"``): a real call
would update the rows' reference counts, atomically, at every tick.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb

from . import law_rules as _lr
from . import trigger_rules as _tr
from .jit import CACHE, LEAF

#: Built-in law ids (see :mod:`etnav.laws`; the rules of the others are in
#: :mod:`etnav.engine.law_rules`).
EFIMOV = 0
AICARDI = 1
MOVE_TO_POINT = 2
TURN_THEN_GO = 3
#: Built-in trigger ids (see :mod:`etnav.triggers`).
PERIODIC = 0
EVENT = 1
RELATIVE = 2
DYNAMIC = 3
#: The deadband wrapper around a built-in rule, whose id is ``tp[-3]`` (its own
#: parameters ``du1, du2`` are ``tp[-2:]``, the wrapped rule's come first).
DEADBAND = 4
#: The self-triggered rule (its scheduler is :mod:`etnav.engine.selftrig`).
SELF = 9


@nb.njit(**LEAF)
def sat(s: float) -> float:
    if s > 1.0:
        return 1.0
    if s < -1.0:
        return -1.0
    return s


@nb.njit(**LEAF)
def control(p, q, e, r2, k1, k2, eta, u1max, u2max):
    """Control (5) from ``p = x cos th + y sin th``, ``q = x sin th - y cos th``, ``e``."""
    u1 = -math.exp(-eta * e * e) * u1max * sat(k1 * p)
    thd_dot = u1 * q / r2 if r2 > 0.0 else 0.0
    u2 = -u2max * sat(k2 * e - thd_dot / u2max)
    return u1, u2


@nb.njit(**LEAF)
def lyap_W(u1, u2, p, q, e, r2, gamma):
    """``W(X, U)`` of (3) for the control ``(u1, u2)``."""
    thd_dot = u1 * q / r2 if r2 > 0.0 else 0.0
    return 2.0 * u1 * p + 2.0 * gamma * e * (u2 - thd_dot)


# --- built-in laws ---------------------------------------------------------------------


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def efimov_control(lp, x, y, th, c, s, e, r2, u1max, u2max):
    """The paper's law (5); ``lp = [k1, k2, eta, gamma]``."""
    return control(x * c + y * s, x * s - y * c, e, r2, lp[0], lp[1], lp[2], u1max, u2max)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def efimov_W(lp, x, y, th, c, s, e, r2, u1, u2):
    """``W`` (3) of ``V = x^2 + y^2 + gamma e^2``, ``gamma = lp[3]``."""
    return lyap_W(u1, u2, x * c + y * s, x * s - y * c, e, r2, lp[3])


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def builtin_control(law_id, lp, x, y, th, c, s, e, r2, u1max, u2max):
    """The built-in law number ``law_id`` (:data:`EFIMOV` first: the paper's law is the
    common case)."""
    if law_id is None or law_id == EFIMOV:
        return efimov_control(lp, x, y, th, c, s, e, r2, u1max, u2max)
    if law_id == AICARDI:
        return _lr.aicardi_control(lp, x, y, th, c, s, e, r2, u1max, u2max)
    if law_id == MOVE_TO_POINT:
        return _lr.move_to_point_control(lp, x, y, th, c, s, e, r2, u1max, u2max)
    return _lr.turn_then_go_control(lp, x, y, th, c, s, e, r2, u1max, u2max)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def builtin_W(law_id, lp, x, y, th, c, s, e, r2, u1, u2):
    """``W`` of the built-in law number ``law_id``: its own ``V``'s, or for a law without
    one (``move-to-point``, ``turn-then-go``) the paper's ``W`` (3) with its ``gamma``."""
    if law_id is None or law_id == EFIMOV:
        return efimov_W(lp, x, y, th, c, s, e, r2, u1, u2)
    if law_id == AICARDI:
        return _lr.aicardi_W(lp, x, y, th, c, s, e, r2, u1, u2)
    if law_id == MOVE_TO_POINT:
        return _lr.move_to_point_W(lp, x, y, th, c, s, e, r2, u1, u2)
    return _lr.turn_then_go_W(lp, x, y, th, c, s, e, r2, u1, u2)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def builtin_W2(law_id, lp, x, y, th, c, s, e, r2, u1h, u2h, u1n, u2n):
    """``(W(U_held), W(U_fresh))`` of the built-in law ``law_id``: one dispatch, so that
    each law's ``W`` is inlined once (every inlined copy costs compile time)."""
    if law_id is None or law_id == EFIMOV:
        return (efimov_W(lp, x, y, th, c, s, e, r2, u1h, u2h),
                efimov_W(lp, x, y, th, c, s, e, r2, u1n, u2n))
    if law_id == AICARDI:
        return (_lr.aicardi_W(lp, x, y, th, c, s, e, r2, u1h, u2h),
                _lr.aicardi_W(lp, x, y, th, c, s, e, r2, u1n, u2n))
    if law_id == MOVE_TO_POINT:
        return (_lr.move_to_point_W(lp, x, y, th, c, s, e, r2, u1h, u2h),
                _lr.move_to_point_W(lp, x, y, th, c, s, e, r2, u1n, u2n))
    return (_lr.turn_then_go_W(lp, x, y, th, c, s, e, r2, u1h, u2h),
            _lr.turn_then_go_W(lp, x, y, th, c, s, e, r2, u1n, u2n))


# --- built-in trigger rules ------------------------------------------------------------


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def event_rule(tp, Wh, Wn):
    """Event trigger (9): send when ``W(X, U(t_k)) >= alpha W(X, U(t))``; ``tp = [alpha,
    tie]``, ``tie = 1`` the strict reading ``>`` (a tie holds)."""
    if tp[1] != 0.0:
        return Wh > tp[0] * Wn
    return Wh >= tp[0] * Wn


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def decide_periodic(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
    """Periodic sample-and-hold: send at every tick."""
    return True


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def decide_event(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
    """:func:`event_rule` (9) with the trigger seam's signature."""
    return event_rule(tp, Wh, Wn)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def decide_self(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
    """Self-triggered: send at the time ``ts[0]`` that the engine schedules at each send
    (:func:`etnav.engine.selftrig.schedule`); ``tp = [alpha, tie]`` as (9)'s."""
    return t >= ts[0]


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def family9_rule(kind, tp, ts, t, Wh, Wn):
    """The built-in rule number ``kind`` of the (9) family (:data:`SELF`,
    :data:`PERIODIC`, else :data:`EVENT`), as its ``decide_*`` seam function decides."""
    if kind == SELF:
        return t >= ts[0]
    if kind == PERIODIC:
        return True
    return event_rule(tp, Wh, Wn)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def builtin_rule(kind, tp, ts, t, x, y, th, xl, yl, thl, Wh, Wn):
    """The built-in rule number ``kind`` other than a wrapper (:data:`PERIODIC`,
    :data:`EVENT`, :data:`RELATIVE`, :data:`DYNAMIC`, :data:`SELF`), as its ``decide_*``
    seam function decides, from the arguments the built-ins read (each argument of an
    inlined call is code of its own in the engine: see :mod:`etnav.engine.trigger_rules`)."""
    if kind == RELATIVE:
        return _tr.relative_rule(tp, x, y, th, xl, yl, thl)
    if kind == DYNAMIC:
        return _tr.dynamic_rule(tp, ts, Wh, Wn)
    return family9_rule(kind, tp, ts, t, Wh, Wn)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def builtin_decide(kind, tp, ts, t, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
    """The built-in rule number ``kind``: :func:`builtin_rule`, or :data:`DEADBAND`
    around the built-in rule ``tp[-3]`` (which sees every tick; its send is vetoed when
    the fresh command is within the deadband: ``trigger_rules.within_deadband``)."""
    # one inlined copy of the rules (each copy costs compile time)
    rule = int(tp[tp.shape[0] - 3]) if kind == DEADBAND else kind
    send = builtin_rule(rule, tp, ts, t, x, y, th, xl, yl, thl, Wh, Wn)
    if kind == DEADBAND and send:
        return not _tr.within_deadband(tp, u1h, u2h, u1n, u2n)
    return send


# --- the shared tick -------------------------------------------------------------------

#: The built-in rules of the (9) family (:func:`family9_rule`), which
#: :data:`paper_decision` serves.
PAPER_RULES = (PERIODIC, EVENT, SELF)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def paper_control(law_id, lp, x, y, th, c, s, e, r2, u1max, u2max):
    """:func:`builtin_control` of an engine compiled for the paper's law alone."""
    return efimov_control(lp, x, y, th, c, s, e, r2, u1max, u2max)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def paper_W2(law_id, lp, x, y, th, c, s, e, r2, u1h, u2h, u1n, u2n):
    """:func:`builtin_W2` of an engine compiled for the paper's law alone."""
    return (efimov_W(lp, x, y, th, c, s, e, r2, u1h, u2h),
            efimov_W(lp, x, y, th, c, s, e, r2, u1n, u2n))


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def paper_decide(kind, tp, ts, t, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
    """:func:`builtin_decide` of an engine compiled for :data:`PAPER_RULES` alone."""
    return family9_rule(kind, tp, ts, t, Wh, Wn)


def _decision_with(control_rule: Any, w2_rule: Any, decide_rule: Any) -> Any:
    """The decision step whose built-in laws are ``control_rule`` and ``w2_rule`` and
    whose built-in triggers are ``decide_rule`` (with :func:`builtin_control`'s,
    :func:`builtin_W2`'s and :func:`builtin_decide`'s signatures)."""

    @nb.njit(nogil=True, error_model="numpy", inline="always")
    def decision(law_u, law_w, law_id, lp, decide, kind, tp, ts, forced, t, t_last,
                 x, y, th, c, s, e, r2, u1max, u2max, u1h, u2h, xl, yl, thl):
        """One tick of the supervisor: the fresh command from the observation and whether to
        send it.

        ``law_u``/``law_w`` are a user law's compiled rules, or ``None`` for the built-in law
        ``law_id``; ``decide`` a user trigger's, or ``None`` for the built-in rule ``kind``.
        ``forced`` sends without asking the trigger (first tick of a run or a leg).
        ``(x, y, th, c, s, e, r2)`` is the observation at the tick (the true state, or the
        estimate of :mod:`etnav.engine.stages`, computed by the engine before this step).
        Returns ``(send, u1n, u2n, xo, yo, tho)``: the observation too, which the caller
        keeps as ``(xl, yl, thl)`` when it sends."""
        if law_u is None:
            u1n, u2n = control_rule(law_id, lp, x, y, th, c, s, e, r2, u1max, u2max)
        else:
            u1n, u2n = law_u(lp, x, y, th, c, s, e, r2, u1max, u2max)
        if forced:
            send = True
        else:
            if law_w is None:
                Wh, Wn = w2_rule(law_id, lp, x, y, th, c, s, e, r2, u1h, u2h, u1n, u2n)
            else:
                Wh = law_w(lp, x, y, th, c, s, e, r2, u1h, u2h)
                Wn = law_w(lp, x, y, th, c, s, e, r2, u1n, u2n)
            if decide is None:
                send = decide_rule(kind, tp, ts, t, x, y, th, xl, yl, thl, u1h, u2h, u1n,
                                   u2n, Wh, Wn)
            else:
                send = decide(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh,
                              Wn)
        return send, u1n, u2n, x, y, th

    return decision


#: The decision step of every engine (:func:`_decision_with` the built-in rules by id).
decision = _decision_with(builtin_control, builtin_W2, builtin_decide)
#: The same for the paper's method alone: its law (5) with a rule of :data:`PAPER_RULES`.
#: The single-robot engine calls it where ``law_id`` is ``None``, a branch that Numba
#: prunes before it inlines, so that engine's specialisation for the paper's method does
#: not copy (and compile) the other laws' and triggers' rules.
paper_decision = _decision_with(paper_control, paper_W2, paper_decide)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def book_send(t, nup, t_first, t_last, miet):
    """Message bookkeeping of a send at ``t``: returns the new ``(nup, t_first, t_last,
    miet)`` (count, first and last send times, shortest inter-event time)."""
    if nup > 0:
        d = t - t_last
        if d < miet:
            miet = d
    else:
        t_first = t
    return nup + 1, t_first, t, miet
