"""Numbers quoted in docs/stages.md: the stages on the paper's 2 m conditions.

Usage: ``python scripts/stages_doc.py`` writes ``docs/stages.json`` (and prints it).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from etnav import initial_pose, simulate
from etnav.stages import Actuator, Sensor

OUT = Path(__file__).resolve().parents[1] / "docs" / "stages.json"


def compute() -> dict[str, dict[str, float]]:
    """The numbers of the page's table."""
    # 2 m, the paper's 18 headings 5..175 deg and their mirror images
    hd = np.deg2rad(np.linspace(5.0, 175.0, 18))
    X = initial_pose(np.full(36, 2.0), np.concatenate([hd, -hd]))
    noisy = Sensor(noise_xy=0.05, noise_theta=0.05)
    cases = {
        "perfect": {},
        "noise": {"sensor": noisy},
        "noise_ekf": {"sensor": noisy, "observer": "ekf"},
        "delay": {"actuator": Actuator(delay=0.6)},
        "delay_predictor": {"actuator": Actuator(delay=0.6), "observer": "predictor"},
        "self": {"trigger": "self"},
    }
    out = {}
    for name, kw in cases.items():
        r = simulate(X, seed=1, **kw)
        assert r.reports is not None
        out[name] = {
            "converged": float((r.status == 0).mean()),
            "T": round(float(np.nanmean(r.T)), 3),
            "m_d": round(float(np.nanmean(r.m_d)), 4),
            "messages_per_s": round(float(np.nanmean(r.tf)), 3),
            "reports_per_s": round(float(np.nanmean(r.reports / r.T)), 3),
        }
    return out


def main() -> None:
    out = compute()
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
