"""Regenerate the figures the docs show (``docs/img/``).

    python scripts/doc_figures.py

``run.png`` is the user guide's run (README's gains, ``alpha = 0.5``); ``figure1.png``
and ``pareto.png`` come from the default reproduction (the same figures as
``etnav reproduce``); ``warehouse20_paths.png`` and ``warehouse20_channel.png`` from
``etnav fleet warehouse20`` (event trigger, periodic baseline; the map under the paths).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"


def main() -> int:
    sys.path.insert(0, str(ROOT / "src"))
    import matplotlib.pyplot as plt
    import numpy as np

    import etnav
    from etnav.fleet.scenario import load_scenario
    from etnav.plots import fleet as fleet_plots
    from etnav.plots import paper as figures
    from etnav.plots.run import plot_run
    from etnav.study.analysis import pareto_table
    from etnav.study.settings import SweepSettings
    from etnav.study.sweep import sweep

    IMG.mkdir(parents=True, exist_ok=True)
    meta = {"Software": None}  # no version or date: same results, same file

    x0 = etnav.initial_pose(2.0, np.deg2rad(120))
    gains = etnav.Gains(k1=5.0, k2=3.0, eta=0.85)
    res = etnav.simulate(x0, gains=gains, trigger=etnav.EventTriggered(alpha=0.5), record=True)
    fig = plot_run(res.trajectory(0), gains=gains, title="2 m, 120 deg, alpha = 0.5")
    fig.savefig(IMG / "run.png", dpi=100, metadata=meta)
    plt.close(fig)

    rep = sweep(SweepSettings())
    figures.figure1(rep).savefig(IMG / "figure1.png", dpi=80, metadata=meta)
    figures.pareto_figure(pareto_table(rep), rate_hz=rep.settings.rate_hz).savefig(
        IMG / "pareto.png", dpi=90, metadata=meta)

    sc = load_scenario("warehouse20")
    ev = sc.run(record=True)
    per = sc.run(trigger=sc.periodic())
    for name, fig in (("paths", fleet_plots.plot_paths(ev, world=sc.world)),
                      ("channel", fleet_plots.plot_channel(ev, per))):
        fig.savefig(IMG / f"warehouse20_{name}.png", dpi=90, metadata=meta)
        plt.close(fig)
    for p in sorted(IMG.glob("*.png")):
        print(f"{p.relative_to(ROOT)}  {p.stat().st_size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
