"""Figures: each function takes computed results and returns a Matplotlib figure (Agg
backend); nothing is computed here.

* :mod:`etnav.plots.run`: one run (path, heading error, ``V``, controls).
* :mod:`etnav.plots.paper`: the paper's Figure 1 and the Pareto view of the event trigger.
* :mod:`etnav.plots.fleet`: fleet paths, channel load, robustness sweeps, the animation.

Import the module you need (this package imports none of them: Matplotlib loads only
when a figure is drawn).
"""
