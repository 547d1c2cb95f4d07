"""The formulas of docs/laws.md, docs/compare.md and docs/triggers.md are the code's.

Each law's and trigger's formula is written below as the docs state it (the exact text is
checked to be in the page, table cells read as GitHub renders them), evaluated at a set
of states and parameters, and compared with the compiled rule the engines dispatch
(``etnav.engine.step.builtin_control``, ``builtin_W``, ``builtin_decide``). A doc that
states another formula than the code computes fails here (issue 25, section 4).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from etnav import EventTriggered, Gains, Periodic
from etnav.engine import step
from etnav.laws import Aicardi, Efimov, MoveToPoint, TurnThenGo
from etnav.triggers import Deadband, Dynamic, Relative
from etnav.triggers.base import params_matrix, rule_of, state_matrix

pytestmark = pytest.mark.numerics

ROOT = Path(__file__).resolve().parents[1]
PIPE = re.compile(r"(?<!\\)\|")
U1MAX, U2MAX = 0.5, 1.65


def page(name: str) -> str:
    """The page's text as a reader sees it: every table row has its header's number of
    cells (GitHub splits a row at every unescaped ``|``, inside code spans too), and the
    escaped ``\\|`` of a cell reads ``|``."""
    lines = (ROOT / "docs" / name).read_text().splitlines()
    fence, ncells = False, None
    for ln in lines:
        if ln.startswith("```"):
            fence = not fence
        if fence or not ln.startswith("|"):
            ncells = None
            continue
        n = len(PIPE.split(ln.strip().strip("|")))
        if ncells is None:
            ncells = n
        assert n == ncells, f"docs/{name}: a table row splits into {n} cells, not " \
                            f"{ncells} (escape | in a cell as \\|): {ln}"
    return "\n".join(lines).replace("\\|", "|")


def states() -> np.ndarray:
    """States around the waypoint: every quadrant, near and far, any heading (none at
    an exact wrap boundary, where ``wrap`` and ``-e`` may differ by 2 pi)."""
    rng = np.random.default_rng(25)
    n = 400
    r = np.exp(rng.uniform(np.log(0.02), np.log(8.0), n))
    b = rng.uniform(-np.pi, np.pi, n)
    th = rng.uniform(-4.0, 4.0, n)
    X = np.stack([r * np.cos(b), r * np.sin(b), th], axis=1)
    # the go/turn threshold of turn-then-go, and headings straight at / away from it
    thd = np.arctan2(-X[:40, 1], -X[:40, 0])
    X[:20, 2] = thd[:20] + rng.choice([-1, 1], 20) * rng.uniform(0.2, 0.5, 20)
    X[20:40, 2] = thd[20:] + np.pi - 1e-3
    return X


def wrap(a: float) -> float:
    """``wrap`` to ``[-pi, pi)``, as the notation defines it."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def clip(v: float, m: float) -> float:
    return min(max(v, -m), m)


def sat(v: float) -> float:
    return clip(v, 1.0)


def sign(v: float) -> float:
    return math.copysign(1.0, v) if v != 0.0 else 0.0


def geometry(x: float, y: float, th: float) -> dict[str, float]:
    """The docs' notation (docs/laws.md): ``rho``, ``theta_d``, ``e``, ``a``."""
    theta_d = math.atan2(-y, -x)
    e = wrap(th - theta_d)
    return {"x": x, "y": y, "theta": th, "rho": math.hypot(x, y), "theta_d": theta_d,
            "e": e, "a": -e}


def engine_args(x: float, y: float, th: float) -> tuple[float, ...]:
    """The arguments the engine passes a law rule: ``x, y, th, c, s, e, r2``."""
    g = geometry(x, y, th)
    return (x, y, th, math.cos(th), math.sin(th), g["e"], x * x + y * y)


# --- laws: (doc text, formula as the doc states it) --------------------------------------

def f_efimov(g: dict[str, float], k1: float, k2: float, eta: float) -> tuple[float, float]:
    # u1 = -exp(-eta e^2) u1max sat(k1 (x cos theta + y sin theta))
    # u2 = -u2max sat(k2 e - theta_d' / u2max), theta_d' from (4)
    x, y, th, e = g["x"], g["y"], g["theta"], g["e"]
    u1 = -math.exp(-eta * e**2) * U1MAX * sat(k1 * (x * math.cos(th) + y * math.sin(th)))
    thd_dot = u1 * (x * math.sin(th) - y * math.cos(th)) / g["rho"] ** 2
    return u1, -U2MAX * sat(k2 * e - thd_dot / U2MAX)


