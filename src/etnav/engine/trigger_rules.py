"""Compiled rules of the built-in triggers beyond periodic and (9): ``relative``,
``dynamic`` and the ``deadband`` veto (:mod:`etnav.triggers`).

Each rule is written once, with the arguments it reads (``relative_rule``,
``dynamic_rule``), which :func:`etnav.engine.step.builtin_rule` dispatches by id
(:data:`etnav.engine.step.RELATIVE`, ...): every argument of an inlined call is copied
into the engine's code, and the engines' first-use compile grows with it. The trigger
seam's 16-argument rules (``decide_relative``, ``decide_dynamic``: what the triggers
expose as ``decide``, for user rules that wrap them) call the same. They take the rows
``tp`` (parameters) and ``ts`` (state) and are therefore inlined (``inline="always"``),
as the other built-ins are. The parameter rows are written by the triggers' ``params()``
(``etnav/triggers/relative.py``, ``dynamic.py``, ``deadband.py``).
"""

from __future__ import annotations

import numba as nb

from .arcs import wrap
from .jit import CACHE


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def relative_rule(tp, x, y, th, xl, yl, thl):
    """Tabuada's relative threshold: send when ``|X - X_k| >= sigma |p|`` with ``p = (x,
    y)`` now, ``X_k`` the observation at the last send and the error norm
    ``|X - X_k|^2 = (x - xl)^2 + (y - yl)^2 + w wrap(th - thl)^2`` (``w = 0``: the
    position part alone). Compared squared (the same for ``sigma > 0``);
    ``tp = [sigma, w]``."""
    dx = x - xl
    dy = y - yl
    err2 = dx * dx + dy * dy
    if tp[1] != 0.0:
        dth = wrap(th - thl)
        err2 += tp[1] * dth * dth
    sig = tp[0]
    return err2 >= sig * sig * (x * x + y * y)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def dynamic_rule(tp, ts, Wh, Wn):
    """Girard's dynamic trigger on the margin of (9), ``g = alpha W_now - W_held``.

    Sends when ``eta + theta g < 0`` (strict: a tie holds), then advances the internal
    variable over the coming sample, ``eta' = -lam eta + g`` with ``g`` held at its value
    for the command applied over that sample (``(alpha - 1) W_now`` after a send, when the
    held command becomes the fresh one): ``eta <- max(0, a eta + b g)``, ``a = exp(-lam h)``,
    ``b = (1 - a) / lam`` (the exact solution for constant ``g``). ``tp = [alpha, theta, a,
    b]``, ``ts = [eta]``. The clamp at 0 acts only when ``theta < (exp(lam h) - 1) / lam``
    (below that, a tick that holds has ``g >= -eta / theta`` and keeps ``eta >= 0``).
    """
    alpha = tp[0]
    g = alpha * Wn - Wh
    eta = ts[0]
    send = eta + tp[1] * g < 0.0
    if send:
        g = (alpha - 1.0) * Wn
    eta = tp[2] * eta + tp[3] * g
    ts[0] = eta if eta > 0.0 else 0.0
    return send


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def decide_relative(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
    """:func:`relative_rule` with the trigger seam's signature."""
    return relative_rule(tp, x, y, th, xl, yl, thl)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def decide_dynamic(tp, ts, t, t_last, x, y, th, xl, yl, thl, u1h, u2h, u1n, u2n, Wh, Wn):
    """:func:`dynamic_rule` with the trigger seam's signature."""
    return dynamic_rule(tp, ts, Wh, Wn)


@nb.njit(cache=CACHE, nogil=True, error_model="numpy", inline="always")
def within_deadband(tp, u1h, u2h, u1n, u2n):
    """Whether the fresh command is within the deadband of the held one:
    ``|u1n - u1h| <= du1`` and ``|u2n - u2h| <= du2``, with ``du1, du2`` the last two
    entries of the row ``tp`` (the wrapped rule's own parameters come first)."""
    n = tp.shape[0]
    return abs(u1n - u1h) <= tp[n - 2] and abs(u2n - u2h) <= tp[n - 1]
