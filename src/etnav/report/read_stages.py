"""Read the output folders of the robustness studies over the stages for
:mod:`etnav.report.read`:

* ``robustness_stages``: ``<name>_robustness_stages.parquet`` (``etnav robustness
  SCENARIO`` with a stage option: :func:`etnav.study.fleet_stages_sweep.fleet_stage_sweep`),
  its run file ``<name>_robustness_stages_run.json`` (the command's words and versions)
  and the scenario copy ``<name>_scenario.toml``;
* ``robustness_single``: ``single_robustness.parquet`` (``etnav robustness --single``:
  :func:`etnav.study.stages_sweep.stage_sweep`) and its ``settings.toml``.

A folder may hold these beside the loss x delay study's ``<name>_robustness.parquet``
(all three default to ``--out robustness``), and several of each kind (one per
scenario): :func:`robustness_studies` finds every one.
"""

from __future__ import annotations

import dataclasses
import math
import shlex
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ._base import Table, _plain, _read_parquet

__all__ = ["LABELS", "NO_INTERVAL", "SINGLE", "STAGES", "confidence_level", "repetitions",
           "robustness_studies", "swept"]

#: The single-robot study's table (:data:`etnav.cli._robust.TABLE`).
SINGLE = "single_robustness.parquet"
#: The fleet study's table, ``<name>`` + this (:func:`etnav.cli._robust.fleet_files`).
STAGES = "_robustness_stages.parquet"
#: What each robustness study is called in the page.
LABELS = {"robustness": "loss x delay study", "robustness_stages": "study over the stages",
          "robustness_single": "single-robot study over the stages"}


