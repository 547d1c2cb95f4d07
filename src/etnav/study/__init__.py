"""Sections V-VI and the studies beyond them, in layers (each imports only those above):

* :mod:`etnav.study.settings`: what determines a sweep (:class:`SweepSettings`,
  :class:`Priority`), its TOML form and its key.
* :mod:`etnav.study.score`: the score (11), tie-breaking, the Pareto front.
* :mod:`etnav.study.chunk`: one condition's runs (:func:`run_chunk`).
* :mod:`etnav.study.store`: the chunk store and the executors (in-process, Dask).
* :mod:`etnav.study.sweep`: :func:`sweep` and :class:`SweepResult`.
* :mod:`etnav.study.analysis`: the Pareto table and the communication trade-off.
* :mod:`etnav.study.ties`: the chosen event-trigger parameters under ``tie="hold"``.
* :mod:`etnav.study.table1`: the paper's Table I and the comparison with it.
* :mod:`etnav.study.reproduce`: the output folder of ``etnav reproduce``.
* :mod:`etnav.study.robustness`: loss rate x delay sweeps of a fleet scenario.
* :mod:`etnav.study.compare_settings`, :mod:`~etnav.study.compare_run`,
  :mod:`~etnav.study.compare_tables`, :mod:`~etnav.study.compare`: ``etnav compare``,
  every (law, trigger) pair tuned the same way.
* :mod:`etnav.study.methods`: a (law, trigger, observer) triple of the study below.
* :mod:`etnav.study.stages_sweep`: the single-robot robustness study over the stages
  (noise, dropouts, delay, disturbance, slip) with Monte Carlo intervals.
* :mod:`etnav.study.fleet_stages_sweep`: the same for a fleet scenario, crossed with the
  loss rate x network delay, with repetitions over seeds.

The public names are re-exported by :mod:`etnav`; this package re-exports nothing, so
that ``etnav.study.sweep`` and ``etnav.study.reproduce`` stay the modules.
"""