def f_aicardi(g: dict[str, float], ke: float, ka: float) -> tuple[float, float]:
    # u1 = clip(ke rho cos a, u1max), u2 = clip(ka a + ke cos a sin a, u2max)
    a, rho = g["a"], g["rho"]
    return clip(ke * rho * math.cos(a), U1MAX), clip(ka * a + ke * math.cos(a) * math.sin(a),
                                                     U2MAX)


def f_move_to_point(g: dict[str, float], kv: float, kh: float) -> tuple[float, float]:
    # u1 = min(kv rho, u1max), u2 = clip(kh wrap(theta_d - theta), u2max)
    return min(kv * g["rho"], U1MAX), clip(kh * wrap(g["theta_d"] - g["theta"]), U2MAX)


def f_turn_then_go(g: dict[str, float], e_go: float, kh: float) -> tuple[float, float]:
    # |e| >= e_go: u1 = 0, u2 = -u2max sign(e)
    # |e| <  e_go: u1 = min(u1max, k_go rho), u2 = clip(-kh e, u2max)
    # k_go = min(kh e_go, u2max) / (2 sin e_go)
    e = g["e"]
    if abs(e) >= e_go:
        return 0.0, -U2MAX * sign(e)
    k_go = min(kh * e_go, U2MAX) / (2 * math.sin(e_go))
    return min(U1MAX, k_go * g["rho"]), clip(-kh * e, U2MAX)


LAWS: dict[str, tuple[Callable[..., object], Callable[..., tuple[float, float]],
                      dict[str, list[str]], list[tuple[float, ...]]]] = {
    "efimov": (
        lambda k1, k2, eta: Efimov(gains=Gains(k1=k1, k2=k2, eta=eta)), f_efimov,
        {"laws.md": ["u1 = -exp(-eta e^2) u1max sat(k1 (x cos theta + y sin theta))",
                     "u2 = -u2max sat(k2 e - theta_d' / u2max)"],
         "compare.md": ["u1 = -exp(-eta e^2) u1max sat(k1 (x cos theta + y sin theta))",
                        "u2 = -u2max sat(k2 e - theta_d' / u2max)"]},
        [(2.0, 1.5, 0.25), (6.0, 4.0, 2.0), (0.5, 0.8, 0.1)]),
    "aicardi": (
        Aicardi, f_aicardi,
        {"laws.md": ["u1 = clip(ke rho cos a, u1max)", "u2 = clip(ka a + ke cos a sin a, u2max)"],
         "compare.md": ["u1 = clip(ke rho cos a, u1max)",
                        "u2 = clip(ka a + ke cos a sin a, u2max)"]},
        [(1.0, 1.5), (0.25, 8.0), (4.0, 1.0)]),
    "move-to-point": (
        MoveToPoint, f_move_to_point,
        {"laws.md": ["u1 = min(kv rho, u1max)", "u2 = clip(kh wrap(theta_d - theta), u2max)"],
         "compare.md": ["u1 = min(kv rho, u1max)",
                        "u2 = clip(kh wrap(theta_d - theta), u2max)"]},
        [(1.0, 4.0), (0.25, 1.0), (4.0, 8.0)]),
    "turn-then-go": (
        TurnThenGo, f_turn_then_go,
        {"laws.md": ["|e| >= e_go:  u1 = 0,                      u2 = -u2max sign(e)",
                     "|e| <  e_go:  u1 = min(u1max, k_go rho),   u2 = clip(-kh e, u2max)",
                     "k_go = min(kh e_go, u2max) / (2 sin e_go)"],
         "compare.md": ["(`u1 = 0`, `u2 = -u2max sign(e)`) while `|e| >= e_go`",
                        "`u1 = min(u1max, k_go rho)`, `u2 = clip(-kh e, u2max)`",
                        "`k_go = min(kh e_go, u2max) / (2 sin e_go)`"]},
        [(0.35, 4.7), (0.1, 1.0), (1.0, 8.0)]),
}


@pytest.mark.parametrize("name", sorted(LAWS))
def test_law_formula_is_the_compiled_rule(name: str) -> None:
    make, formula, texts, grid = LAWS[name]
    for doc, snippets in texts.items():
        text = page(doc)
        for snip in snippets:
            assert snip in text, f"docs/{doc} does not state {name}'s {snip!r}"
    X = states()
    for params in grid:
        law = make(*params)
        lp = params_matrix(law, 1)[0]
        for x, y, th in X:
            got = step.builtin_control(type(law).law_id, lp, *engine_args(x, y, th),
                                       U1MAX, U2MAX)
            want = formula(geometry(x, y, th), *params)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12,
                                       err_msg=f"{name}{params} at {(x, y, th)}")


