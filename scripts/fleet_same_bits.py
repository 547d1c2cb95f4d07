"""Whether this tree's fleet engine gives the same bits as another tree's: the plain and
the staged robot tick, each with and without the onboard safety filter, on a perfect, a
lossy and a capacity-limited network; every result array and the recorded poses,
velocities and commands. Prints one JSON object (``same``: all arrays equal, byte for
byte).

Usage::

    python scripts/fleet_same_bits.py ../etnav-before/src     # this tree: ./src
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from same_bits import compare  # scripts/ is not a package


def _dump(path: str) -> None:
    """Run the settings in this process (the tree on ``PYTHONPATH``) and save them."""
    import dataclasses

    from etnav import Network, load_scenario
    from etnav.stages import Actuator, Observer, Sensor

    stages = {
        "plain": {},
        "ekf_delay": {"sensor": Sensor(noise_xy=0.02, noise_theta=0.02),
                      "actuator": Actuator(delay=0.3, disturbance=(0.02, 0.05)),
                      "observer": Observer("ekf")},
        "slip_drop": {"sensor": Sensor(noise_xy=0.01, p_drop=0.1),
                      "actuator": Actuator(slip=(0.9, 1.1)), "observer": Observer("predictor")},
        "delay_only": {"actuator": Actuator(delay=0.45)},
    }
    out: dict[str, np.ndarray] = {}
    for name in ("warehouse20_open", "warehouse20", "swap16"):
        sc = load_scenario(name)
        nets = {"own": sc.network, "lossy": Network.lossy(0.1, 0.05),
                "perfect": Network.perfect()}
        for sname, kw in stages.items():
            for nname, net in nets.items():
                for avoid in (False, True):
                    filt = dataclasses.replace(sc.avoidance, replan_window=0.0) if (
                        avoid and sc.avoidance is not None) else avoid
                    r = sc.run(network=net, record=True, avoidance=filt, **kw)
                    key = f"{name}/{sname}/{nname}/{avoid}"
                    for f in dataclasses.fields(r):
                        v = getattr(r, f.name)
                        if isinstance(v, np.ndarray) and v.dtype != object:
                            out[f"{key}/{f.name}"] = v
    np.savez(path, **out)


def main() -> None:
    compare(__file__, _dump, __doc__ or "")


if __name__ == "__main__":
    main()
