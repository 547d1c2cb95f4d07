"""Whether this tree's single-robot engine gives the same bits as another tree's: under
the stages, eight stage settings (EKF, noise, predictor with dropouts, bias, slip, delay
with a disturbance, delay with the predictor, identity) with the event and the periodic
trigger; without them, every built-in law with every built-in sampled trigger (periodic,
event, relative, dynamic, self-triggered, a deadband around the event trigger); 300
random initial poses each, every result array and the recorded trajectories,
observations and covariances. Prints one JSON object (``same``: all arrays equal).

Usage::

    python scripts/same_bits.py ../etnav-before/src         # this tree: ./src
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ("T", "s", "n_ticks", "updates", "final", "status", "m_h", "m_d", "m_s", "min_iet",
          "u_applied_max")


def _dump(path: str) -> None:
    """Run the settings in this process (the tree on ``PYTHONPATH``) and save them."""
    import etnav
    from etnav.stages import Actuator, Observer, Sensor

    rng = np.random.default_rng(5)
    x0 = np.column_stack([rng.uniform(-3, 3, 300) for _ in range(3)])
    x0[0] = (2.0, -0.0, 0.0)  # signed zeros
    x0[1] = (0.0, 1.5, -0.0)
    noise = Sensor(noise_xy=0.02, noise_theta=0.02)
    settings = {
        "ekf": {"sensor": noise, "observer": Observer("ekf")},
        "noise": {"sensor": Sensor(noise_xy=0.05, noise_theta=0.03)},
        "predictor_drop": {"sensor": Sensor(noise_xy=0.02, noise_theta=0.02, p_drop=0.2),
                           "observer": Observer("predictor")},
        "ekf_drop_bias": {"sensor": Sensor(noise_xy=0.02, noise_theta=0.01, p_drop=0.1,
                                           bias=(0.01, -0.02, 0.005)),
                          "observer": Observer("ekf")},
        "slip": {"sensor": noise, "actuator": Actuator(slip=(0.9, 1.1)),
                 "observer": Observer("ekf")},
        "delay_disturbance": {"sensor": Sensor(noise_xy=0.01, noise_theta=0.01),
                              "actuator": Actuator(delay=0.3, disturbance=(0.02, 0.05)),
                              "observer": Observer("ekf")},
        "delay_predictor": {"actuator": Actuator(delay=0.45), "observer": Observer("predictor")},
        "identity": {"sensor": Sensor(), "actuator": Actuator(), "observer": Observer()},
    }
    out: dict[str, np.ndarray] = {}
    for name, kw in settings.items():
        for trig in (etnav.EventTriggered(alpha=0.9), etnav.Periodic()):
            r = etnav.simulate(x0, trigger=trig, seed=3, record=True, **kw)
            key = f"{name}/{type(trig).__name__}"
            for f in FIELDS:
                v = getattr(r, f, None)
                if v is not None:
                    out[f"{key}/{f}"] = np.asarray(v)
            for j, v in enumerate(r._record):  # trajectories, commands, observations
                if isinstance(v, np.ndarray):
                    out[f"{key}/record{j}"] = v
    from etnav.laws import Aicardi, MoveToPoint, TurnThenGo
    from etnav.triggers import Deadband, Dynamic, Relative, SelfTriggered

    laws = (etnav.Efimov(), Aicardi(), MoveToPoint(), TurnThenGo())
    triggers = (etnav.Periodic(), etnav.EventTriggered(alpha=0.9), Relative(sigma=0.2),
                Dynamic(alpha=0.9, lam=2.0, theta=0.5), SelfTriggered(alpha=0.9),
                Deadband(etnav.EventTriggered(alpha=0.9), du1=0.01, du2=0.02))
    for law in laws:
        for trig in triggers:
            r = etnav.simulate(x0, controller=law, trigger=trig, record=True)
            key = f"rules/{type(law).__name__}/{type(trig).__name__}"
            for f in FIELDS:
                v = getattr(r, f, None)
                if v is not None:
                    out[f"{key}/{f}"] = np.asarray(v)
            for j, v in enumerate(r._record):
                if isinstance(v, np.ndarray):
                    out[f"{key}/record{j}"] = v
    np.savez(path, **out)


def compare(script: str, dump: Callable[[str], None], doc: str) -> None:
    """The command line of ``script``: ``--dump PATH`` runs ``dump`` in this process;
    ``OTHER/src`` dumps this tree and that one in two processes and prints which arrays
    differ in their bytes."""
    if len(sys.argv) == 3 and sys.argv[1] == "--dump":
        dump(sys.argv[2])
        return
    if len(sys.argv) != 2:
        sys.exit(doc)
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for k, src in enumerate((str(ROOT / "src"), sys.argv[1])):
            path = os.path.join(tmp, f"{k}.npz")
            env = {**os.environ, "PYTHONPATH": os.path.abspath(src)}
            subprocess.run([sys.executable, script, "--dump", path], env=env, check=True)
            files.append(np.load(path))
        a, b = files
        differ = sorted(k for k in set(a.files) | set(b.files)
                        if k not in a.files or k not in b.files
                        or a[k].shape != b[k].shape or a[k].tobytes() != b[k].tobytes())
        print(json.dumps({"arrays": len(a.files), "values": int(sum(a[k].size for k in a.files)),
                          "differ": differ, "same": not differ}))


def main() -> None:
    compare(__file__, _dump, __doc__ or "")


if __name__ == "__main__":
    main()