def _is_single(path: Path) -> bool:
    """Whether ``path`` is the single-robot study's table (a loss x delay study of a
    scenario named ``single`` has the same file name, and no ``distance`` column)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..errors import ConfigError

    try:
        names = set(pq.read_schema(path).names)
    except (OSError, pa.ArrowException) as exc:
        raise ConfigError(path.name, f"{type(exc).__name__}: {exc}", "a parquet table",
                          where=str(path.parent)) from None
    return {"method", "distance"} <= names and "loss" not in names


def robustness_studies(folder: Path) -> list[tuple[str, Path]]:
    """``(kind, table file)`` of every robustness study in ``folder``, in page order: the
    loss x delay studies (one per scenario, by scenario name), the fleet studies over the
    stages (likewise), the single-robot study. A folder holds several studies of a kind
    when ``etnav robustness`` ran for several scenarios into it (all default to ``--out
    robustness``)."""
    def by_name(paths: list[Path], suffix: str) -> list[Path]:  # tiny before tiny2
        return sorted(paths, key=lambda p: p.name.removesuffix(suffix))

    links = by_name([p for p in folder.glob("*_robustness.parquet")
                     if p.is_file() and not (p.name == SINGLE and _is_single(p))],
                    "_robustness.parquet")
    out = [("robustness", p) for p in links]
    out += [("robustness_stages", p)
            for p in by_name([p for p in folder.glob("*" + STAGES) if p.is_file()], STAGES)]
    if (folder / SINGLE).is_file() and _is_single(folder / SINGLE):
        out.append(("robustness_single", folder / SINGLE))
    return out


def _key(v: Any) -> Any:
    return tuple(np.asarray(v).tolist()) if isinstance(v, list | tuple | np.ndarray) else v


def swept(df: pd.DataFrame, axes: tuple[str, ...]) -> list[str]:
    """The axes of ``axes`` with more than one value in ``df`` (pairs compared whole)."""
    return [a for a in axes if a in df.columns and df[a].map(_key).nunique(dropna=False) > 1]


def _fixed(df: pd.DataFrame, axes: tuple[str, ...]) -> str:
    """``"noise_theta = 0, slip = (1.0, 1.0)"``: the axes with one value."""
    parts = []
    for a in axes:
        if a in df.columns and a not in swept(df, axes):
            v = _key(df[a].iloc[0])
            parts.append(f"{a} = " + ("the scenario's" if v is None else _text(v)))
    return ", ".join(parts)


def _text(v: Any) -> str:
    """A value as the CLI takes it: ``0.05``, a pair ``0.05:0.1``."""
    if isinstance(v, tuple):
        return ":".join(repr(float(x)) for x in v)
    return repr(float(v))


def confidence_level(df: pd.DataFrame, metrics: tuple[str, ...]) -> float | None:
    """The level of the cells' Student t intervals, read back from a cell with a spread:
    ``c = 2 F_{n-1}(h sqrt(n) / s) - 1`` (``h`` the half width, ``s`` the standard
    deviation of the ``n`` repetition values, ``F`` Student's t distribution). The fleet
    study does not record its level; ``None`` where no cell has a spread."""
    from scipy import stats

    for m in metrics:
        if f"{m}_values" not in df.columns:
            continue
        for vals, lo, hi in zip(df[f"{m}_values"], df[f"{m}_lo"], df[f"{m}_hi"], strict=True):
            x = np.asarray(vals, dtype=np.float64)
            x = x[np.isfinite(x)]
            if x.size >= 2 and math.isfinite(hi - lo) and np.std(x, ddof=1) > 0.0:
                t = 0.5 * (hi - lo) * math.sqrt(x.size) / float(np.std(x, ddof=1))
                return round(float(2.0 * stats.t.cdf(t, x.size - 1) - 1.0), 6)
    return None


#: What an interval bound of a study of one repetition shows (it needs two).
NO_INTERVAL = "n/a (1 repetition)"


def _level_text(level: float | None, reps: int) -> str:
    if reps == 1:
        return "no interval: an interval needs 2 repetitions"
    return ("an interval whose level could not be read back (no cell has a spread)"
            if level is None else f"the {100 * level:g} % interval")


def repetitions(n: int) -> str:
    """``"1 repetition"``, ``"2 repetitions"``."""
    return f"{n} repetition" + ("" if n == 1 else "s")


def _interval_table(table: Table, metrics: tuple[str, ...], reps: int) -> Table:
    """``table`` whose interval bounds show :data:`NO_INTERVAL` where the study has one
    repetition (the files hold NaN there)."""
    if reps != 1:
        return table
    return dataclasses.replace(table, missing={c: NO_INTERVAL for m in metrics
                                               for c in (f"{m}_lo", f"{m}_hi")})


def _metric_cols(metrics: tuple[str, ...]) -> list[str]:
    return [c for m in metrics for c in (m, f"{m}_lo", f"{m}_hi")]


def fleet_stages(p: Path, sources: dict[str, pd.DataFrame], fp: Path) -> dict[str, Any]:
    """The fleet study over the stages of folder ``p`` whose table is ``fp`` (a reader of
    :mod:`etnav.report.read`)."""
    from ..study.fleet_stages_sweep import ALL_AXES, METRICS

    name = fp.name.removesuffix(STAGES)
    df = _read_parquet(p, fp.name, sources, ("method", "reps", "seed", "observer", "loss",
                                             "delay"))
    assert df is not None
    axes = swept(df, ALL_AXES)  # with the density and avoidance axes where the table has them
    level = confidence_level(df, METRICS)
    fixed = _fixed(df, ALL_AXES)
    reps, seed = int(df["reps"].iloc[0]), int(df["seed"].iloc[0])
    seeds = f"seed {seed}" if reps == 1 else f"seeds {seed} to {seed + reps - 1}"
    note = (f"One row per method (trigger/observer) and cell of the grid of {name}: the mean "
            f"over {repetitions(reps)} ({seeds}) and {_level_text(level, reps)} (_lo, "
            "_hi); time in s, messages per robot per second in "
            "1/s; completed and time_limit: missions, summed over the repetitions."
            + (f" Fixed: {fixed}." if fixed else ""))
    tables = [_interval_table(_plain(df, fp.name, "Every cell of the study over the stages",
                                     note, ["method", *axes, "reps", "completed",
                                            "time_limit", *_metric_cols(METRICS)]),
                              METRICS, reps)]
    run = f"{name}_robustness_stages_run.json"
    return {"name": name, "label": f"{LABELS['robustness_stages']} of {name}",
            "tables": tables, "data": {"stages": df}, "manifest": run,
            "rerun": rebuild_fleet(df, p, name), "settings": [f"{name}_scenario.toml"],
            "info": {"axes": axes, "level": level, "fixed": fixed}}


def rebuild_fleet(df: pd.DataFrame, p: Path, name: str) -> str:
    """The command of the fleet study over the stages, rebuilt from its table (for a
    folder without its run file): every axis with its values (giving the scenario's own
    value is the same cell), the observers, repetitions and seed. The triggers are the
    command's (periodic and the scenario's): a table made in Python with others is not
    rerun by it."""
    from ..study.fleet_stages_sweep import STAGE_AXES

    copy = p / f"{name}_scenario.toml"
    words = ["etnav", "robustness", str(copy) if copy.is_file() else name]

    def values(col: str) -> str:
        return ",".join(_text(v) for v in dict.fromkeys(df[col].map(_key)))

    if df["loss"].notna().all():
        words += ["--loss", values("loss"), "--net-delay", values("delay"), "--mean-burst",
                  _text(float(df["mean_burst"].iloc[0]))]
    words += ["--observer", ",".join(dict.fromkeys(df["observer"].astype(str)))]
    for a in STAGE_AXES:  # --noise-xy ... (tau: the input delay, --delay)
        opt = "--delay" if a == "tau" else "--" + a.replace("_", "-")
        if a in ("disturbance", "slip"):  # one value or pair u1,u2 a repeat
            for v in dict.fromkeys(df[a].map(_key)):
                words += [opt, _text(v).replace(":", ",")]
        else:
            words += [opt, values(a)]
    if "fleet_size" in df.columns:
        words += ["--fleet-size", ",".join(str(int(v)) for v in
                                         dict.fromkeys(df["fleet_size"]))]
    if "avoidance" in df.columns:
        words += ["--avoidance", ",".join("on" if v else "off" for v in
                                         dict.fromkeys(df["avoidance"].map(bool)))]
        words += ["--margin", values("margin"), "--sense-radius", values("sense_radius")]
    words += ["--reps", str(int(df["reps"].iloc[0])), "--seed", str(int(df["seed"].iloc[0])),
              "--out", str(p)]
    return shlex.join(words)


def single(p: Path, sources: dict[str, pd.DataFrame], fp: Path) -> dict[str, Any]:
    """The single-robot study over the stages of folder ``p`` whose table is ``fp``
    (:data:`SINGLE`; a reader of :mod:`etnav.report.read`)."""
    from ..study.stages_sweep import AXES, METRICS, StageSweepSettings

    df = _read_parquet(p, fp.name, sources, ("method", "reps", "distance"))
    assert df is not None
    axes = swept(df, AXES)
    settings = p / "settings.toml"
    level = (StageSweepSettings.from_toml(settings).confidence if settings.is_file()
             else None)
    fixed = _fixed(df, AXES)
    reps = int(df["reps"].iloc[0])
    note = (f"One row per method (law/trigger/observer), cell and initial distance (m): the "
            f"mean over {repetitions(reps)} of the per-repetition means over the headings "
            f"and {_level_text(level, reps)} (_lo, _hi); converged: fraction of the runs; T (s), "
            "m_s, m_d, m_h and messages_per_s (1/s) over the runs that converged."
            + (f" Fixed: {fixed}." if fixed else ""))
    tables = [_interval_table(_plain(df, fp.name, "Every cell of the single-robot study",
                                     note, ["method", *axes, "distance", "runs",
                                            "n_converged", *_metric_cols(METRICS)]),
                              METRICS, reps)]
    rerun = shlex.join(["etnav", "robustness", "--single", "--settings", str(settings),
                        "--out", str(p)])
    why = ("rebuilt from settings.toml (the study's settings, written before it ran; the "
           "study records no command)" if settings.is_file() else
           "settings.toml is missing from the folder: the command needs it")
    return {"name": "single robot", "label": LABELS["robustness_single"], "tables": tables,
            "data": {"single": df}, "manifest": None, "rerun": rerun, "rerun_from": why,
            "settings": ["settings.toml"],
            "info": {"axes": axes, "level": level, "fixed": fixed}}
