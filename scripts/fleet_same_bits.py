"""Whether this tree's fleet engine gives the same bits as another tree's: the plain and
the staged robot tick, each with and without the onboard safety filter, on a perfect, a
lossy and a capacity-limited network; every result array and the recorded poses,
velocities and commands. Prints one JSON object (``same``: all arrays equal).

Usage::

    python scripts/fleet_same_bits.py ../etnav-before/src     # this tree: ./src
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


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
    if len(sys.argv) == 3 and sys.argv[1] == "--dump":
        _dump(sys.argv[2])
        return
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    other = Path(sys.argv[1]).resolve()
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for j, src in enumerate((ROOT / "src", other)):
            f = os.path.join(tmp, f"{j}.npz")
            env = {**os.environ, "PYTHONPATH": str(src)}
            subprocess.run([sys.executable, __file__, "--dump", f], check=True, env=env)
            files.append(np.load(f))
        a, b = files
        keys = sorted(set(a.files) | set(b.files))
        diff = [k for k in keys if k not in a.files or k not in b.files
                or a[k].shape != b[k].shape or not np.array_equal(a[k], b[k], equal_nan=True)]
        print(json.dumps({"same": not diff, "arrays": len(keys), "differ": diff[:20]}))
        sys.exit(1 if diff else 0)


if __name__ == "__main__":
    main()