def f_W(g: dict[str, float], u1: float, u2: float, gamma: float) -> float:
    # W(X, U) = 2 u1 (x cos theta + y sin theta) + 2 gamma e (u2 - theta_d')
    # theta_d' = u1 (x sin theta - y cos theta) / rho^2
    x, y, th, e = g["x"], g["y"], g["theta"], g["e"]
    thd_dot = u1 * (x * math.sin(th) - y * math.cos(th)) / g["rho"] ** 2
    return 2 * u1 * (x * math.cos(th) + y * math.sin(th)) + 2 * gamma * e * (u2 - thd_dot)


def test_W_is_the_papers_and_aicardis_half_of_it() -> None:
    text = page("laws.md")
    for snip in ("W(X, U) = 2 u1 (x cos theta + y sin theta) + 2 gamma e (u2 - theta_d')",
                 "theta_d' = u1 (x sin theta - y cos theta) / rho^2",
                 "`V = (rho^2 + gamma a^2) / 2`", "its `W` exactly half\n(3)"):
        assert snip in text, snip
    rng = np.random.default_rng(3)
    gamma = 2.5
    for law, half in ((Efimov(gamma=gamma), False), (Aicardi(gamma=gamma), True),
                      (MoveToPoint(gamma=gamma), False), (TurnThenGo(gamma=gamma), False)):
        lp = params_matrix(law, 1)[0]
        for x, y, th in states()[::4]:
            u1, u2 = rng.uniform(-U1MAX, U1MAX), rng.uniform(-U2MAX, U2MAX)
            got = step.builtin_W(type(law).law_id, lp, *engine_args(x, y, th), u1, u2)
            want = f_W(geometry(x, y, th), u1, u2, gamma) * (0.5 if half else 1.0)
            assert got == pytest.approx(want, rel=1e-12, abs=1e-12), (law.name, x, y, th)


# --- triggers -------------------------------------------------------------------------------

def decide(trig: object, ts: np.ndarray, t: float, X: np.ndarray, Xl: np.ndarray,
           Uh: tuple[float, float], Un: tuple[float, float], Wh: float, Wn: float) -> bool:
    """The engine's decision for the built-in ``trig`` (its id, parameter and state rows)."""
    _, kind = rule_of(trig)  # type: ignore[arg-type]
    assert kind >= 0, "a built-in rule"
    tp = params_matrix(trig, 1)[0]
    return bool(step.builtin_decide(kind, tp, ts, t, X[0], X[1], X[2], Xl[0], Xl[1], Xl[2],
                                    Uh[0], Uh[1], Un[0], Un[1], Wh, Wn))


