"""One-at-a-time sensitivity of the metrics to the assumed parameters (tornado data).

For each parameter with a plausible range (low, high), the run is evaluated at low and
at high with every other parameter at its default, and compared with the baseline (all
at defaults). This is a local, one-at-a-time study: it ranks which unknowns matter and
in which direction, it does not capture interactions (use a random sweep for those).
The points run through :func:`rbs_hsd.sweep.engine.run_sweep`, so they use any executor
and resume like a sweep.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from rbs_base.errors import ParameterError, SolverError
from rbs_hsd.sweep.engine import run_sweep
from rbs_hsd.sweep.space import ParameterSpace, run_id

#: Columns of :attr:`SensitivityResult.table` and their units.
TABLE_UNITS = {
    "parameter": "-", "unit": "-", "low": "parameter unit", "high": "parameter unit",
    "default": "parameter unit", "metric": "-", "metric_unit": "-",
    "baseline": "metric unit", "value_low": "metric unit", "value_high": "metric unit",
    "change_low": "1 (relative to baseline)", "change_high": "1 (relative to baseline)",
    "swing": "1 (|change_high - change_low|)",
    "failed": "text: the run error at a range end (empty when both ran)",
}
#: Columns of the table that are empty (NaN) where a range end's run failed.
NAN_COLUMNS = ("value_low", "value_high", "change_low", "change_high", "swing")


@dataclass(frozen=True)
class SensitivityResult:
    """Outcome of :func:`sensitivity`.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per (metric, parameter), sorted by metric then by decreasing ``swing``:
        parameter, unit, low, high, default, metric, metric_unit, baseline, value_low,
        value_high, change_low/high ((value - baseline) / |baseline|, 1), swing
        (|change_high - change_low|, 1), failed (text; with ``on_error="record"``, the
        error of a range end whose run failed, whose value and change are then NaN).
    runs : pandas.DataFrame
        The sweep rows (baseline first, then low/high of each parameter).
    baseline : dict
        Metric -> value at the defaults.
    """

    table: pd.DataFrame
    runs: pd.DataFrame
    baseline: dict


def _relative(value: float, base: float) -> float:
    if base != 0:
        return (value - base) / abs(base)
    # A zero baseline has no relative scale; report "no change" or an unbounded one.
    return 0.0 if value == base else math.copysign(math.inf, value - base)


def _checked_units(ranges: Mapping[str, tuple[float, float]], defaults: Mapping[str, Any],
                   metrics: Sequence[str], units: Mapping[str, str] | None) -> dict:
    """Check the parameters, ranges and metrics of a study; its units as a new dict.

    Raises
    ------
    ParameterError
        No parameter or no metric, a range that is not finite with low < high, or a
        parameter without a default.
    """
    if not ranges:
        raise ParameterError("sensitivity needs at least one parameter with a (low, high) range")
    if not metrics:
        raise ParameterError("sensitivity needs at least one metric")
    units = dict(units or {})
    for n in ranges:
        lo, hi = ranges[n]
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"sensitivity range of '{n}' must be finite with low < high, "
                                 f"got ({lo!r}, {hi!r})")
        if n not in defaults:
            raise ParameterError(f"sensitivity parameter '{n}' has no default value")
    return units


def _study_points(ranges: Mapping[str, tuple[float, float]], base: Mapping[str, Any]
                  ) -> list[dict]:
    """The points of the study: the baseline, then low and high of each parameter.

    A range end equal to the default is the baseline point, so it runs once.
    """
    wanted = [dict(base)]
    for n in ranges:
        for v in ranges[n]:
            wanted.append({**base, n: v})
    unique: dict[str, dict] = {}
    for p in wanted:
        unique.setdefault(run_id(p), p)
    return list(unique.values())


def _error_lookup(rows: pd.DataFrame) -> Callable[[dict], str]:
    """Point -> the error its run recorded in the sweep ``rows`` ("" when it ran)."""
    errors = rows.set_index("run_id")["error"] if "error" in rows.columns else None

    def error_of(point: dict) -> str:
        return "" if errors is None else str(errors.loc[run_id(point)] or "")

    return error_of


def _check_metrics(rows: pd.DataFrame, metrics: Sequence[str], names: Sequence[str]) -> None:
    """Raise ParameterError if the run did not return every metric of the study."""
    missing = [m for m in metrics if m not in rows.columns]
    if missing:
        raise ParameterError(f"the run does not return metric(s) {missing}; it returns "
                             f"{[c for c in rows.columns if c not in ('point', 'run_id', *names)]}")


def _table_row(by_id: pd.DataFrame, parameter: str, metric: str, *,
               ranges: Mapping[str, tuple[float, float]], base: Mapping[str, Any],
               baseline: float, units: Mapping[str, str],
               error_of: Callable[[dict], str]) -> dict:
    """One (metric, parameter) row of the table: the values at low and high, and changes.

    Parameters
    ----------
    by_id : pandas.DataFrame
        The sweep rows indexed by run_id.
    parameter, metric : str
        The parameter varied and the metric reported.
    ranges, base : mapping
        Parameter -> (low, high), and parameter -> default (SI).
    baseline : float
        The metric at the defaults.
    units : mapping
        Parameter and metric units.
    error_of : callable
        Point -> its recorded run error (:func:`_error_lookup`).
    """
    lo, hi = ranges[parameter]
    v_lo = float(by_id.loc[run_id({**base, parameter: lo}), metric])
    v_hi = float(by_id.loc[run_id({**base, parameter: hi}), metric])
    c_lo, c_hi = _relative(v_lo, baseline), _relative(v_hi, baseline)
    failed = "; ".join(f"{end} {v:g}: {err}" for end, v in (("low", lo), ("high", hi))
                       if (err := error_of({**base, parameter: v})))
    return {
        "parameter": parameter, "unit": units.get(parameter, ""), "low": float(lo),
        "high": float(hi), "default": float(base[parameter]), "metric": metric,
        "metric_unit": units.get(metric, ""), "baseline": baseline, "value_low": v_lo,
        "value_high": v_hi, "change_low": c_lo, "change_high": c_hi,
        "swing": abs(c_hi - c_lo), "failed": failed,
    }


def _sorted_table(table: pd.DataFrame, metrics: Sequence[str]) -> pd.DataFrame:
    """The table ordered by metric (as asked), then by decreasing swing, then parameter."""
    order = {m: i for i, m in enumerate(metrics)}
    return (table.assign(_m=table["metric"].map(order))
            .sort_values(["_m", "swing", "parameter"], ascending=[True, False, True],
                         kind="stable")
            .drop(columns="_m").reset_index(drop=True))


def sensitivity(
    *, run: Callable[[dict], dict], ranges: Mapping[str, tuple[float, float]],
    defaults: Mapping[str, Any], metrics: Sequence[str], units: Mapping[str, str] | None = None,
    executor: str = "serial", scheduler: Any = None, n_workers: int | None = None,
    out: str | os.PathLike | None = None, resume: bool = True, progress: bool = True,
    on_error: str = "raise",
) -> SensitivityResult:
    """Low/high one-at-a-time sensitivity of ``metrics`` to the parameters in ``ranges``.

    Parameters
    ----------
    run : callable
        ``run(point) -> metrics`` (see :func:`run_sweep`).
    ranges : mapping
        Parameter -> (low, high), SI, low < high.
    defaults : mapping
        Value of every parameter in ``ranges`` when it is not the one varied.
    metrics : sequence of str
        Metrics to report (each must be returned by ``run``).
    units : mapping, optional
        Parameter and metric units for the table.
    executor, scheduler, n_workers, progress
        As for :func:`run_sweep`.
    out : path, optional
        Table of the raw runs (.csv/.parquet), written and resumed by :func:`run_sweep`.
    resume : bool
        As for :func:`run_sweep`.
    on_error : {"raise", "record"}
        As for :func:`run_sweep`: with "record" a range end whose run fails gets NaN
        values and its error in the ``failed`` column; the baseline must run.

    Returns
    -------
    SensitivityResult

    Raises
    ------
    ParameterError
        No parameter, a bad range, a parameter without default, or a metric the run
        does not return.
    SolverError
        The baseline run failed (with ``on_error="record"``).
    """
    units = _checked_units(ranges, defaults, metrics, units)
    names = list(ranges)
    base = {n: defaults[n] for n in names}
    space = ParameterSpace.from_points(_study_points(ranges, base), purpose="sensitivity",
                                       ranges={k: list(v) for k, v in ranges.items()})
    rows = run_sweep(run=run, space=space, executor=executor, scheduler=scheduler,
                     n_workers=n_workers, out=out, resume=resume, progress=progress,
                     units=units, parameters={"ranges": ranges, "defaults": base},
                     on_error=on_error)
    error_of = _error_lookup(rows)
    if error_of(base):
        raise SolverError(f"sensitivity: the baseline run (every parameter at its default "
                          f"{base}) failed: {error_of(base)}")
    _check_metrics(rows, metrics, names)
    by_id = rows.set_index("run_id")
    baseline = {m: float(by_id.loc[run_id(base), m]) for m in metrics}
    recs = [_table_row(by_id, n, m, ranges=ranges, base=base, baseline=baseline[m],
                       units=units, error_of=error_of)
            for m in metrics for n in names]
    return SensitivityResult(table=_sorted_table(pd.DataFrame(recs), metrics), runs=rows,
                             baseline=baseline)


def tornado_png(result: SensitivityResult, path: str | os.PathLike, *,
                title: str | None = None) -> Path:
    """Tornado chart (:func:`tornado_figure`) of a sensitivity result, as a PNG.

    Parameters
    ----------
    result : SensitivityResult
        From :func:`sensitivity`.
    path : path-like
        PNG file to write (120 dpi).
    title : str, optional
        Figure title.

    Returns
    -------
    Path
        ``path``.
    """
    from rbs_hsd.plotting.sweep_figures import tornado_figure

    fig = tornado_figure(result.table, title=title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def sensitivity_for_run(spec, *, names: Sequence[str] | None = None, **kwargs: Any
                        ) -> SensitivityResult:
    """:func:`sensitivity` of a registered run over its assumed parameters.

    Parameters
    ----------
    spec : rbs_hsd.sweep.runs.RunSpec
        The run (its ``assumed`` plausible ranges, ``defaults()``, ``sensitivity_metrics``
        and units are used).
    names : sequence of str, optional
        Subset of the assumed parameters; default all.
    **kwargs
        executor, scheduler, n_workers, out, resume, progress (see :func:`sensitivity`).
    """
    assumed = spec.assumed
    names = list(assumed) if names is None else list(names)
    bad = [n for n in names if n not in assumed]
    if bad:
        raise ParameterError(f"no plausible range for {bad} in run '{spec.name}'; assumed "
                             f"parameters: {', '.join(assumed)}")
    defaults = spec.defaults()
    return sensitivity(run=spec.func, ranges={n: assumed[n] for n in names},
                       defaults={n: defaults[n] for n in names},
                       metrics=list(spec.sensitivity_metrics),
                       units=spec.units(tuple(names)), **kwargs)