def ticks(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, tuple[float, float],
                                          tuple[float, float], float, float]]:
    """``(X, X_k, U(t_k), U(t), W_held, W_now)`` samples, ties ``W_held == alpha W_now``
    and commands inside and outside a deadband among them."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        X = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-4, 4)])
        Xl = X + rng.normal(scale=[0.3, 0.3, 1.0]) * rng.choice([1e-3, 0.1, 1.0])
        Uh = (rng.uniform(-0.5, 0.5), rng.uniform(-1.65, 1.65))
        du = rng.choice([0.0, 5e-4, 5e-3, 0.1], size=2) * rng.choice([-1, 1], size=2)
        Un = (Uh[0] + du[0], Uh[1] + du[1])
        Wn = -rng.uniform(0.0, 2.0)
        Wh = Wn * rng.uniform(0.0, 1.5) if i % 5 else Wn  # ties at alpha = 1
        out.append((X, Xl, Uh, Un, Wh, Wn))
    return out


def test_event_formula() -> None:
    assert "`W_held >= alpha W_now` (9); `>` with `tie=\"hold\"`" in page("triggers.md")
    assert "`W(X, U(t_k)) >= alpha W(X, U(t))` sends" in page("compare.md")
    for alpha in (1.0, 0.5):
        for tie in ("send", "hold"):
            trig = EventTriggered(alpha=alpha, tie=tie)
            ts = state_matrix(trig, 1)[0]
            for X, Xl, Uh, Un, Wh, Wn in ticks(200, 1):
                want = Wh >= alpha * Wn if tie == "send" else Wh > alpha * Wn
                assert decide(trig, ts, 1.0, X, Xl, Uh, Un, Wh, Wn) == want


def test_periodic_sends_every_tick() -> None:
    assert "| `periodic` | `Periodic` | every tick |" in page("triggers.md")
    trig = Periodic()
    ts = state_matrix(trig, 1)[0]
    assert all(decide(trig, ts, 1.0, *tk) for tk in ticks(20, 2))


def test_relative_formula() -> None:
    for doc in ("triggers.md", "compare.md"):
        text = page(doc)
        assert "`|X(t) - X(t_k)| >= sigma |p(t)|`" in text, doc
        assert "`|X(t) - X(t_k)|² = (x - x_k)² + (y - y_k)² + heading_weight · " \
               "wrap(theta - theta_k)²`" in text, doc
    assert "sigma |X(t)|" not in page("compare.md")
    n_send = 0
    for sigma in (0.05, 0.1, 0.4):
        for w in (0.0, 0.25):
            trig = Relative(sigma=sigma, heading_weight=w)
            ts = state_matrix(trig, 1)[0]
            for X, Xl, Uh, Un, Wh, Wn in ticks(200, 3):
                (x, y, th), (xk, yk, thk) = X, Xl
                err = math.sqrt((x - xk) ** 2 + (y - yk) ** 2 + w * wrap(th - thk) ** 2)
                want = err >= sigma * math.hypot(x, y)
                assert decide(trig, ts, 1.0, X, Xl, Uh, Un, Wh, Wn) == want
                n_send += want
    assert 0 < n_send < 6 * 200  # both outcomes occur


def test_deadband_formula() -> None:
    text = page("triggers.md")
    assert "`|u1(t) - u1(t_k)| <= du1` and `|u2(t) - u2(t_k)| <= du2`" in text
    assert "`|u1(t) - u1(t_k)| <= du1` and `|u2(t) - u2(t_k)| <= du2`" in page("compare.md")
    for du1, du2 in ((1e-3, 1e-3), (1e-2, 1e-6)):
        inner = EventTriggered(alpha=1.0, tie="send")
        trig = Deadband(inner=inner, du1=du1, du2=du2)
        ts = state_matrix(trig, 1)[0]
        for X, Xl, Uh, Un, Wh, Wn in ticks(300, 4):
            inside = abs(Un[0] - Uh[0]) <= du1 and abs(Un[1] - Uh[1]) <= du2
            want = (Wh >= 1.0 * Wn) and not inside
            assert decide(trig, ts, 1.0, X, Xl, Uh, Un, Wh, Wn) == want


def test_dynamic_formula() -> None:
    text = page("triggers.md")
    for snip in ("`g = alpha W_now - W_held`", "eta + theta g < 0",
                 "eta <- max(0, exp(-lam h) eta + (1 - exp(-lam h)) g / lam)",
                 "`g = (alpha - 1) W_now >= 0`",
                 "| `dynamic` | `Dynamic` | `eta + theta (alpha W_now - W_held) < 0` |"):
        assert snip in text, snip
    assert "sends when `eta + theta (alpha W_now - W_held) < 0`" in page("compare.md")
    for alpha, lam, theta, eta0, rate in ((1.0, 1.0, 1.0, 0.0, 5.0), (0.5, 2.0, 10.0, 0.1, 5.0),
                                          (0.7, 5.0, 0.1, 0.3, 2.0)):
        trig = Dynamic(alpha=alpha, lam=lam, theta=theta, eta0=eta0, rate_hz=rate)
        h = 1.0 / rate
        ts = state_matrix(trig, 1)[0]
        eta = eta0
        sends = 0
        for X, Xl, Uh, Un, Wh, Wn in ticks(300, 5):
            g = alpha * Wn - Wh
            want = eta + theta * g < 0
            if want:
                g = (alpha - 1) * Wn
            eta = max(0.0, math.exp(-lam * h) * eta + (1 - math.exp(-lam * h)) * g / lam)
            assert decide(trig, ts, 1.0, X, Xl, Uh, Un, Wh, Wn) == want
            assert ts[0] == pytest.approx(eta, rel=1e-12, abs=1e-15)
            sends += want
        assert 0 < sends < 300


def test_compare_score_formula() -> None:
    from etnav.study.score import score
    from etnav.study.settings import Priority

    text = " ".join(page("compare.md").split())
    assert ("`w_s m_s / max m_s - w_d m_d / min m_d - w_h m_h / min m_h - w_c tf / min tf`"
            in text)
    rng = np.random.default_rng(11)
    m_s, m_d, m_h = rng.uniform(0.5, 1, 9), rng.uniform(1, 2, 9), rng.uniform(0.1, 1, 9)
    tf = rng.uniform(0.5, 5, 9)
    ok = np.ones(9, bool)
    ok[3] = False
    w = Priority("speed", 0.4, 0.3, 0.3, 0.05)
    got = score(m_s, m_d, m_h, ok, w, tf)
    v = ok
    want = (0.4 * m_s / m_s[v].max() - 0.3 * m_d / m_d[v].min() - 0.3 * m_h / m_h[v].min()
            - 0.05 * tf / tf[v].min())
    np.testing.assert_allclose(got[v], want[v], rtol=1e-14)
    assert got[3] == -np.inf
